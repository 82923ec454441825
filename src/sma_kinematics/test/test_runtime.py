"""Process settings shared by the nodes (sma_kinematics.runtime)."""

from __future__ import annotations

import gc
import os
import signal

import pytest
import rclpy
from rclpy.executors import Executor, SingleThreadedExecutor

from sma_kinematics.runtime import EXECUTORS, StopSignals, freeze_heap, make_executor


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
