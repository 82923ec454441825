"""What ``ros2 bag info`` prints about a bag, as a mapping and as text.

Pure Python (no rclpy). Times are nanoseconds since the epoch in the mapping; the text shows
them as rosbag2 does (UTC date and the raw nanoseconds).
"""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import Any, Sequence

from .metadata import BagMetadata

_SERVICE_SUFFIX = '/_service_event'


def describe(metadata: BagMetadata, paths: Sequence[Path]) -> dict[str, Any]:
    """The bag's summary: files, size [bytes], storage, times [ns], topics and services.

    Each topic has its type, message count, rate [Hz] over the bag's duration (None when the
    bag spans no time), serialization format and offered QoS profiles.
    """
    seconds = metadata.duration * 1e-9
    topics = []
    for t in sorted(metadata.topics, key=lambda t: t.name):
        topics.append({
            'name': t.name, 'type': t.type, 'count': t.message_count,
            'rate_hz': t.message_count / seconds if seconds > 0 else None,
            'serialization_format': t.serialization_format,
            'offered_qos_profiles': [p.to_dict() for p in t.offered_qos_profiles]})
    return {
        'files': [p.name for p in paths],
        'size_bytes': sum(p.stat().st_size for p in paths if p.is_file()),
        'storage_identifier': metadata.storage_identifier,
        'ros_distro': metadata.ros_distro,
        'compression_format': metadata.compression_format,
        'compression_mode': metadata.compression_mode,
        'duration_ns': metadata.duration,
        'start_ns': metadata.starting_time,
        'end_ns': metadata.starting_time + metadata.duration,
        'message_count': metadata.message_count,
        'topics': [t for t in topics if not t['name'].endswith(_SERVICE_SUFFIX)],
        'services': [t for t in topics if t['name'].endswith(_SERVICE_SUFFIX)],
    }


def _time(ns: int) -> str:
    stamp = datetime.datetime.fromtimestamp(ns // 10**9, datetime.timezone.utc)
    return f'{stamp:%b %d %Y %H:%M:%S}.{ns % 10**9:09d} ({ns // 10**9}.{ns % 10**9:09d})'


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n} B'


def _qos(profiles: list[dict[str, Any]]) -> str:
    if not profiles:
        return 'none recorded'
    return '; '.join(f"{p['reliability']}, {p['durability']}, {p['history']} {p['depth']}"
                     for p in profiles)


def format_text(info: dict[str, Any]) -> str:
    """``info`` laid out as ``ros2 bag info`` prints it, with rate and QoS per topic."""
    label = '{:<19}'.format
    lines = [label('Files:') + ('\n' + ' ' * 19).join(info['files']),
             label('Bag size:') + _size(info['size_bytes']),
             label('Storage id:') + info['storage_identifier'],
             label('ROS Distro:') + (info['ros_distro'] or 'unknown'),
             label('Duration:') + f"{info['duration_ns'] * 1e-9:.9f}s",
             label('Start:') + _time(info['start_ns']),
             label('End:') + _time(info['end_ns']),
             label('Messages:') + str(info['message_count'])]
    if info['compression_mode'] not in ('', 'none'):
        lines.append(label('Compression:') + f"{info['compression_format']} "
                     f"({info['compression_mode']})")
    for key, title in (('topics', 'Topic information:'), ('services', 'Service information:')):
        items = info[key]
        lines.append(title if items else label(title) + '(none)')
        for t in items:
            rate = f"{t['rate_hz']:.1f} Hz" if t['rate_hz'] is not None else 'n/a'
            lines.append(f"  {'Topic' if key == 'topics' else 'Service'}: {t['name']} | "
                         f"Type: {t['type']} | Count: {t['count']} | Rate: {rate} | "
                         f"Serialization Format: {t['serialization_format']} | "
                         f"QoS: {_qos(t['offered_qos_profiles'])}")
    return '\n'.join(lines)
