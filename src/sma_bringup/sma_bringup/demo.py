"""``make demo``: the whole simulated graph doing the robot's default task; bag, plots, table.

``python -m sma_bringup.demo --robot R --output DIR [--foxglove]`` (also ``ros2 run sma_bringup
demo``; ``make demo LIVE=1`` adds ``--foxglove``)

Runs the robot's default scenario through the sim runner (:mod:`sma_bringup.sim`: driver with
the sim backend, controller and kinematics node as processes, the scenario publisher and the
recorder), records the contract topics into ``DIR/bag``, then writes the report
(:mod:`sma_bringup.report`) into ``DIR``: ``bending.png`` (setpoint vs self-sensed vs true
central angle), ``currents.png``, ``resistance.png``, ``tip_path.png`` (3-D), ``summary.txt``
(the printed table), and the children's logs in ``DIR/logs``. With ``--foxglove`` the Foxglove
bridge runs with the graph (ws://127.0.0.1:8765, view only); the task starts once a Foxglove
client subscribes, or after :data:`LIVE_WAIT` seconds.

Default task per robot (bounded so that the demo takes well under 3 minutes):

``goergen_3wire``
    ``circle``: 15° central angle, one circle at the paper's 0.05 Hz (2 s ramp + 20 s).
``fish_3segment``
    ``steady_swimming``: a_tail = 0.49 rad (β), 0.5 Hz, four tail beats (8 s).
``atbr_tendril``
    ``trial_a``: ATBR Table I trial a through the controller's feed-forward (~36 s).

DDS stays on this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``); the domain id is
``--domain-id``, else ``ROS_DOMAIN_ID``, else :data:`DEFAULT_DOMAIN_ID`.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from sma_description.errors import RobotDescriptionError
from sma_description import DEFAULT_ROBOT, SHIPPED_ROBOTS, load_robot

DEFAULT_DOMAIN_ID = 71
LIVE_WAIT = 120.0             # s the live demo waits for Foxglove to connect before the task
#: Scenario options of the demo per robot kind (the rest are the scenario's defaults).
DEMO_OPTIONS: dict[str, dict[str, Any]] = {
    'spatial': {'turns': 1.0},
    'planar': {'beats': 4.0},
    'tendril': {},
}


class DemoError(RuntimeError):
    """The demo could not run or produced no usable bag."""


def demo_scenario(description: Any, name: str | None = None) -> tuple[str, dict[str, Any]]:
    """(scenario name, options) the demo runs for a robot."""
    from sma_bringup.scenarios import default_scenario

    kinds = {s.kind for s in description.sections}
    kind = next(iter(kinds)) if len(kinds) == 1 else ''
    chosen = name or default_scenario(description)
    options = dict(DEMO_OPTIONS.get(kind, {})) if name is None else {}
    return chosen, options


def _prepare(output: Path) -> Path:
    """Create ``output``; remove a bag a previous demo left in ``output/bag``."""
    output.mkdir(parents=True, exist_ok=True)
    bag = output / 'bag'
    if bag.exists():
        if not ((bag / 'metadata.yaml').is_file() or not any(bag.iterdir())
                or all(p.suffix in ('.mcap', '.orig') for p in bag.iterdir())):
            raise DemoError(f'{str(bag)!r} exists and is not a bag from a previous demo')
        shutil.rmtree(bag)
    return bag


def run(robot: str, output: Path, scenario: str | None = None,
        domain_id: int | None = None, out: Any = None, foxglove: bool = False) -> int:
    """Run the demo (module docstring); the exit code (0 ok, 1 failed)."""
    from sma_bringup import report
    from sma_bringup.sim import SimOptions
    from sma_bringup.sim import run as run_sim

    out = out if out is not None else sys.stdout
    description = load_robot(robot)
    name, options = demo_scenario(description, scenario)
    bag = _prepare(output)
    if domain_id is None:
        env_id = os.environ.get('ROS_DOMAIN_ID', '').strip()
        domain_id = int(env_id) if env_id.isdigit() else DEFAULT_DOMAIN_ID
    start = time.monotonic()
    code = run_sim(SimOptions(robot=robot, scenario=name, scenario_options=options,
                              record=bag, log_dir=output / 'logs', domain_id=domain_id,
                              extra_custom_data={'source': 'sma_bringup.demo'},
                              foxglove=foxglove, foxglove_wait=LIVE_WAIT if foxglove else 0.0),
                   out=out)
    if code != 0:
        raise DemoError(f'the sim graph failed (exit {code}); logs in '
                        f'{str(output / "logs")!r}')
    if not (bag / 'metadata.yaml').is_file():
        raise DemoError(f'no bag was written to {str(bag)!r}')
    data = report.load_run(bag)
    paths = report.write_plots(data, output)
    table = report.format_table(data, report.summarise(data))
    (output / 'summary.txt').write_text(table + '\n')
    print('', file=out)
    print(table, file=out)
    print(f'wall time {time.monotonic() - start:.0f} s; wrote {bag} and '
          + ', '.join(p.name for p in paths) + f' in {output}', file=out)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='python -m sma_bringup.demo',
        description="Run the robot's default scenario on the simulated graph (driver, "
                    'controller, kinematics as processes, loopback DDS), record a bag and '
                    'write plots and a summary table.')
    parser.add_argument('--robot', default=DEFAULT_ROBOT,
                        help=f'shipped robot id {SHIPPED_ROBOTS} or robot YAML path '
                             f'(default {DEFAULT_ROBOT})')
    parser.add_argument('--output', type=Path, default=Path('demo_output'),
                        help='output directory (default demo_output)')
    parser.add_argument('--scenario', default=None,
                        help="scenario instead of the robot's default demo task")
    parser.add_argument('--domain-id', type=int, default=None,
                        help=f'ROS domain id (default $ROS_DOMAIN_ID, else {DEFAULT_DOMAIN_ID})')
    parser.add_argument('--foxglove', action='store_true',
                        help='watch it live: the Foxglove bridge on ws://127.0.0.1:8765; the '
                             f'task starts once Foxglove subscribes (at most {LIVE_WAIT:g} s)')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; exit code 0 on success, 2 on bad arguments, 1 if the demo fails."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        parser.error(f'--domain-id must be within 0..232, got {args.domain_id!r}')
    try:
        description = load_robot(args.robot)
    except RobotDescriptionError as exc:
        parser.error(' '.join(str(exc).split()))
    if args.scenario is not None:
        from sma_bringup.scenarios import ScenarioError, make_scenario
        try:
            make_scenario(description, args.scenario)
        except ScenarioError as exc:
            parser.error(str(exc))
    if args.output.exists() and not args.output.is_dir():
        parser.error(f'--output {str(args.output)!r} exists and is not a directory')
    try:
        probe = args.output if args.output.exists() else args.output.parent
        if probe.exists() and not os.access(probe if str(probe) else Path('.'), os.W_OK):
            raise PermissionError(f'{str(probe)!r} is not writable')
        return run(args.robot, args.output, args.scenario, args.domain_id,
                   foxglove=args.foxglove)
    except (DemoError, OSError, ValueError) as exc:
        print(f'demo: error: {" ".join(str(exc).split())}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == '__main__':
    sys.exit(main())
