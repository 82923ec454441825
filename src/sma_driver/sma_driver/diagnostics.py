"""Diagnostic statuses of the driver: one per wire and one for the node and its backend.

:func:`assess` turns the driver's state into levels and messages (plain Python, no ROS);
:func:`build_array` turns an :class:`Assessment` into a ``diagnostic_msgs/DiagnosticArray``.
Status names follow diagnostic_updater's convention, the node's fully qualified name and the
task: ``/sma_driver: driver`` and ``/sma_driver: <wire id>`` (``/robot1/sma_driver: w1`` in a
namespace); ``hardware_id`` names the robot (the ``hardware_id`` parameter, by default
``<namespace>/<robot id>``: :func:`sma_common.parameters.robot_hardware_id`). Levels are
those of ``diagnostic_msgs/DiagnosticStatus`` (0 OK, 1 WARN, 2 ERROR).

Wire level: ERROR when tripped by the guard, when the backend reports the channel faulty, or
when commanded current does not flow (open circuit: the node cuts it to 0 A until reset). When
the backend reports the channel at ERROR, its message (the cause) is the wire's message, also
when the node has inferred an open circuit from the missing current (the symptom);
WARN when the thermal estimate is within :data:`WARN_MARGIN` of the trip limit; otherwise OK.
Driver level: ERROR on a hardware fault or any trip; WARN when e-stopped, disabled, or when the
watchdog ended a command while active; otherwise OK.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from numpy.typing import NDArray
from sma_common.parameters import status_name
from sma_hardware_interface import Health, HealthLevel

from .safety import SafetyState

WARN_MARGIN = 20.0      # K below max_wire_temperature where a wire's status turns WARN
OK, WARN, ERROR = int(HealthLevel.OK), int(HealthLevel.WARN), int(HealthLevel.ERROR)


@dataclass(frozen=True)
class Assessment:
    """Levels and messages of the driver and of every wire, plus the key values to report."""

    driver_level: int
    driver_message: str
    driver_values: tuple[tuple[str, str], ...]
    wire_levels: tuple[int, ...]
    wire_messages: tuple[str, ...]
    wire_values: tuple[tuple[tuple[str, str], ...], ...]

    @property
    def levels(self) -> tuple[int, ...]:
        """Every level, driver first: compare two of these to detect a change of level."""
        return (self.driver_level, *self.wire_levels)


def _fmt(value: float, digits: int = 4) -> str:
    return 'nan' if not math.isfinite(value) else f'{value:.{digits}g}'


def assess(*, lifecycle_state: str, backend_name: str, fault: str, safety: SafetyState,
           health: Health | None, wire_ids: Sequence[str], current: NDArray[np.float64],
           resistance: NDArray[np.float64], applied: NDArray[np.float64],
           limits: NDArray[np.float64], temperature: NDArray[np.float64],
           max_temperature: float, open_circuit: Sequence[bool], active: bool,
           reconnect_attempts: int = 0) -> Assessment:
    """Judge the driver's state; see the module docstring for the rules.

    Parameters are arrays of shape (n_wires,): measured ``current`` [A] and ``resistance`` [Ω],
    ``applied`` current [A], hard ``limits`` [A], thermal-estimate ``temperature`` [K] (NaN where
    there is none); ``fault`` is the current hardware-fault message ('' if none).
    """
    wire_levels, wire_messages, wire_values = [], [], []
    ch_levels = health.channel_levels if health is not None else ()
    ch_msgs = health.channel_messages if health is not None else ()
    for k, wid in enumerate(wire_ids):
        level, message = OK, 'ok'
        temp = float(temperature[k])
        if math.isfinite(temp) and temp > max_temperature - WARN_MARGIN:
            level, message = WARN, f'hot: estimated {temp:.1f} K'
        backend_error = k < len(ch_levels) and ch_levels[k] >= HealthLevel.ERROR
        if k < len(ch_levels) and ch_levels[k] >= HealthLevel.WARN:
            level = max(level, int(ch_levels[k]))
            message = f'backend: {ch_msgs[k] if k < len(ch_msgs) else "channel fault"}'
        if open_circuit[k]:
            # the backend's own ERROR names the cause (a chip that does not answer, a short);
            # the node's inference "commanded current does not flow" is only its symptom
            if backend_error:
                if 'until ~/reset' not in message:
                    message += '; channel cut to 0 A until ~/reset'
            else:
                message = ('open circuit: commanded current does not flow; '
                           'channel cut to 0 A until ~/reset')
            level = ERROR
        if safety.tripped[k]:
            level, message = ERROR, f'tripped ({safety.trip_reasons[k]}); call ~/reset'
        wire_levels.append(level)
        wire_messages.append(message)
        wire_values.append((
            ('current', _fmt(float(current[k]))), ('resistance', _fmt(float(resistance[k]))),
            ('applied_current', _fmt(float(applied[k]))), ('limit', _fmt(float(limits[k]))),
            ('temperature_estimate', _fmt(temp, 5)), ('tripped', str(safety.tripped[k]))))

    problems: list[tuple[int, str]] = []
    if fault:
        problems.append((ERROR, f'hardware fault: {fault}'))
    if any(safety.tripped):
        names = [w for w, t in zip(wire_ids, safety.tripped) if t]
        problems.append((ERROR, f'wires tripped: {names!r}'))
    if safety.estop:
        problems.append((WARN, f'e-stop latched ({safety.estop_reason}); call ~/reset'))
    if not safety.enabled:
        problems.append((WARN, 'disabled (~/enable false)'))
    if active and safety.watchdog_expired:
        problems.append((WARN, 'command watchdog expired: commanded currents zero'))
    if health is not None and health.level >= HealthLevel.WARN and not fault:
        problems.append((int(health.level), f'backend: {health.message}'))
    if problems:
        level = max(p[0] for p in problems)
        message = '; '.join(p[1] for p in problems)
    else:
        level, message = OK, f'{lifecycle_state}'
    watchdog = ('idle' if safety.watchdog_idle else
                'expired' if safety.watchdog_expired else 'fed')
    values = (
        ('state', lifecycle_state), ('backend', backend_name),
        ('backend_health', health.message if health is not None else 'n/a'),
        ('watchdog', watchdog), ('estop', str(safety.estop)), ('enabled', str(safety.enabled)),
        ('rejected_commands', str(safety.rejected_count)),
        ('last_reject_reason', safety.last_reject_reason),
        ('hardware_fault', fault), ('reconnect_attempts', str(reconnect_attempts)))
    return Assessment(level, message, values, tuple(wire_levels), tuple(wire_messages),
                      tuple(wire_values))


def _status(name: str, hardware_id: str, level: int, message: str,
            values: Sequence[tuple[str, str]]) -> DiagnosticStatus:
    status = DiagnosticStatus()
    status.level = bytes([level])
    status.name = name
    status.message = message
    status.hardware_id = hardware_id
    status.values = [KeyValue(key=k, value=v) for k, v in values]
    return status


def build_array(assessment: Assessment, wire_ids: Sequence[str], hardware_id: str,
                stamp: object, node_name: str) -> DiagnosticArray:
    """The ``/diagnostics`` message: the driver's status first, then one per wire;
    ``node_name`` is the node's fully qualified name."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = [_status(status_name(node_name, 'driver'), hardware_id,
                          assessment.driver_level, assessment.driver_message,
                          assessment.driver_values)]
    msg.status += [_status(status_name(node_name, wid), hardware_id, lvl, text, vals)
                   for wid, lvl, text, vals in zip(wire_ids, assessment.wire_levels,
                                                   assessment.wire_messages,
                                                   assessment.wire_values)]
    return msg
