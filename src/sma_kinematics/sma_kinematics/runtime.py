"""Process-level settings shared by the nodes of every package: executor choice, heap freeze,
stop on SIGINT/SIGTERM.

rclpy is imported inside the functions only, so importing this module loads no ROS library
(the core-module rule of ``test_no_rclpy_in_core``).
"""

from __future__ import annotations

import gc
import signal
import threading
from types import TracebackType
from typing import Any

#: Executors a node's ``executor`` parameter may name.
EXECUTORS = ('events', 'single')


def make_executor(kind: str, context: Any = None) -> Any:
    """A new executor: ``events`` (rclpy.experimental.EventsExecutor) or ``single``.

    The EventsExecutor waits on rmw events instead of rebuilding a wait set for every
    ``spin_once``: in this project's measurements its wake-up is about a third of the
    SingleThreadedExecutor's (see DESIGN.md, "Measured on this kind of machine").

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


def freeze_heap() -> int:
    """Collect once, then move every object alive now out of the collector's reach.

    Called when a node has finished starting: the imported modules, the robot description and
    the preallocated messages (tens of thousands of objects) are then never traversed again,
    so a full collection during a callback costs what the few objects made since cost, not
    milliseconds. Returns the number of frozen objects.
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


class StopSignals(threading.Event):
    """An event that SIGINT and SIGTERM set, instead of raising ``KeyboardInterrupt``.

    Used as a context manager around a node's spin loop (``while not stop.is_set() and
    rclpy.ok(): executor.spin_once(timeout_sec=...)``): the loop ends within one
    ``spin_once`` timeout and the node makes its hardware safe while the ROS context is still
    valid. An asynchronous ``KeyboardInterrupt`` can land inside a callback's argument
    conversion in rclpy's C++ executor code, where pybind11 turns it into a ``RuntimeError``
    and the signal is lost (the process then has to be killed). The previous handlers are
    restored on exit. Install it in the main thread only (Python delivers signals there).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        super().__init__()
        self.signum: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, _frame: Any) -> None:
        self.signum = signum
        self.set()

    def install(self) -> 'StopSignals':
        """Install the handlers (main thread only); returns self."""
        for sig in self.SIGNALS:
            self._previous.setdefault(sig, signal.signal(sig, self._handle))
        return self

    def restore(self) -> None:
        """Put the handlers found by :meth:`install` back."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def __enter__(self) -> 'StopSignals':
        return self.install()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.restore()
