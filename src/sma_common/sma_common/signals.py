"""Stop on SIGINT and SIGTERM without ``KeyboardInterrupt``: :class:`StopSignals`."""

from __future__ import annotations

import signal
import threading
from types import TracebackType
from typing import Any

__all__ = ['StopSignals']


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
