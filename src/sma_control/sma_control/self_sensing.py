"""Self-sensing: each wire's strain (and its section's bending) from its resistance.

An SMA wire's resistance R = ρ(ξ, T)·L²/V changes with its length (volume conserved) and with
its phase and temperature, so R alone determines the strain only up to the thermal hysteresis
of ρ(ξ, T). :class:`SelfSensing` holds a robot's calibrated per-wire maps (their kinds are the
classes of :mod:`sma_control.wire_maps`, identified by :mod:`sma_control.calibration` and
stored as YAML) and the state some kinds need: the branch of a ``branches`` map follows the
sign of the filtered dR/dt (falling R = heating) with a hysteresis threshold, the heat state of
a ``thermal`` map the wire's Joule power. :class:`PairBending` turns the pulling wire of an
antagonistic pair into its section's bending; :func:`paper_bending_maps` are the fish paper's
R = −0.0245·β + 12.5 (β = κℓ/2 in degrees, half the central angle), the baseline.

The self-sensed strain feeds the ``wire_strain`` topic and the ε_T guard; the controller's
setpoints for section targets are strains mapped back to resistances with
:meth:`~sma_control.wire_maps.WireMap.resistance`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Container, Mapping, Sequence

import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from .errors import CalibrationError
from .wire_maps import LinearMap, ThermalMap, WireMap, interp_scalar

__all__ = ['SelfSensing', 'fish_paper_map', 'PairBending', 'heat_state', 'paper_bending_maps',
           'FISH_SLOPE', 'FISH_REST_RESISTANCE']

FISH_SLOPE = -0.0245            # Ω/deg of β (fish paper §3.4, Fig. 12)
FISH_REST_RESISTANCE = 12.5     # Ω at β = 0


def heat_state(resistance: ArrayLike, current: ArrayLike, dt: float, time_constant: float
               ) -> NDArray[np.float64]:
    """Heat state h [W] of a wire along a record: its Joule power I²R low-passed with its
    thermal time constant (zero before the first sample; an unmeasurable R repeats the last
    finite one), the series :class:`SelfSensing` computes sample by sample."""
    r = np.asarray(resistance, dtype=float)
    fill = np.where(np.isfinite(r), np.arange(r.size), 0)
    r = r[np.maximum.accumulate(fill)]
    power = np.nan_to_num(np.asarray(current, dtype=float) ** 2 * r, nan=0.0)
    a = -math.expm1(-dt / time_constant)
    return lfilter([a], [1.0, a - 1.0], power)


def fish_paper_map(description: Any, wire_id: str) -> 'LinearBendingMap':
    """The fish paper's linear map R = −0.0245·β + 12.5 for one wire (the baseline)."""
    return LinearBendingMap(description, wire_id)


def paper_bending_maps(description: Any, slope: float = FISH_SLOPE,
                       r0: float = FISH_REST_RESISTANCE) -> dict[str, WireMap]:
    """The fish paper's R = slope·β + r0 as bending maps (R → |κℓ| = 2β [rad]) for every
    wire of an antagonistic pair."""
    c1 = 2.0 * math.radians(1.0) / slope              # rad of κℓ per Ω
    pairs = PairBending(description)
    out = {}
    for plus, minus in pairs.pairs.values():
        for j in (plus, minus):
            wid = description.wire_ids[j]
            out[wid] = LinearMap(wid, r0, 1.0, (0.0, c1), strain_range=(0.0, math.pi))
    return out


