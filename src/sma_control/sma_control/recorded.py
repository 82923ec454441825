"""Calibration records from recorded data: a rosbag2 bag of the robot with a truth topic.

The path a hardware user has: record ``wire_states`` while the wires are driven through their
range, together with an external measurement of the shape, and fit the self-sensing maps to
it (``python -m sma_control.calibration --bag DIR``). :func:`record_from_bag` reads the bag
with rosbags (sqlite3 or MCAP storage, any writer: ``ros2 bag record``, rosbag2_py, rosbags,
this workspace's recorder) and returns the :class:`~sma_control.map_fitting.Record` the fits
take, on a uniform time grid:

* ``wire_states`` (sensor_msgs/JointState): resistance ``position`` [Ω] and current ``effort``
  [A] by wire name, averaged over each grid interval (NaN resistances, no current to measure,
  are left out of the mean; an interval without a finite one stays NaN);
* the truth, interpolated to the grid: a sensor_msgs/JointState with ``<section>/kappa``,
  ``<section>/phi`` (and optionally ``<section>/length``) per section -- what the simulator
  publishes on ``sim/sections`` -- or a geometry_msgs/PoseStamped of the tip in the robot's
  base frame (a motion-capture marker), turned into the sections' arcs by inverse kinematics
  (closed form for one section, :func:`sma_kinematics.inverse.solve_ik` otherwise). The true
  wire strains follow from the arcs (:func:`sma_kinematics.mappings.wire_strains`).

Time is the messages' header stamp (the sample time), so the record does not depend on when
the recorder received them. Topic names are matched absolute (``/robot1/wire_states``) or,
given without a leading ``/``, as the last part of a recorded name (``wire_states`` matches
``/wire_states`` and ``/robot1/wire_states`` if only one of them is in the bag).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from numpy.typing import NDArray

from .errors import CalibrationError

__all__ = ['record_from_bag', 'JOINT_STATE', 'POSE_STAMPED']

JOINT_STATE = 'sensor_msgs/msg/JointState'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'


def _stamp(msg: Any) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def _connection(reader: Any, topic: str, types: tuple[str, ...]) -> Any:
    names = sorted({c.topic for c in reader.connections})
    if topic.startswith('/'):
        found = [c for c in reader.connections if c.topic == topic]
    else:
        found = [c for c in reader.connections
                 if c.topic == '/' + topic or c.topic.endswith('/' + topic)]
    if not found:
        raise CalibrationError(f'bag has no topic {topic!r} (topics: {names})')
    if len({c.topic for c in found}) > 1:
        raise CalibrationError(f'topic {topic!r} is ambiguous in the bag: '
                               f'{sorted({c.topic for c in found})}; give it absolute')
    conn = found[0]
    if conn.msgtype not in types:
        raise CalibrationError(f'topic {conn.topic!r} is {conn.msgtype}, expected one of '
                               f'{list(types)}')
    return conn


def _messages(reader: Any, conn: Any) -> Iterator[Any]:
    for c, _, raw in reader.messages(connections=[conn]):
        yield reader.deserialize(raw, c.msgtype)


def _truth_arcs(description: Any, conn: Any, msgs: list[Any]
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(times (m,), arcs (m, n_sections, 3)) of the truth messages."""
    sections = list(description.section_ids)
    lengths = np.array([description.section(s).length for s in sections])
    t = np.array([_stamp(m) for m in msgs])
    arcs = np.empty((len(msgs), len(sections), 3))
    if conn.msgtype == JOINT_STATE:
        for k, m in enumerate(msgs):
            values = dict(zip(m.name, np.asarray(m.position, dtype=float)))
            try:
                arcs[k, :, 0] = [values[f'{s}/kappa'] for s in sections]
            except KeyError as exc:
                raise CalibrationError(f'truth topic {conn.topic!r}: no {exc.args[0]!r} in '
                                       f'{list(m.name)}') from None
            arcs[k, :, 1] = [values.get(f'{s}/phi', 0.0) for s in sections]
            arcs[k, :, 2] = [values.get(f'{s}/length', lengths[j])
                             for j, s in enumerate(sections)]
        return t, arcs
    from sma_kinematics.inverse import single_section_ik, solve_ik
    for k, m in enumerate(msgs):
        p = m.pose.position
        target = np.array([p.x, p.y, p.z])
        if len(sections) == 1:
            a = single_section_ik(target)
            arcs[k, 0] = (a.kappa, a.phi, a.length)
        else:
            result = solve_ik(description, target)
            arcs[k] = [(a.kappa, a.phi, a.length) for a in result.arcs]
    return t, arcs


