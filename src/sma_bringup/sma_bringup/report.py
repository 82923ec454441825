"""Report of a recorded sim run: bag -> time series, PNG plots and a summary table.

``ros2 run sma_bringup report BAG [--output DIR] [--robot R]``

Reads the bag with rosbags (no rclpy). Times are the messages' header stamps (the driver's sample
time; ``current_command``, which has no header, uses its receive time), in seconds from the
earliest message of the bag. Angles in the plots are central angles κ·ℓ [deg] (Goergen's α; the
fish paper's β is half of it).

Figures written into DIR:

- ``bending.png`` -- per section: setpoint, self-sensed (``sections``) and true (``sim/sections``)
  central angle, and for spatial/tendril sections the bending direction φ;
- ``currents.png`` -- commanded and measured current per wire;
- ``resistance.png`` -- measured resistance per wire;
- ``tip_path.png`` -- the self-sensed and the true tip path in 3-D.

Table (also returned as :class:`Summary`): tracking RMS (setpoint vs true, from the first to the
last setpoint: after it the scenario is over, the graph stops and the robot relaxes), self-sensing
RMS (self-sensed vs true), both as the bending-vector error ℓ·|κ_a e^{iφ_a} − κ_b e^{iφ_b}| [deg]
(which is wrap-free in φ and equal to |Δ(κℓ)| for planar sections); max |wire strain| (self-
sensed); duration; messages recorded.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import yaml
from numpy.typing import NDArray

__all__ = ['Series', 'RunData', 'Summary', 'ReportError', 'load_run', 'summarise',
           'bending_error', 'hold_interpolate', 'format_table', 'write_plots', 'main']


class ReportError(ValueError):
    """A bag that cannot be reported on (missing topics, unreadable), naming it."""


@dataclass
class Series:
    """A time series: ``t`` (m,) [s], ``values`` (m, k), column ``names``."""

    t: NDArray[np.float64]
    values: NDArray[np.float64]
    names: tuple[str, ...] = ()

    def __len__(self) -> int:
        return int(self.t.size)

    def column(self, name: str) -> NDArray[np.float64]:
        return self.values[:, self.names.index(name)]


@dataclass
class RunData:
    """Everything the report uses from one bag."""

    robot: str
    scenario: str
    message_count: int
    duration: float
    topics: dict[str, int]
    series: dict[str, Series] = field(default_factory=dict)
    wire_ids: tuple[str, ...] = ()
    section_ids: tuple[str, ...] = ()


@dataclass(frozen=True)
class Summary:
    """The report's table (units in the field names)."""

    tracking_rms_deg: float
    sensing_rms_deg: float
    max_wire_strain: float
    duration_s: float
    messages: int
    per_section_tracking_deg: tuple[float, ...] = ()


