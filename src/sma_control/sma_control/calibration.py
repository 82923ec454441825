"""Calibration of the self-sensing maps: a current sweep on the robot, a fit per wire, a file.

``python -m sma_control.calibration --robot R --output FILE`` runs a calibration sequence on
the simulated robot (:class:`sma_sim_hw.robot_sim.RobotSim`, the default source) -- or reads
recorded data from a rosbag2 bag (``--bag DIR``: ``wire_states`` and a truth topic,
``--truth-topic``, either the sections as ``sim/sections`` carries them or a
geometry_msgs/PoseStamped tip pose from a motion-capture system; :mod:`sma_control.recorded`)
-- fits every map kind of :mod:`sma_control.self_sensing` to it, evaluates them on a second,
independent stretch against the truth (a second random sequence on the simulator; the last
``--eval-fraction`` of a bag), and writes the chosen kind (``--kind``, default: the best on
the evaluation) as the YAML the controller loads. ``--json`` prints the accuracy table.

The sequence: for each section in turn one wire (or, on a three-wire section, a pair) is driven
with random current levels between the pre-heat floor and ``max_current`` -- ramps up and down
and holds, so heating and cooling branches and minor loops are all visited -- while the others
sit at the floor, as they do under control.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from .errors import CalibrationError
from .map_fitting import Record, fit_bending_maps, fit_maps, monotone_table
from .preheat import PreheatConfig
from .self_sensing import LinearBendingMap, PairBending, SelfSensing, paper_bending_maps
from .wire_maps import KINDS, WireMap

__all__ = ['run_sequence', 'calibration_currents', 'evaluate', 'calibrate',
           'calibrate_records', 'split_record', 'main', 'bending_angles', 'steady_bending_maps',
           'steady_staircase', 'steady_maps', 'preheat_floor']


def bending_angles(description: Any, arcs: Sequence[Any]) -> NDArray[np.float64]:
    """Central angle κℓ [rad] of every section (signed for planar sections)."""
    return np.array([a.kappa * a.length for a in arcs])


def calibration_currents(description: Any, duration: float, dt: float, seed: int,
                         floor: float, hold: float = 2.0, ramp: float = 1.0,
                         max_level: float | None = None, relax: float = 2.5
                         ) -> NDArray[np.float64]:
    """Current profile (m, n_wires) [A] of a calibration run (see the module docstring).

    Every segment (``relax`` + ``ramp`` + ``hold`` [s]) picks, in every section at once, one
    wire (or a pair of a three-wire section, or all its wires: antagonists pulling against
    each other, as under control; all in turn) and a random level -- a quarter of
    the time the floor, else uniform between 25 % and 100 % of ``max_level`` (default the wire's
    ``max_current``). If the section keeps its wire, the current ramps to the new level;
    if it changes wires, all of the section's wires first relax at the floor for ``relax``
    seconds (so that an antagonistic pair never pulls against a bent section, as under
    control), then the new wire ramps up.
    """
    rng = np.random.default_rng(seed)
    n = len(description.wires)
    m = int(round(duration / dt))
    out = np.full((m, n), floor)
    sections = []
    for s in description.sections:
        idx = [j for j, w in enumerate(description.wires) if w.section == s.id]
        groups = [[j] for j in idx]
        if s.kind == 'spatial':
            groups += [[a, b] for k, a in enumerate(idx) for b in idx[k + 1:]]
            if len(idx) > 2:
                groups.append(list(idx))
        sections.append((idx, groups))
    n_relax = int(round(relax / dt))
    n_ramp = max(int(round(ramp / dt)), 1)
    seg = n_relax + n_ramp + int(round(hold / dt))
    level = np.full(n, floor)
    current_group: list[int | None] = [None] * len(sections)
    visits = [0] * len(sections)
    orders = [rng.permutation(len(groups)) for _, groups in sections]
    for k in range(0, m, seg):
        q = np.arange(min(seg, m - k))
        for si, (idx, groups) in enumerate(sections):
            # every group in turn (shuffled); half of the time the same wire again at a new
            # level, which visits minor loops
            if current_group[si] is None or rng.random() >= 0.5:
                g = int(orders[si][visits[si] % len(groups)])
                visits[si] += 1
            else:
                g = current_group[si]
            target = np.full(n, floor)
            for j in groups[g]:
                top = description.wires[j].max_current if max_level is None else max_level
                if rng.random() >= 0.25:
                    target[j] = float(rng.uniform(0.25 * top, top))
            if g == current_group[si]:
                frac = np.minimum(q / (n_relax + n_ramp), 1.0)
                for j in idx:
                    out[k + q, j] = level[j] + (target[j] - level[j]) * frac
            else:
                frac = np.clip((q - n_relax) / n_ramp, 0.0, 1.0)
                for j in idx:
                    out[k + q, j] = floor + (target[j] - floor) * frac
            current_group[si] = g
            for j in idx:
                level[j] = target[j]
    return np.maximum(out, floor)


def preheat_floor(description: Any) -> float:
    """The current [A] of the wires a calibration run does not drive: the robot's pre-heat
    floor, as under control (50 mA where pre-heating is off: a wire must carry current to be
    measured)."""
    floor = PreheatConfig.from_mapping(description.block('control').get('preheat')).floor
    return floor if floor > 0.0 else 0.05


def run_sequence(description: Any, currents: NDArray[np.float64], dt: float, seed: int = 0
                 ) -> Record:
    """Run ``currents`` (m, n) on a fresh :class:`RobotSim` and record it."""
    from sma_sim_hw.robot_sim import RobotSim

    sim = RobotSim(description, seed=seed)
    m, n = currents.shape
    res = np.empty((m, n))
    cur = np.empty((m, n))
    eps = np.empty((m, n))
    force = np.empty((m, n))
    bend = np.empty((m, len(description.sections)))
    for k in range(m):
        sim.step(currents[k], dt)
        meas = sim.measure()
        truth = sim.truth()
        res[k], cur[k], eps[k], force[k] = (meas.resistance, meas.current, truth.strain,
                                            truth.force)
        bend[k] = bending_angles(description, truth.arcs)
    return Record(np.arange(1, m + 1) * dt, res, cur, eps, bend, dt, force)


def steady_staircase(description: Any, wires: Sequence[int], levels: Sequence[float], *,
                     hold: float = 3.0, average: float = 0.5, dt: float = 0.02,
                     floor: float = 0.05, seed: int = 0
                     ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Quasi-static run: the given wires step through ``levels`` [A] together (every other
    wire at the floor), each level held ``hold`` [s]; at the end of each level the measured
    resistance is averaged over ``average`` [s].

    Returns
    -------
    currents : (k,) levels [A]
    resistance : (k, len(wires)) mean measured resistance [Ω]
    bending : (k, n_sections) true central angle κℓ [rad] at the end of each level
    """
    from sma_sim_hw.robot_sim import RobotSim

    sim = RobotSim(description, seed=seed)
    n = len(description.wire_ids)
    cur = np.full(n, floor)
    sim.step(cur, 2.0)
    steps = int(round(hold / dt))
    avg = max(1, int(round(average / dt)))
    rs, th = [], []
    for level in levels:
        cur[list(wires)] = level
        acc = []
        for k in range(steps):
            sim.step(cur, dt)
            if k >= steps - avg:
                acc.append(sim.measure().resistance[list(wires)])
        rs.append(np.nanmean(np.array(acc), axis=0))
        th.append(bending_angles(description, sim.truth().arcs))
    return np.asarray(levels, dtype=float), np.array(rs), np.array(th)


