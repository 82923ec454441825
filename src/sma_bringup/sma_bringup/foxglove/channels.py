"""Which graph topics are forwarded, and the channel each one is advertised as (pure).

A forwarded topic's messages go to clients as the very CDR bytes the middleware delivered
(``message_encoding`` ``cdr``), described by the full ``ros2msg`` definition text of the type
-- the text the bag writer stores (:func:`sma_bag.msgdef.full_text`), which the
Foxglove app and ``@foxglove/rosmsg2-serialization`` parse.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Sequence

from sma_bag.msgdef import full_text

MESSAGE_ENCODING = 'cdr'
SCHEMA_ENCODING = 'ros2msg'


@dataclass(frozen=True)
class ChannelSpec:
    """A channel as the server advertises it: topic, encodings, schema name and text."""

    topic: str
    type_name: str
    schema: bytes
    message_encoding: str = MESSAGE_ENCODING
    schema_encoding: str = SCHEMA_ENCODING


def channel_spec(topic: str, type_name: str) -> ChannelSpec:
    """The channel of ``topic`` carrying ``type_name`` (``'pkg/msg/Type'``).

    Raises
    ------
    MessageDefinitionError
        When the type's ``.msg`` files are not installed.
    """
    return ChannelSpec(topic=topic, type_name=type_name,
                       schema=full_text(type_name).encode('utf-8'))


def select_topics(graph: Iterable[tuple[str, Sequence[str]]], wanted: Iterable[str],
                  ) -> tuple[list[tuple[str, str]], list[str]]:
    """The wanted topics present in the graph, each with its one type; and warnings.

    Parameters
    ----------
    graph : iterable of (str, sequence of str)
        ``node.get_topic_names_and_types()``: absolute names and their types.
    wanted : iterable of str
        Absolute (resolved) names of the topics to forward.

    Returns
    -------
    list of (str, str)
        ``(topic, type)`` in name order; a topic offered with several types is left out.
    list of str
        One warning per topic left out, naming its types.
    """
    want = set(wanted)
    out: list[tuple[str, str]] = []
    warnings: list[str] = []
    for name, types in sorted(graph, key=lambda item: item[0]):
        if name not in want or not types:
            continue
        if len(types) > 1:
            warnings.append(f'topic {name!r} is offered with several types {list(types)!r}: '
                            f'not forwarded')
            continue
        out.append((name, types[0]))
    return out, warnings
