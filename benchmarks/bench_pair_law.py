"""The fish's pair law in-process: β steps with a delayed command and a mismatched simulator.

``python benchmarks/bench_pair_law.py [--angles 10 20] [--delays 0 0.03 0.05] [--resend 20]
[--jitter 0] [--physics-rate 1000] [--mismatch] [--section s1] [--seconds 6]
[--set key=value ...]``

A mechanism check, not the product's figure (that is ``bench_loop_graph.py``, the executables
over DDS): :class:`~sma_control.loop.ControlLoop` and :class:`~sma_sim_hw.robot_sim.RobotSim`
in one process at the shipped 200 Hz, the command applied ``delay`` later (a queue of whole
samples), so that a law can be compared quickly against the same delays the graph has.

For every case a held step of the fish paper's angle β = κℓ/2 on one section, the others
straight. Reported: *settle*, the last time β was outside ±0.5° of the target; *error*, the
mean of β − target over the last second (signed: + is overshoot); *p-p*, the peak-to-peak of
β over the last 3 s (a limit cycle shows here).

``--mismatch`` runs the same steps on simulators whose physics differ from the one the
shipped calibration was made on (the issue's model-mismatch table): convection ±30 %, both
resistivities ±10 %, the four transformation temperatures ±5 K, backbone stiffness ±20 %.
``--set key=value`` overrides a ``control:`` key of the fish description (numbers, or
``pair_resistance_pid.kp=0.35``) for the controller only. Prints figures, asserts nothing.
"""

from __future__ import annotations

import argparse
import collections
import math
from typing import Any

import numpy as np

from sma_control.loop import ControlLoop, LoopConfig
from sma_description import load_robot
from sma_sim_hw.robot_sim import RobotSim

RATE = 200.0                 # Hz, the shipped control rate
BAND = 0.5                   # deg of beta, settling band
MISMATCH: dict[str, dict[str, tuple[str, float]]] = {
    'nominal': {},
    'convection +30 %': {'convection_coefficient': ('scale', 1.3)},
    'convection -30 %': {'convection_coefficient': ('scale', 0.7)},
    'resistivity +10 %': {'resistivity_martensite': ('scale', 1.1),
                          'resistivity_austenite': ('scale', 1.1)},
    'resistivity -10 %': {'resistivity_martensite': ('scale', 0.9),
                          'resistivity_austenite': ('scale', 0.9)},
    'transformation +5 K': {k: ('add', 5.0) for k in (
        'austenite_start', 'austenite_finish', 'martensite_start', 'martensite_finish')},
    'transformation -5 K': {k: ('add', -5.0) for k in (
        'austenite_start', 'austenite_finish', 'martensite_start', 'martensite_finish')},
    'stiffness +20 %': {'backbone.modulus': ('scale', 1.2)},
    'stiffness -20 %': {'backbone.modulus': ('scale', 0.8)},
}


class MismatchedDescription:
    """A robot description whose ``material`` block (and backbone modulus) differ.

    Only the simulator is built from it; the controller keeps the shipped description.
    """

    def __init__(self, description: Any, changes: dict[str, tuple[str, float]]):
        self._description = description
        self._material = {k: v for k, v in changes.items() if not k.startswith('backbone.')}
        self._backbone = {k.split('.', 1)[1]: v for k, v in changes.items()
                          if k.startswith('backbone.')}
        if self._backbone:
            self.sections = [self._changed_section(s) for s in description.sections]

    def __getattr__(self, name: str) -> Any:
        return getattr(self._description, name)

    @staticmethod
    def _apply(value: float, how: tuple[str, float]) -> float:
        kind, amount = how
        return value * amount if kind == 'scale' else value + amount

    def _changed_section(self, section: Any) -> Any:
        from dataclasses import replace
        backbone = section.backbone
        fields = {k: self._apply(getattr(backbone, k), how) for k, how in self._backbone.items()}
        return replace(section, backbone=replace(backbone, **fields))

    def block(self, name: str) -> dict[str, Any]:
        raw = dict(self._description.block(name))
        if name == 'material':
            for key, how in self._material.items():
                raw[key] = self._apply(float(raw[key]), how)
        return raw


def _overrides(pairs: list[str], base: LoopConfig) -> dict[str, Any]:
    from dataclasses import replace
    out: dict[str, Any] = {}
    for pair in pairs:
        key, _, value = pair.partition('=')
        if '.' in key:
            block, field = key.split('.', 1)
            out[block] = replace(out.get(block, getattr(base, block)), **{field: float(value)})
        else:
            out[key] = float(value)
    return out


