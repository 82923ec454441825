"""Process entry of the ``sma_controller`` node: ``ros2 run sma_control controller``.

Prints ``--help``; else runs :class:`~sma_control.controller_node.ControllerNode` through
:func:`sma_common.run_node` (the one start, spin and shutdown order of every node: the
context outlives Ctrl-C for the final zero command) with :data:`PROCESS_HOOKS`: ``~/autotune``
served from a helper thread, zero commanded at the end. A bad robot, parameter, calibration or
``--ros-args`` exits 2 with one line on stderr.
"""

from __future__ import annotations

import sys
import threading
from typing import Callable

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from sma_common import NodeHooks, run_node, wants_help
from sma_description.errors import RobotDescriptionError
from std_srvs.srv import Trigger

from .autotune import AUTOTUNE_THREADS
from .controller_diagnostics import NODE_NAME
from .controller_node import ControllerNode
from .controller_parameters import USAGE
from .errors import ControlError

__all__ = ['CONFIG_ERRORS', 'PROCESS_HOOKS', 'executor_failed', 'main', 'serve_autotune']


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


def _serve_autotune_hook(node: ControllerNode) -> Callable[[], None]:
    """:func:`serve_autotune` as a process hook: returns the function that ends it."""
    helper, executor = serve_autotune(node)

    def end() -> None:
        executor.shutdown(timeout_sec=1.0)
        helper.destroy_node()
    return end


#: The controller's part of a process (its own, or ``sma_bringup robot``'s with driver and
#: kinematics): the autotune helper beside the main executor; a callback exception that no
#: guard caught is counted and the controller commands zero until its next step; at the end it
#: commands zero (before a driver in the same process zeroes its channels and closes its
#: backend).
PROCESS_HOOKS = NodeHooks(attach=_serve_autotune_hook,
                          make_safe=lambda node: node.command_zero(),
                          on_error=executor_failed)

#: What the node's constructor raises for a bad robot, parameter or calibration (exit 2).
CONFIG_ERRORS = (RobotDescriptionError, ControlError, KeyError, ValueError, TypeError,
                 ParameterException)


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_control controller``; returns the exit code."""
    if wants_help(sys.argv[1:] if args is None else args):
        print(USAGE, end='')
        return 0
    return run_node(NODE_NAME, args, ControllerNode, CONFIG_ERRORS,
                    lambda node: node.executor_kind, PROCESS_HOOKS,
                    lambda node: node.thread_priority)
