"""Benchmark of sma_kinematics: batched section transforms and inverse kinematics.

Prints figures (no assertions): section transforms per second on one core for batches of
random arcs, the wire-strain mapping rate, the per-call time of the strain inverse
(``StrainSolver`` single and batched, ``arcs_from_strains``, and a solver rebuilt for every
call, i.e. the geometry pseudo-inverted per call), and the IK success rate and mean time for
robots of 1-3 spatial sections (100 mm in total, bends up to 90 deg per section) on random
reachable targets (fixed seed), plus the shipped fish and tendril robots.

Run: ``python benchmarks/bench_kinematics_batch.py [--targets N]``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from sma_kinematics.arc import Arc
from sma_kinematics.errors import UnreachableError
from sma_kinematics.inverse import default_limits, solve_ik
from sma_kinematics.mappings import StrainSolver, arcs_from_strains, wire_strains
from sma_description import load_robot
from sma_kinematics.transforms import arc_transform, tip_transform
from sma_kinematics.workspace import compare_section_counts, spatial_robot


def bench_transforms(batch: int, repeats: int = 5) -> float:
    rng = np.random.default_rng(0)
    k = rng.uniform(-40, 40, batch)
    p = rng.uniform(-math.pi, math.pi, batch)
    ln = rng.uniform(0.0, 0.1, batch)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        arc_transform(k, p, ln)
        best = min(best, time.perf_counter() - t0)
    return batch / best


def bench_strains(batch: int) -> float:
    desc = load_robot('atbr_tendril')
    rng = np.random.default_rng(1)
    arcs = np.stack([rng.uniform(0, 80, (batch, 5)), rng.uniform(-3, 3, (batch, 5)),
                     np.full((batch, 5), 6.741e-3)], axis=-1)
    t0 = time.perf_counter()
    wire_strains(desc, arcs)
    return batch / (time.perf_counter() - t0)


def bench_inverse(robot: str, n_vectors: int = 200, repeats: int = 5) -> dict[str, float]:
    """Best-of-``repeats`` mean time per strain vector [s] of each form of the inverse."""
    desc = load_robot(robot)
    rng = np.random.default_rng(2)
    arcs = [[Arc(rng.uniform(-20, 20), 0.0, s.length) if s.planar else
             Arc(rng.uniform(0, 20), rng.uniform(-math.pi, math.pi),
                 s.length * (rng.uniform(0.8, 1.0) if s.kind == 'tendril' else 1.0))
             for s in desc.sections] for _ in range(n_vectors)]
    strains = np.stack([wire_strains(desc, a) for a in arcs])
    solver = StrainSolver(desc)
    forms = {
        'solver': lambda: [solver(e) for e in strains],
        'arcs_from_strains': lambda: [arcs_from_strains(desc, e) for e in strains],
        'solver.solve (batch)': lambda: solver.solve(strains),
        'rebuilt per call': lambda: [StrainSolver(desc)(e) for e in strains],
    }
    out = {}
    for name, fun in forms.items():
        best = math.inf
        for _ in range(repeats if name != 'rebuilt per call' else 2):
            t0 = time.perf_counter()
            fun()
            best = min(best, time.perf_counter() - t0)
        out[name] = best / n_vectors
    return out


def bench_ik(desc, limits, n_targets: int, seed: int = 0) -> tuple[float, float, float]:
    rng = np.random.default_rng(seed)
    targets = []
    for _ in range(n_targets):
        arcs = []
        for j, sec in enumerate(desc.sections):
            k = math.sqrt(rng.uniform()) * limits.kappa_max[j]
            ln = rng.uniform(limits.length_min[j], limits.length_max[j])
            arcs.append(Arc(rng.choice([-1, 1]) * k, 0.0, ln) if sec.planar
                        else Arc(k, rng.uniform(-math.pi, math.pi), ln))
        targets.append(tip_transform(desc, arcs)[:3, 3])
    ok, times, residuals = 0, [], []
    for t in targets:
        t0 = time.perf_counter()
        try:
            res = solve_ik(desc, t, limits=limits)
            ok += 1
            residuals.append(res.residual)
        except UnreachableError:
            pass
        times.append(time.perf_counter() - t0)
    return ok / n_targets, float(np.mean(times)), float(np.max(residuals) if residuals else 0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--targets', type=int, default=200, help='IK targets per robot')
    parser.add_argument('--mc-points', type=int, default=400,
                        help='points of the IK Monte-Carlo reachable volume per robot')
    args = parser.parse_args()
    print(f'cpu count {os.cpu_count()}, threads: numpy default (single-threaded element ops)')
    for batch in (1_000, 100_000, 1_000_000):
        print(f'arc_transform batch {batch:>9,d}: {bench_transforms(batch):.3e} transforms/s')
    print(f'wire_strains (tendril, 5 sections x 15 zones, batch 100k): '
          f'{bench_strains(100_000):.3e} configurations/s')
    for robot in ('goergen_3wire', 'fish_3segment', 'atbr_tendril'):
        times = bench_inverse(robot)
        print(f'strain inverse {robot}: ' + ', '.join(
            f'{name} {1e6 * t:.1f} us' for name, t in times.items())
            + f' per vector (rebuilt / solver: '
            f'{times["rebuilt per call"] / times["solver"]:.0f}x)')
    for n in (1, 2, 3):
        desc = spatial_robot(n)
        lim = default_limits(desc, max_bend=math.pi / 2)
        rate, mean, worst = bench_ik(desc, lim, args.targets)
        print(f'IK {n} spatial section(s): success {100 * rate:.1f} %, mean {1e3 * mean:.2f} ms,'
              f' worst residual {worst:.1e} m')
    for robot in ('fish_3segment', 'atbr_tendril'):
        desc = load_robot(robot)
        lim = default_limits(desc, max_bend=math.radians(60))
        rate, mean, worst = bench_ik(desc, lim, args.targets // 2)
        print(f'IK {robot}: success {100 * rate:.1f} %, mean {1e3 * mean:.2f} ms, '
              f'worst residual {worst:.1e} m')
    for change in (0.0, 0.2):
        t0 = time.perf_counter()
        cmp = compare_section_counts((1, 2, 3), n_samples=50_000, voxel=3e-3,
                                     length_change=change, mc_points=args.mc_points)
        print(f'workspace (ATBR Fig. 4; 100 mm, kappa_max 15 1/m, sections may shorten by '
              f'{100 * change:.0f} %; 50k samples, 3 mm voxels; IK Monte Carlo '
              f'{args.mc_points} points) [{time.perf_counter() - t0:.1f} s]:')
        for n, v in cmp.items():
            print(f'  {n} section(s): voxels {1e6 * v["voxel_volume"]:.1f} cm^3, hull '
                  f'{1e6 * v["hull_volume"]:.1f} cm^3, reachable '
                  f'{1e6 * v["reachable_volume"]:.1f} +- '
                  f'{1e6 * v["reachable_volume_error"]:.1f} cm^3')


if __name__ == '__main__':
    main()
