"""The public ROS interface of every node executable, against a committed golden file.

For each node executable and each shipped robot, the real executable is started as a process
(as ``ros2 run`` starts it, one process per case, in a ROS domain of its own) and a test node
reads from the graph what the process offers:

* every node of the process (hidden helper nodes included), with its publishers and
  subscriptions (topic, types, reliability and durability), its services and its clients;
* every declared parameter of each node: type, value at start (the default, unless the case
  sets it), read-only flag, dynamic typing, integer and floating-point ranges (from the
  descriptors, through the ``list_parameters``, ``describe_parameters`` and
  ``get_parameters`` services).

The result must equal ``test/golden/public_interface.json``: topic names, types, services and
parameters are the project's public contract (README, "Topic contract"), and a change of
layout or a refactoring must leave them as they are. Descriptions are left out on purpose
(rewording a help text is not an interface change).

To regenerate the golden file after an intended interface change (and review the diff)::

    SMA_UPDATE_GOLDEN=1 python -m pytest test/test_public_interface_golden.py -q

Each case writes its own entry; cases no longer defined are dropped when the whole file runs.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

import pytest

ROBOTS = ('goergen_3wire', 'fish_3segment', 'atbr_tendril')
GOLDEN = Path(__file__).resolve().parent / 'golden' / 'public_interface.json'
UPDATE = os.environ.get('SMA_UPDATE_GOLDEN', '') not in ('', '0')
#: s, the graph must stay the same this long before it is taken as complete
SETTLE = 1.5
#: s, longest wait for a process's nodes and their parameter services
READY_TIMEOUT = 45.0


def _cases() -> list[tuple[str, str, str, tuple[str, ...], dict[str, Any], tuple[str, ...]]]:
    """(case id, package, executable, arguments, parameters, expected node names)."""
    out = []
    for robot in ROBOTS:
        out += [
            (f'driver-sim-{robot}', 'sma_driver', 'driver', (),
             {'robot': robot, 'backend': 'sim'}, ('sma_driver',)),
            (f'controller-{robot}', 'sma_control', 'controller', (), {'robot': robot},
             ('sma_controller',)),
            (f'kinematics-{robot}', 'sma_kinematics', 'kinematics', (), {'robot': robot},
             ('sma_kinematics',)),
            (f'scenario-{robot}', 'sma_bringup', 'scenario',
             ('--robot', robot, '--wait-for-subscribers', '120'), {}, ('sma_scenario',)),
            (f'robot-{robot}', 'sma_bringup', 'robot', ('--robot', robot), {},
             ('sma_driver', 'sma_controller', 'sma_kinematics')),
        ]
    # port 0: any free port (8765 may be taken on this machine)
    out.append(('foxglove', 'sma_bringup', 'foxglove', (), {'port': 0}, ('sma_foxglove',)))
    return out


CASES = _cases()


def _json_value(value: Any) -> Any:
    """A parameter value as JSON can hold it (arrays as lists; non-finite floats as text)."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, (list, tuple)) or hasattr(value, 'tolist'):
        return [_json_value(v) for v in (value.tolist() if hasattr(value, 'tolist') else value)]
    if isinstance(value, bytes):
        return list(value)
    return value


def _endpoints(node: Any, name: str, ns: str, kind: str) -> dict[str, Any]:
    """Topics of one node: ``{topic: {types, qos: [reliability/durability, ...]}}``."""
    if kind == 'publishers':
        topics = node.get_publisher_names_and_types_by_node(name, ns)
        info_of = node.get_publishers_info_by_topic
    else:
        topics = node.get_subscriber_names_and_types_by_node(name, ns)
        info_of = node.get_subscriptions_info_by_topic
    out = {}
    for topic, types in topics:
        qos = sorted(f'{i.qos_profile.reliability.name.lower()}/'
                     f'{i.qos_profile.durability.name.lower()}'
                     for i in info_of(topic)
                     if i.node_name == name and i.node_namespace == ns)
        out[topic] = {'types': sorted(types), 'qos': qos}
    return out


def _graph(node: Any) -> dict[str, Any]:
    """Everything the graph says about the nodes other than ``node``."""
    own = (node.get_name(), node.get_namespace())
    out = {}
    for name, ns in sorted(node.get_node_names_and_namespaces()):
        if (name, ns) == own:
            continue
        fq = ns.rstrip('/') + '/' + name
        out[fq] = {
            'publishers': _endpoints(node, name, ns, 'publishers'),
            'subscriptions': _endpoints(node, name, ns, 'subscriptions'),
            'services': {s: sorted(t) for s, t in
                         node.get_service_names_and_types_by_node(name, ns)},
            'clients': {s: sorted(t) for s, t in
                        node.get_client_names_and_types_by_node(name, ns)},
        }
    return out


