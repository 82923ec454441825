"""I2C samples at current steps: bus voltage and current of one conversion, none straddling.

The monitors are emulated at register level (shunt and bus sampled in their own ADC windows,
every result register loaded at once at the end of a cycle, the conversion-ready flag set and
cleared as the datasheets say), the bus runs in simulated time (:class:`BusClock`: 9 bit times
a byte at 400 kHz), and the wires are fixed resistors, so any deviation of a measured
resistance from them is the sampling's own (12 Ω, about a fish wire, on the Goergen robot's
three channels). The loop is the driver's: sample, then write the
currents, every 5 ms with up to +-0.5 ms jitter, so the current steps fall at every phase of
the monitors' conversion cycle.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from sma_driver.backends.i2c import I2cBackend
from sma_description import load_robot
from sma_sim_hw.i2c import BusClock, DacChannel, I2cRig

LOOP_PERIOD = 5e-3          # s, the driver's 200 Hz
JITTER = 0.5e-3             # s, +- on each period
STEP_PROBABILITY = 0.1      # per wire and loop
GLITCH_LIMIT = 5e-3         # relative resistance error allowed
OHMS = np.array([12.1, 11.8, 12.4])
# currents [A] where the monitors resolve resistance well below GLITCH_LIMIT on 12 Ω wires
CURRENT_RANGE = {'ina226': (0.1, 0.6), 'ina219': (0.25, 0.6)}


class FixedWires:
    """Constant resistors standing in for the wire physics."""

    def __init__(self, ohms: np.ndarray):
        self.resistance = np.array(ohms, dtype=float)
        self.wire_ids = ()

    def step(self, currents: np.ndarray, dt: float) -> None:
        pass

    def truth(self) -> SimpleNamespace:
        return SimpleNamespace(resistance=self.resistance.copy())


def emulated_backend(monitor: str, ohms: np.ndarray, seed: int, **settings: Any
                     ) -> tuple[I2cBackend, BusClock]:
    """An opened backend (``settings``: its monitor options) on a rig of fixed resistors that
    follows a simulated bus clock."""
    robot = load_robot('goergen_3wire')
    backend = I2cBackend(robot, bus='emulated', monitor=monitor, seed=seed, **settings)
    rig = I2cRig(robot, physics=FixedWires(ohms), monitor=monitor, seed=seed,
                 shunt_resistance=backend.shunt_resistance,
                 transconductance=backend.transconductance, sync_resolution=0.0)
    safe = DacChannel(code=0, vref=1, pd=1, gain=backend.dac_gain - 1)
    for dac in rig.dacs.values():                    # a board set up by an earlier open()
        dac.eeprom = [safe] * 4
        dac.power_cycle()
    clock = BusClock(rig.bus)
    rig.start(clock=clock, period=None)
    backend.rig = rig
    backend.open()
    return backend, clock


def random_steps(monitor: str, seconds: float, seed: int) -> SimpleNamespace:
    """Run the loop for ``seconds`` [s] of simulated time with random current steps.

    Returns the relative resistance error of every finite reading, the conversion phase of
    the monitor at every step and the number of readings and of discarded (NaN) readings.
    """
    rng = np.random.default_rng(seed)
    ohms = OHMS
    backend, clock = emulated_backend(monitor, ohms, seed)
    low, high = CURRENT_RANGE[monitor]
    currents = rng.uniform(low, high, backend.channel_count)
    errors: list[np.ndarray] = []
    phases: list[float] = []
    readings = discarded = 0
    try:
        backend.set_currents(currents)
        clock.wait(0.05)
        for _ in range(int(seconds / LOOP_PERIOD)):
            start = clock()
            sample = backend.sample()
            ok = np.isfinite(sample.resistance)
            errors.append(np.abs(sample.resistance[ok] / ohms[ok] - 1.0))
            readings += ok.size
            discarded += int((~ok).sum())
            steps = rng.random(backend.channel_count) < STEP_PROBABILITY
            currents = np.where(steps, rng.uniform(low, high, backend.channel_count), currents)
            phases += [backend.rig.monitors[k].conversion_phase for k in np.flatnonzero(steps)]
            backend.set_currents(currents)
            period = LOOP_PERIOD + rng.uniform(-JITTER, JITTER)
            clock.wait(max(period - (clock() - start), 0.0))
    finally:
        backend.close()
    return SimpleNamespace(errors=np.concatenate(errors), phases=np.array(phases),
                           readings=readings, discarded=discarded)


@pytest.mark.parametrize('monitor', ['ina226', 'ina219'])
def test_no_resistance_glitch_at_current_steps_over_60_s(monitor):
    """60 s of random steps at every conversion phase: every reading within 0.5 %."""
    run = random_steps(monitor, 60.0, seed=17)
    counts, _ = np.histogram(run.phases, bins=10, range=(0.0, 1.0))
    assert counts.min() > 100, f'steps per tenth of the conversion cycle: {counts.tolist()}'
    worst = float(run.errors.max())
    glitches = int((run.errors > GLITCH_LIMIT).sum())
    assert glitches == 0, (f'{glitches} readings off by > {GLITCH_LIMIT:.1%} '
                           f'(worst {worst:.2%}) in {run.readings}')
    # a step costs at most the readings of two conversion cycles
    assert run.discarded <= 2 * len(run.phases), (run.discarded, len(run.phases))


@pytest.mark.parametrize('monitor', ['ina226', 'ina219'])
def test_steady_currents_are_never_discarded(monitor):
    """Without a current change every sample is a reading."""
    backend, clock = emulated_backend(monitor, np.full(3, 12.0), seed=3)
    try:
        backend.set_currents(np.full(3, 0.3))
        clock.wait(0.05)
        backend.sample()
        for _ in range(200):
            backend.set_currents(np.full(3, 0.3))
            clock.wait(LOOP_PERIOD)
            sample = backend.sample()
            assert np.isfinite(sample.resistance).all()
            np.testing.assert_allclose(sample.resistance, 12.0, rtol=GLITCH_LIMIT)
    finally:
        backend.close()


def test_steps_within_the_tolerance_keep_every_reading():
    """One DAC code (0.25 mA) at 0.3 A is 0.08 %; with INA226 4-sample interleaving a
    straddling conversion is off by a quarter of that: no reading is discarded."""
    backend, clock = emulated_backend('ina226', np.full(3, 12.0), seed=5)
    try:
        base = np.full(3, 0.3)
        backend.set_currents(base)
        clock.wait(0.05)
        backend.sample()
        for tick in range(200):
            backend.set_currents(base + (tick % 2) * backend.current_step)
            clock.wait(LOOP_PERIOD)
            sample = backend.sample()
            assert np.isfinite(sample.resistance).all()
            np.testing.assert_allclose(sample.resistance, 12.0, rtol=GLITCH_LIMIT)
    finally:
        backend.close()


def loop_run(backend: I2cBackend, clock: BusClock, currents, seconds: float,
             seed: int) -> SimpleNamespace:
    """The driver's loop for ``seconds`` [s] of simulated time; ``currents(rng, previous)``
    gives each loop's currents [A]. Returns the relative resistance error of every finite
    reading, the share of NaN readings and the longest NaN run [samples] on any wire."""
    rng = np.random.default_rng(seed)
    ohms = OHMS
    errors: list[np.ndarray] = []
    missing: list[np.ndarray] = []
    try:
        now = currents(rng, None)
        backend.set_currents(now)
        clock.wait(0.05)
        backend.sample()
        for _ in range(int(seconds / LOOP_PERIOD)):
            start = clock()
            sample = backend.sample()
            ok = np.isfinite(sample.resistance)
            errors.append(np.abs(sample.resistance[ok] / ohms[ok] - 1.0))
            missing.append(~ok)
            now = currents(rng, now)
            backend.set_currents(now)
            period = LOOP_PERIOD + rng.uniform(-JITTER, JITTER)
            clock.wait(max(period - (clock() - start), 0.0))
    finally:
        backend.close()
    nan = np.array(missing)
    longest = 0
    for column in nan.T:
        run = 0
        for value in column:
            run = run + 1 if value else 0
            longest = max(longest, run)
    return SimpleNamespace(errors=np.concatenate(errors), nan_share=float(nan.mean()),
                           longest=longest)


def controller_like(monitor: str):
    """Currents as the closed loop commands them (Goergen tip circle, measured): in about
    a third of the loops a wire's current changes, by 0.1 % to 100 % (log-uniform)."""
    low, high = CURRENT_RANGE[monitor]

    def currents(rng: np.random.Generator, previous: np.ndarray | None) -> np.ndarray:
        if previous is None:
            return rng.uniform(low, high, OHMS.size)
        change = np.exp(rng.uniform(np.log(1e-3), 0.0, OHMS.size)) * rng.choice([-1, 1],
                                                                                OHMS.size)
        moved = np.clip(previous * (1.0 + change), low, high)
        return np.where(rng.random(OHMS.size) < 0.35, moved, previous)
    return currents