def steady_maps(description: Any, *, floor: float = 0.05, dt: float = 0.02,
                hold: float = 2.0, seed: int = 0, levels: Sequence[float] | None = None
                ) -> tuple[dict[str, WireMap], dict[str, WireMap], dict[str, WireMap]]:
    """Steady-state maps of antagonistic-pair wires from a quasi-static staircase (up, then
    down; each side of every pair in turn, the sections together).

    Returns
    -------
    bending : wire id → map R → |κℓ| [rad] (both branches; see :func:`steady_bending_maps`)
    heating, cooling : wire id → map R → the steady current [A] that holds R, on the heating
        branch (levels going up) and the cooling branch (going down) -- the hysteresis-aware
        feed-forward of a resistance loop. Only the points inside the transformation (R at
        least 2 mΩ from the rest and the fully contracted values) are used.
    """
    pairs = PairBending(description)
    if not pairs.pairs:
        return {}, {}, {}
    if levels is None:
        # the fish's transformation band (heating 0.22-0.32 A, cooling 0.25-0.18 A) with margin,
        # 2 mA apart where the wire moves on heating (0.25-0.31 A: 13 deg per 10 mA, so 10 mA
        # steps left only a few knots on the convex R(angle) curve and the map read 0.6 deg
        # low at 20 deg)
        top = min(0.36, min(w.max_current for w in description.wires))
        up = np.unique(np.round(np.concatenate([np.arange(0.17, top + 1e-9, 0.01),
                                                np.arange(0.25, 0.31 + 1e-9, 0.002)]), 6))
        levels = np.concatenate([up, up[::-1][1:]])
    levels = np.asarray(levels, dtype=float)
    rising = np.concatenate([[True], np.diff(levels) > 0.0])
    bending: dict[str, WireMap] = {}
    heating: dict[str, WireMap] = {}
    cooling: dict[str, WireMap] = {}
    for side in (0, 1):
        idx = [pair[side] for pair in pairs.pairs.values()]
        secs = list(pairs.pairs)
        cur, r, th = steady_staircase(description, idx, levels, hold=hold, dt=dt, floor=floor,
                                      seed=seed)
        for col, (j, i) in enumerate(zip(idx, secs)):
            wid = description.wire_ids[j]
            rr = r[:, col]
            bending[wid] = monotone_table(wid, rr, np.abs(th[:, i]))
            inside = (rr < np.nanmax(rr) - 2e-3) & (rr > np.nanmin(rr) + 2e-3)
            for branch, out in ((rising, heating), (~rising, cooling)):
                k = inside & branch
                if np.count_nonzero(k) >= 2:
                    out[wid] = monotone_table(wid, rr[k], cur[k])
    return bending, heating, cooling


