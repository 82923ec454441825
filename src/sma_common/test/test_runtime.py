"""Process settings shared by the nodes (sma_common: executors, signals, real-time)."""

from __future__ import annotations

import gc
import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest
import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor

from sma_common.executors import EXECUTORS, make_executor
from sma_common.realtime import SWITCH_INTERVAL, freeze_heap, set_thread_priority
from sma_common.signals import StopSignals


def test_make_executor_builds_each_kind_on_the_given_context(context) -> None:
    assert EXECUTORS == ('events', 'single')
    single = make_executor('single', context)
    assert type(single) is SingleThreadedExecutor and single.context is context
    single.shutdown()
    events = make_executor('events', context)
    # The EventsExecutor is a C++ class that only looks like an rclpy Executor.
    assert not isinstance(events, Executor)
    assert type(events).__name__ == 'EventsExecutor'
    node = rclpy.create_node('runtime_probe', context=context)
    calls = []
    node.create_timer(0.001, lambda: calls.append(1))
    events.add_node(node)
    events.spin_once(timeout_sec=1.0)
    assert calls
    events.shutdown()
    node.destroy_node()


def test_make_executor_rejects_an_unknown_kind() -> None:
    with pytest.raises(ValueError, match=r"executor must be one of \('events', 'single'\), "
                                         r"got 'multi'"):
        make_executor('multi')


def test_freeze_heap_moves_live_objects_out_of_collections() -> None:
    keep = [[i] for i in range(1000)]          # container objects the collector tracks
    try:
        frozen = freeze_heap()
        assert frozen == gc.get_freeze_count() >= len(keep)
        assert not any(x is keep for x in gc.get_objects())
    finally:
        gc.unfreeze()
    assert gc.get_freeze_count() == 0
    assert any(x is keep for x in gc.get_objects())


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_stop_signals_set_the_flag_instead_of_raising_and_restore_the_handlers(sig) -> None:
    before = {s: signal.getsignal(s) for s in StopSignals.SIGNALS}
    with StopSignals() as stop:
        assert not stop.is_set()
        os.kill(os.getpid(), sig)               # delivered before the next bytecode
        assert stop.is_set() and stop.signum == sig
    assert {s: signal.getsignal(s) for s in StopSignals.SIGNALS} == before


def test_thread_priority_zero_leaves_the_scheduler_and_bad_values_raise() -> None:
    before = os.sched_getscheduler(0)
    assert set_thread_priority(0) == ''
    assert os.sched_getscheduler(0) == before
    for bad in (-1, 100, 5.0, True, '5'):
        with pytest.raises(ValueError, match='thread_priority must be an integer in'):
            set_thread_priority(bad)


CHILD = textwrap.dedent('''
    import json, os, sys, rclpy
    from sma_common.realtime import set_thread_priority
    rclpy.init()                                  # starts the middleware's threads
    node = rclpy.create_node('priority_probe')
    why = set_thread_priority(7)
    tids = os.listdir('/proc/self/task')
    print(json.dumps({'why': why, 'threads': len(tids),
                      'policies': sorted({os.sched_getscheduler(int(t)) for t in tids}),
                      'fifo': os.SCHED_FIFO, 'other': os.SCHED_OTHER,
                      'priority': os.sched_getparam(0).sched_priority,
                      'switch': sys.getswitchinterval()}))
    node.destroy_node()
    rclpy.shutdown()
''')


@pytest.mark.timeout(60)
def test_thread_priority_puts_every_thread_under_sched_fifo_or_says_why_not() -> None:
    """In a child process (the test process keeps its scheduler): either every thread, the
    middleware's included, runs SCHED_FIFO at the priority, or none does and the reason is
    returned."""
    out = json.loads(subprocess.run([sys.executable, '-c', CHILD], capture_output=True,
                                    text=True, timeout=50, check=True).stdout.splitlines()[-1])
    assert out['threads'] > 1                        # rclpy's threads exist
    if out['why'] == '':
        assert out['policies'] == [out['fifo']] and out['priority'] == 7
        assert out['switch'] == pytest.approx(SWITCH_INTERVAL)
    else:
        assert 'not permitted' in out['why'] and out['policies'] == [out['other']]
        assert out['switch'] == pytest.approx(0.005)            # Python's default, untouched