def _stamp(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def load_run(bag: Path | str) -> RunData:
    """Read the bag's contract topics into :class:`Series` (see the module docstring).

    Raises
    ------
    ReportError
        If the bag cannot be read or has no ``wire_states``.
    """
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    bag = Path(bag)
    try:
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    except (OSError, KeyError, TypeError, yaml.YAMLError) as exc:
        raise ReportError(f'{str(bag)!r} is not a readable bag: {exc}') from None
    custom = meta.get('custom_data') or {}
    topics = {t['topic_metadata']['name']: int(t['message_count'])
              for t in meta.get('topics_with_message_count', [])}
    raw: dict[str, list[tuple[int, Any]]] = {}
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            for conn, log_time, data in reader.messages(connections=reader.connections):
                msg = reader.deserialize(data, conn.msgtype)
                stamp = _stamp(msg.header) if hasattr(msg, 'header') else log_time
                raw.setdefault(conn.topic.lstrip('/'), []).append((stamp, msg))
    except Exception as exc:        # rosbags raises several unrelated types on bad input
        raise ReportError(f'cannot read {str(bag)!r}: {exc}') from None
    if not raw.get('wire_states'):
        raise ReportError(f'{str(bag)!r} has no wire_states messages; topics: '
                          f'{sorted(topics)!r}')
    t0 = min(min(s for s, _ in items) for items in raw.values() if items)
    run = RunData(robot=str(custom.get('robot', '')), scenario=str(custom.get('scenario', '')),
                  message_count=int(meta.get('message_count', 0)),
                  duration=int(meta.get('duration', {}).get('nanoseconds', 0)) * 1e-9,
                  topics=topics)

    def times(items: list[tuple[int, Any]]) -> NDArray[np.float64]:
        return (np.array([s for s, _ in items], dtype=np.int64) - t0) * 1e-9

    def joint(topic: str, attr: str = 'position') -> Series | None:
        items = sorted(raw.get(topic, []), key=lambda x: x[0])
        if not items:
            return None
        names = tuple(items[0][1].name)
        vals = np.array([np.asarray(getattr(m, attr), dtype=float) for _, m in items])
        return Series(times(items), vals.reshape(len(items), -1), names)

    for topic in ('wire_states', 'wire_strain', 'sections', 'sim/sections',
                  'setpoint/sections'):
        s = joint(topic)
        if s is not None:
            run.series[topic] = s
    current = joint('wire_states', 'effort')
    if current is not None:
        run.series['wire_current'] = current
    run.wire_ids = run.series['wire_states'].names
    for topic in ('tip_pose', 'sim/tip_pose'):
        items = sorted(raw.get(topic, []), key=lambda x: x[0])
        if items:
            p = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z]
                          for _, m in items])
            run.series[topic] = Series(times(items), p, ('x', 'y', 'z'))
    items = sorted(raw.get('current_command', []), key=lambda x: x[0])
    if items:
        run.series['current_command'] = Series(
            times(items), np.array([np.asarray(m.data, dtype=float) for _, m in items]),
            run.wire_ids)
    sec = run.series.get('sections') or run.series.get('sim/sections')
    if sec is not None:
        run.section_ids = tuple(dict.fromkeys(n.rpartition('/')[0] for n in sec.names))
    return run


def hold_interpolate(t_src: NDArray, v_src: NDArray, t: NDArray) -> NDArray:
    """Zero-order hold of ``v_src`` (m, k) at ``t_src`` onto ``t``; NaN before the first."""
    idx = np.searchsorted(t_src, t, side='right') - 1
    out = np.full((t.size, v_src.shape[1]), np.nan)
    ok = idx >= 0
    out[ok] = v_src[idx[ok]]
    return out


def bending_error(kappa_a: NDArray, phi_a: NDArray, kappa_b: NDArray, phi_b: NDArray,
                  length: NDArray | float) -> NDArray:
    """ℓ·|κ_a e^{iφ_a} − κ_b e^{iφ_b}| [rad]: the bending-vector difference (no φ wrap)."""
    a = kappa_a * np.exp(1j * phi_a)
    b = kappa_b * np.exp(1j * phi_b)
    return np.abs(a - b) * length


def _section_arrays(s: Series, section: str) -> tuple[NDArray, NDArray]:
    kappa = s.column(f'{section}/kappa')
    phi = s.column(f'{section}/phi') if f'{section}/phi' in s.names else np.zeros_like(kappa)
    return kappa, phi


def _lengths(run: RunData) -> dict[str, float]:
    s = run.series.get('sim/sections') or run.series.get('sections')
    if s is None:
        return {}
    return {sid: float(np.nanmedian(s.column(f'{sid}/length'))) for sid in run.section_ids}


def _rms(x: NDArray) -> float:
    x = x[np.isfinite(x)]
    return float(math.sqrt(np.mean(x ** 2))) if x.size else math.nan