def steady_bending_maps(description: Any, **kwargs: Any) -> dict[str, WireMap]:
    """R → |κℓ| [rad] maps of antagonistic-pair wires from steady states (a quasi-static
    staircase up and down, heating and cooling branch), as piecewise-linear ``table`` maps
    (keywords: :func:`steady_maps`).

    The held states are what a controller regulates, and R(κℓ) of a chord-guided wire is
    convex (the chord's contraction grows with the square of the angle), which a line through
    the moving samples of a random sequence does not capture. The steady points of both
    branches are sorted by resistance and made monotone (the angle never grows with R) by a
    running maximum from high to low R; the knots are their resistances.
    """
    return steady_maps(description, **kwargs)[0]


def evaluate(description: Any, record: Record, sensor: Any, settle: float = 1.0,
             bending_maps: Mapping[str, WireMap] | None = None) -> dict[str, float]:
    """Strain and bending errors of a self-sensing model on a record (vs the truth).

    ``sensor`` is a :class:`SelfSensing` or a mapping wire id → map with ``strain(R, I)``.
    Strain errors count every wire where R is measurable; bending errors compare the
    sections' central angles from the self-sensed strains (:class:`PairBending` for
    antagonistic pairs, :func:`sma_kinematics.mappings.arcs_from_strains` otherwise) with the
    truth. Strain errors of a pair's passive wire include its slack.

    Returns
    -------
    dict
        ``strain_rms``, ``strain_max`` [1], ``taut_strain_rms`` [1] (only the wires under
        tension, where the record has the force: a slack wire's resistance reads its own
        length, which no map turns into the path's; NaN without), ``bending_rms_deg``,
        ``bending_max_deg`` [deg].
    """
    from sma_kinematics.mappings import arcs_from_strains

    if isinstance(sensor, SelfSensing):
        sensor.reset()
    pairs = PairBending(description)
    skip = int(round(settle / record.dt))
    strain_err = []
    taut_err = []
    bend_err = []
    wires = description.wire_ids
    for k in range(record.t.size):
        r, i = record.resistance[k], record.current[k]
        if isinstance(sensor, SelfSensing):
            eps = sensor.update(r, i, record.dt)
        else:
            eps = np.array([float(sensor[w].value(r[j], i[j])) if np.isfinite(r[j])
                            else np.nan for j, w in enumerate(wires)])
        if k < skip:
            continue
        ok = np.isfinite(eps)
        strain_err.append(np.abs(eps[ok] - record.strain[k, ok]))
        if record.force is not None:
            taut = ok & (record.force[k] > 0.0)
            taut_err.append(np.abs(eps[taut] - record.strain[k, taut]))
        if np.all(ok):
            try:
                bend = bending_angles(description, arcs_from_strains(description, eps))
            except ValueError:
                continue
            maps = bending_maps
            if maps is None and isinstance(sensor, SelfSensing):
                maps = sensor.bending_maps
            for i, theta in pairs.bending(eps, r, i, maps).items():
                bend[i] = theta
            bend_err.append(np.abs(bend - record.bending[k]))
    se = np.concatenate(strain_err) if strain_err else np.array([np.nan])
    te = np.concatenate(taut_err) if taut_err else np.array([np.nan])
    be = np.concatenate(bend_err) if bend_err else np.array([np.nan])
    return {'strain_rms': float(np.sqrt(np.mean(se ** 2))), 'strain_max': float(np.max(se)),
            'taut_strain_rms': float(np.sqrt(np.mean(te ** 2))) if te.size else math.nan,
            'bending_rms_deg': float(np.degrees(np.sqrt(np.mean(be ** 2)))),
            'bending_max_deg': float(np.degrees(np.max(be)))}


