"""The rclpy plumbing the nodes and tools of the workspace share.

* :mod:`.signals` -- :class:`StopSignals`: SIGINT and SIGTERM set a flag instead of raising.
* :mod:`.executors` -- :func:`make_executor` (``events`` | ``single``), :func:`spin_until_stopped`.
* :mod:`.realtime` -- :func:`freeze_heap`, :func:`set_thread_priority` (SCHED_FIFO).
* :mod:`.process` -- :func:`run_nodes` / :func:`run_node`: one start, spin and shutdown order
  for every node process; :class:`NodeHooks`; :func:`init_ros`.
* :mod:`.parameters` -- parameter descriptors with ranges, ``hardware_id``, integers accepted
  for floating-point parameters (imports rcl_interfaces).
* :mod:`.launching` -- :func:`executable_path` (the file ``ros2 run`` starts),
  :func:`claim_domain_id` (a ROS domain id of a graph's own): for whoever starts node processes.

rclpy itself is imported inside functions only: importing this package loads no ROS library
but rcl_interfaces (the messages of the parameter descriptors).
"""

from __future__ import annotations

from .executors import EXECUTORS, SPIN_TIMEOUT, make_executor, spin_until_stopped
from .process import (EXIT_BAD_CONFIG, NodeHooks, init_ros, one_line, run_node, run_nodes,
                      user_arguments, wants_help)
from .realtime import (SWITCH_INTERVAL, THREAD_PRIORITY_RANGE, check_thread_priority,
                       freeze_heap, set_thread_priority)
from .signals import StopSignals

__all__ = ['EXECUTORS', 'EXIT_BAD_CONFIG', 'NodeHooks', 'SPIN_TIMEOUT', 'SWITCH_INTERVAL',
           'StopSignals', 'THREAD_PRIORITY_RANGE', 'check_thread_priority', 'freeze_heap',
           'init_ros', 'make_executor', 'one_line', 'run_node', 'run_nodes',
           'set_thread_priority', 'spin_until_stopped', 'user_arguments', 'wants_help']