def _call(ros_graph: Any, node: Any, srv_type: Any, service: str, request: Any) -> Any:
    client = node.create_client(srv_type, service)
    try:
        ros_graph.spin_until(client.service_is_ready, timeout=READY_TIMEOUT,
                             message=f'service {service}')
        future = client.call_async(request)
        ros_graph.spin_until(future.done, timeout=15.0, message=f'answer of {service}')
        return future.result()
    finally:
        node.destroy_client(client)


def _parameters(ros_graph: Any, node: Any, fq: str) -> dict[str, Any]:
    """Every declared parameter of node ``fq`` with type, value, read-only flag and ranges."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
    from rclpy.parameter import parameter_value_to_python

    names = sorted(_call(ros_graph, node, ListParameters, f'{fq}/list_parameters',
                         ListParameters.Request(depth=0)).result.names)
    descriptors = _call(ros_graph, node, DescribeParameters, f'{fq}/describe_parameters',
                        DescribeParameters.Request(names=names)).descriptors
    values = _call(ros_graph, node, GetParameters, f'{fq}/get_parameters',
                   GetParameters.Request(names=names)).values
    type_names = {getattr(ParameterType, k): k[len('PARAMETER_'):].lower()
                  for k in dir(ParameterType) if k.startswith('PARAMETER_')}
    out = {}
    for name, d, v in zip(names, descriptors, values):
        entry: dict[str, Any] = {
            'type': type_names.get(d.type, d.type),
            'value': _json_value(parameter_value_to_python(v)),
            'read_only': bool(d.read_only),
        }
        if d.dynamic_typing:
            entry['dynamic_typing'] = True
        if d.integer_range:
            r = d.integer_range[0]
            entry['integer_range'] = [r.from_value, r.to_value, r.step]
        if d.floating_point_range:
            r = d.floating_point_range[0]
            entry['floating_point_range'] = [r.from_value, r.to_value, r.step]
        out[name] = entry
    return out


def _capture(ros_graph: Any, proc: Any, expected: tuple[str, ...]) -> dict[str, Any]:
    probe = ros_graph.node('golden_probe')
    wanted = {f'/{n}' for n in expected}

    def up() -> bool:
        assert proc.alive(), f'process exited early:\n{proc.output()[-4000:]}'
        return wanted <= set(_graph(probe))

    ros_graph.spin_until(up, timeout=READY_TIMEOUT, message=f'nodes {sorted(wanted)}')
    parameters = {fq: _parameters(ros_graph, probe, fq) for fq in sorted(_graph(probe))}
    # discovery delivers endpoints one by one: take the graph once it holds still
    last, since = _graph(probe), time.monotonic()
    deadline = since + READY_TIMEOUT
    while time.monotonic() - since < SETTLE:
        assert time.monotonic() < deadline, 'the graph did not settle'
        ros_graph.spin_for(0.1)
        now = _graph(probe)
        if now != last:
            last, since = now, time.monotonic()
    for fq in last:
        if fq not in parameters:
            parameters[fq] = _parameters(ros_graph, probe, fq)
    for fq, entry in last.items():
        entry['parameters'] = parameters[fq]
    assert proc.alive(), f'process exited:\n{proc.output()[-4000:]}'
    return last


def _load() -> dict[str, Any]:
    return json.loads(GOLDEN.read_text()) if GOLDEN.exists() else {}


def _dump(data: dict[str, Any]) -> str:
    return json.dumps(data, indent=1, sort_keys=True) + '\n'


@pytest.mark.graph
@pytest.mark.timeout(150)
@pytest.mark.parametrize('case, package, executable, args, params, expected', CASES,
                         ids=[c[0] for c in CASES])
def test_public_interface_matches_golden(ros_graph, case, package, executable, args, params,
                                         expected) -> None:
    proc = ros_graph.start(package, executable, *args, params=params)
    try:
        got = _capture(ros_graph, proc, expected)
    finally:
        proc.stop(timeout=10.0)
    if UPDATE:
        data = _load()
        data[case] = got
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        GOLDEN.write_text(_dump(data))
        return
    golden = _load()
    assert case in golden, (f'no golden entry for {case!r}: run with SMA_UPDATE_GOLDEN=1 '
                            f'(see the module docstring)')
    if got != golden[case]:
        import difflib
        diff = ''.join(difflib.unified_diff(
            _dump(golden[case]).splitlines(True), _dump(got).splitlines(True),
            f'golden {case}', f'now {case}', n=2))
        pytest.fail(f'public interface of {case!r} changed:\n{diff}')


def test_golden_file_holds_exactly_the_cases() -> None:
    golden = _load()
    ids = {c[0] for c in CASES}
    if UPDATE:
        GOLDEN.write_text(_dump({k: v for k, v in golden.items() if k in ids}))
        return
    assert set(golden) == ids, (f'golden entries {sorted(set(golden) - ids)!r} have no case, '
                                f'cases {sorted(ids - set(golden))!r} no entry')
