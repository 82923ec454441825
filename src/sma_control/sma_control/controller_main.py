"""Process entry of the ``sma_controller`` node: ``ros2 run sma_control controller``.

Parses ``--help``, initialises rclpy with the node's own signal handling (the context must
outlive Ctrl-C for the final zero command), creates :class:`~sma_control.controller_node.
ControllerNode`, serves ``~/autotune`` from a helper thread and spins until a signal; a bad
robot, parameter, calibration or ``--ros-args`` exits 2 with one line on stderr.
"""

from __future__ import annotations

import sys
import threading

import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from sma_description.errors import RobotDescriptionError
from sma_common import (StopSignals, freeze_heap, init_ros, make_executor, set_thread_priority,
                        spin_until_stopped)
from std_srvs.srv import Trigger

from .autotune import AUTOTUNE_THREADS
from .controller_diagnostics import NODE_NAME
from .controller_node import ControllerNode
from .controller_parameters import USAGE
from .errors import ControlError

__all__ = ['executor_failed', 'main', 'serve_autotune']

EXIT_BAD_CONFIG = 2


def serve_autotune(node: ControllerNode) -> tuple[Node, MultiThreadedExecutor]:
    """Serve ``<node>/autotune`` from a hidden helper node spun in a daemon thread.

    The service call blocks for the whole identification step while the samples that drive
    it are handled by the main executor. (An async callback would starve rclpy 7's
    executors, and a multi-threaded main executor would run queued samples out of order.)
    The helper's own executor is multi-threaded with a reentrant group, so that a second
    call during a run is answered at once (refused, see :meth:`Autotuner.serve`) instead of
    queueing behind the first and running after it.
    """
    helper = Node(f'_{node.get_name()}_autotune', namespace=node.get_namespace(),
                  context=node.context)
    helper.create_service(Trigger, f'{node.get_fully_qualified_name()}/autotune',
                          node.errors.guard('~/autotune', node._on_autotune, node._service_failed),
                          callback_group=ReentrantCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=AUTOTUNE_THREADS, context=node.context)
    executor.add_node(helper)
    threading.Thread(target=executor.spin, name='autotune', daemon=True).start()
    return helper, executor


def executor_failed(node: ControllerNode, exc: Exception) -> None:
    """Backstop of the spin: an exception no callback guard caught is counted and logged,
    and the node commands zero; the spin goes on."""
    node.errors.note('executor', exc)
    node._step_failed(None)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_control controller``; returns the exit code."""
    argv = sys.argv[1:] if args is None else list(args)
    user = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '-h' in user or '--help' in user:
        print(USAGE, end='')
        return 0
    with StopSignals() as stop:
        if not init_ros(NODE_NAME, args):
            return EXIT_BAD_CONFIG
        return _run(stop)


def _run(stop: StopSignals) -> int:
    """Create the node and spin it until ``stop`` is set; the exit code."""
    node = None
    executor = None
    helper = None
    try:
        try:
            node = ControllerNode()
        except (RobotDescriptionError, ControlError, KeyError, ValueError, TypeError,
                rclpy.exceptions.ParameterException) as exc:
            print(f'{NODE_NAME}: error: {exc}'.splitlines()[0], file=sys.stderr)
            return EXIT_BAD_CONFIG
        executor = make_executor(node.executor_kind)
        executor.add_node(node)
        helper = serve_autotune(node)
        set_thread_priority(node.thread_priority, node.get_logger())
        freeze_heap()
        spin_until_stopped(executor, stop, on_error=lambda exc: executor_failed(node, exc))
    finally:
        if helper is not None:
            helper[1].shutdown(timeout_sec=1.0)
            helper[0].destroy_node()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            try:
                node.command_zero()
            except Exception:      # the context may already be gone (external shutdown)
                pass
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