def record_from_bag(description: Any, bag: Path | str, *, states_topic: str = 'wire_states',
                    truth_topic: str = 'sim/sections', dt: float = 0.02) -> Any:
    """A calibration :class:`~sma_control.map_fitting.Record` from a rosbag2 bag.

    Raises
    ------
    CalibrationError
        For a missing, ambiguous or mistyped topic, wire names that do not match the robot,
        or too little data (the message says which).
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    from sma_kinematics.arc import Arc
    from sma_kinematics.mappings import wire_strains

    from .map_fitting import Record

    if not (0.0 < dt <= 0.1):
        raise CalibrationError(f'dt must be in (0, 0.1] s, got {dt!r}')
    path = Path(bag)
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY))
        reader.open()
    except Exception as exc:  # noqa: BLE001 - rosbags raises its own error types
        raise CalibrationError(f'cannot read bag {str(path)!r}: {exc}') from None
    try:
        sconn = _connection(reader, states_topic, (JOINT_STATE,))
        tconn = _connection(reader, truth_topic, (JOINT_STATE, POSE_STAMPED))
        states = list(_messages(reader, sconn))
        truth = list(_messages(reader, tconn))
    finally:
        reader.close()
    wires = list(description.wire_ids)
    if not states or not truth:
        raise CalibrationError(f'bag {str(path)!r}: {len(states)} {sconn.topic} and '
                               f'{len(truth)} {tconn.topic} messages')
    missing = set(wires) - set(states[0].name)
    if missing:
        raise CalibrationError(f'{sconn.topic}: wires {sorted(missing)} of robot '
                               f'{description.id!r} are not in {list(states[0].name)}')
    ts = np.array([_stamp(m) for m in states])
    r = np.full((len(states), len(wires)), np.nan)
    i = np.full((len(states), len(wires)), np.nan)
    for k, m in enumerate(states):
        index = {name: j for j, name in enumerate(m.name)}
        pos, eff = np.asarray(m.position, dtype=float), np.asarray(m.effort, dtype=float)
        cols = [index[w] for w in wires]
        if pos.size == len(m.name):
            r[k] = pos[cols]
        if eff.size == len(m.name):
            i[k] = eff[cols]
    tt, arcs = _truth_arcs(description, tconn, truth)
    order_s, order_t = np.argsort(ts, kind='stable'), np.argsort(tt, kind='stable')
    ts, r, i = ts[order_s], r[order_s], i[order_s]
    tt, arcs = tt[order_t], arcs[order_t]
    start, end = max(ts[0], tt[0]), min(ts[-1], tt[-1])
    if end - start < 10.0 * dt or end - start < 1.0:
        raise CalibrationError(f'bag {str(path)!r}: {sconn.topic} and {tconn.topic} overlap '
                               f'for {max(end - start, 0.0):.2f} s only')
    edges = np.arange(start, end + 0.5 * dt, dt)
    m = edges.size - 1
    bins = np.searchsorted(edges, ts, side='right') - 1
    inside = (bins >= 0) & (bins < m)
    res = np.full((m, len(wires)), np.nan)
    cur = np.full((m, len(wires)), np.nan)
    for grid, data in ((res, r), (cur, i)):
        ok = inside[:, None] & np.isfinite(data)
        for j in range(len(wires)):
            sums = np.bincount(bins[ok[:, j]], data[ok[:, j], j], minlength=m)
            counts = np.bincount(bins[ok[:, j]], minlength=m)
            with np.errstate(invalid='ignore', divide='ignore'):
                grid[:, j] = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
    t = edges[1:]
    # interpolate (kappa cos phi, kappa sin phi) and the length: smooth through kappa = 0
    kx = np.empty((m, arcs.shape[1]))
    ky, length = np.empty_like(kx), np.empty_like(kx)
    for s in range(arcs.shape[1]):
        kx[:, s] = np.interp(t, tt, arcs[:, s, 0] * np.cos(arcs[:, s, 1]))
        ky[:, s] = np.interp(t, tt, arcs[:, s, 0] * np.sin(arcs[:, s, 1]))
        length[:, s] = np.interp(t, tt, arcs[:, s, 2])
    planar = [sec.planar for sec in description.sections]
    strain = np.empty((m, len(wires)))
    bending = np.empty((m, arcs.shape[1]))
    for k in range(m):
        row = []
        for s in range(arcs.shape[1]):
            if planar[s]:
                row.append(Arc(float(kx[k, s]), 0.0, float(length[k, s])))   # signed kappa
            else:
                row.append(Arc(float(math.hypot(kx[k, s], ky[k, s])),
                               float(math.atan2(ky[k, s], kx[k, s])), float(length[k, s])))
        strain[k] = wire_strains(description, row)
        bending[k] = [a.kappa * a.length for a in row]
    return Record(t - t[0] + dt, res, cur, strain, bending, dt, None)
