"""Process entry of the ``sma_foxglove`` node: ``ros2 run sma_bringup foxglove``.

``--help`` prints the parameters; a bad parameter (or an address the server cannot bind) exits
2 with one line on stderr; SIGINT/SIGTERM stop the server and the node cleanly (exit 0).
"""

from __future__ import annotations

import sys

from rclpy.exceptions import ParameterException
from sma_kinematics.runtime import run_node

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
    return run_node(NODE_NAME, args, FoxgloveBridge,
                    (BridgeConfigError, ParameterException, TypeError, RuntimeError), 'single')


if __name__ == '__main__':
    sys.exit(main())