def summarise(run: RunData) -> Summary:
    """The report table of a run (see the module docstring)."""
    lengths = _lengths(run)
    true = run.series.get('sim/sections')
    sensed = run.series.get('sections')
    sp = run.series.get('setpoint/sections')
    track_all: list[NDArray] = []
    sense_all: list[NDArray] = []
    per_section = []
    for sid in run.section_ids:
        length = lengths.get(sid, math.nan)
        err_t = np.array([])
        if true is not None and sp is not None and f'{sid}/kappa' in sp.names:
            k_t, p_t = _section_arrays(true, sid)
            cols = [sp.names.index(f'{sid}/kappa')]
            cols.append(sp.names.index(f'{sid}/phi') if f'{sid}/phi' in sp.names else cols[0])
            held = hold_interpolate(sp.t, sp.values[:, cols], true.t)
            phi_sp = held[:, 1] if f'{sid}/phi' in sp.names else np.zeros(true.t.size)
            # while the setpoints stream: after the last one the run ends and the robot relaxes
            within = true.t <= sp.t[-1]
            err_t = bending_error(held[:, 0], phi_sp, k_t, p_t, length)[within]
            track_all.append(err_t)
        per_section.append(math.degrees(_rms(err_t)) if err_t.size else math.nan)
        if true is not None and sensed is not None:
            k_s, p_s = _section_arrays(sensed, sid)
            k_t, p_t = _section_arrays(true, sid)
            held = hold_interpolate(true.t, np.stack([k_t, p_t], axis=1), sensed.t)
            sense_all.append(bending_error(k_s, p_s, held[:, 0], held[:, 1], length))
    strain = run.series.get('wire_strain')
    max_strain = float(np.nanmax(np.abs(strain.values))) if strain is not None and len(
        strain) else math.nan
    cat = (lambda parts: np.concatenate(parts) if parts else np.array([]))
    return Summary(tracking_rms_deg=math.degrees(_rms(cat(track_all))),
                   sensing_rms_deg=math.degrees(_rms(cat(sense_all))),
                   max_wire_strain=max_strain, duration_s=run.duration,
                   messages=run.message_count, per_section_tracking_deg=tuple(per_section))


def format_table(run: RunData, summary: Summary) -> str:
    """The summary as a short aligned text table."""
    rows = [('robot / scenario', f'{run.robot or "?"} / {run.scenario or "-"}'),
            ('tracking RMS, setpoint vs true [deg]', f'{summary.tracking_rms_deg:.2f}'),
            ('  per section [deg]', ', '.join(
                f'{s} {v:.2f}' for s, v in zip(run.section_ids,
                                               summary.per_section_tracking_deg))),
            ('self-sensing RMS, sensed vs true [deg]', f'{summary.sensing_rms_deg:.2f}'),
            ('max |wire strain| (self-sensed) [1]', f'{summary.max_wire_strain:.4f}'),
            ('duration [s]', f'{summary.duration_s:.1f}'),
            ('messages recorded', f'{summary.messages}'),
            ('  per topic', ', '.join(f'{k.lstrip("/")} {v}'
                                      for k, v in sorted(run.topics.items())))]
    width = max(len(k) for k, _ in rows)
    return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows)


