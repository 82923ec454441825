"""One process path for every node (sma_common.process.run_nodes): start, spin, teardown order.

Each test runs a small program in its own process (in the graph fixture's private domain,
loopback only), with nodes whose hooks print what they do.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

from sma_common import NodeHooks, one_line, user_arguments, wants_help

PROGRAM = textwrap.dedent('''
    import sys
    from rclpy.node import Node
    from sma_common import NodeHooks, run_nodes

    mode = sys.argv[1]

    def say(text):
        print(text, flush=True)

    def make(name):
        def factory():
            if mode == 'bad_node' and name == 'b':
                raise ValueError('robot description: wires[0].max_current: must be > 0,\\n'
                                 '  got -1.0')
            say(f'made {name}')
            return Node(f'node_{name}')
        return factory

    def start(node, stop):
        say(f'start {node.get_name()}')
        if mode == 'bad_start':
            return 'backend: no such port\\n(second line)'
        if mode == 'finish':
            node.create_timer(0.2, lambda: (say('finished'), stop.set()))
        return ''

    def attach(node):
        say(f'attach {node.get_name()}')
        return lambda: say(f'detach {node.get_name()}')

    def make_safe(node):
        say(f'safe {node.get_name()}')
        if mode == 'unsafe' and node.get_name() == 'node_b':
            raise RuntimeError('zero command failed')

    def ready(nodes):
        say('spinning ' + ' '.join(n.get_name() for n in nodes))

    hooks = NodeHooks(start=start, attach=attach, make_safe=make_safe,
                      result=lambda node: 3 if mode == 'finish' else 0)
    sys.exit(run_nodes('prog', [sys.argv[0], *sys.argv[2:]],
                       [(make('a'), hooks), (make('b'), hooks)], (ValueError,), 'single', 0,
                       announce=ready))
''')


def _start(ros_graph, tmp_path, mode: str, *extra: str) -> subprocess.Popen:
    script = tmp_path / 'program.py'
    script.write_text(PROGRAM)
    return subprocess.Popen([sys.executable, str(script), mode, *extra], env=ros_graph.env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for(proc: subprocess.Popen, text: str, timeout: float = 30.0) -> list[str]:
    lines: list[str] = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.strip())
        if line.strip() == text:
            return lines
    proc.kill()
    raise AssertionError(f'no {text!r} in {lines!r}; stderr: {proc.stderr.read()}')


@pytest.mark.timeout(60)
def test_sigint_tears_down_in_order_and_exits_0(ros_graph, tmp_path) -> None:
    proc = _start(ros_graph, tmp_path, 'run')
    head = _wait_for(proc, 'spinning node_a node_b')
    assert head == ['made a', 'made b', 'start node_a', 'start node_b', 'attach node_a',
                    'attach node_b', 'spinning node_a node_b']
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    # helpers first (last attached first), then make_safe in reverse order of creation
    assert out.split() == ['detach', 'node_b', 'detach', 'node_a', 'safe', 'node_b', 'safe',
                           'node_a']
    assert proc.returncode == 0, err


@pytest.mark.timeout(60)
def test_a_node_that_cannot_be_made_exits_2_with_one_line(ros_graph, tmp_path) -> None:
    proc = _start(ros_graph, tmp_path, 'bad_node')
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert err.strip().splitlines() == [
        'prog: error: robot description: wires[0].max_current: must be > 0, got -1.0']
    # the node made before is still made safe
    assert out.split() == ['made', 'a', 'safe', 'node_a']


@pytest.mark.timeout(60)
def test_a_start_that_fails_exits_2_and_every_node_is_made_safe(ros_graph, tmp_path) -> None:
    proc = _start(ros_graph, tmp_path, 'bad_start')
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2
    assert err.strip() == 'prog: error: backend: no such port (second line)'
    assert out.split()[-4:] == ['safe', 'node_b', 'safe', 'node_a']


@pytest.mark.timeout(60)
def test_bad_ros_arguments_exit_2_with_one_line(ros_graph, tmp_path) -> None:
    proc = _start(ros_graph, tmp_path, 'run', '--ros-args', '-p', 'no value')
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 2 and out == ''
    # rcl logs its own '[rcl]: Failed to parse global arguments' before the process's line
    lines = [ln for ln in err.strip().splitlines() if '[rcl]' not in ln]
    assert len(lines) == 1 and lines[0].startswith('prog: error: '), lines


@pytest.mark.timeout(60)
def test_a_make_safe_that_fails_does_not_skip_the_next_and_exits_1(ros_graph, tmp_path) -> None:
    proc = _start(ros_graph, tmp_path, 'unsafe')
    _wait_for(proc, 'spinning node_a node_b')
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=20)
    assert out.split()[-4:] == ['safe', 'node_b', 'safe', 'node_a']
    assert 'prog: error: making node_b safe failed: zero command failed' in err
    assert proc.returncode == 1


@pytest.mark.timeout(60)
def test_a_node_may_end_the_spin_with_its_exit_code(ros_graph, tmp_path) -> None:
    proc = _start(ros_graph, tmp_path, 'finish')
    out, err = proc.communicate(timeout=30)
    assert 'finished' in out.split() and out.split()[-2:] == ['safe', 'node_a']
    assert proc.returncode == 3, err


@pytest.mark.parametrize('argv, user, help_', [
    (['--robot', 'x', '--ros-args', '-p', 'a:=1'], ['--robot', 'x'], False),
    (['-h'], ['-h'], True),
    (['--ros-args', '--help'], [], False),
], ids=['split', 'help', 'ros_help'])
def test_user_arguments_stop_at_ros_args(argv, user, help_) -> None:
    assert user_arguments(argv) == user
    assert wants_help(argv) is help_


def test_one_line_joins_whitespace() -> None:
    assert one_line(ValueError('a\n  b\tc ')) == 'a b c'


def test_hooks_default_to_nothing() -> None:
    hooks = NodeHooks()
    assert (hooks.start, hooks.attach, hooks.make_safe, hooks.on_error, hooks.result) == \
        (None,) * 5
