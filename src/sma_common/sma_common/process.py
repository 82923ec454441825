"""The process of one or more nodes: one start, one spin loop, one shutdown order.

Every node executable of the workspace runs through :func:`run_nodes` (or :func:`run_node`
for a node without hooks):

1. ``rclpy.init`` without rclpy's signal handlers (:func:`init_ros`): SIGINT and SIGTERM set
   a :class:`~sma_common.signals.StopSignals` flag, so the context outlives Ctrl-C for the
   nodes' last zero commands. An unparsable ``--ros-args`` exits 2 with one line on stderr.
2. The nodes are made in order; an exception of ``errors`` from a constructor (a bad robot or
   parameter) exits 2 with one line ``<prog>: error: ...`` on stderr.
3. Each node's :attr:`NodeHooks.start` (the driver's lifecycle autostart: a text returned is a
   reason to exit 2), one executor for all nodes, each node's :attr:`NodeHooks.attach` (helper
   executors, such as the controller's autotune service), the thread priority, and the heap is
   frozen (:func:`~sma_common.realtime.freeze_heap`).
4. Spin until a stop signal or an external shutdown; an exception escaping a callback goes to
   the nodes' :attr:`NodeHooks.on_error` backstops (the spin goes on), or ends the process.
5. Teardown, in this order whatever happened: the attached helpers go, then every node's
   :attr:`NodeHooks.make_safe` in reverse order of creation (the controller commands zero
   before the driver zeroes its channels and closes its backend; each one runs even if an
   earlier one failed), then the executor (before the nodes and the context: an executor left
   to the collector after them crashed the process at exit), the nodes, the context.
"""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from .executors import make_executor, spin_until_stopped
from .realtime import freeze_heap, set_thread_priority
from .signals import StopSignals

__all__ = ['EXIT_BAD_CONFIG', 'NodeHooks', 'init_ros', 'one_line', 'run_node', 'run_nodes',
           'user_arguments', 'wants_help']

#: Exit code of a process whose robot, parameters or arguments are bad.
EXIT_BAD_CONFIG = 2


@dataclass(frozen=True)
class NodeHooks:
    """What a node's process does with it besides spinning it (all optional).

    Attributes
    ----------
    start : callable(node, stop) -> str
        After every node is made, before the spin: '' to go on, else why the node cannot run
        (the process exits 2 with it).
    attach : callable(node) -> callable() or None
        After the executor is made: start what runs beside the main executor; returns the
        function that ends it (called first at teardown).
    make_safe : callable(node)
        At teardown, before the executor goes, for every node that was made (also when the
        process exits 2): leave the hardware safe (zero commands, close the backend). The
        context is still valid, unless it was shut down from outside (an exception is then
        ignored).
    on_error : callable(node, exception)
        Backstop of the spin for an exception no callback guard caught; the spin goes on.
    result : callable(node) -> int
        After the spin: the process's exit code as the node sees it (a node that ends the
        spin itself sets the ``stop`` event given to ``start``); the largest one is returned.
    """

    start: Callable[[Any, threading.Event], str] | None = None
    attach: Callable[[Any], Callable[[], None] | None] | None = None
    make_safe: Callable[[Any], None] | None = None
    on_error: Callable[[Any, Exception], None] | None = None
    result: Callable[[Any], int] | None = None


def one_line(exc: BaseException | str) -> str:
    """The text of ``exc`` on one line (whitespace runs, newlines included, as one space)."""
    return ' '.join(str(exc).split())


def user_arguments(argv: Sequence[str] | None) -> list[str]:
    """The process's own arguments: ``argv`` (default ``sys.argv[1:]``) before ``--ros-args``."""
    args = list(sys.argv[1:] if argv is None else argv)
    return args[:args.index('--ros-args')] if '--ros-args' in args else args


def wants_help(argv: Sequence[str] | None) -> bool:
    """True when the process's own arguments ask for ``-h`` / ``--help``."""
    user = user_arguments(argv)
    return '-h' in user or '--help' in user


