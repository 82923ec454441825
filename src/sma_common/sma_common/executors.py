"""Executors of the nodes and the spin loop every node process runs.

rclpy is imported inside the functions only, so importing this module loads no ROS library
(the core-module rule of ``test_no_rclpy_in_core``).
"""

from __future__ import annotations

import threading
from typing import Any

__all__ = ['EXECUTORS', 'SPIN_TIMEOUT', 'make_executor', 'spin_until_stopped']

#: Executors a node's ``executor`` parameter may name.
EXECUTORS = ('events', 'single')
#: s, longest wait of one ``spin_once`` in :func:`spin_until_stopped`: the reaction time to a
#: stop signal when no callback is due
SPIN_TIMEOUT = 0.1


def make_executor(kind: str, context: Any = None) -> Any:
    """A new executor: ``events`` (rclpy.experimental.EventsExecutor) or ``single``.

    The EventsExecutor waits on rmw events instead of rebuilding a wait set for every
    ``spin_once``: in this project's measurements its wake-up is about a third of the
    SingleThreadedExecutor's (README, "Measured figures").

    Raises
    ------
    ValueError
        If ``kind`` is not one of :data:`EXECUTORS`.
    """
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single':
        from rclpy.executors import SingleThreadedExecutor
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'executor must be one of {EXECUTORS}, got {kind!r}')


def spin_until_stopped(executor: Any, stop: threading.Event,
                       on_error: Any = None) -> None:
    """Spin ``executor`` until ``stop`` is set or the context shuts down.

    Each wait is bounded by :data:`SPIN_TIMEOUT` (the events executor waits in C++, where a
    signal is not seen). An external shutdown ends the spin quietly. Any other exception
    escaping a callback is passed to ``on_error(exc)`` and the spin goes on, or, without
    ``on_error``, raised.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    while not stop.is_set() and rclpy.ok(context=executor.context):
        try:
            executor.spin_once(timeout_sec=SPIN_TIMEOUT)
        except ExternalShutdownException:
            return
        except Exception as exc:       # noqa: BLE001 -- the caller's backstop decides
            if on_error is None:
                raise
            on_error(exc)
