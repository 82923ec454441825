"""Setpoints of the controller node: validated on arrival, stored, applied on the next step.

``setpoint/sections`` carries ``<section>/kappa`` [1/m] and ``<section>/phi`` [rad] (phi
optional, 0), ``setpoint/wires`` a target resistance [Ω] per wire id. A message is validated
in its callback (a bad one raises :class:`~sma_control.errors.SetpointError`, rejected as a
whole) and stored, the newest per section; :meth:`SetpointStore.apply_pending` hands the
stored ones to the loop on the next control step. A flood of setpoints therefore costs one
cheap callback per message and never one control-law call each. The sections of failed wires
refuse setpoints. No ROS here: a message is anything with ``name`` and ``position``.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

from .errors import ControlError, SetpointError

SECTIONS, WIRES = 'setpoint/sections', 'setpoint/wires'


class SetpointStore:
    """Stored and applied setpoints of a :class:`~sma_control.loop.ControlLoop`.

    ``reject(topic, reason)`` is called for a message :meth:`take` rejects and for a setpoint
    the loop refuses when it is applied, ``clamped(key, message)`` for each one it clamps
    (``key``: ``section <id>`` or ``wire <id>``), ``clamps_changed()`` when the set of
    clamped setpoints changed. Stored entries are ``('shape', (kappa, phi))`` or
    ``('wires', {wire: resistance})`` per section id.
    """

    def __init__(self, loop: Any, description: Any, reject: Callable[[str, str], None],
                 clamped: Callable[[str, str], None], clamps_changed: Callable[[], None]):
        self._loop = loop
        self._description = description
        self._wire_ids = list(description.wire_ids)
        self._wire_index = {w: j for j, w in enumerate(self._wire_ids)}
        self._sections = list(description.section_ids)
        self._reject = reject
        self._clamped_hook = clamped
        self._clamps_changed = clamps_changed
        self.pending: dict[str, tuple[str, Any]] = {}      # applied on the next step
        self.in_force: dict[str, tuple[str, Any]] = {}     # handed to the loop
        self.clamp_active: dict[str, str] = {}             # section/wire -> message
        self.clamped = 0
        self.rejected = 0
        self.last_reject_reason = ''
        self.last_reject_time = -math.inf                   # s, steady clock

    def note_reject(self, topic: str, reason: str, now: float) -> None:
        """Count a rejected setpoint of ``topic`` at ``now`` [s]."""
        self.rejected += 1
        self.last_reject_reason = f'{topic}: {reason}'
        self.last_reject_time = now

    def take(self, topic: str, msg: Any, failed: Mapping[int, str]) -> None:
        """A message of ``topic`` (:data:`SECTIONS` or :data:`WIRES`) arrived: stored
        (:meth:`store_sections`, :meth:`store_wires`), or rejected as a whole (``reject``)."""
        try:
            if topic == SECTIONS:
                self.store_sections(msg, failed)
            else:
                self.store_wires(msg, failed)
        except (SetpointError, ControlError, ValueError) as exc:
            self._reject(topic, str(exc))

    def store_sections(self, msg: Any, failed: Mapping[int, str]) -> None:
        """Validate and store a ``setpoint/sections`` message (``failed``: failed wires).

        Raises
        ------
        SetpointError, ControlError, ValueError
            For a malformed message, a missing calibration or a section with a failed wire.
        """
        targets = self._parse_sections(msg)
        if not self._loop.feed_forward and self._loop.config.sensing is None:
            raise SetpointError(
                'no self-sensing calibration loaded (parameter calibration): section '
                'setpoints need the resistance -> strain maps; use setpoint/wires')
        for sid in targets:
            self._refuse_failed(sid, failed)
        for sid, value in targets.items():
            self.pending[sid] = ('shape', value)

    def store_wires(self, msg: Any, failed: Mapping[int, str]) -> None:
        """Validate and store a ``setpoint/wires`` message (``failed``: failed wires).

        Raises
        ------
        SetpointError, ControlError, ValueError
            For a malformed message, a feed-forward robot or a section with a failed wire.
        """
        if len(msg.position) != len(msg.name) or not msg.name:
            raise SetpointError(f'need one position per name, got {len(msg.name)} names '
                                f'and {len(msg.position)} positions')
        for name, value in zip(msg.name, msg.position):
            if name not in self._wire_index:
                raise SetpointError(f'unknown wire {name!r}; wires: {self._wire_ids!r}')
            if not (math.isfinite(value) and value > 0.0):
                raise SetpointError(f'wire {name!r}: resistance must be finite and > 0 Ω, '
                                    f'got {value!r}')
        if self._loop.feed_forward:
            raise SetpointError(f'robot {self._description.id!r} is feed-forward: its zones '
                                f'take no resistance setpoints')
        for name in msg.name:
            self._refuse_failed(self._section_of(name), failed)
        for name, value in zip(msg.name, msg.position):
            sid = self._section_of(name)
            kind, targets = self.pending.get(sid, ('wires', {}))
            if kind != 'wires':
                targets = {}                 # a shape before it in this period is replaced
            targets = dict(targets)
            targets[name] = float(value)
            self.pending[sid] = ('wires', targets)

    def apply_pending(self) -> None:
        """Hand the stored setpoints to the loop (control thread)."""
        pending, self.pending = self.pending, {}
        for sid, (kind, value) in pending.items():
            self._apply(sid, kind, value)

    def drop_section(self, section: str) -> None:
        """Drop the setpoint of ``section`` (a wire of it failed); the others stay."""
        self.pending.pop(section, None)
        if self.in_force.pop(section, None) is not None:
            # ControlLoop drops setpoints as a whole: the other sections get theirs again
            self._loop.clear_setpoints()
            for sid, (kind, value) in list(self.in_force.items()):
                self._apply(sid, kind, value)
        wires = {f'wire {w.id}' for w in self._description.wires_of(section)}
        for key in [k for k in self.clamp_active if k == f'section {section}' or k in wires]:
            self.clamp_active.pop(key)

    def clear(self) -> None:
        """Forget every stored setpoint and clamp (the loop's are cleared by the caller)."""
        self.pending.clear()
        self.in_force.clear()
        self.clamp_active.clear()

    def drop_all(self) -> None:
        """Drop every setpoint, the loop's and the stored ones (``~/clear``, an ``~/autotune``
        run taking its first sample)."""
        self._loop.clear_setpoints()
        self.clear()

    def _section_of(self, wire: str) -> str:
        return self._description.wires[self._wire_index[wire]].section

    def _refuse_failed(self, section: str, failed: Mapping[int, str]) -> None:
        bad = [self._wire_ids[j] for j in failed
               if self._description.wires[j].section == section]
        if bad:
            raise SetpointError(
                f'section {section!r} has failed wire(s) {bad!r} (resistance not '
                f'measurable while driven): setpoints refused until their readings return or '
                f'~/clear')

    def _parse_sections(self, msg: Any) -> dict[str, tuple[float, float]]:
        if len(msg.position) != len(msg.name) or not msg.name:
            raise SetpointError(f'need one position per name, got {len(msg.name)} names and '
                                f'{len(msg.position)} positions')
        fields: dict[str, dict[str, float]] = {}
        for name, value in zip(msg.name, msg.position):
            section, _, field = name.rpartition('/')
            if section not in self._sections or field not in ('kappa', 'phi'):
                raise SetpointError(
                    f'unknown name {name!r}; expected <section>/kappa or <section>/phi with '
                    f'sections {self._sections!r}')
            if not math.isfinite(value):
                raise SetpointError(f'{name!r} must be finite, got {value!r}')
            fields.setdefault(section, {})[field] = float(value)
        out = {}
        for section, f in fields.items():
            if 'kappa' not in f:
                raise SetpointError(f'section {section!r}: {section}/kappa missing')
            out[section] = (f['kappa'], f.get('phi', 0.0))
        return out

    def _apply(self, sid: str, kind: str, value: Any) -> None:
        """Hand one stored setpoint to the loop (clamps noted, loop errors rejected)."""
        topic = SECTIONS if kind == 'shape' else WIRES
        try:
            if kind == 'shape':
                results = self._loop.set_section_setpoints({sid: value})
                keys = {sid: f'section {sid}'}
            else:
                results = {w: self._loop.set_wire_setpoint(w, r) for w, r in value.items()}
                keys = {w: f'wire {w}' for w in value}
        except (SetpointError, ControlError, ValueError) as exc:
            self._reject(topic, str(exc))
            return
        if kind == 'wires' and self.in_force.get(sid, ('',))[0] == 'wires':
            value = {**self.in_force[sid][1], **value}
        self.in_force[sid] = (kind, value)
        changed = False
        for name, res in results.items():
            key = keys[name]
            was = key in self.clamp_active
            if res.clamped:
                self.clamped += 1
                self.clamp_active[key] = res.message
                self._clamped_hook(key, res.message)
            else:
                self.clamp_active.pop(key, None)
            changed = changed or was != res.clamped
        if changed:
            self._clamps_changed()