def calibrate(description: Any, *, duration: float = 60.0, dt: float = 0.02, seed: int = 1,
              floor: float = 0.05, eval_duration: float = 40.0
              ) -> tuple[dict[str, SelfSensing], dict[str, dict[str, float]]]:
    """Calibrate every map kind on the simulator and evaluate all (plus the fish baseline).

    Returns
    -------
    sensors : dict kind → SelfSensing
    table : dict model name → errors (see :func:`evaluate`); ``paper_linear`` is the fish
        paper's R = −0.0245·β + 12.5 for robots with planar sections.
    """
    if any(s.kind == 'tendril' for s in description.sections):
        raise CalibrationError(f'robot {description.id!r} has tendril zones: they are not '
                               f'self-sensing (feed-forward only)')
    train = run_sequence(description, calibration_currents(description, duration, dt, seed,
                                                           floor), dt, seed)
    test = run_sequence(description, calibration_currents(description, eval_duration, dt,
                                                          seed + 1000, floor), dt, seed + 1)
    return calibrate_records(description, train, test, floor=floor)


def split_record(record: Record, eval_fraction: float) -> tuple[Record, Record]:
    """(training, evaluation): the record cut in time, the last ``eval_fraction`` for the
    evaluation."""
    if not 0.05 <= eval_fraction <= 0.5:
        raise CalibrationError(f'eval fraction must be in [0.05, 0.5], got {eval_fraction!r}')
    cut = int(round(record.t.size * (1.0 - eval_fraction)))

    def part(sl: slice) -> Record:
        force = None if record.force is None else record.force[sl]
        t = record.t[sl]
        return Record(t - t[0] + record.dt, record.resistance[sl], record.current[sl],
                      record.strain[sl], record.bending[sl], record.dt, force)
    return part(slice(0, cut)), part(slice(cut, None))


def calibrate_records(description: Any, train: Record, test: Record, *, floor: float = 0.05
                      ) -> tuple[dict[str, SelfSensing], dict[str, dict[str, float]]]:
    """Fit every map kind on ``train`` and evaluate each on ``test`` (see :func:`calibrate`)."""
    sensors = {}
    table = {}
    pairs = bool(PairBending(description).pairs)
    paper = paper_bending_maps(description) if pairs else {}
    for kind in KINDS:
        bending = (fit_bending_maps(description, train, 'table' if kind == 'table' else 'linear',
                                    floor=floor) if pairs else {})
        sensors[kind] = SelfSensing(description.wire_ids,
                                    fit_maps(description, train, kind, floor=floor),
                                    bending_maps=bending)
        table[kind] = evaluate(description, test, sensors[kind])
        if pairs:
            # the fish paper's linear R-beta map against the fitted bending maps: keep the
            # better one (by bending RMS on the evaluation run)
            alt = SelfSensing(description.wire_ids, sensors[kind].maps, bending_maps=paper)
            row = evaluate(description, test, alt)
            if row['bending_rms_deg'] < table[kind]['bending_rms_deg']:
                sensors[kind], row['bending_map'] = alt, 'paper'
                table[kind] = row
    if all(s.planar for s in description.sections):
        paper = {w: LinearBendingMap(description, w) for w in description.wire_ids}
        table['paper_linear'] = evaluate(description, test, paper)
    return sensors, table


