"""``ros2 run sma_bringup sim``: the whole graph on the simulated robot, as processes.

``sim [--robot R] [--scenario S] [--set K=V ...] [--record DIR] [--duration S] [--hold]
[--network] [--log-dir DIR] [--one-process] [--foxglove [--foxglove-port N]
[--foxglove-wait S]]``

Starts ``sma_driver driver`` (backend sim), ``sma_control controller`` and ``sma_kinematics
kinematics`` -- the executables ``ros2 run`` starts; with ``--one-process`` the three nodes in
one process, ``sma_bringup robot`` -- with the robot's parameter file
(``share/sma_bringup/config/<robot>.yaml``), and waits until each is up: the driver's lifecycle
state is *active* and ``wire_states`` flows, the controller publishes ``wire_strain``, the
kinematics node offers ``sections`` (it publishes once the strains are finite). Then it
optionally starts the recorder (``record``, all contract topics) and the scenario publisher
(``scenario``), streams every child's output with a
``[name]`` prefix, and runs until Ctrl-C (SIGINT/SIGTERM), ``--duration`` seconds, the end of the
scenario (unless ``--hold``), or a child dying. With ``--foxglove`` the bridge
(``sma_bringup foxglove``, node ``sma_foxglove``, view only) joins the graph once it is ready,
the address to open in Foxglove and the shipped layout are printed, and the scenario starts
once a client subscribes (or after ``--foxglove-wait`` seconds). A scenario that drives the
wires itself (``calibration``: open-loop currents on ``current_command``) runs with the driver
alone -- no controller, no kinematics -- and records ``wire_states``, ``current_command``, the
simulator's truth and ``/diagnostics``: the bag ``python -m sma_control.calibration --bag``
fits the self-sensing maps to. It then stops the children in this order:
scenario, controller (which commands zero current as it exits), kinematics, driver (zero current
on every channel, hardware closed; or the one robot process), bridge, recorder (bag
finalised), says why, and exits 0 -- or 1 when a child died, failed to start, or exited with
an error.

DDS stays on this machine: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` unless the user set it
(``--network`` keeps the user's or the DDS defaults); ``ROS_DOMAIN_ID`` when set, else a free id
of :data:`sma_bringup.runner.DOMAIN_RANGE` (printed).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import yaml

from sma_bringup.runner import (ChildSpec, RunnerError, Supervisor, claim_domain_id,
                                describe_exit,
                                ros_environment)
from sma_bringup.scenarios import ScenarioError, make_scenario
from sma_description.errors import RobotDescriptionError
from sma_description import DEFAULT_ROBOT, SHIPPED_ROBOTS, load_robot
from sma_common import StopSignals

PROG = 'sim'
READY_TIMEOUT = 60.0          # s per stage; the machine may be loaded
STATE_RETRY = 1.0             # s without a get_state response before it is asked again
#: Every topic of the contract that has a publisher in the sim graph (setpoint/sections is
#: added when a scenario runs; setpoint/wires has no publisher here).
CONTRACT_TOPICS = ('wire_states', 'current_command', 'wire_strain', 'sections', 'tip_pose',
                   'backbone', 'markers', 'sim/sections', 'sim/tip_pose', '/diagnostics')
#: What a scenario that drives the wires itself (no controller, no kinematics) records.
OPEN_LOOP_TOPICS = ('wire_states', 'current_command', 'sim/sections', 'sim/tip_pose',
                    'sim/wires', '/diagnostics')
STOP_ORDER = ('scenario', 'controller', 'kinematics', 'driver', 'robot', 'foxglove', 'record')
FOXGLOVE_PORT = 8765
LAYOUT_FILE = 'foxglove_layout.json'
EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


@dataclass
class SimOptions:
    """What ``sim`` runs (the parsed command line)."""

    robot: str = DEFAULT_ROBOT
    scenario: str | None = None
    scenario_options: dict[str, Any] = field(default_factory=dict)
    record: Path | None = None
    record_topics: tuple[str, ...] | None = None
    duration: float | None = None
    hold: bool = False
    network: bool = False
    params_file: Path | None = None
    log_dir: Path | None = None
    ready_timeout: float = READY_TIMEOUT
    domain_id: int | None = None
    extra_custom_data: dict[str, str] = field(default_factory=dict)
    foxglove: bool = False
    foxglove_port: int = FOXGLOVE_PORT
    foxglove_wait: float = 0.0
    one_process: bool = False


def params_file_for(robot: str) -> Path | None:
    """The shipped parameter file of a robot id (``share/sma_bringup/config/<robot>.yaml``).

    None for a robot given as a description path without a shipped file.
    """
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    name = Path(robot).stem if robot.endswith(('.yaml', '.yml')) else robot
    try:
        path = Path(get_package_share_directory('sma_bringup')) / 'config' / f'{name}.yaml'
    except PackageNotFoundError:
        path = Path(__file__).resolve().parents[1] / 'config' / f'{name}.yaml'
    return path if path.is_file() else None


def layout_file() -> Path:
    """The shipped Foxglove layout (``share/sma_bringup/config/foxglove_layout.json``)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory('sma_bringup')) / 'config' / LAYOUT_FILE
    except PackageNotFoundError:
        return Path(__file__).resolve().parents[1] / 'config' / LAYOUT_FILE


