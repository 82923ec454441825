"""The precomputed StrainSolver equals the per-call algebra of the inverse mapping.

The reference below rebuilds and pseudo-inverts each section's matrix on every call and finds
the spacer-disk root with numpy's sinc -- the uncached form of the module docstring's inverse.
The solver must answer the same (to 1e-12) and fail the same way (type and message).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.optimize import brentq

from sma_kinematics.arc import Arc
from sma_kinematics.errors import ConfigurationError, InconsistentStrainsError
from sma_kinematics.mappings import (StrainSolver, arcs_from_strains, strain_solver,
                                     wire_geometry, wire_strains)
from sma_description import SHIPPED_ROBOTS, load_robot, robot_description_path

RTOL = ATOL = 1e-12


def reference_section(angles, offsets, n_seg, targets, length, planar, section_id) -> Arc:
    """One section, every matrix built and pseudo-inverted on the spot."""
    cols = [offsets * np.cos(angles)]
    if not planar:
        cols.append(offsets * np.sin(angles))
    a = np.stack(cols, axis=1)
    free = length is None
    if free:
        a = np.concatenate([-np.ones((len(targets), 1)), a], axis=1)
    if np.linalg.matrix_rank(a) < a.shape[1]:
        raise InconsistentStrainsError(
            f'section {section_id!r}: wires at angles {np.degrees(angles)!r} deg do not '
            f'determine its configuration')
    pinv = np.linalg.pinv(a)

    def scaled(s):
        return pinv @ (-targets if free else length * s - targets)

    def g_fun(t):
        s = float(np.sinc(t / (2.0 * n_seg) / np.pi))
        w = scaled(s)
        return t * s - float(np.linalg.norm(w[1:] if free else w))

    if math.isinf(n_seg):
        t, s = float(np.linalg.norm(scaled(1.0)[1:] if free else scaled(1.0))), 1.0
    else:
        if g_fun(0.0) >= 0.0:
            t = 0.0
        else:
            if g_fun(n_seg * math.pi) <= 0.0:
                raise InconsistentStrainsError(
                    f'section {section_id!r}: no configuration with < 180 deg per spacer '
                    f'segment gives path lengths {targets!r} m')
            t = brentq(g_fun, 0.0, n_seg * math.pi, xtol=1e-300,
                       rtol=4.0 * np.finfo(float).eps, maxiter=200)
        s = float(np.sinc(t / (2.0 * n_seg) / np.pi))
    w = scaled(s) / s
    ell, bend = (float(w[0]), w[1:]) if free else (float(length), w)
    if ell <= 0.0:
        raise InconsistentStrainsError(
            f'section {section_id!r}: path lengths {targets!r} m give a non-positive length '
            f'{ell!r} m')
    if planar:
        return Arc(float(bend[0]) / ell, 0.0, ell)
    u, v = float(bend[0]), float(bend[1])
    return Arc(t / ell if t > 0.0 else math.hypot(u, v) / ell, math.atan2(v, u), ell)


def reference_arcs(desc, strains, free_length=None) -> list[Arc]:
    eps = np.asarray(strains, dtype=float)
    if not np.all(np.isfinite(eps)):
        raise ConfigurationError(f'strains must be finite, got {eps!r}')
    if np.any(eps <= -1.0):
        raise ConfigurationError(f'strains must be > -1, got {eps!r}')
    g = wire_geometry(desc)
    targets = g.straight_length * (1.0 + eps) / (1.0 + g.prestrain)
    out = []
    for i, sec in enumerate(desc.sections):
        idx = np.flatnonzero(g.section_index == i)
        free = (sec.kind == 'tendril') if free_length is None else free_length
        out.append(reference_section(g.angle[idx], g.offset[idx], float(g.n_segments[idx][0]),
                                     targets[idx], None if free else sec.length, sec.planar,
                                     sec.id))
    return out


def bending(arcs) -> np.ndarray:
    """``(kappa cos phi, kappa sin phi, l)`` per section: continuous where phi is not."""
    a = np.asarray(arcs, dtype=float).reshape(-1, 3)
    return np.stack([a[:, 0] * np.cos(a[:, 1]), a[:, 0] * np.sin(a[:, 1]), a[:, 2]], axis=1)


def random_strains(desc, rng, noise: float, top: float = 2.0) -> np.ndarray:
    """Strains of a random configuration (|kappa| log-uniform in 1e-12..10**top 1/m)."""
    arcs = []
    for sec in desc.sections:
        k = rng.uniform(-1.0, 1.0) * 10.0 ** rng.uniform(-12.0, top)
        if sec.planar:
            arcs.append(Arc(k, 0.0, sec.length))
        else:
            arcs.append(Arc(abs(k), rng.uniform(-math.pi, math.pi),
                            sec.length * rng.uniform(0.7, 1.0)))
    return wire_strains(desc, arcs) + rng.normal(0.0, noise, len(desc.wires))


def outcome(fun, *args):
    try:
        return 'ok', fun(*args)
    except ValueError as exc:
        return type(exc), str(exc)


@pytest.mark.parametrize('free_length', [None, True, False], ids=['default', 'free', 'fixed'])
@pytest.mark.parametrize('robot', SHIPPED_ROBOTS)
def test_solver_equals_uncached_algebra_on_random_configurations(robot, free_length) -> None:
    desc = load_robot(robot)
    solver = StrainSolver(desc, free_length=free_length)
    rng = np.random.default_rng(11)
    solved = failed = 0
    for k in range(150):
        strains = random_strains(desc, rng, (0.0, 1e-4, 1e-2)[k % 3])
        want = outcome(reference_arcs, desc, strains, free_length)
        got = outcome(solver, strains)
        if want[0] != 'ok':
            assert got == want                       # same exception type and message
            failed += 1
            continue
        assert got[0] == 'ok', got
        np.testing.assert_allclose(bending(got[1]), bending(want[1]), rtol=RTOL, atol=ATOL)
        assert all(type(x) is float for arc in got[1] for x in arc)
        solved += 1
    assert solved >= 50                              # the comparison is not vacuous
    if robot == 'fish_3segment':
        assert failed > 0                            # and covers the root's failure branch


@pytest.mark.parametrize('robot', SHIPPED_ROBOTS)
def test_batch_equals_single_calls(robot) -> None:
    desc = load_robot(robot)
    solver = StrainSolver(desc)
    rng = np.random.default_rng(12)
    batch = np.stack([random_strains(desc, rng, 0.0, 1.3) for _ in range(24)]).reshape(4, 6, -1)
    out = solver.solve(batch)
    assert out.shape == (4, 6, len(desc.sections), 3)
    for i in np.ndindex(4, 6):
        # Same algebra; a batched product may sum in another order (last bits only).
        np.testing.assert_allclose(bending(out[i]), bending(solver(batch[i])), rtol=RTOL,
                                   atol=ATOL)
        np.testing.assert_allclose(bending(out[i]), bending(reference_arcs(desc, batch[i])),
                                   rtol=RTOL, atol=ATOL)


def test_batch_error_names_section_and_vector() -> None:
    desc = load_robot('fish_3segment')
    batch = np.full((3, 6), 0.07)
    batch[1, 2] = -0.9                                # s2 90 % shorter: no configuration
    batch[2, 0] = -0.9                                # s1 of a later vector: not reported
    with pytest.raises(InconsistentStrainsError, match=r"section 's1'.*\(strain vector 2\)"):
        StrainSolver(desc).solve(batch)
    with pytest.raises(InconsistentStrainsError, match=r"section 's2'.*\(strain vector 1\)"):
        StrainSolver(desc).solve(batch[:2])


def test_library_function_is_the_cached_solver() -> None:
    desc = load_robot('atbr_tendril')
    assert strain_solver(desc) is strain_solver(desc)
    assert strain_solver(desc, free_length=False) is not strain_solver(desc)
    strains = random_strains(desc, np.random.default_rng(13), 1e-3)
    assert arcs_from_strains(desc, strains) == strain_solver(desc)(strains)


def test_tendril_round_trip_and_straight_coil() -> None:
    desc = load_robot('atbr_tendril')
    solver = StrainSolver(desc)
    rng = np.random.default_rng(42)
    for _ in range(100):
        arcs = [Arc(rng.uniform(1.0, 200.0), rng.uniform(-math.pi, math.pi),
                    s.length * rng.uniform(0.7, 1.0)) for s in desc.sections]
        np.testing.assert_allclose(bending(solver(wire_strains(desc, arcs))), bending(arcs),
                                   rtol=1e-9, atol=1e-12)
    for arc, sec in zip(solver(np.zeros(15)), desc.sections):
        assert arc.kappa == pytest.approx(0.0, abs=1e-9)
        assert arc.length == pytest.approx(sec.length, rel=1e-12)


@pytest.mark.parametrize('bad, match', [
    (np.zeros(14), 'has 15 wires'),
    (np.full(15, np.inf), 'finite'),
    (np.r_[np.zeros(14), -1.0], '> -1'),
])
def test_bad_strain_vectors_raise_configuration_error(bad, match) -> None:
    solver = StrainSolver(load_robot('atbr_tendril'))
    with pytest.raises(ConfigurationError, match=match):
        solver(bad)
    with pytest.raises(ConfigurationError, match=match):
        solver.solve(bad[None, :])


def test_undeterminable_section_fails_every_call_not_the_construction(tmp_path) -> None:
    raw = yaml.safe_load(Path(robot_description_path('goergen_3wire')).read_text())
    raw['wires'] = raw['wires'][:2]                   # two wires cannot fix (l, u, v)
    raw['max_channels_on'] = 2
    path = tmp_path / 'two_wires.yaml'
    path.write_text(yaml.safe_dump(raw))
    desc = load_robot(str(path))
    solver = StrainSolver(desc, free_length=True)
    for _ in range(2):
        with pytest.raises(InconsistentStrainsError, match="section 's1'.*do not determine"):
            solver([0.02, 0.02])
    # A fixed length leaves two unknowns (u, v): solvable, and equal to the reference.
    strains = wire_strains(desc, [Arc(4.0, 0.3, 0.1)])
    np.testing.assert_allclose(bending(StrainSolver(desc)(strains)),
                               bending([Arc(4.0, 0.3, 0.1)]), rtol=0, atol=1e-9)


@pytest.mark.parametrize('robot', SHIPPED_ROBOTS)
def test_partial_solves_the_measured_sections_and_marks_the_others_unknown(robot: str) -> None:
    """Every section in turn without its wires' strains (NaN): that section comes back as a
    NaN arc and the only unknown index, the others exactly as from the full strain vector."""
    d = load_robot(robot)
    solver = StrainSolver(d)
    arcs = [Arc(0.3 / s.length, 0.0 if s.planar else 0.7, s.length) for s in d.sections]
    strains = wire_strains(d, solver(wire_strains(d, arcs)))
    full = solver(strains)
    assert solver.partial(strains) == (full, ())
    section_of = wire_geometry(d).section_index
    for i in range(len(d.sections)):
        eps = np.where(section_of == i, math.nan, strains)
        got, unknown = solver.partial(eps)
        assert unknown == (i,)
        assert all(math.isnan(v) for v in got[i])
        for k in range(len(d.sections)):
            if k != i:
                np.testing.assert_allclose(got[k], full[k], rtol=RTOL, atol=ATOL)
    with pytest.raises(ConfigurationError):
        solver.partial(np.where(section_of == 0, math.inf, strains))
