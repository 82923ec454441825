"""The link delay (sma_control.link_delay): the lag of each pair's commands behind its
measured currents, all pairs in one set of array operations."""

import math

import numpy as np
import pytest

from sma_control.link_delay import LAG_SAMPLES, LinkDelay


def _run(link: LinkDelay, commands: np.ndarray, delay: int, dt: float = 0.005,
         lost: tuple[int, ...] = ()) -> list[list[int]]:
    """Feed ``commands`` (samples × wires) through a link ``delay`` samples late (the wires
    ``lost`` never measured: NaN); the lags after each sample."""
    lags = []
    n = commands.shape[1]
    for k in range(commands.shape[0]):
        flowing = commands[k - 1 - delay] if k - 1 - delay >= 0 else np.zeros(n)
        measured = flowing.astype(float).copy()
        measured[list(lost)] = math.nan
        lags.append(list(link.measure(measured.tolist(), dt)))
        link.command(commands[k].tolist())
    return lags


def _commands(samples: int, wires: int, moving: list[int], seed: int) -> np.ndarray:
    """Piecewise-constant commands [A]: the ``moving`` wires change every 20 samples, the
    others hold 0.05 A (a section held straight at the floor)."""
    rng = np.random.default_rng(seed)
    out = np.full((samples, wires), 0.05)
    for j in moving:
        levels = rng.uniform(0.05, 0.5, samples // 20 + 1)
        out[:, j] = np.repeat(levels, 20)[:samples]
    return out


@pytest.mark.parametrize('delay', [0, 4, 17, LAG_SAMPLES - 1])
def test_the_moving_pairs_delay_is_found_and_the_steady_pairs_keep_theirs(delay):
    """Three pairs (the fish); the second pair's pulling wire moves, the others hold steady:
    its lag is the link's delay after 1 s and stays there; the steady pairs, whose commands
    match at every lag alike, keep the lag they started with."""
    link = LinkDelay(3)
    lags = _run(link, _commands(600, 6, [2], seed=delay), delay)
    assert {tuple(x) for x in lags[200:]} == {(0, delay, 0)}


def test_each_pair_gets_its_own_lag():
    """Both moving pairs find the delay independently, whatever the other does."""
    link = LinkDelay(2)
    lags = _run(link, _commands(600, 4, [0, 3], seed=11), 13)
    assert {tuple(x) for x in lags[200:]} == {(13, 13)}


def test_a_wire_not_measured_is_left_out_and_a_pair_not_measured_keeps_its_mismatch():
    """The moving wire's partner reads NaN every sample: its pair's delay is still found from
    the wire measured. A pair with neither wire measured changes neither its mismatch nor its
    lag; no NaN enters any mismatch."""
    link = LinkDelay(2)
    lags = _run(link, _commands(600, 4, [0, 2], seed=3), 9, lost=(1,))
    assert {tuple(x) for x in lags[200:]} == {(9, 9)}
    frozen = link._cost[:, 1].copy()
    _run(link, _commands(100, 4, [0, 2], seed=4), 9, lost=(1, 2, 3))
    np.testing.assert_array_equal(link._cost[:, 1], frozen)
    assert link.lags[1] == 9
    assert np.all(np.isfinite(link._cost))


def test_steady_commands_keep_the_lag_and_reset_forgets_it():
    """Once found, a lag is kept while every command holds steady (all lags match equally);
    reset starts again at 0."""
    link = LinkDelay(1)
    _run(link, _commands(400, 2, [0], seed=5), 12)
    assert link.lags == [12]
    steady = np.full((300, 2), 0.2)
    assert {tuple(x) for x in _run(link, steady, 12)} == {(12,)}
    link.reset()
    assert link.lags == [0]
    assert link.measure([0.2, 0.2], 0.005) == [0]      # no command yet: nothing to compare


def test_groups_of_three_wires_sum_their_mismatch():
    """Groups of any size: two groups of three wires, the first group's third wire moving."""
    link = LinkDelay(2, wires=3)
    lags = _run(link, _commands(600, 6, [2], seed=8), 7)
    assert {tuple(x) for x in lags[200:]} == {(7, 0)}


def test_no_wire_or_no_time_step_is_refused_or_ignored():
    with pytest.raises(ValueError):
        LinkDelay(0)
    with pytest.raises(ValueError):
        LinkDelay(1, wires=0)
    link = LinkDelay(1)
    _run(link, _commands(300, 2, [0], seed=6), 5)
    assert link.measure([math.nan, math.nan], 0.005) == [5]
    assert link.measure([0.0, 0.0], 0.0) == [5]
