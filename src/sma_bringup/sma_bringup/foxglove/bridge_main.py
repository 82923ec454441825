"""Process entry of the ``sma_foxglove`` node: ``ros2 run sma_bringup foxglove``.

``--help`` prints the parameters; a bad parameter (or an address the server cannot bind) exits
2 with one line on stderr; SIGINT/SIGTERM stop the server and the node cleanly (exit 0).
"""

from __future__ import annotations

import sys

from rclpy.exceptions import ParameterException
from sma_common import EXIT_BAD_CONFIG, run_node, user_arguments, wants_help

from .bridge_node import NODE_NAME, FoxgloveBridge
from .config import BridgeConfigError, usage


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_bringup foxglove``; returns the exit code."""
    if wants_help(args):
        print(usage(), end='')
        return 0
    user = user_arguments(args)
    if user:
        print(f'{NODE_NAME}: error: unexpected arguments {user!r} (parameters go after '
              f'--ros-args, e.g. --ros-args -p port:=8766)', file=sys.stderr)
        return EXIT_BAD_CONFIG
    return run_node(NODE_NAME, args, FoxgloveBridge,
                    (BridgeConfigError, ParameterException, TypeError, RuntimeError), 'single')


if __name__ == '__main__':
    sys.exit(main())
