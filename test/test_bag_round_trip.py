"""``record`` -> ``play`` -> ``record`` gives the same messages, at the same times.

The first recording is a reference bag (``bags/goergen_3wire``, recorded by ``record`` from the
sim graph); its last two seconds (nine topics, ~1 400 messages, one of them transient-local) are
played by ``play`` while a second ``record`` records the played topics. Both bags are read with
rosbags only: the topics, types, offered reliability and durability, and each topic's sequence
of serialised messages must be identical, and every message must arrive at its recorded time
(relative to the run) within :data:`TIMING_TOLERANCE_NS`, at the recorded rate within
:data:`RATE_TOLERANCE`.
"""

from __future__ import annotations

import statistics
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader
from scipy.stats import theilslopes

REFERENCE = Path(__file__).resolve().parents[1] / 'bags' / 'goergen_3wire'
PLAYED_S = 2.0                      # the bag's last seconds that are played
#: Largest deviation of a message's arrival from its recorded time, relative to the median
#: deviation of the run (player lateness and DDS delivery jitter on a loaded 2-core machine).
TIMING_TOLERANCE_NS = 50_000_000
#: Largest relative error of the playback rate (the Theil-Sen slope of arrival over recorded
#: time; measured 1.0000 quiet and with two busy processes, where a least-squares line read
#: 0.9996, and 0.989 in one full-suite run).
RATE_TOLERANCE = 0.01


def _read(bag: Path, start: int = 0) -> tuple[dict[str, tuple], dict[str, list]]:
    """Per topic: (type, {(reliability, durability)} offered) and [(log_time, data)] from
    ``start`` on."""
    with Reader(bag) as reader:
        topics = {c.topic: (c.msgtype, {(q.reliability.name, q.durability.name)
                                        for q in c.ext.offered_qos_profiles})
                  for c in reader.connections}
        messages: dict[str, list] = {t: [] for t in topics}
        for conn, stamp, data in reader.messages():
            if stamp >= start:
                messages[conn.topic].append((stamp, bytes(data)))
    return topics, messages


@pytest.mark.graph
@pytest.mark.timeout(60)
def test_record_play_record_gives_the_same_messages(ros_graph, tmp_path):
    with Reader(REFERENCE) as reader:
        start = reader.end_time - int(PLAYED_S * 1e9)
        offset_s = (start - reader.start_time) * 1e-9
    ref_topics, ref_messages = _read(REFERENCE, start)
    assert all(ref_messages.values()) and len(ref_topics) == 9

    copy = tmp_path / 'copy'
    recorder = ros_graph.start('sma_bringup', 'record', '-o', str(copy),
                               '--topics', *sorted(ref_topics))
    recorder.wait_for_output(r'waiting for', timeout=20)
    player = ros_graph.start('sma_bringup', 'play', str(REFERENCE),
                             '--start-offset', f'{offset_s:.9f}', '--wait-for-subscribers', '20')
    recorder.wait_for_output(r'ready: recording 9 topic', timeout=25)
    assert player.popen.wait(timeout=25) == 0, player.output()
    sent = sum(map(len, ref_messages.values()))
    assert f'published {sent} messages' in player.output(), player.output()
    assert recorder.stop(timeout=10) == 0, recorder.output()
    assert f'written {sent}, dropped 0' in recorder.output(), recorder.output()

    topics, messages = _read(copy)
    assert topics == ref_topics
    for topic, ref in ref_messages.items():
        got = messages[topic]
        assert [d for _t, d in got] == [d for _t, d in ref], topic
    pairs = [(t_ref - start, t) for topic, ref in ref_messages.items()
             for (t, _d), (t_ref, _r) in zip(messages[topic], ref)]
    first = min(t for _x, t in pairs)
    # Theil-Sen: the median of the pairwise slopes, so that a burst of late deliveries (DDS on
    # a loaded machine) does not tilt the fit as it tilts a least-squares line
    slope = theilslopes([(t - first) * 1e-9 for _x, t in pairs],
                        [x * 1e-9 for x, _t in pairs])[0]
    assert abs(slope - 1.0) <= RATE_TOLERANCE, f'played at {slope:.4f} x the recorded rate'
    deviations = [t - x for x, t in pairs]
    median = statistics.median(deviations)
    worst = max(abs(d - median) for d in deviations)
    assert worst <= TIMING_TOLERANCE_NS, f'a message {worst * 1e-6:.1f} ms off its time'
