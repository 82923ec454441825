"""The link delay (sma_control.link_delay): the lag of the commands behind the measured
currents, found from every wire at once."""

import math

import numpy as np
import pytest

from sma_control.link_delay import LAG_SAMPLES, LinkDelay


def _run(link: LinkDelay, commands: np.ndarray, delay: int, dt: float = 0.005,
         lost: int | None = None) -> list[int]:
    """Feed ``commands`` (samples × wires) through a link ``delay`` samples late (the wire
    ``lost`` never measured: NaN); the lag after each sample."""
    lags = []
    n = commands.shape[1]
    for k in range(commands.shape[0]):
        flowing = commands[k - 1 - delay] if k - 1 - delay >= 0 else np.zeros(n)
        measured = flowing.astype(float).copy()
        if lost is not None:
            measured[lost] = math.nan
        lags.append(link.measure(measured.tolist(), dt))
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
def test_the_delay_of_one_moving_section_is_found_for_all_wires(delay):
    """Six wires (three pairs); only the first pair's pulling wire moves, the others hold
    steady: the lag is the link's delay after 1 s, and stays there."""
    link = LinkDelay(6)
    lags = _run(link, _commands(600, 6, [0], seed=delay), delay)
    assert set(lags[200:]) == {delay}


def test_a_wire_not_measured_is_left_out():
    """The moving wire's partner reads NaN every sample: the delay is still found from the
    wires measured, and the NaN never enters the mismatch."""
    link = LinkDelay(4)
    lags = _run(link, _commands(600, 4, [0, 2], seed=3), 9, lost=1)
    assert set(lags[200:]) == {9}
    assert np.all(np.isfinite(link._cost[:LAG_SAMPLES]))


def test_steady_commands_keep_the_lag_and_reset_forgets_it():
    """Once found, a lag is kept while every command holds steady (all lags match equally);
    reset starts again at 0."""
    link = LinkDelay(2)
    _run(link, _commands(400, 2, [0], seed=5), 12)
    assert link.lag == 12
    steady = np.full((300, 2), 0.2)
    assert set(_run(link, steady, 12)) == {12}
    link.reset()
    assert link.lag == 0
    assert link.measure([0.2, 0.2], 0.005) == 0      # no command yet: nothing to compare


def test_no_wire_or_no_time_step_is_refused_or_ignored():
    with pytest.raises(ValueError):
        LinkDelay(0)
    link = LinkDelay(2)
    _run(link, _commands(300, 2, [0], seed=6), 5)
    assert link.measure([math.nan, math.nan], 0.005) == 5
    assert link.measure([0.0, 0.0], 0.0) == 5