class LinearBendingMap:
    """R = slope·β + r0 with β = κℓ/2 [deg] (the fish paper's Fig. 12 map) as a strain map.

    The pulling wire's β maps to its section's κ, then to the wire's strain through
    :func:`sma_kinematics.mappings.wire_strains` (the wire bends its section towards itself).
    """

    def __init__(self, description: Any, wire_id: str, slope: float = FISH_SLOPE,
                 r0: float = FISH_REST_RESISTANCE):
        from sma_kinematics.arc import Arc
        from sma_kinematics.mappings import wire_strains

        self.wire = wire_id
        self.slope = slope
        self.r0 = r0
        wires = description.wire_ids
        j = wires.index(wire_id)
        w = description.wires[j]
        sec_i = description.section_ids.index(w.section)
        sec = description.sections[sec_i]
        self.length = sec.length
        self._sign = 1.0 if math.cos(w.angle) >= 0.0 else -1.0
        betas = np.radians(np.linspace(0.0, 60.0, 241))
        eps = []
        for b in betas:
            arcs = [Arc(0.0, 0.0, s.length) for s in description.sections]
            arcs[sec_i] = Arc(self._sign * 2.0 * b / sec.length, 0.0 if sec.planar else w.angle,
                              sec.length)
            eps.append(float(wire_strains(description, arcs)[j]))
        self._beta_deg = np.degrees(betas)
        self._eps = np.asarray(eps)

    def beta_deg(self, resistance: ArrayLike) -> NDArray[np.float64]:
        """β [deg] (half the central angle) read from R [Ω]."""
        return (np.asarray(resistance, dtype=float) - self.r0) / self.slope

    def value(self, resistance: ArrayLike, current: ArrayLike = 0.0,
              heating: ArrayLike = True) -> NDArray[np.float64]:
        """The pulling wire's strain [1] at R [Ω] (as :meth:`WireMap.value`)."""
        return np.interp(self.beta_deg(resistance), self._beta_deg, self._eps)

    def resistance(self, strain: float, current: float = 0.0, heating: bool = True) -> float:
        """R [Ω] for a strain of the pulling wire (beyond the chord's crossover angle, where
        the strain falls monotonically with β)."""
        beta = float(np.interp(strain, self._eps[::-1], self._beta_deg[::-1]))
        return self.r0 + self.slope * beta


