"""Process entry of the ``sma_foxglove`` node: ``ros2 run sma_bringup foxglove``.

``--help`` prints the parameters; a bad parameter (or an address the server cannot bind) exits
2 with one line on stderr; SIGINT/SIGTERM stop the server and the node cleanly (exit 0).
"""

from __future__ import annotations

import sys

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.exceptions import ParameterException
from sma_kinematics.runtime import StopSignals, init_ros, spin_until_stopped

from .bridge_node import NODE_NAME, FoxgloveBridge
from .config import BridgeConfigError, usage

EXIT_BAD_CONFIG = 2


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_bringup foxglove``; returns the exit code."""
    argv = sys.argv[1:] if args is None else list(args)
    user = argv[:argv.index('--ros-args')] if '--ros-args' in argv else argv
    if '-h' in user or '--help' in user:
        print(usage(), end='')
        return 0
    if user:
        print(f'{NODE_NAME}: error: unexpected arguments {user!r} (parameters go after '
              f'--ros-args, e.g. --ros-args -p port:=8766)', file=sys.stderr)
        return EXIT_BAD_CONFIG
    with StopSignals() as stop:
        if not init_ros(NODE_NAME, args):
            return EXIT_BAD_CONFIG
        try:
            node = FoxgloveBridge()
        except (BridgeConfigError, ParameterException, TypeError, RuntimeError) as exc:
            text = ' '.join(str(exc).split())
            print(f'{NODE_NAME}: error: {text}', file=sys.stderr, flush=True)
            rclpy.try_shutdown()
            return EXIT_BAD_CONFIG
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            spin_until_stopped(executor, stop)
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
