"""Which topics of a bag ``play`` publishes, where, and with which QoS.

Pure Python (no rclpy). Bags written by rosbag2_py scripts and by rosbags may name their topics
without the leading ``/`` (``joint_states``); ROS resolves such a name against the player's
namespace, the root, so ``joint_states`` and ``/joint_states`` are the same topic. The flags
``--topics``, ``--remap`` and ``--qos-override`` are matched on the absolute form of both the
flag and the bag's names, and a flag that matches no topic of the bag is an error that says so
(rosbag2 ignores such a flag silently). Topics whose serialization format is not CDR are
refused: there is no converter for them (rosbag2: "Could not find converter for format ...").
A topic with a QoS override gets no warning that its recorded publishers' profiles differed:
rosbag2 then uses the override instead of adapting (here the override's policies are applied
over the adapted profile, which for such a topic is the default one).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterable, Mapping, Sequence

from . import qos as bq
from .errors import BagFormatError, BagTopicError
from .metadata import TopicInfo

#: The serialization formats the player can publish (the middleware's own).
PLAYABLE_FORMATS = ('cdr',)


@dataclasses.dataclass(frozen=True)
class PlayTopic:
    """One topic to publish: its name in the bag, the topic it goes out on, its QoS."""

    name: str
    out: str
    info: TopicInfo
    profile: bq.QosProfile


def absolute(name: str) -> str:
    """``name`` with the leading ``/`` that ROS resolves a root-namespace name to."""
    return name if name.startswith('/') else '/' + name


def select(topics: Sequence[TopicInfo], requested: Iterable[str] | None = None,
           remaps: Mapping[str, str] | None = None,
           qos_overrides: Mapping[str, Mapping[str, Any]] | None = None
           ) -> tuple[list[PlayTopic], list[str]]:
    """The topics to play, in name order, and warnings for the user.

    Parameters
    ----------
    topics : sequence of TopicInfo
        The bag's topics (names as stored, with or without the leading ``/``).
    requested : iterable of str, optional
        ``--topics``: only these (all topics when None).
    remaps : mapping of str to str, optional
        ``--remap`` FROM -> TO.
    qos_overrides : mapping of str to mapping, optional
        ``--qos-override`` topic -> QoS fields; the topic is the bag's name or the remapped one.

    Raises
    ------
    BagTopicError
        A requested topic, a remap source or a QoS override matches no topic of the bag.
    BagFormatError
        A topic to play has a serialization format other than CDR.
    """
    by_name = {absolute(t.name): t for t in topics}
    known = sorted(by_name)
    remaps = {absolute(k): absolute(v) for k, v in (remaps or {}).items()}
    overrides = {absolute(k): dict(v) for k, v in (qos_overrides or {}).items()}
    if requested is None:
        wanted = known
    else:
        wanted = sorted({absolute(t) for t in requested})
        missing = [t for t in wanted if t not in by_name]
        if missing:
            raise BagTopicError(f'--topics {missing[0]!r} matches no topic of the bag; it has '
                                f'{known!r}')
    for src in remaps:
        if src not in by_name:
            raise BagTopicError(f'--remap {src!r} matches no topic of the bag; it has {known!r}')
    outputs = {remaps.get(name, name) for name in known}
    for key in overrides:
        if key not in by_name and key not in outputs:
            raise BagTopicError(f'--qos-override {key!r} matches no topic of the bag (nor a '
                                f'remapped name); it has {known!r}')
    chosen: list[PlayTopic] = []
    warnings: list[str] = []
    for name in wanted:
        info = by_name[name]
        if info.serialization_format not in PLAYABLE_FORMATS:
            raise BagFormatError(f'topic {name!r} has serialization format '
                                 f'{info.serialization_format!r}: could not find a converter '
                                 f'for it (only {list(PLAYABLE_FORMATS)!r} can be played; '
                                 f'leave the topic out with --topics)')
        out = remaps.get(name, name)
        profile, notes = bq.adapt_offer_to_recorded_offers(info.offered_qos_profiles)
        overridden = [key for key in (name, out) if key in overrides]
        if not overridden:
            warnings += [f'{name}: {text}' for text in notes]
        for key in overridden:
            profile = bq.apply_override(profile, overrides[key])
        chosen.append(PlayTopic(name=info.name, out=out, info=info, profile=profile))
    return chosen, warnings
