"""rosbag2 bags with MCAP storage: writing, reading, QoS rules, recovery, playback timing.

Pure Python modules (no rclpy): :mod:`.writer`, :mod:`.reader`, :mod:`.metadata`, :mod:`.qos`,
:mod:`.msgdef`, :mod:`.recovery`, :mod:`.schedule`, :mod:`.selection`. :mod:`.ros` is the rclpy
adapter used by the ``record`` and ``play`` tools.
"""

from __future__ import annotations

from .errors import (BagError, BagFormatError, BagNotFoundError, BagTopicError, BagWriteError,
                     MessageDefinitionError, QosError)
from .metadata import BagMetadata, FileInfo, TopicInfo
from .qos import QosProfile, adapt_offer_to_recorded_offers, adapt_request_to_offers
from .reader import BagMessage, BagReader
from .recovery import RecoveryReport, recover_bag, scan_mcap
from .schedule import PlaybackSchedule
from .writer import PRESETS, BagWriter

__all__ = [
    'BagError', 'BagFormatError', 'BagMessage', 'BagMetadata', 'BagNotFoundError', 'BagReader',
    'BagTopicError', 'BagWriteError', 'BagWriter', 'FileInfo', 'MessageDefinitionError', 'PRESETS',
    'PlaybackSchedule', 'QosError', 'QosProfile', 'RecoveryReport', 'TopicInfo',
    'adapt_offer_to_recorded_offers', 'adapt_request_to_offers', 'recover_bag', 'scan_mcap',
]
