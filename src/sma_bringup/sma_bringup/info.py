"""``ros2 run sma_bringup info DIR|FILE``: what a bag holds, as ``ros2 bag info`` prints it.

Files, size, storage, duration, start and end, message count, and per topic (service event
topics apart) its type, count, rate, serialization format and QoS. ``--json`` prints the same
as one JSON document. A bag that cannot be read gives a one-line error and exit status 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Sequence

from sma_bag.errors import BagError
from sma_bag.info import describe, format_text
from sma_bag.reader import BagReader

PROG = 'info'


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``info``."""
    parser = argparse.ArgumentParser(prog=PROG, description='Describe a rosbag2 MCAP bag.')
    parser.add_argument('bag', type=Path, help='bag directory, or a single .mcap storage file')
    parser.add_argument('--json', action='store_true', help='print JSON instead of text')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_bringup info``."""
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        reader = BagReader(args.bag)
        info = describe(reader.metadata, reader.paths)
    except (BagError, OSError) as exc:
        print(f'{PROG}: error: {" ".join(str(exc).split())}', file=sys.stderr)
        return 2
    try:
        print(json.dumps(info, indent=2) if args.json else format_text(info), flush=True)
    except BrokenPipeError:
        pass
    return 0


if __name__ == '__main__':
    sys.exit(main())