def start_foxglove(sup: Supervisor, opts: SimOptions, probe: 'GraphProbe', stop: Any) -> None:
    """Start the bridge, print where to connect, wait for a client up to ``foxglove_wait``."""
    bridge = sup.start(ChildSpec('foxglove', 'sma_bringup', 'foxglove',
                                 ('--ros-args', '-p', f'port:={opts.foxglove_port}')))
    sup.wait_until(lambda: bridge.matches(r'serving on ws://'), opts.ready_timeout,
                   'the Foxglove bridge', probe.spin, stop.is_set)
    sup.say(f'Foxglove: open ws://127.0.0.1:{opts.foxglove_port} (Open connection > Foxglove '
            f'WebSocket), then Layouts > Import {layout_file()}')
    if opts.foxglove_wait > 0:
        sup.say(f'waiting up to {opts.foxglove_wait:g} s for a Foxglove client to subscribe')
        try:
            sup.wait_until(lambda: bridge.matches(r'forwarding /'), opts.foxglove_wait,
                           'a Foxglove client', probe.spin, stop.is_set)
        except RunnerError as exc:
            if not bridge.alive() or stop.is_set():
                raise
            sup.say(f'{exc}: going on without one')


def node_args(robot: str, params_file: Path | None) -> tuple[str, ...]:
    """``--ros-args`` of a node: the parameter file, then ``robot`` (which always wins)."""
    out = ['--ros-args']
    if params_file is not None:
        out += ['--params-file', str(params_file)]
    out += ['-p', f'robot:={robot}']
    return tuple(out)


# --- the graph probe (rclpy, own context) -----------------------------------------------------

class GraphProbe:
    """A small rclpy node in its own context that checks the graph's readiness."""

    def __init__(self, domain_id: int):
        import rclpy
        from lifecycle_msgs.srv import GetState
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import JointState

        self._rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('sma_sim_probe', context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.counts = {'wire_states': 0, 'wire_strain': 0, 'sections': 0}
        for topic in self.counts:
            self.node.create_subscription(JointState, topic, self._counter(topic),
                                          qos_profile_sensor_data)
        self._get_state = self.node.create_client(GetState, 'sma_driver/get_state')
        self._state_future: Any = None
        self._state_asked = 0.0
        self.driver_state = ''

    def _counter(self, topic: str):
        def cb(_msg: Any) -> None:
            self.counts[topic] += 1
        return cb

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.02))

    def driver_active(self) -> bool:
        """Poll the driver's lifecycle state (``sma_driver/get_state``)."""
        from lifecycle_msgs.srv import GetState

        if self._state_future is not None and self._state_future.done():
            result = self._state_future.result()
            self._state_future = None
            if result is not None:
                self.driver_state = result.current_state.label
        if self.driver_state == 'active':
            return True
        if self._state_future is not None \
                and time.monotonic() - self._state_asked > STATE_RETRY:
            # a response DDS dropped (sent before the reply reader was matched) never comes:
            # ask again
            self._get_state.remove_pending_request(self._state_future)
            self._state_future = None
        if self._state_future is None and self._get_state.service_is_ready():
            self._state_future = self._get_state.call_async(GetState.Request())
            self._state_asked = time.monotonic()
        return False

    def publishes(self, node_name: str, topic: str) -> bool:
        """Whether node ``node_name`` has a publisher on ``topic`` (relative name)."""
        name = self.node.resolve_topic_name(topic)
        return any(info.node_name == node_name
                   for info in self.node.get_publishers_info_by_topic(name))

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