def step_case(robot: Any, sim_description: Any, config: LoopConfig, section: str,
              beta_deg: float, delay: float, seconds: float, seed: int = 5,
              resend: float = 0.0, substeps: int = 1, jitter: float = 0.0
              ) -> tuple[float, float, float]:
    """Settle [s], mean error over the last second [deg], p-p over the last 3 s [deg].

    ``resend`` [Hz]: the setpoint is set again at this rate, as a held setpoint arrives in the
    graph (0: once). ``substeps``: physics steps per control period (the driver's sim backend
    steps its physics at 1 kHz, 5 per sample at 200 Hz). ``jitter`` [s]: each command reaches
    the wires later by a further uniform draw from [0, jitter], order kept (as
    :class:`sma_sim_hw.link.LinkModel`)."""
    dt = 1.0 / RATE
    loop = ControlLoop(robot, config)
    sim = RobotSim(sim_description, seed=seed)
    i = robot.section_ids.index(section)
    length = robot.sections[i].length
    kappa = 2.0 * math.radians(beta_deg) / length
    loop.set_section_setpoint(section, kappa)
    every = int(round(RATE / resend)) if resend > 0.0 else 0
    rng = np.random.default_rng(seed)
    queue: collections.deque = collections.deque()
    applied = np.zeros(len(robot.wire_ids))
    due = 0.0
    beta = np.empty(int(seconds * RATE))
    for k in range(beta.size):
        if every and k % every == 0:
            loop.set_section_setpoints({sid: (kappa if sid == section else 0.0, 0.0)
                                        for sid in robot.section_ids})
        m = sim.measure()
        due = max(due, sim.time + delay + jitter * rng.random())
        queue.append((due, loop.update(m.resistance, m.current, dt, sim.time).currents))
        for _ in range(substeps):
            while queue and queue[0][0] <= sim.time + 1e-9:
                applied = queue.popleft()[1]
            sim.step(applied, dt / substeps)
        beta[k] = math.degrees(sim.truth().arcs[i].kappa * length / 2.0)
    t = dt * np.arange(1, beta.size + 1)
    outside = np.flatnonzero(np.abs(beta - beta_deg) > BAND)
    settle = float(t[outside[-1]]) if outside.size else 0.0
    return (settle, float(beta[t > seconds - 1.0].mean() - beta_deg),
            float(np.ptp(beta[t > seconds - 3.0])))


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--angles', nargs='+', type=float, default=[10.0, 20.0], help='beta [deg]')
    p.add_argument('--delays', nargs='+', type=float, default=[0.0, 0.03, 0.05],
                   help='command delay [s]')
    p.add_argument('--jitter', type=float, default=0.0,
                   help='further command delay, uniform in [0, jitter] [s]')
    p.add_argument('--section', default='s1')
    p.add_argument('--seconds', type=float, default=6.0)
    p.add_argument('--resend', type=float, default=0.0,
                   help='re-send the setpoints (all sections) at this rate [Hz], as the graph')
    p.add_argument('--physics-rate', type=float, default=1000.0,
                   help='physics steps per second [Hz], as the driver sim backend (1000)')
    p.add_argument('--mismatch', action='store_true', help='the model-mismatch table')
    p.add_argument('--set', nargs='*', default=[], metavar='KEY=VALUE',
                   help='control: overrides for the controller')
    args = p.parse_args(argv)
    robot = load_robot('fish_3segment')
    base = LoopConfig.from_description(robot)
    config = LoopConfig.from_description(robot, sensing=base.sensing,
                                         **_overrides(args.set, base))
    cases = MISMATCH if args.mismatch else {'nominal': {}}
    print(f'fish_3segment {args.section}, beta steps, in-process at {RATE:.0f} Hz '
          f'(settle [s] / error [deg] / p-p [deg])')
    for name, changes in cases.items():
        sim_description = MismatchedDescription(robot, changes) if changes else robot
        cells = []
        for beta in args.angles:
            for delay in args.delays:
                s, e, pp = step_case(robot, sim_description, config, args.section, beta, delay,
                                     args.seconds, resend=args.resend,
                                     substeps=max(1, int(round(args.physics_rate / RATE))),
                                     jitter=args.jitter)
                cells.append(f'{beta:.0f}deg/{delay * 1e3:.0f}ms {s:4.2f} {e:+5.2f} {pp:4.2f}')
        print(f'{name:20s} ' + ' | '.join(cells), flush=True)


if __name__ == '__main__':
    main()