def _parser() -> argparse.ArgumentParser:
    class P(argparse.ArgumentParser):
        def error(self, message: str) -> None:
            self.exit(2, f'{self.prog}: error: {message}\n')

    p = P(prog='python -m sma_control.calibration',
          description='Calibrate the resistance -> strain self-sensing maps of a robot on the '
                      'simulator and write the YAML the controller loads.')
    p.add_argument('--robot', default='goergen_3wire', help='shipped robot id or YAML path')
    p.add_argument('--output', type=Path, required=True, help='calibration YAML to write')
    p.add_argument('--kind', choices=('best', *KINDS), default='best',
                   help='map kind to store (default: lowest evaluation strain RMS)')
    p.add_argument('--duration', type=float, default=60.0, help='calibration run [s]')
    p.add_argument('--eval-duration', type=float, default=40.0, help='evaluation run [s]')
    p.add_argument('--dt', type=float, default=0.02, help='sample period [s]')
    p.add_argument('--seed', type=int, default=1, help='random sequence and noise seed')
    p.add_argument('--json', action='store_true', help='print the accuracy table as JSON')
    p.add_argument('--no-steady', action='store_true',
                   help='antagonistic pairs: keep the fitted bending maps instead of the '
                        'quasi-static staircase maps and steady-current feed-forward tables '
                        '(implied by --bag: the staircase runs on the simulator)')
    p.add_argument('--bag', type=Path, default=None, metavar='DIR',
                   help='fit to a rosbag2 bag (sqlite3 or MCAP) instead of the simulator')
    p.add_argument('--truth-topic', default='sim/sections',
                   help='--bag: the truth: JointState <section>/kappa, /phi[, /length] or a '
                        'PoseStamped tip pose in the base frame (default sim/sections)')
    p.add_argument('--states-topic', default='wire_states', help='--bag: the wire states')
    p.add_argument('--eval-fraction', type=float, default=0.3,
                   help='--bag: last share of the bag kept for the evaluation (0.05-0.5)')
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point (``calibrate`` console script)."""
    from sma_description import load_robot

    parser = _parser()
    args = parser.parse_args(argv)
    try:
        if not (0.0 < args.dt <= 0.1) or not (args.duration >= 10.0):
            raise CalibrationError(f'need 0 < --dt <= 0.1 s and --duration >= 10 s, got '
                                   f'{args.dt!r}, {args.duration!r}')
        description = load_robot(args.robot)
        floor = preheat_floor(description)
        if args.bag is not None:
            from .recorded import record_from_bag
            if any(s.kind == 'tendril' for s in description.sections):
                raise CalibrationError(f'robot {description.id!r} has tendril zones: they '
                                       f'are not self-sensing (feed-forward only)')
            record = record_from_bag(description, args.bag, states_topic=args.states_topic,
                                     truth_topic=args.truth_topic, dt=args.dt)
            train, test = split_record(record, args.eval_fraction)
            sensors, table = calibrate_records(description, train, test, floor=floor)
            source = {'bag': str(args.bag), 'truth_topic': args.truth_topic,
                      'seconds': float(record.t[-1])}
        else:
            sensors, table = calibrate(description, duration=args.duration, dt=args.dt,
                                       seed=args.seed,
                                       eval_duration=max(args.eval_duration, 5.0), floor=floor)
            source = {'duration': args.duration, 'seed': args.seed}
        kind = (min(KINDS, key=lambda k: table[k]['strain_rms']) if args.kind == 'best'
                else args.kind)
        if args.bag is None and not args.no_steady and PairBending(description).pairs:
            bending, heat, cool = steady_maps(description, dt=args.dt, seed=args.seed)
            sensors[kind] = SelfSensing(description.wire_ids, sensors[kind].maps,
                                        bending_maps=bending, heating_currents=heat,
                                        cooling_currents=cool)
            test = run_sequence(description, calibration_currents(
                description, max(args.eval_duration, 5.0), args.dt, args.seed + 1000, floor),
                args.dt, args.seed + 1)
            table['steady'] = evaluate(description, test, sensors[kind])
        sensors[kind].to_yaml(args.output, description.id,
                              meta={'kind': kind, 'dt': args.dt, **source,
                                    'evaluation': table.get('steady', table[kind])})
    except (ValueError, OSError) as exc:
        print(f'{parser.prog}: error: {exc}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({'robot': description.id, 'stored': kind, 'table': table}))
    else:
        print(f'{description.id}: stored {kind!r} maps in {args.output}')
        for name, row in table.items():
            if 'bending_map' in row:
                name = f'{name}+paper'
            print(f"  {name:13s} strain rms {row['strain_rms']:.2e} (taut "
                  f"{row.get('taut_strain_rms', math.nan):.2e}) max {row['strain_max']:.2e}"
                  f"  bending rms {row['bending_rms_deg']:.2f} deg max "
                  f"{row['bending_max_deg']:.2f} deg")
    return 0


if __name__ == '__main__':
    sys.exit(main())