def drifting(monitor: str):
    """Currents that move by 0.1 % to 1 % at every loop (a slow closed-loop drift)."""
    low, high = CURRENT_RANGE[monitor]

    def currents(rng: np.random.Generator, previous: np.ndarray | None) -> np.ndarray:
        if previous is None:
            return np.full(OHMS.size, 0.5 * (low + high))
        change = rng.uniform(1e-3, 1e-2, OHMS.size) * rng.choice([-1, 1], OHMS.size)
        return np.clip(previous * (1.0 + change), low, high)
    return currents


@pytest.mark.parametrize('monitor', ['ina226', 'ina219'])
def test_closed_loop_current_changes_keep_most_readings(monitor):
    """20 s of controller-like current changes: each step is restarted around instead of
    discarded, so few readings are NaN, none for long, and every one is within 0.5 %
    (discarding every straddled conversion cost about one reading per step: ~30 %, runs of
    8-9 samples)."""
    backend, clock = emulated_backend(monitor, OHMS, seed=29)
    run = loop_run(backend, clock, controller_like(monitor), 20.0, seed=29)
    assert run.nan_share < 0.1, run.nan_share
    assert run.longest <= 6, run.longest             # 30 ms, well inside stale_timeout
    worst = float(run.errors.max())
    assert worst < GLITCH_LIMIT, f'worst {worst:.3%}'


@pytest.mark.parametrize('monitor, setting', [('ina226', {'conversion_time': 332e-6}),
                                              ('ina219', {'averaging': 2})],
                         ids=['ina226-2.66ms', 'ina219-2.13ms'])
def test_currents_moving_every_loop_keep_every_reading_with_a_short_cycle(monitor, setting):
    """A current that moves by 0.1-1 % at every 5 ms loop: with a conversion cycle that fits
    between two DAC writes (here 2.66 / 2.13 ms) every reading is kept and within 0.5 %."""
    backend, clock = emulated_backend(monitor, OHMS, seed=31, **setting)
    run = loop_run(backend, clock, drifting(monitor), 10.0, seed=31)
    assert run.nan_share == 0.0, run.nan_share
    assert float(run.errors.max()) < GLITCH_LIMIT
