"""``ros2 run sma_bringup recover DIR``: make a damaged or unfinished bag readable again.

Rewrites every complete chunk of the bag's MCAP files into a new, valid bag in place (MCAP
summary and footer, ``metadata.yaml``), and says how many messages it saved, how many bytes of
an incomplete tail it discarded, and exactly what else was lost and why (each damaged chunk with
its messages by topic). Complete storage files with a missing or unreadable ``metadata.yaml``
get a rebuilt ``metadata.yaml`` and are not rewritten. A bag that is complete is left alone
(``--force`` rewrites it anyway). Input is never deleted unless a valid bag with its messages
replaced it. Exit status: 0 on success, 2 when nothing can be recovered (nothing is changed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Sequence

from sma_bag.errors import BagError
from sma_bag.recovery import recover_bag

PROG = 'recover'


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``recover``."""
    parser = argparse.ArgumentParser(
        prog=PROG, description='Recover a rosbag2 MCAP bag whose recorder was killed.')
    parser.add_argument('bag', type=Path, help='bag directory')
    parser.add_argument('--force', action='store_true',
                        help='rewrite the bag even if it looks complete')
    parser.add_argument('--keep-original', action='store_true',
                        help='keep each damaged file as <name>.mcap.orig')
    parser.add_argument('-q', '--quiet', action='store_true', help='print only the result')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_bringup recover``."""
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    log = None if args.quiet else (lambda line: print(f'[{PROG}] {line}', flush=True))
    try:
        report = recover_bag(args.bag, force=args.force, keep_original=args.keep_original,
                             log=log)
    except (BagError, OSError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    print(f'[{PROG}] {report.summary()}', flush=True)
    for line in report.lost:
        print(f'[{PROG}] lost: {line}', flush=True)
    if report.kept:
        print(f'[{PROG}] the original file(s) are kept: {", ".join(report.kept)}', flush=True)
    if not report.already_complete:
        for topic, count in sorted(report.per_topic.items()):
            print(f'[{PROG}]   {topic}: {count} messages', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