def write_plots(run: RunData, output: Path) -> list[Path]:
    """Write the four PNGs into ``output``; their paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    output.mkdir(parents=True, exist_ok=True)
    lengths = _lengths(run)
    paths = []
    sp, sensed, true = (run.series.get(k) for k in ('setpoint/sections', 'sections',
                                                    'sim/sections'))
    n = max(len(run.section_ids), 1)
    spatial = any(f'{sid}/phi' in sp.names for sid in run.section_ids) if sp else False
    spatial = spatial or run.robot in ('goergen_3wire', 'atbr_tendril')
    cols = 2 if spatial else 1
    fig, axes = plt.subplots(n, cols, figsize=(6.5 * cols, 2.2 * n + 1.0), squeeze=False,
                             sharex=True)
    for i, sid in enumerate(run.section_ids):
        length = lengths.get(sid, math.nan)
        for label, s, style in (('setpoint', sp, dict(color='k', lw=1.2, ls='--',
                                                      drawstyle='steps-post')),
                                ('self-sensed', sensed, dict(color='tab:blue', lw=1.0)),
                                ('true (sim)', true, dict(color='tab:orange', lw=1.0,
                                                          alpha=0.8))):
            if s is None or f'{sid}/kappa' not in s.names:
                continue
            k, p = _section_arrays(s, sid)
            axes[i, 0].plot(s.t, np.degrees(np.abs(k) * length if spatial else k * length),
                            label=label, **style)
            if spatial:
                p_eff = np.where(k < 0, p + math.pi, p)
                pd = np.degrees(np.angle(np.exp(1j * p_eff)))
                pd = np.where(np.abs(k) * length > math.radians(0.5), pd, np.nan)
                dots = {**style, 'drawstyle': 'default', 'marker': '.', 'ms': 2,
                        'ls': '--' if label == 'setpoint' else 'none'}
                axes[i, 1].plot(s.t, pd, label=label, **dots)
        axes[i, 0].set_ylabel(f'{sid}: κ·ℓ [°]')
        axes[i, 0].grid(True, alpha=0.3)
        if spatial:
            axes[i, 1].set_ylabel(f'{sid}: φ [°]')
            axes[i, 1].set_ylim(-185, 185)
            axes[i, 1].grid(True, alpha=0.3)
    axes[0, 0].legend(loc='best', fontsize=8)
    axes[0, 0].set_title(f'{run.robot} {run.scenario}: bending (central angle)')
    if spatial:
        axes[0, 1].set_title('bending direction φ (shown where κ·ℓ > 0.5°)')
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')
    fig.tight_layout()
    paths.append(output / 'bending.png')
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    wires = run.wire_ids
    cmd, cur, res = (run.series.get(k) for k in ('current_command', 'wire_current',
                                                 'wire_states'))
    for name, title, unit, draw in (
            ('currents.png', 'current per wire', 'I [A]', 'current'),
            ('resistance.png', 'measured resistance per wire', 'R [Ω]', 'resistance')):
        m = len(wires)
        ncol = 3 if m > 6 else (2 if m > 3 else 1)
        nrow = math.ceil(m / ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(5.0 * ncol, 1.8 * nrow + 0.8),
                                 squeeze=False, sharex=True)
        for j, w in enumerate(wires):
            ax = axes[j // ncol, j % ncol]
            if draw == 'current':
                if cmd is not None and cmd.values.shape[1] == m:
                    ax.plot(cmd.t, cmd.values[:, j], color='k', lw=0.8, ls='--',
                            drawstyle='steps-post', label='commanded')
                if cur is not None:
                    ax.plot(cur.t, cur.values[:, j], color='tab:red', lw=0.8,
                            label='measured')
            elif res is not None:
                ax.plot(res.t, res.values[:, j], color='tab:green', lw=0.8)
            ax.set_ylabel(f'{w}: {unit}', fontsize=8)
            ax.grid(True, alpha=0.3)
        for j in range(m, nrow * ncol):
            axes[j // ncol, j % ncol].set_visible(False)
        if draw == 'current':
            axes[0, 0].legend(loc='best', fontsize=7)
        for ax in axes[-1]:
            ax.set_xlabel('t [s]')
        fig.suptitle(f'{run.robot} {run.scenario}: {title}')
        fig.tight_layout()
        paths.append(output / name)
        fig.savefig(paths[-1], dpi=100)
        plt.close(fig)

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection='3d')
    for key, label, color in (('tip_pose', 'self-sensed', 'tab:blue'),
                              ('sim/tip_pose', 'true (sim)', 'tab:orange')):
        s = run.series.get(key)
        if s is not None and len(s):
            p = 1e3 * s.values
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=color, lw=1.0, label=label)
            ax.scatter(*p[-1], color=color, s=12)
    ax.set_xlabel('x [mm]')
    ax.set_ylabel('y [mm]')
    ax.set_zlabel('z [mm]')
    ax.set_title(f'{run.robot} {run.scenario}: tip path (base frame)')
    ax.legend(loc='upper left')
    fig.tight_layout()
    paths.append(output / 'tip_path.png')
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='report', description='Plots and a summary table of a recorded sim run '
        '(bending setpoint/self-sensed/true, currents, resistances, tip path).')
    parser.add_argument('bag', type=Path, help='bag directory (with metadata.yaml)')
    parser.add_argument('--output', type=Path, default=None,
                        help='directory for the PNGs (default: BAG/../report)')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; 0 on success, 2 on bad arguments or an unreadable bag."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (args.bag / 'metadata.yaml').is_file():
        parser.error(f'{str(args.bag)!r} is not a bag directory (no metadata.yaml)')
    try:
        run = load_run(args.bag)
    except ReportError as exc:
        parser.error(str(exc))
    output = args.output or args.bag.parent / 'report'
    paths = write_plots(run, output)
    print(format_table(run, summarise(run)))
    print('wrote ' + ', '.join(str(p) for p in paths))
    return 0


if __name__ == '__main__':
    sys.exit(main())
