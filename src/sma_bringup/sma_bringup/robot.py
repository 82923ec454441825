"""``ros2 run sma_bringup robot``: one robot's driver, controller and kinematics in one process.

``robot [--robot R] [--params-file F] [--executor events|single] [--thread-priority N]
[--ros-args ...]``

The three nodes of a robot -- ``sma_driver`` (lifecycle, configured and activated at start as
its ``autostart`` parameter says), ``sma_controller`` and ``sma_kinematics``, the same classes
that ``ros2 run`` starts as three processes -- in one rclpy context, spun by one executor in
one thread: rclpy's counterpart of a component container. Names, topics, services and
parameters are those of the three processes, so every tool sees the same graph, and
``-r __ns:=/robot1`` moves all three. ``-p NAME:=VALUE`` sets the parameter of every node that
declares it; a value for one node goes in a parameter file (``--ros-args --params-file F``,
sections ``/**/sma_controller:`` as in the shipped files, which match under any namespace;
rcl's ``-p sma_controller:kp:=2.0`` matches the node only in the root namespace). The nodes
share one DDS
participant, so ``wire_states``, ``current_command``, ``wire_strain`` and ``sections`` reach
each other through the middleware's intra-process delivery instead of a loopback socket
(still serialized: rclpy has no zero-copy path) and no message waits for another process to
be scheduled.

The robot's shipped parameter file (``share/sma_bringup/config/<robot>.yaml``, as ``sim``
uses) is read unless ``--params-file`` names another; ``--robot`` always wins. Ctrl-C or
SIGTERM: the controller commands zero, the driver zeroes every channel and closes its
backend, the nodes go, exit 0. A bad robot, parameter or ``--ros-args`` exits 2 with one line
on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Sequence

from rclpy.exceptions import ParameterException

from sma_bringup.sim import params_file_for
from sma_common import EXECUTORS, EXIT_BAD_CONFIG, THREAD_PRIORITY_RANGE, NodeHooks, run_nodes
from sma_control.controller_main import PROCESS_HOOKS as CONTROLLER_HOOKS
from sma_control.controller_node import ControllerNode
from sma_control.errors import ControlError
from sma_description import DEFAULT_ROBOT, SHIPPED_ROBOTS
from sma_description.errors import RobotDescriptionError
from sma_driver.driver_node import PROCESS_HOOKS as DRIVER_HOOKS
from sma_driver.driver_node import DriverNode
from sma_driver.errors import DriverConfigError
from sma_kinematics.kinematics_node import KinematicsNode

PROG = 'robot'
#: what a node's constructor raises for a bad robot, parameter or calibration
CONFIG_ERRORS = (RobotDescriptionError, DriverConfigError, ControlError, ParameterException,
                 KeyError, ValueError, TypeError)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=f'ros2 run sma_bringup {PROG}',
        description="One robot's sma_driver, sma_controller and sma_kinematics nodes in one "
                    'process on one executor (topics, names and services unchanged).',
        epilog='Arguments after --ros-args go to all three nodes, e.g. --ros-args -r '
               '__ns:=/robot1 -p backend:=serial -p port:=/dev/ttyACM0 --params-file '
               'mine.yaml (a value for one node: a /**/sma_controller: section in a '
               'parameter file)')
    parser.add_argument('--robot', default=DEFAULT_ROBOT,
                        help=f'shipped robot id ({", ".join(SHIPPED_ROBOTS)}) or robot '
                             f'description YAML (default {DEFAULT_ROBOT})')
    parser.add_argument('--params-file', type=Path, default=None,
                        help="ROS 2 parameter file (default: the robot's shipped "
                             'share/sma_bringup/config/<robot>.yaml, if any)')
    parser.add_argument('--executor', choices=EXECUTORS, default='events',
                        help='executor spinning the three nodes (default events)')
    lo, hi = THREAD_PRIORITY_RANGE
    parser.add_argument('--thread-priority', type=int, default=0, metavar='N',
                        choices=range(lo, hi + 1),
                        help=f'SCHED_FIFO priority {lo + 1}-{hi} of the process (default 0: '
                             'the normal scheduler); needs CAP_SYS_NICE or an rtprio limit')
    return parser


def ros_arguments(robot: str, params_file: Path | None, user: Sequence[str]) -> list[str]:
    """rclpy's arguments: ``--ros-args``, the parameter file, the user's ``--ros-args`` (later
    ones win), then ``robot`` (it always wins)."""
    out = ['--ros-args']
    if params_file is not None:
        out += ['--params-file', str(params_file)]
    out += [a for a in user if a != '--ros-args']
    return out + ['-p', f'robot:={robot}']


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_bringup robot``; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    split = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    opts = build_parser().parse_args(argv[:split])
    params = opts.params_file if opts.params_file is not None else params_file_for(opts.robot)
    if params is not None and not params.is_file():
        print(f'{PROG}: error: parameter file {str(params)!r} not found', file=sys.stderr)
        return EXIT_BAD_CONFIG
    args = [PROG, *ros_arguments(opts.robot, params, argv[split:])]
    return run_nodes(PROG, args, [(DriverNode, DRIVER_HOOKS),
                                  (ControllerNode, CONTROLLER_HOOKS),
                                  (KinematicsNode, NodeHooks())],
                     CONFIG_ERRORS, opts.executor, opts.thread_priority,
                     announce=lambda nodes: _announce(nodes, opts.executor))


def _announce(nodes: Sequence[Any], executor: str) -> None:
    nodes[0].get_logger().info(
        f'{PROG}: {", ".join(n.get_fully_qualified_name() for n in nodes)} in one process '
        f'({executor} executor)')


if __name__ == '__main__':
    sys.exit(main())
