"""Process-level settings shared by the nodes of every package: rclpy start, the spin loop,
executor choice, heap freeze, real-time scheduling, stop on SIGINT/SIGTERM.

rclpy is imported inside the functions only, so importing this module loads no ROS library
(the core-module rule of ``test_no_rclpy_in_core``).
"""

from __future__ import annotations

import gc
import os
import signal
import sys
import threading
from types import TracebackType
from typing import Any

#: Executors a node's ``executor`` parameter may name.
EXECUTORS = ('events', 'single')
#: Range of a node's ``thread_priority`` parameter (0: the normal scheduler).
THREAD_PRIORITY_RANGE = (0, 99)
#: [s] sys.setswitchinterval under SCHED_FIFO (Python's default is 5 ms).
SWITCH_INTERVAL = 2.0e-4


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


def check_thread_priority(priority: Any) -> int:
    """``priority`` if it is an integer in :data:`THREAD_PRIORITY_RANGE`, else ValueError."""
    lo, hi = THREAD_PRIORITY_RANGE
    if isinstance(priority, bool) or not isinstance(priority, int) or not lo <= priority <= hi:
        raise ValueError(f'thread_priority must be an integer in [{lo}, {hi}], got {priority!r}')
    return priority


def set_thread_priority(priority: int, logger: Any = None) -> str:
    """Run every thread of this process under SCHED_FIFO at ``priority`` (1-99).

    As ros2_control's controller_manager does with its ``thread_priority``: on a machine whose
    cores are shared, the 1 kHz loop then holds (README, "Measured figures"). Threads started
    later inherit the policy from the thread that starts them. 0 leaves the scheduling alone.
    Linux only; needs CAP_SYS_NICE or an ``rtprio`` limit (``/etc/security/limits.conf``).
    With a ``logger`` (an rclpy node's), the outcome is logged: INFO when applied, WARN why not.

    Returns
    -------
    str
        '' when applied (or 0), else why not -- the process keeps the normal scheduler.

    Raises
    ------
    ValueError
        If ``priority`` is not an integer in :data:`THREAD_PRIORITY_RANGE`.
    """
    if check_thread_priority(priority) == 0:
        return ''
    if not hasattr(os, 'sched_setscheduler'):
        why = 'thread_priority: SCHED_FIFO is not available on this system'
        if logger is not None:
            logger.warning(why)
        return why
    param = os.sched_param(priority)
    try:
        tids = sorted(int(t) for t in os.listdir('/proc/self/task'))
    except OSError:
        tids = [0]
    for tid in tids:
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
        except ProcessLookupError:
            continue                                   # a thread that has just ended
        except OSError as exc:
            why = (f'SCHED_FIFO priority {priority} not permitted ({exc.strerror}): needs '
                   f'CAP_SYS_NICE or an rtprio limit; running with the normal scheduler')
            if logger is not None:
                logger.warning(why)
            return why
    # a thread waiting for the GIL asks the holder to drop it after this interval: at the
    # default 5 ms a 1 kHz tick could wait for the sim physics thread several periods
    sys.setswitchinterval(SWITCH_INTERVAL)
    if logger is not None:
        logger.info(f'thread_priority {priority}: {len(tids)} thread(s) under SCHED_FIFO, GIL '
                    f'switch interval {SWITCH_INTERVAL * 1e3:g} ms')
    return ''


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


#: s, longest wait of one ``spin_once`` in :func:`spin_until_stopped`: the reaction time to a
#: stop signal when no callback is due
SPIN_TIMEOUT = 0.1


def init_ros(prog: str, args: list[str] | None) -> bool:
    """``rclpy.init`` with the process's own signal handling (no rclpy handlers: the context
    must outlive Ctrl-C for the nodes' last zero commands; see :class:`StopSignals`).

    Returns False, after one line ``<prog>: error: ...`` on stderr, when rcl cannot parse
    the ``--ros-args`` (an unknown flag, a malformed ``-p`` rule).
    """
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation
    from rclpy.signals import SignalHandlerOptions

    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except rclpy_implementation.RCLError as exc:
        print(f'{prog}: error: {exc}'.splitlines()[0], file=sys.stderr)
        return False
    return True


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


def run_node(prog: str, args: list[str] | None, make_node: Any, errors: tuple,
             executor_kind: Any = 'events') -> int:
    """The whole process of a node without hardware: start rclpy, create the node, spin it
    until SIGINT/SIGTERM, tear down in order (executor, node, context); the exit code.

    ``make_node()`` builds the node; an exception of ``errors`` from it (a bad robot or
    parameter) exits 2 with one line ``<prog>: error: ...`` on stderr, as does an unparsable
    ``--ros-args``. ``executor_kind`` is one of :data:`EXECUTORS` or a function of the node
    giving it (its ``executor`` parameter). The heap is frozen once the node is up.
    """
    import rclpy

    with StopSignals() as stop:
        if not init_ros(prog, args):
            return 2
        try:
            node = make_node()
        except errors as exc:
            text = ' '.join(str(exc).split())
            print(f'{prog}: error: {text}', file=sys.stderr, flush=True)
            rclpy.try_shutdown()
            return 2
        executor = make_executor(executor_kind(node) if callable(executor_kind)
                                 else executor_kind)
        executor.add_node(node)
        # everything alive now lives as long as the process: keep the collector off it
        freeze_heap()
        try:
            spin_until_stopped(executor, stop)
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
    return 0