# --- running ------------------------------------------------------------------------------------

def run(opts: SimOptions, out: Any = None) -> int:
    """Run the graph (module docstring); the exit code."""
    out = out if out is not None else sys.stdout
    description = load_robot(opts.robot)
    scenario = (make_scenario(description, opts.scenario, **opts.scenario_options)
                if opts.scenario is not None else None)
    claim = None
    if opts.domain_id is not None:
        domain = opts.domain_id
    elif os.environ.get('ROS_DOMAIN_ID', '').strip():
        domain = int(os.environ['ROS_DOMAIN_ID'])
    else:
        domain, claim = claim_domain_id()
    env = ros_environment(domain, network=opts.network)
    for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'RMW_IMPLEMENTATION'):
        if key in env:
            os.environ[key] = env[key]
    if not opts.network:
        os.environ.pop('ROS_LOCALHOST_ONLY', None)
    params = opts.params_file if opts.params_file is not None else params_file_for(opts.robot)
    sup = Supervisor(env, out, opts.log_dir, prefix=PROG)
    sup.say(f'robot {description.id!r}, domain {domain}, discovery '
            f'{env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "(DDS default)")}, parameters '
            f'{str(params) if params else "(none)"}')
    stop = StopSignals().install()
    probe: GraphProbe | None = None
    reason = ''
    failed = False
    try:
        probe = GraphProbe(domain)
        args = node_args(opts.robot, params)
        open_loop = scenario is not None and scenario.currents is not None
        if open_loop:
            sup.start(ChildSpec('driver', 'sma_driver', 'driver', args))
        elif opts.one_process:
            sup.start(ChildSpec('robot', 'sma_bringup', 'robot', (
                '--robot', opts.robot, *(('--params-file', str(params)) if params else ()))))
        else:
            sup.start(ChildSpec('driver', 'sma_driver', 'driver', args))
            sup.start(ChildSpec('controller', 'sma_control', 'controller', args))
            sup.start(ChildSpec('kinematics', 'sma_kinematics', 'kinematics', args))
        wait = opts.ready_timeout
        sup.wait_until(probe.driver_active, wait, 'the driver to become active',
                       probe.spin, stop.is_set)
        sup.wait_until(lambda: probe.counts['wire_states'] > 0, wait, 'wire_states',
                       probe.spin, stop.is_set)
        if open_loop:
            sup.say('ready: driver active (open loop: the scenario commands the currents)')
        else:
            sup.wait_until(lambda: probe.counts['wire_strain'] > 0, wait,
                           'wire_strain from the controller', probe.spin, stop.is_set)
            sup.wait_until(lambda: probe.publishes('sma_kinematics', 'sections'), wait,
                           'the kinematics node to offer sections', probe.spin, stop.is_set)
            sup.say('ready: driver active, controller publishing, kinematics up')
        if opts.foxglove:
            start_foxglove(sup, opts, probe, stop)
        scenario_topic = 'current_command' if open_loop else 'setpoint/sections'
        if opts.record is not None:
            topics = list(opts.record_topics or (OPEN_LOOP_TOPICS if open_loop
                                                 else CONTRACT_TOPICS))
            if scenario is not None and scenario_topic not in topics \
                    and opts.record_topics is None:
                topics.append(scenario_topic)
            custom = {'robot': description.id,
                      'scenario': scenario.name if scenario is not None else '',
                      **opts.extra_custom_data}
            rec = sup.start(ChildSpec(
                'record', 'sma_bringup', 'record',
                ('-o', str(opts.record), '--topics', *topics, '--custom-data',
                 *(f'{k}={v}' for k, v in custom.items())), stop_timeout=30.0))
            # the scenario starts once the recorder records everything else (it publishes
            # setpoint/sections, so the recorder cannot be 'ready' before it runs) and then
            # waits for the recorder's subscription to setpoint/sections too
            ready = r'\[record\] ready'
            if scenario is not None and scenario_topic in topics:
                ready += (rf'|\[record\] matched: .* without publishers: /{scenario_topic}'
                          r'\s*$')
            sup.wait_until(lambda: rec.matches(ready), wait, 'the recorder', probe.spin,
                           stop.is_set)
        if scenario is not None:
            subscribers = 2 if (opts.record is not None and scenario_topic in topics) \
                else 1
            sargs = ['--robot', opts.robot, '--scenario', scenario.name,
                     '--min-subscribers', str(subscribers),
                     '--wait-for-subscribers', str(wait)]
            for k, v in opts.scenario_options.items():
                sargs += ['--set', f'{k}={yaml.safe_dump(v, default_flow_style=True).strip()}'
                          .replace('\n...', '')]
            if not opts.hold:
                sargs.append('--exit-at-end')
            sup.start(ChildSpec('scenario', 'sma_bringup', 'scenario', tuple(sargs)))
            sup.say(f'scenario {scenario.name!r}: {scenario.title} ({scenario.duration:g} s)')
        started = time.monotonic()
        while True:
            if stop.is_set():
                reason = 'interrupted (SIGINT/SIGTERM)'
                break
            if opts.duration is not None and time.monotonic() - started >= opts.duration:
                reason = f'--duration {opts.duration:g} s elapsed'
                break
            dead = sup.dead()
            if dead:
                c = dead[0]
                code = c.poll()
                if c.name == 'scenario' and code == 0:
                    reason = f'scenario {scenario.name!r} finished'
                else:
                    reason = f'{c.name} died ({describe_exit(code)})'
                    failed = True
                break
            probe.spin(0.1)
    except RunnerError as exc:
        reason = str(exc)
        failed = True
    finally:
        if probe is not None:
            probe.close()
        codes = sup.stop_all(STOP_ORDER)
        stop.restore()
        if claim is not None:
            claim.close()
    bad = {n: c for n, c in codes.items() if c != 0 and not (n == 'scenario' and c == 0)}
    if bad and not failed:
        failed = True
        reason += '; ' + ', '.join(f'{n} {describe_exit(c)}' for n, c in bad.items())
    if opts.record is not None and 'record' in codes:
        sup.say(f'bag: {opts.record}')
    sup.say(f'stopped: {reason or "done"}' + (' -- FAILED' if failed else ''))
    return EXIT_FAILED if failed else EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG, description='Run the driver (sim backend), controller and kinematics nodes '
        'as processes on the simulated robot; optionally a scenario and a recorder. Ctrl-C '
        'stops everything cleanly (currents end at zero).')
    parser.add_argument('--robot', default=DEFAULT_ROBOT,
                        help=f'shipped robot {SHIPPED_ROBOTS} or description path '
                             f'(default {DEFAULT_ROBOT})')
    parser.add_argument('--scenario', default=None,
                        help="scenario to run ('default' = the robot's default; none if "
                             'omitted)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='scenario option (YAML value), e.g. --set frequency=0.2')
    parser.add_argument('--record', type=Path, default=None, metavar='DIR',
                        help='record the contract topics into the bag directory DIR')
    parser.add_argument('--record-topics', nargs='+', default=None, metavar='TOPIC',
                        help='record these topics instead of all contract topics')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='stop after S seconds from readiness')
    parser.add_argument('--hold', action='store_true',
                        help='keep running after the scenario ends (until Ctrl-C/--duration)')
    parser.add_argument('--network', action='store_true',
                        help='allow DDS discovery beyond localhost (keeps your '
                             'ROS_AUTOMATIC_DISCOVERY_RANGE)')
    parser.add_argument('--params-file', type=Path, default=None,
                        help="ROS 2 parameter file (default: sma_bringup's config/<robot>.yaml)")
    parser.add_argument('--log-dir', type=Path, default=None,
                        help="also write each child's output to DIR/<name>.log")
    parser.add_argument('--ready-timeout', type=float, default=READY_TIMEOUT, metavar='S',
                        help=f'timeout of each start-up stage [s] (default {READY_TIMEOUT:g})')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain id (default: $ROS_DOMAIN_ID, else a free one)')
    parser.add_argument('--one-process', action='store_true',
                        help='run driver, controller and kinematics as three nodes in one '
                             'process (ros2 run sma_bringup robot) instead of three processes')
    parser.add_argument('--foxglove', action='store_true',
                        help='also run the Foxglove bridge (view only, 127.0.0.1) and print '
                             'the address to open')
    parser.add_argument('--foxglove-port', type=int, default=FOXGLOVE_PORT, metavar='N',
                        help=f'port of the bridge (default {FOXGLOVE_PORT})')
    parser.add_argument('--foxglove-wait', type=float, default=0.0, metavar='S',
                        help='start the scenario once a Foxglove client subscribes, or after '
                             'S seconds (default 0: at once)')
    return parser


