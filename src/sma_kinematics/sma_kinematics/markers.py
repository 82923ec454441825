"""RViz/Foxglove markers of a continuum robot: backbone, wires (or tendril zones), spacer disks.

A :class:`MarkerBuilder` is made once per robot description and reused: it keeps one
``visualization_msgs/MarkerArray`` whose namespaces and ids never change (so viewers update the
markers in place) and overwrites its points and poses for every new configuration.

Namespaces (ids count from 0 in description order):

``backbone``
    One LINE_STRIP along the neutral fibre, inactive straight segments included.
``wires``
    One LINE_STRIP per wire through its guide points on the spacer disks (a guided wire runs
    straight from disk to disk, Goergen eq. 8). For a tendril, one LINE_STRIP per activation
    zone: the third of the section's active helix turn centred on the zone's angle.
    Colour: grey when slack or stretched, red at full contraction (strain = -``strain_scale``).
``disks``
    One CYLINDER per spacer disk (spatial and planar sections).
``helix``
    Tendril robots only: one LINE_STRIP along the whole helical spring.

Pure: builds message objects, imports no rclpy, reads no clock.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray
from sma_description import RobotDescription

from .messages import poses_from_transforms
from .transforms import arc_transform, section_bases

HELIX_POINTS_PER_TURN = 24
DISK_THICKNESS = 0.5e-3          # m, drawn thickness of a spacer disk
DISK_MARGIN = 1.0e-3             # m, disk radius beyond the outermost wire
WIRE_LINE_WIDTH = 0.4e-3         # m, drawn width (wider than a 150 µm wire, to be visible)
WIRE_STRAIN_SCALE = 0.04         # 1, contraction drawn fully red (nominal ε_T)
ZONE_STRAIN_SCALE = 0.3          # 1, tendril zone contraction drawn fully red
_SLACK_RGB = np.array([0.55, 0.6, 0.65])
_HOT_RGB = np.array([0.9, 0.1, 0.05])


def _colours(strains: NDArray[np.float64], scales: NDArray[np.float64]) -> NDArray[np.float64]:
    """RGB per wire, shape (n, 3): grey when slack or stretched (or not finite), red at
    strain = -scale."""
    t = np.where(np.isfinite(strains), np.clip(-strains / scales, 0.0, 1.0), 0.0)
    return _SLACK_RGB + (_HOT_RGB - _SLACK_RGB) * t[:, None]


class _Plan:
    """Every point the markers need, as rows into one batch of frames (built once).

    Frames are either on a section's arc (section index, fraction of its arc length) or on
    the straight segment before it (section index, distance [m] from the previous tip). A
    marker point is a frame's origin plus an offset ``(ox, oy)`` [m] in its x-y plane.
    """

    def __init__(self) -> None:
        self.arc_section: list[int] = []
        self.arc_fraction: list[float] = []
        self.straight_section: list[int] = []
        self.straight_distance: list[float] = []
        self.point_frame: list[int] = []      # frame row, arcs after straights (fixed below)
        self.point_on_arc: list[bool] = []
        self.point_offset: list[tuple[float, float]] = []

    def arc_frame(self, section: int, fraction: float) -> tuple[bool, int]:
        self.arc_section.append(section)
        self.arc_fraction.append(fraction)
        return True, len(self.arc_section) - 1

    def straight_frame(self, section: int, distance: float) -> tuple[bool, int]:
        self.straight_section.append(section)
        self.straight_distance.append(distance)
        return False, len(self.straight_section) - 1

    def point(self, frame: tuple[bool, int], ox: float = 0.0, oy: float = 0.0) -> int:
        self.point_on_arc.append(frame[0])
        self.point_frame.append(frame[1])
        self.point_offset.append((ox, oy))
        return len(self.point_frame) - 1

    def freeze(self) -> None:
        n_straight = len(self.straight_section)
        self.arc_section_a = np.asarray(self.arc_section, dtype=np.intp)
        self.arc_fraction_a = np.asarray(self.arc_fraction, dtype=float)
        self.straight_section_a = np.asarray(self.straight_section, dtype=np.intp)
        self.straight_distance_a = np.asarray(self.straight_distance, dtype=float)
        self.point_row = np.asarray([f + (n_straight if on_arc else 0) for f, on_arc in
                                     zip(self.point_frame, self.point_on_arc)], dtype=np.intp)
        self.offset = np.asarray(self.point_offset, dtype=float).reshape(-1, 2)


class MarkerBuilder:
    """Reusable MarkerArray of one robot (see the module docstring).

    All frames of one update come from a single vectorised ``arc_transform`` call.

    Parameters
    ----------
    description : RobotDescription
    frame_id : str
        Base frame id written into every marker header.
    samples_per_section : int
        Backbone points per arc (>= 2).
    """

    def __init__(self, description: RobotDescription, frame_id: str,
                 samples_per_section: int = 10):
        if samples_per_section < 2:
            raise ValueError(f'samples_per_section must be >= 2, got {samples_per_section!r}')
        self.description = description
        self.frame_id = frame_id
        tendril = description.block('tendril')
        self._tendril = any(s.kind == 'tendril' for s in description.sections)
        coil = float(tendril.get('coil_radius', 0.0))
        pitch = float(tendril.get('pitch', 0.0))
        wire_diameter = float(tendril.get('wire_diameter', 0.5e-3))
        plan = _Plan()
        section_index = {s.id: k for k, s in enumerate(description.sections)}

        # backbone: previous tip (start of the straight segment), then the arc samples
        backbone: list[int] = []
        for k, section in enumerate(description.sections):
            if section.straight_before > 0.0 or k == 0:
                backbone.append(plan.point(plan.straight_frame(k, 0.0)))
            for f in np.linspace(0.0, 1.0, samples_per_section):
                backbone.append(plan.point(plan.arc_frame(k, float(f))))
        # disks: frames only (their poses), wires: guide points on the disks
        disk_frames: list[int] = []
        disk_radius: list[float] = []
        first_disk: dict[int, int] = {}
        for k, section in enumerate(description.sections):
            if section.kind == 'tendril':
                continue
            first_disk[k] = len(disk_frames)
            radius = max(w.offset for w in description.wires_of(section.id)) + DISK_MARGIN
            for f in np.linspace(0.0, 1.0, section.spacers):
                disk_frames.append(plan.arc_frame(k, float(f))[1])
                disk_radius.append(radius)
        wire_points: list[list[int]] = []
        for wire in description.wires:
            k = section_index[wire.section]
            section = description.sections[k]
            if section.kind == 'tendril':
                # The active turn's helix angle runs from -60 deg at the section base through
                # 300 deg, so zones at 0, 120, 240 deg cover consecutive thirds of the turn.
                theta = np.linspace(wire.angle - math.pi / 3.0, wire.angle + math.pi / 3.0,
                                    HELIX_POINTS_PER_TURN // 3 + 1)
                fractions = (theta + math.pi / 3.0) / (2.0 * math.pi) % 1.0
                if fractions[-1] == 0.0:
                    fractions[-1] = 1.0
                pts = [plan.point(plan.arc_frame(k, float(f)), coil * math.cos(t),
                                  coil * math.sin(t)) for f, t in zip(fractions, theta)]
            else:
                ox, oy = wire.offset * math.cos(wire.angle), wire.offset * math.sin(wire.angle)
                start = first_disk[k]
                pts = [plan.point((True, disk_frames[start + j]), ox, oy)
                       for j in range(section.spacers)]
            wire_points.append(pts)
        helix: list[int] = []
        if self._tendril:
            theta0 = -math.pi / 3.0
            for k, section in enumerate(description.sections):
                sb = section.straight_before
                if sb > 0.0 and pitch > 0.0:
                    count = max(int(round(sb / pitch * HELIX_POINTS_PER_TURN)), 2)
                    for s in np.linspace(0.0, sb, count, endpoint=False):
                        t = theta0 + 2.0 * math.pi * s / pitch
                        helix.append(plan.point(plan.straight_frame(k, float(s)),
                                                coil * math.cos(t), coil * math.sin(t)))
                for f in np.linspace(0.0, 1.0, HELIX_POINTS_PER_TURN + 1):
                    t = theta0 + 2.0 * math.pi * f
                    helix.append(plan.point(plan.arc_frame(k, float(f)),
                                            coil * math.cos(t), coil * math.sin(t)))
        plan.freeze()
        self._plan = plan
        self._backbone_rows = np.asarray(backbone, dtype=np.intp)
        self._disk_rows = np.asarray(disk_frames, dtype=np.intp)
        self._wire_rows = [np.asarray(w, dtype=np.intp) for w in wire_points]
        self._helix_rows = np.asarray(helix, dtype=np.intp)
        self._wire_scale = np.array([WIRE_STRAIN_SCALE if description.sections[
            section_index[w.section]].kind != 'tendril' else ZONE_STRAIN_SCALE
            for w in description.wires])
        # Points of every LINE_STRIP, in the order of ``fields``: backbone, wires, helix.
        strip_rows = [self._backbone_rows, *self._wire_rows]
        if self._tendril:
            strip_rows.append(self._helix_rows)
        self._point_rows = np.concatenate(strip_rows)

        self.msg = MarkerArray()
        self._backbone = self._marker('backbone', 0, Marker.LINE_STRIP)
        self._backbone.scale.x = self._backbone_width(wire_diameter)
        self._backbone.color = ColorRGBA(r=0.2, g=0.2, b=0.25, a=1.0)
        self._wires = [self._marker('wires', i, Marker.LINE_STRIP)
                       for i, _ in enumerate(description.wires)]
        for w in self._wires:
            w.scale.x = 1.6 * wire_diameter if self._tendril else WIRE_LINE_WIDTH
            w.color.a = 1.0
        self._disks = []
        for i, radius in enumerate(disk_radius):
            disk = self._marker('disks', i, Marker.CYLINDER)
            disk.scale.x = disk.scale.y = 2.0 * radius
            disk.scale.z = DISK_THICKNESS
            disk.color = ColorRGBA(r=0.75, g=0.7, b=0.5, a=0.8)
            self._disks.append(disk)
        self._helix = None
        if self._tendril:
            self._helix = self._marker('helix', 0, Marker.LINE_STRIP)
            self._helix.scale.x = wire_diameter
            self._helix.color = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.6)
        self.msg.markers = ([self._backbone] + self._wires + self._disks
                            + ([self._helix] if self._helix is not None else []))
        strips = [self._backbone, *self._wires] + ([self._helix] if self._tendril else [])
        for marker, rows in zip(strips, strip_rows):
            marker.points = [Point() for _ in range(len(rows))]
        self._fields = ([(pt, a) for m in strips for pt in m.points for a in 'xyz']
                        + [(w.color, a) for w in self._wires for a in 'rgb']
                        + [(obj, a) for d in self._disks
                           for obj, names in ((d.pose.position, 'xyz'),
                                              (d.pose.orientation, 'xyzw'))
                           for a in names])

    # construction helpers -------------------------------------------------------------------
    def _marker(self, ns: str, marker_id: int, kind: int) -> Marker:
        m = Marker()
        m.header.frame_id = self.frame_id
        m.ns, m.id, m.type, m.action = ns, marker_id, kind, Marker.ADD
        m.pose.orientation.w = 1.0
        return m

    def _backbone_width(self, wire_diameter: float) -> float:
        for section in self.description.sections:
            bb = section.backbone
            if bb is not None:
                return max(bb.diameter, bb.thickness, 0.5e-3)
        return max(wire_diameter, 0.5e-3)

    # update ---------------------------------------------------------------------------------
    def frames(self, arcs: Sequence[Sequence[float]],
               tips: NDArray[np.float64]) -> NDArray[np.float64]:
        """Every planned frame for one configuration: straight ones first, then arc ones.

        Returns
        -------
        NDArray, shape (n_frames, 4, 4)
            Base -> frame transforms [m].
        """
        plan = self._plan
        arr = np.asarray(arcs, dtype=float).reshape(-1, 3)
        prev = np.concatenate([np.eye(4)[None], tips[:-1]])
        bases = section_bases(self.description, tips)
        straight = prev[plan.straight_section_a]
        straight[:, :3, 3] += plan.straight_distance_a[:, None] * straight[:, :3, 2]
        k = plan.arc_section_a
        local = arc_transform(arr[k, 0], arr[k, 1], plan.arc_fraction_a * arr[k, 2])
        return np.concatenate([straight, bases[k] @ local])

    def fields(self) -> list[tuple[object, str]]:
        """The fields an update changes, as (message object, attribute), in the order of
        :meth:`values`: every LINE_STRIP point (x, y, z; backbone, wires, helix), every wire
        colour (r, g, b), every disk pose (position x, y, z, orientation x, y, z, w)."""
        return list(self._fields)

    def headers(self) -> list:
        """The header of every marker (all carry the stamp of the configuration)."""
        return [m.header for m in self.msg.markers]

    def values(self, arcs: Sequence[Sequence[float]], tips: NDArray[np.float64],
               strains: NDArray[np.float64]) -> NDArray[np.float64]:
        """New values of :meth:`fields` for one configuration, flat, in that order.

        Parameters as :meth:`fill`; lengths in m.
        """
        plan = self._plan
        frames = self.frames(arcs, tips)
        f = frames[plan.point_row[self._point_rows]]
        offset = plan.offset[self._point_rows]
        points = f[:, :3, 3] + f[:, :3, 0] * offset[:, :1] + f[:, :3, 1] * offset[:, 1:2]
        colours = _colours(np.asarray(strains, dtype=float), self._wire_scale)
        parts = [points.reshape(-1), colours.reshape(-1)]
        if len(self._disks):
            positions, quats = poses_from_transforms(frames[len(plan.straight_section)
                                                            + self._disk_rows])
            parts.append(np.concatenate([positions, quats], axis=1).reshape(-1))
        return np.concatenate(parts)

    def fill(self, stamp, arcs: Sequence[Sequence[float]], tips: NDArray[np.float64],
             strains: NDArray[np.float64]) -> MarkerArray:
        """Update every marker for one configuration; return the (reused) MarkerArray.

        Parameters
        ----------
        stamp : builtin_interfaces/Time
            Header stamp of every marker.
        arcs : sequence of Arc
            ``(kappa [1/m], phi [rad], length [m])`` per section, base to tip.
        tips : NDArray, shape (n_sections, 4, 4)
            Base -> tip transforms of every section.
        strains : NDArray, shape (n_wires,)
            Wire strains [1] in description order (colours only).
        """
        for (obj, attr), value in zip(self._fields, self.values(arcs, tips, strains).tolist()):
            setattr(obj, attr, value)
        for m in self.msg.markers:
            m.header.stamp = stamp
        return self.msg