def init_ros(prog: str, args: list[str] | None) -> bool:
    """``rclpy.init`` with the process's own signal handling (no rclpy handlers: the context
    must outlive Ctrl-C for the nodes' last zero commands; see
    :class:`~sma_common.signals.StopSignals`).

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


def _choice(value: Any, first: Any) -> Any:
    return value(first) if callable(value) else value


def run_nodes(prog: str, args: list[str] | None,
              parts: Sequence[tuple[Callable[[], Any], NodeHooks]], errors: tuple,
              executor: Any = 'events', thread_priority: Any = 0,
              announce: Callable[[Sequence[Any]], None] | None = None) -> int:
    """The whole process of ``parts`` (node factories with their hooks; module docstring).

    Parameters
    ----------
    prog : str
        The program name of error lines (``<prog>: error: ...``).
    args : list of str, or None
        rclpy's arguments (None: the process's command line).
    parts : sequence of (callable() -> Node, NodeHooks)
        The nodes, made in this order.
    errors : tuple of exception types
        What a factory raises for a bad robot or parameter (exit 2).
    executor : str or callable(node) -> str
        One of :data:`~sma_common.executors.EXECUTORS`, or a function of the first node giving
        it (its ``executor`` parameter).
    thread_priority : int or callable(node) -> int
        SCHED_FIFO priority of the process (0: the normal scheduler), or a function of the
        first node giving it.
    announce : callable(nodes), optional
        Called once everything runs (a log line).

    Returns
    -------
    int
        The exit code: 0 after a stop signal or an external shutdown (or the largest
        :attr:`NodeHooks.result`), 2 for a bad robot, parameter or ``--ros-args``, 1 when
        making a node safe failed at teardown.
    """
    import rclpy

    code = 0
    with StopSignals() as stop:
        if not init_ros(prog, args):
            return EXIT_BAD_CONFIG
        made: list[tuple[Any, NodeHooks]] = []
        spinner = None
        detach: list[Callable[[], None]] = []
        try:
            try:
                for factory, hooks in parts:
                    made.append((factory(), hooks))
            except errors as exc:
                print(f'{prog}: error: {one_line(exc)}', file=sys.stderr, flush=True)
                return EXIT_BAD_CONFIG
            for node, hooks in made:
                why = hooks.start(node, stop) if hooks.start is not None else ''
                if why:
                    print(f'{prog}: error: {one_line(why)}', file=sys.stderr, flush=True)
                    return EXIT_BAD_CONFIG
            first = made[0][0]
            spinner = make_executor(_choice(executor, first))
            for node, _ in made:
                spinner.add_node(node)
            for node, hooks in made:
                end = hooks.attach(node) if hooks.attach is not None else None
                if end is not None:
                    detach.append(end)
            set_thread_priority(_choice(thread_priority, first), first.get_logger())
            # everything alive now lives as long as the process: keep the collector off it
            freeze_heap()
            if announce is not None:
                announce([node for node, _ in made])
            backstops = [(node, hooks.on_error) for node, hooks in made
                         if hooks.on_error is not None]

            def on_error(exc: Exception) -> None:
                for node, backstop in backstops:
                    backstop(node, exc)

            spin_until_stopped(spinner, stop, on_error=on_error if backstops else None)
            code = max([0] + [hooks.result(node) for node, hooks in made
                              if hooks.result is not None])
        finally:
            for end in reversed(detach):
                end()
            for node, hooks in reversed(made):
                if hooks.make_safe is None:
                    continue
                try:
                    hooks.make_safe(node)
                except Exception as exc:  # noqa: BLE001 -- the next node must still run
                    if rclpy.ok():    # (after an external shutdown nothing can be published)
                        print(f'{prog}: error: making {node.get_name()} safe failed: '
                              f'{one_line(exc)}', file=sys.stderr, flush=True)
                        code = 1
            if spinner is not None:
                spinner.shutdown(timeout_sec=1.0)
            for node, _ in reversed(made):
                node.destroy_node()
            rclpy.try_shutdown()
    return code


def run_node(prog: str, args: list[str] | None, make_node: Callable[[], Any], errors: tuple,
             executor_kind: Any = 'events', hooks: NodeHooks = NodeHooks(),
             thread_priority: Any = 0) -> int:
    """:func:`run_nodes` for one node; ``executor_kind`` and ``thread_priority`` as there."""
    return run_nodes(prog, args, [(make_node, hooks)], errors, executor_kind, thread_priority)