def parse_args(argv: Sequence[str] | None) -> SimOptions:
    """Parse and validate the command line (bad values: exit 2 with one line)."""
    parser = build_parser()
    a = parser.parse_args(argv)
    try:
        description = load_robot(a.robot)
    except RobotDescriptionError as exc:
        parser.error(' '.join(str(exc).split()))
    options: dict[str, Any] = {}
    for item in a.set:
        key, eq, value = item.partition('=')
        if not eq or not key.isidentifier():
            parser.error(f'--set needs KEY=VALUE, got {item!r}')
        try:
            options[key] = yaml.safe_load(value)
        except yaml.YAMLError:
            parser.error(f'--set {key}: cannot parse {value!r}')
    if options and a.scenario is None:
        parser.error('--set needs --scenario')
    scenario = a.scenario
    if scenario == 'default':
        scenario = ''
    if scenario is not None:
        try:
            scenario = make_scenario(description, scenario or None, **options).name
        except ScenarioError as exc:
            parser.error(str(exc))
    if a.duration is not None and not (math.isfinite(a.duration) and a.duration > 0):
        parser.error(f'--duration must be > 0 s, got {a.duration!r}')
    if not (math.isfinite(a.ready_timeout) and a.ready_timeout > 0):
        parser.error(f'--ready-timeout must be > 0 s, got {a.ready_timeout!r}')
    if a.domain_id is not None and not 0 <= a.domain_id <= 232:
        parser.error(f'--domain-id must be within 0..232, got {a.domain_id!r}')
    env_domain = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if a.domain_id is None and env_domain and not (env_domain.isdigit()
                                                   and int(env_domain) <= 232):
        parser.error(f'ROS_DOMAIN_ID must be an integer within 0..232, got {env_domain!r}')
    if a.record is not None and a.record.exists():
        parser.error(f'--record: {str(a.record)!r} already exists')
    if not 1 <= a.foxglove_port <= 65535:
        parser.error(f'--foxglove-port must be within 1..65535, got {a.foxglove_port!r}')
    if not (math.isfinite(a.foxglove_wait) and a.foxglove_wait >= 0):
        parser.error(f'--foxglove-wait must be >= 0 s, got {a.foxglove_wait!r}')
    if (a.foxglove_wait or a.foxglove_port != FOXGLOVE_PORT) and not a.foxglove:
        parser.error('--foxglove-port and --foxglove-wait need --foxglove')
    if a.params_file is not None and not a.params_file.is_file():
        parser.error(f'--params-file: no file {str(a.params_file)!r}')
    return SimOptions(robot=a.robot, scenario=scenario, scenario_options=options,
                      record=a.record,
                      record_topics=tuple(a.record_topics) if a.record_topics else None,
                      duration=a.duration, hold=a.hold, network=a.network,
                      params_file=a.params_file, log_dir=a.log_dir,
                      ready_timeout=a.ready_timeout, domain_id=a.domain_id,
                      foxglove=a.foxglove, foxglove_port=a.foxglove_port,
                      foxglove_wait=a.foxglove_wait, one_process=a.one_process)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run sma_bringup sim``."""
    opts = parse_args(argv)
    try:
        return run(opts)
    except (RunnerError, OSError) as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return EXIT_FAILED


if __name__ == '__main__':
    sys.exit(main())
