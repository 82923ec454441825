"""``ros2 run sma_bringup scenario``: publish a scenario's section setpoints.

``scenario [--robot R] [--scenario S] [--set KEY=VALUE ...] [--exit-at-end]
[--wait-for-subscribers S] [--min-subscribers N] [--list] [--ros-args ...]``

Publishes ``setpoint/sections`` (sensor_msgs/JointState, ``<section>/kappa`` [1/m] and
``<section>/phi`` [rad]) from :mod:`sma_bringup.scenarios`: sampled at the scenario's rate, or
once per change for feed-forward scenarios (rate 0). The scenario clock starts when
``--min-subscribers`` subscribers (the controller, and the recorder) are matched, and runs on
the node's clock (``use_sim_time`` works).
QoS: reliable, transient local, depth 10 (a late subscriber still gets the last setpoint).
After the scenario's duration the last setpoint holds; with ``--exit-at-end`` the node exits 0.

A scenario that drives the wires itself (``calibration``) publishes ``current_command``
(std_msgs/Float64MultiArray, A per wire) at its rate instead, for a driver with no controller
running; ``--min-subscribers`` then counts the subscribers of ``current_command`` (the driver,
and a recorder); at its end it commands zero once (and the driver's watchdog ends any current
if the node dies).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, Sequence

import yaml

from sma_bringup.scenarios import ScenarioError, make_scenario, scenario_names
from sma_description.errors import RobotDescriptionError
from sma_description import DEFAULT_ROBOT, load_robot

PROG = 'scenario'
NODE_NAME = 'sma_scenario'
POLL_PERIOD = 0.02          # s, timer of on-change scenarios and of the start wait


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """(own arguments, ``--ros-args ... [--]`` part) of a command line."""
    own: list[str] = []
    ros: list[str] = []
    inside = False
    for a in argv:
        if a == '--ros-args':
            inside = True
            ros.append(a)
        elif inside and a == '--':
            inside = False
            ros.append(a)
        elif inside:
            ros.append(a)
        else:
            own.append(a)
    return own, ros


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description='Publish the section setpoints of a scenario on '
        'setpoint/sections (see sma_bringup.scenarios).')
    parser.add_argument('--robot', default=DEFAULT_ROBOT,
                        help=f'robot id or description path (default {DEFAULT_ROBOT})')
    parser.add_argument('--scenario', default=None,
                        help="scenario name (default: the robot's default)")
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='scenario option, e.g. --set frequency=0.5 (YAML value)')
    parser.add_argument('--exit-at-end', action='store_true',
                        help='exit 0 when the scenario has run its duration')
    parser.add_argument('--wait-for-subscribers', type=float, default=60.0, metavar='S',
                        help='wait this long [s] for a subscriber before failing (default 60)')
    parser.add_argument('--min-subscribers', type=int, default=1, metavar='N',
                        help='start the scenario once N subscribers are matched (default 1; '
                             '2 = controller and recorder)')
    parser.add_argument('--list', action='store_true',
                        help="print the robot's scenarios and exit")
    return parser


def parse_options(items: Sequence[str], parser: argparse.ArgumentParser) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, eq, value = item.partition('=')
        if not eq or not key.isidentifier():
            parser.error(f'--set needs KEY=VALUE, got {item!r}')
        try:
            out[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            parser.error(f'--set {key}: cannot parse {value!r}')
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; 0 on success, 2 on bad arguments, 1 if no subscriber came."""
    raw = list(sys.argv[1:] if argv is None else argv)
    own, ros_args = split_ros_args(raw)
    parser = build_parser()
    args = parser.parse_args(own)
    if not (math.isfinite(args.wait_for_subscribers) and args.wait_for_subscribers > 0):
        parser.error(f'--wait-for-subscribers must be > 0 s, got {args.wait_for_subscribers!r}')
    if args.min_subscribers < 1:
        parser.error(f'--min-subscribers must be >= 1, got {args.min_subscribers!r}')
    try:
        description = load_robot(args.robot)
    except RobotDescriptionError as exc:
        parser.error(' '.join(str(exc).split()))
    if args.list:
        print('\n'.join(scenario_names(description)))
        return 0
    try:
        scenario = make_scenario(description, args.scenario,
                                 **parse_options(args.set, parser))
    except ScenarioError as exc:
        parser.error(str(exc))

    from sma_common import NodeHooks, run_node

    hooks = NodeHooks(start=lambda node, stop: node.bind_stop(stop),
                      result=lambda node: node.exit_code or 0)
    return run_node(PROG, [PROG, *ros_args],
                    lambda: ScenarioPublisher(scenario, args.wait_for_subscribers,
                                              args.exit_at_end, args.min_subscribers),
                    (), 'single', hooks)