@dataclass
class SelfSensing:
    """The maps of all wires of a robot, with the per-wire branch state.

    Parameters
    ----------
    wire_ids : sequence of str
        Description order.
    maps : mapping wire id → WireMap
        Missing wires read NaN strain.
    branch_threshold : float
        |dR/dt| [Ω/s] of the filtered resistance beyond which the branch switches.
    filter_time : float
        Time constant [s] of the dR/dt filter.
    bending_maps : mapping wire id → WireMap
        For wires of antagonistic pairs: R (and I) → |κℓ| [rad] of the section while this
        wire is the pulling one (see :class:`PairBending`).
    heating_currents, cooling_currents : mapping wire id → WireMap
        R [Ω] → the steady current [A] that holds that resistance on the heating (cooling)
        branch of the pulling wire: the hysteresis-aware feed-forward of a resistance loop
        (:func:`sma_control.calibration.steady_maps`).
    """

    wire_ids: Sequence[str]
    maps: Mapping[str, WireMap]
    branch_threshold: float = 0.05
    filter_time: float = 0.1
    source: str = ''
    bending_maps: Mapping[str, WireMap] = field(default_factory=dict)
    heating_currents: Mapping[str, WireMap] = field(default_factory=dict)
    cooling_currents: Mapping[str, WireMap] = field(default_factory=dict)
    _state: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        unknown = set(self.maps) - set(self.wire_ids)
        if unknown:
            raise CalibrationError(f'calibration names unknown wires {sorted(unknown)!r}; '
                                   f'robot wires: {list(self.wire_ids)!r}')
        #: (index, map, keeps a heat state) of every wire with a map, in wire order
        self._mapped = tuple((j, self.maps[w], isinstance(self.maps[w], ThermalMap))
                             for j, w in enumerate(self.wire_ids) if w in self.maps)
        self.reset()

    def reset(self) -> None:
        """Forget branch history (all wires on the heating branch)."""
        n = len(self.wire_ids)
        # per wire, plain floats: the last finite R [Ω], the filtered dR/dt [Ω/s], the branch
        # and the heat state [W] (NaN: a map without one)
        heat = [math.nan] * n
        for j, _, thermal in self._mapped:
            if thermal:
                heat[j] = 0.0
        self._state = {'r': [math.nan] * n, 'rate': [0.0] * n, 'heating': [True] * n,
                       'heat': heat}

    @property
    def heat(self) -> NDArray[np.float64]:
        """Heat state [W] of every wire with a ``thermal`` map (its Joule power I²R low-passed
        with its time constant: the steady power of its present temperature); NaN for the
        others."""
        return np.array(self._state['heat'])

    def heat_of(self) -> list[float]:
        """:attr:`heat` as plain floats (the control loop's path)."""
        return list(self._state['heat'])

    @property
    def heating(self) -> NDArray[np.bool_]:
        """Branch of every wire (True = heating)."""
        return np.array(self._state['heating'], dtype=bool)

    def update(self, resistance: ArrayLike, current: ArrayLike, dt: float
               ) -> NDArray[np.float64]:
        """Self-sensed strain [1] of every wire; NaN where R is NaN or the wire has no map."""
        r = np.asarray(resistance, dtype=float)
        i = np.asarray(current, dtype=float)
        return np.array(self.strains_of(r.reshape(-1).tolist(), i.reshape(-1).tolist(), dt)
                        ).reshape(r.shape)

    def strains_of(self, resistance: list[float], current: list[float], dt: float,
                   skip: Container[int] = ()) -> list[float]:
        """:meth:`update` of one sample on plain floats, one per wire (the control loop's
        path); the wires in ``skip`` read NaN (their branch and heat state go on all the
        same)."""
        st = self._state
        last_r, rates, heating, heats = st['r'], st['rate'], st['heating'], st['heat']
        if dt > 0.0:
            a = dt / (self.filter_time + dt)
            threshold = self.branch_threshold
            for j, r_j in enumerate(resistance):
                if math.isfinite(r_j):
                    if math.isfinite(last_r[j]):
                        rates[j] += a * ((r_j - last_r[j]) / dt - rates[j])
                    last_r[j] = r_j
                if rates[j] < -threshold:
                    heating[j] = True
                elif rates[j] > threshold:
                    heating[j] = False
        out = [math.nan] * len(resistance)
        for j, m, thermal in self._mapped:
            r_j, i_j = resistance[j], current[j]
            if not math.isfinite(i_j):
                i_j = 0.0
            if thermal and dt > 0.0:
                # first-order heat balance (as heat_state): h follows the Joule power with
                # the wire's time constant; the last finite R stands in while R is unmeasurable
                r_h = r_j if math.isfinite(r_j) else last_r[j]
                power = i_j * i_j * r_h if math.isfinite(r_h) else 0.0
                heats[j] += -math.expm1(-dt / m.time_constant) * (power - heats[j])
            if math.isfinite(r_j) and j not in skip:
                out[j] = m.value_of(r_j, i_j, heating[j], heats[j] if thermal else None)
        return out

    # persistence ---------------------------------------------------------------------------
    def to_yaml(self, path: Path, robot_id: str, meta: Mapping[str, Any] | None = None) -> None:
        """Write the calibration file the controller loads."""
        doc = {'robot': robot_id, 'branch_threshold': self.branch_threshold,
               'filter_time': self.filter_time, 'meta': dict(meta or {}),
               'wires': {w: self.maps[w].to_dict() for w in self.wire_ids if w in self.maps}}
        if self.bending_maps:
            doc['bending'] = {w: m.to_dict() for w, m in self.bending_maps.items()}
        for key, maps in (('heating_current', self.heating_currents),
                          ('cooling_current', self.cooling_currents)):
            if maps:
                doc[key] = {w: m.to_dict() for w, m in maps.items()}
        Path(path).write_text(yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')

    @classmethod
    def from_yaml(cls, path: Path | str, description: Any) -> 'SelfSensing':
        """Load a calibration file for ``description`` (robot id and wire ids are checked)."""
        try:
            doc = yaml.safe_load(Path(path).read_text(encoding='utf-8'))
        except OSError as exc:
            raise CalibrationError(f'cannot read calibration {str(path)!r}: {exc.strerror}') \
                from None
        except yaml.YAMLError as exc:
            raise CalibrationError(f'calibration {str(path)!r} is not YAML: {exc}') from None
        if not isinstance(doc, Mapping) or 'wires' not in doc:
            raise CalibrationError(f'calibration {str(path)!r}: no wires mapping')
        if doc.get('robot') != description.id:
            raise CalibrationError(f'calibration {str(path)!r} is for robot '
                                   f'{doc.get("robot")!r}, not {description.id!r}')
        maps = {w: WireMap.from_dict(w, raw) for w, raw in doc['wires'].items()}
        bending = {w: WireMap.from_dict(w, raw) for w, raw in (doc.get('bending') or {}).items()}
        heat, cool = ({w: WireMap.from_dict(w, raw) for w, raw in (doc.get(k) or {}).items()}
                      for k in ('heating_current', 'cooling_current'))
        return cls(description.wire_ids, maps, bending_maps=bending, heating_currents=heat,
                   cooling_currents=cool,
                   branch_threshold=float(doc.get('branch_threshold', 0.05)),
                   filter_time=float(doc.get('filter_time', 0.1)), source=str(path))


class PairBending:
    """Bending of antagonistic-pair sections from the pulling wire's sensed strain alone.

    A wire guided only at its ends is a chord of its section: bending shortens it either way
    (chord/arc, the fish paper's Fig. 5), and only its small offset from the neutral fibre
    tells the directions apart. The passive wire of a bent pair is therefore slack or nearly
    so and its resistance says little; the pulling wire -- the one with the lower sensed
    strain -- gives |θ| through its monotone path-length relation (tabulated from
    :func:`sma_kinematics.mappings.wire_strains`), and its side gives the sign.
    """

    def __init__(self, description: Any, max_angle: float = math.radians(120.0)):
        from sma_kinematics.mappings import wire_strains

        self.description = description
        #: the antagonistic pairs: section index → its (plus, minus) wire indices (the
        #: description's topology)
        self.pairs: dict[int, tuple[int, int]] = dict(description.pairs)
        self._ids = tuple(description.wire_ids)
        #: per pair section: bending |κℓ| [rad] and the plus and minus wires' strain tables
        self.tables: dict[int, tuple[NDArray, NDArray, NDArray]] = {}
        self._convex: dict[int, tuple[NDArray, NDArray]] = {}
        self._lists: dict[int, tuple[list[float], ...]] = {}
        thetas = np.linspace(0.0, max_angle, 481)
        for i, (plus, minus) in self.pairs.items():
            sec = description.sections[i]
            arcs = np.zeros((thetas.size, len(description.sections), 3))
            arcs[:, :, 2] = [s.length for s in description.sections]
            arcs[:, i, 0] = thetas / sec.length
            e_plus = np.asarray(wire_strains(description, arcs))[:, plus]
            arcs[:, i, 0] = -thetas / sec.length
            e_minus = np.asarray(wire_strains(description, arcs))[:, minus]
            self.tables[i] = (thetas, e_plus, e_minus)
            # the convex-side wire of each direction: the plus wire bent away (-theta) and the
            # minus wire bent away (+theta)
            c_plus = np.asarray(wire_strains(description, arcs))[:, plus]
            arcs[:, i, 0] = thetas / sec.length
            c_minus = np.asarray(wire_strains(description, arcs))[:, minus]
            self._convex[i] = (c_plus, c_minus)
            # the same tables as plain lists, for the one-sample path
            self._lists[i] = tuple(v.tolist() for v in (thetas, e_plus, e_minus, c_plus,
                                                        c_minus))

    def section_strains(self, i: int, theta: float) -> tuple[float, float]:
        """Strains [1] of the (plus, minus) wire of pair section i bent to the central angle
        ``theta`` [rad] (signed, towards the plus wire when positive), from the geometry."""
        thetas, e_plus, e_minus, c_plus, c_minus = self._lists[i]
        a = abs(theta)
        if theta >= 0.0:
            return interp_scalar(a, thetas, e_plus), interp_scalar(a, thetas, c_minus)
        return interp_scalar(a, thetas, c_plus), interp_scalar(a, thetas, e_minus)

    def sensed_bending(self, resistance: ArrayLike, current: ArrayLike,
                       bending_maps: Mapping[str, WireMap] | None) -> dict[int, float]:
        """Central angle κℓ [rad] (signed; NaN if unknown) of every pair section whose two
        wires have calibrated bending maps, from the measured sample alone: the pulling wire
        is chosen by the measured currents (else the larger map reading, see
        :meth:`bending`) and read through its (R, I) map -- no branch or command history."""
        if not bending_maps:
            return {}
        r = _floats(resistance)
        c = [abs(x) for x in _floats(current)]
        ids = self._ids
        return {i: self._read(plus, minus, r, c, bending_maps)
                for i, (plus, minus) in self.pairs.items()
                if ids[plus] in bending_maps and ids[minus] in bending_maps}

    def pair_strains(self, strains: ArrayLike, bending: Mapping[int, float]) -> list[float]:
        """The strains (as plain floats) with both wires of every pair section in ``bending``
        (section index → central angle [rad], e.g. :meth:`sensed_bending`) replaced by that
        bending's geometry, so that they are consistent with it; NaN angles keep the per-wire
        strains."""
        out = _floats(strains)
        for i, theta in bending.items():
            if math.isfinite(theta):
                plus, minus = self.pairs[i]
                out[plus], out[minus] = self.section_strains(i, theta)
        return out

    def bending(self, strains: ArrayLike, resistance: ArrayLike | None = None,
                current: ArrayLike | None = None,
                bending_maps: Mapping[str, WireMap] | None = None) -> dict[int, float]:
        """Central angle κℓ [rad] (signed) of every pair section; NaN if unknown.

        With ``bending_maps`` (calibrated R, I → |κℓ| of the pulling wire) and the measured
        resistance and current, the pulling wire -- the one carrying clearly more current,
        else the one whose map reads the larger bending -- gives the angle through its map;
        without maps the strains are used as described in the class docstring.
        """
        eps = np.asarray(strains, dtype=float)
        ids = self._ids
        out = {}
        measured = bending_maps and resistance is not None and current is not None
        if measured:
            r = _floats(resistance)
            c = [abs(x) for x in _floats(current)]
        for i, (plus, minus) in self.pairs.items():
            if measured and ids[plus] in bending_maps and ids[minus] in bending_maps:
                out[i] = self._read(plus, minus, r, c, bending_maps)
                continue
            thetas, e_plus, e_minus = self.tables[i]
            a, b = eps[plus], eps[minus]
            if not (math.isfinite(a) and math.isfinite(b)):
                out[i] = math.nan
            elif a <= b:
                out[i] = float(np.interp(a, e_plus[::-1], thetas[::-1]))
            else:
                out[i] = -float(np.interp(b, e_minus[::-1], thetas[::-1]))
        return out

    def _read(self, plus: int, minus: int, r: list[float], c: list[float],
              bending_maps: Mapping[str, WireMap]) -> float:
        """Signed κℓ [rad] of a pair from its wires' bending maps at the measured R [Ω] and
        |I| [A] (see :meth:`bending`); NaN if unknown."""
        c_plus, c_minus = c[plus], c[minus]
        if c_plus > 1.5 * c_minus:
            theta, sign = self._map_reading(plus, r, c, bending_maps), 1.0
        elif c_minus > 1.5 * c_plus:
            theta, sign = self._map_reading(minus, r, c, bending_maps), -1.0
        else:
            read_plus = self._map_reading(plus, r, c, bending_maps)
            read_minus = self._map_reading(minus, r, c, bending_maps)
            if not (math.isfinite(read_plus) or math.isfinite(read_minus)):
                theta, sign = math.nan, 1.0
            else:
                # neither pulls (both at the floor, relaxing): the wire on the concave side is
                # the shorter one for its map, i.e. the one reading the larger bending (the
                # measured sample decides, not the per-wire strain maps' noise)
                theta, sign = ((read_plus, 1.0) if not read_minus > read_plus
                               else (read_minus, -1.0))
        return sign * max(theta, 0.0) if math.isfinite(theta) else math.nan

    def _map_reading(self, j: int, r: list[float], c: list[float],
                     bending_maps: Mapping[str, WireMap]) -> float:
        """|κℓ| [rad] wire j's bending map reads at its R [Ω] and |I| [A] (NaN: R unknown)."""
        r_j = r[j]
        return bending_maps[self._ids[j]].value_of(r_j, c[j]) if math.isfinite(r_j) else math.nan


def _floats(values: ArrayLike) -> list[float]:
    """A sample as a new list of plain floats."""
    return list(values) if isinstance(values, list) else np.asarray(values, dtype=float).tolist()
