"""RViz markers of the three robots (sma_kinematics.markers), checked against the geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from builtin_interfaces.msg import Time
from visualization_msgs.msg import Marker

from sma_kinematics.arc import Arc
from sma_kinematics.mappings import wire_strains
from sma_kinematics.markers import MarkerBuilder
from sma_description import load_robot
from sma_kinematics.transforms import arc_transform, robot_transforms, section_bases

ATOL = 1e-12   # m

# Chosen configurations, as (kappa [1/m], phi [rad], length / section length) per section:
# every section bent (phi is defined), within each robot's range. Planar sections: phi = 0 and
# fixed length; tendril sections shorten with bending (free length).
SHAPES = {
    # 30° central angle towards 100° (kappa = 30° / 100 mm).
    'goergen_3wire': [(math.radians(30.0) / 0.100, math.radians(100.0), 1.0)],
    # Head, body, tail with signed curvature.
    'fish_3segment': [(4.0, 0.0, 1.0), (-6.0, 0.0, 1.0), (9.0, 0.0, 1.0)],
    'atbr_tendril': [(60.0, 0.3, 0.965), (40.0, 2.0, 0.98), (25.0, -2.5, 0.995),
                     (80.0, -1.0, 0.935), (30.0, 1.0, 0.98)],
}


def configuration(robot: str) -> list[Arc]:
    """The chosen arcs of ``robot``, with lengths from its description."""
    sections = load_robot(robot).sections
    return [Arc(k, p, f * s.length) for (k, p, f), s in zip(SHAPES[robot], sections)]


CONFIGS = {robot: configuration(robot) for robot in SHAPES}


def _pts(marker: Marker) -> np.ndarray:
    return np.array([(p.x, p.y, p.z) for p in marker.points])


def _build(robot: str, arcs=None, samples: int = 10):
    d = load_robot(robot)
    arcs = CONFIGS[robot] if arcs is None else arcs
    tips = robot_transforms(d, arcs)
    builder = MarkerBuilder(d, 'base_link', samples)
    msg = builder.fill(Time(sec=3), arcs, tips, wire_strains(d, arcs))
    return d, arcs, tips, {(m.ns, m.id): m for m in msg.markers}, builder


@pytest.mark.parametrize('robot', list(CONFIGS), ids=list(CONFIGS))
def test_namespaces_and_ids_are_stable_across_updates(robot: str) -> None:
    d, arcs, tips, markers, builder = _build(robot)
    keys = [(m.ns, m.id) for m in builder.msg.markers]
    assert len(set(keys)) == len(keys)
    straight = [Arc(0.0, 0.0, s.length) for s in d.sections]
    again = builder.fill(Time(sec=4), straight, robot_transforms(d, straight),
                         wire_strains(d, straight))
    assert [(m.ns, m.id) for m in again.markers] == keys
    assert all(m.header.stamp == Time(sec=4) and m.header.frame_id == 'base_link'
               for m in again.markers)
    assert all(m.action == Marker.ADD for m in again.markers)


@pytest.mark.parametrize('robot', list(CONFIGS), ids=list(CONFIGS))
def test_backbone_strip_runs_from_base_to_tip(robot: str) -> None:
    d, arcs, tips, markers, _ = _build(robot)
    bb = markers[('backbone', 0)]
    assert bb.type == Marker.LINE_STRIP
    pts = _pts(bb)
    np.testing.assert_allclose(pts[0], 0.0, atol=ATOL)
    np.testing.assert_allclose(pts[-1], tips[-1][:3, 3], atol=ATOL)
    # Every section tip is on the strip.
    for tip in tips:
        assert np.min(np.linalg.norm(pts - tip[:3, 3], axis=1)) < ATOL


def test_goergen_wires_pass_through_the_disk_holes() -> None:
    d, arcs, tips, markers, _ = _build('goergen_3wire')
    section = d.sections[0]
    disk_frames = arc_transform(arcs[0].kappa, arcs[0].phi,
                                np.linspace(0.0, section.length, section.spacers))
    for i, wire in enumerate(d.wires):
        pts = _pts(markers[('wires', i)])
        assert len(pts) == section.spacers
        hole = np.array([wire.offset * math.cos(wire.angle),
                         wire.offset * math.sin(wire.angle), 0.0, 1.0])
        np.testing.assert_allclose(pts, (disk_frames @ hole)[:, :3], atol=ATOL)
        # Each hole lies in its disk's plane, at the wire's offset from the centre.
        radial = pts - disk_frames[:, :3, 3]
        np.testing.assert_allclose(np.linalg.norm(radial, axis=1), wire.offset, atol=ATOL)
        np.testing.assert_allclose(np.einsum('ij,ij->i', radial, disk_frames[:, :3, 2]), 0.0,
                                   atol=ATOL)
    disks = [markers[('disks', j)] for j in range(section.spacers)]
    for disk, frame in zip(disks, disk_frames):
        p = disk.pose.position
        np.testing.assert_allclose([p.x, p.y, p.z], frame[:3, 3], atol=ATOL)
        assert disk.type == Marker.CYLINDER
        assert disk.scale.x > 2.0 * d.wires[0].offset


def test_goergen_straight_wires_are_parallel_to_z_and_slack_coloured() -> None:
    d = load_robot('goergen_3wire')
    length = d.sections[0].length
    straight = [Arc(0.0, 0.0, length)]
    _, _, _, markers, _ = _build('goergen_3wire', straight)
    for i, wire in enumerate(d.wires):
        pts = _pts(markers[('wires', i)])
        np.testing.assert_allclose(pts[:, 0], wire.offset * math.cos(wire.angle), atol=ATOL)
        np.testing.assert_allclose(pts[:, 1], wire.offset * math.sin(wire.angle), atol=ATOL)
        np.testing.assert_allclose(pts[[0, -1], 2], [0.0, length], atol=ATOL)
        c = markers[('wires', i)].color
        assert c.r < 0.6    # at prestrain (stretched), not contracted: grey


def test_contracted_wire_is_drawn_red() -> None:
    # Bending towards w1 (phi = psi_1 = 0) shortens w1 below its austenite length.
    d = load_robot('goergen_3wire')
    length = d.sections[0].length
    arcs = [Arc(math.radians(60.0) / length, 0.0, length)]
    strains = wire_strains(d, arcs)
    assert strains[0] < -0.02 < 0.0 < strains[1]
    _, _, _, markers, _ = _build('goergen_3wire', arcs)
    w1, w2 = markers[('wires', 0)].color, markers[('wires', 1)].color
    # Half-way (strain -0.02 of the 0.04 scale) from grey (0.55, 0.6, 0.65) to red.
    assert w1.r > 0.7 and w1.g < 0.4
    assert (w2.r, w2.g, w2.b) == pytest.approx((0.55, 0.6, 0.65))


def test_fish_wires_span_each_segment_at_their_side() -> None:
    d, arcs, tips, markers, _ = _build('fish_3segment')
    bases = section_bases(d, tips)
    for i, wire in enumerate(d.wires):
        k = d.section_ids.index(wire.section)
        pts = _pts(markers[('wires', i)])
        side = math.cos(wire.angle) * wire.offset
        np.testing.assert_allclose(pts[0], (bases[k] @ [side, 0.0, 0.0, 1.0])[:3], atol=ATOL)
        np.testing.assert_allclose(pts[-1], (tips[k] @ [side, 0.0, 0.0, 1.0])[:3], atol=ATOL)
        np.testing.assert_allclose(pts[:, 1], 0.0, atol=ATOL)   # planar: x-z plane


def test_tendril_helix_and_zones_lie_on_the_coil() -> None:
    d, arcs, tips, markers, builder = _build('atbr_tendril')
    radius = d.block('tendril')['coil_radius']
    frames = builder.frames(arcs, tips)
    helix = _pts(markers[('helix', 0)])
    # Every helix point is at the coil radius from the nearest backbone frame.
    dist = np.linalg.norm(helix[:, None, :] - frames[None, :, :3, 3], axis=2).min(axis=1)
    np.testing.assert_allclose(dist, radius, atol=1e-9)
    assert ('disks', 0) not in markers
    bases = section_bases(d, tips)
    for i, wire in enumerate(d.wires):
        k = d.section_ids.index(wire.section)
        pts = _pts(markers[('wires', i)])
        # The zone's middle point sits at the zone angle, on the coil circle.
        mid = len(pts) // 2
        frac = (wire.angle + math.pi / 3.0) / (2.0 * math.pi)
        f = bases[k] @ arc_transform(arcs[k].kappa, arcs[k].phi, frac * arcs[k].length)
        expected = f @ [radius * math.cos(wire.angle), radius * math.sin(wire.angle), 0, 1]
        np.testing.assert_allclose(pts[mid], expected[:3], atol=ATOL)


def test_builder_rejects_too_few_samples() -> None:
    with pytest.raises(ValueError, match='samples_per_section must be >= 2, got 1'):
        MarkerBuilder(load_robot('goergen_3wire'), 'base_link', 1)