def _make_node_class():
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    class _ScenarioPublisher(Node):
        """Publishes one scenario on ``setpoint/sections`` (module docstring)."""

        def __init__(self, scenario: Any, wait: float, exit_at_end: bool,
                     min_subscribers: int = 1):
            super().__init__(NODE_NAME)
            self.min_subscribers = min_subscribers
            self.scenario = scenario
            self.wait = wait
            self.exit_at_end = exit_at_end
            self.exit_code: int | None = None
            self._stop: Any = None
            self.drives = scenario.currents is not None
            if self.drives:
                self.topic = 'current_command'
                self.pub = self.create_publisher(Float64MultiArray, self.topic, QoSProfile(
                    depth=10, reliability=ReliabilityPolicy.RELIABLE))
                self.msg = Float64MultiArray()
            else:
                self.topic = 'setpoint/sections'
                qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
                self.pub = self.create_publisher(JointState, self.topic, qos)
                self.msg = JointState()
                self.msg.name = [f'{s}/{f}' for s in scenario.setpoint(0.0)
                                 for f in ('kappa', 'phi')]
            self.created = self._now()
            self.start: float | None = None
            self.last: list[float] | None = None
            self.sent = 0
            period = 1.0 / scenario.rate if scenario.rate > 0 else POLL_PERIOD
            self.timer = self.create_timer(period, self._tick)
            self.get_logger().info(
                f'scenario {scenario.name!r} for {scenario.robot!r}: {scenario.title}; '
                f'{scenario.duration:g} s, '
                f'{f"{scenario.rate:g} Hz" if scenario.rate > 0 else "on change"}; '
                f'waiting for a subscriber of {self.topic}')

        def bind_stop(self, stop: Any) -> str:
            """The event that ends the process's spin (set once the scenario is done)."""
            self._stop = stop
            return ''

        def _finish(self, code: int) -> None:
            self.exit_code = code
            if self._stop is not None:
                self._stop.set()

        def _now(self) -> float:
            return self.get_clock().now().nanoseconds * 1e-9

        def _tick(self) -> None:
            now = self._now()
            if self.start is None:
                if self.pub.get_subscription_count() >= self.min_subscribers:
                    self.start = now
                    self.get_logger().info(f'subscriber matched: scenario '
                                           f'{self.scenario.name!r} started')
                elif now - self.created > self.wait:
                    self.get_logger().error(f'no subscriber of {self.topic} within '
                                            f'{self.wait:g} s')
                    self._finish(1)
                    return
                else:
                    return
            t = now - self.start
            if self.drives:
                done = t >= self.scenario.duration
                self.msg.data = [0.0] * len(self.scenario.currents(0.0)) if done else \
                    [float(c) for c in self.scenario.currents(t)]
                if not done or self.last is None:
                    self.pub.publish(self.msg)
                    self.sent += 1
                if done:
                    self.last = self.msg.data       # zero once, then nothing more
                if done and self.exit_at_end:
                    self.get_logger().info(f'scenario {self.scenario.name!r} finished after '
                                           f'{t:.1f} s ({self.sent} commands, the last zero)')
                    self._finish(0)
                return
            values = [v for pair in self.scenario.at(t).values() for v in pair]
            if self.scenario.rate > 0 or values != self.last:
                self.msg.header.stamp = self.get_clock().now().to_msg()
                self.msg.position = values
                self.pub.publish(self.msg)
                self.sent += 1
                self.last = values
            if t >= self.scenario.duration and self.exit_at_end:
                self.get_logger().info(f'scenario {self.scenario.name!r} finished after '
                                       f'{t:.1f} s ({self.sent} setpoints)')
                self._finish(0)

    return _ScenarioPublisher


def ScenarioPublisher(scenario: Any, wait: float, exit_at_end: bool,
                      min_subscribers: int = 1) -> Any:
    """The scenario node (built lazily so that ``--help`` needs no rclpy)."""
    return _make_node_class()(scenario, wait, exit_at_end, min_subscribers)


if __name__ == '__main__':
    sys.exit(main())
