"""``/diagnostics`` of the controller node, built from the state of its parts (no rclpy).

One :class:`~diagnostic_msgs.msg.DiagnosticArray` holds ``/sma_controller: controller`` (the
node: the worst condition first, counters as values), ``/sma_controller: <wire>`` per wire
(its mode and values) and ``/sma_controller: kinematics`` (whether the kinematics node
answers ``wire_strain``). Names follow diagnostic_updater's convention (the node's fully
qualified name and the task: ``/robot1/sma_controller: w1`` in a namespace); ``hardware_id``
names the robot (:func:`sma_common.parameters.robot_hardware_id`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sma_common.parameters import status_name

from .autotune import Autotuner
from .controller_parameters import ControllerSettings
from .driver_status import DriverWatch
from .setpoints import SetpointStore
from .supervision import (CallbackErrors, InputWatch, KinematicsWatch, OutputGuard,
                          WireSupervisor)
from .types import LoopOutput

NODE_NAME = 'sma_controller'
REJECT_WARN_TIME = 2.0          # s a rejected setpoint keeps the node status at WARN
DROP_WARN_TIME = 2.0            # s a dropped (implausible) sample keeps the node status at WARN
OUTPUT_ERROR_TIME = 2.0         # s a replaced non-finite output keeps the node status at ERROR
KINEMATICS_TIMEOUT = 1.0        # s without ``sections`` while wire_strain flows: kinematics lost

OK, WARN, ERROR = DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR


@dataclass(frozen=True)
class ControllerParts:
    """The parts of the controller node whose state the diagnostics report."""

    description: Any                            # the robot description
    loop: Any                                   # sma_control.loop.ControlLoop
    inputs: InputWatch
    setpoints: SetpointStore
    wires: WireSupervisor
    output: OutputGuard
    errors: CallbackErrors
    kinematics: KinematicsWatch
    autotuner: Autotuner
    name: str = f'/{NODE_NAME}'                 # the node's fully qualified name
    hardware_id: str = ''                       # names the robot (empty: the robot id)
    driver: DriverWatch | None = None           # what the driver says of its currents

    def status(self, level: int, task: str, message: str = '') -> DiagnosticStatus:
        """An empty status of ``task`` at ``level``, named and with the hardware id."""
        return DiagnosticStatus(level=level, name=status_name(self.name, task),
                                message=message,
                                hardware_id=self.hardware_id or self.description.id)


def _condition(p: ControllerParts, settings: ControllerSettings, out: LoopOutput | None,
               now: float) -> tuple[int, str]:
    """Level and message of the node status: the worst condition [steady s] first."""
    inp, sp, err, guard = p.inputs, p.setpoints, p.errors, p.output
    flags = out.state.flags if out is not None else ()
    run = p.autotuner.run
    if inp.unusable:
        return ERROR, f'wire_states unusable: {inp.bad_sample_reason}'
    if inp.stale:
        message = (f'wire_states stale (no valid sample for > {settings.stale_timeout:g} s): '
                   f'not commanding')
        if inp.dropped_since_arrival:
            message += f'; {inp.dropped} implausible samples dropped, last: {inp.last_dropped}'
        return ERROR, message
    if now - err.last_time < REJECT_WARN_TIME:
        return ERROR, f'internal error in {err.last}'
    if now - guard.last_nonfinite_time < OUTPUT_ERROR_TIME:
        return ERROR, guard.message
    not_driving = p.driver.not_driving(now) if p.driver is not None else ''
    if not_driving:
        return WARN, (f'driver drives no current ({not_driving}): wires not judged, shape '
                      f'published unknown')
    if p.wires.failed:
        j = next(iter(p.wires.failed))
        return ERROR, f'wire {p.description.wire_ids[j]!r} {p.wires.failed[j]}'
    if now - inp.last_drop_time < DROP_WARN_TIME:
        return WARN, (f'wire_states samples dropped as implausible: {inp.dropped} so far, '
                      f'last: {inp.last_dropped}')
    if inp.last_arrival is None:
        return WARN, 'waiting for wire_states'
    if run is not None:
        return WARN, f'autotune of {run.wire!r} running'
    if sp.clamp_active:
        return WARN, 'setpoint clamped: ' + next(iter(sp.clamp_active.values()))
    if now - sp.last_reject_time < REJECT_WARN_TIME:
        return WARN, f'setpoint rejected: {sp.last_reject_reason}'
    if any('eps_T' in f for f in flags):
        return WARN, next(f for f in flags if 'eps_T' in f)
    return OK, 'ok'


def node_status(p: ControllerParts, settings: ControllerSettings, out: LoopOutput | None,
                steps: int, now: float) -> DiagnosticStatus:
    """``<node>: controller``: ``settings`` in force, ``out`` the last control step's
    output (None before the first), ``steps`` the control steps so far, ``now`` [steady s]."""
    level, message = _condition(p, settings, out, now)
    d, inp, sp, s = p.description, p.inputs, p.setpoints, settings
    sensing = p.loop.config.sensing
    st = p.status(level, 'controller', message)
    values = {
        'robot': d.id, 'mode': d.mode,
        'stale': str(inp.stale).lower(), 'stale_events': inp.stale_events,
        'samples': inp.samples, 'control_steps': steps,
        'bad_samples': inp.bad_samples, 'dropped_samples': inp.dropped,
        'last_dropped_sample': inp.last_dropped,
        'nonfinite_outputs': p.output.nonfinite_outputs,
        'rejected_setpoints': sp.rejected,
        'last_reject_reason': sp.last_reject_reason, 'clamped_setpoints': sp.clamped,
        'clamped_now': '; '.join(sp.clamp_active.values()),
        'kp': f'{s.kp:.6g}', 'ti': f'{s.ti:.6g}', 'td': f'{s.td:.6g}',
        'max_current': f'{s.max_current:.4g}', 'control_rate': f'{s.control_rate:g}',
        'calibration': sensing.source if sensing is not None else 'none',
        'autotune_result': p.autotuner.last_result,
        'feed_forward_busy': str(p.loop.busy).lower(),
        'failed_wires': ' '.join(d.wire_ids[j] for j in p.wires.failed),
        'driver': p.driver.summary(now) if p.driver is not None else 'no status',
        'wire_failures': p.wires.failures,
        'internal_errors': p.errors.count,
        'last_internal_error': p.errors.last,
    }
    st.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    return st


def wire_status(p: ControllerParts, j: int, level: int, out: LoopOutput | None,
                currents: np.ndarray) -> DiagnosticStatus:
    """``<node>: <wire j>`` at ``level`` (ERROR if the wire failed); ``out`` the last
    control step's output, ``currents`` [A] the last command."""
    failed = p.wires.failed
    st = p.status(level, p.description.wire_ids[j])
    if j in failed:
        st.level = ERROR
    if out is None:
        st.message = failed.get(j, 'no control step yet')
        return st
    state = out.state
    st.message = failed.get(j, state.modes[j].value)
    st.values = [KeyValue(key=k, value=f'{v:.6g}') for k, v in (
        ('setpoint_ohm', state.setpoint[j]), ('measurement_ohm', state.measurement[j]),
        ('error_ohm', state.error[j]), ('command_a', currents[j]),
        ('strain', out.strains[j]))]
    return st


def kinematics_status(p: ControllerParts, subscribers: int, now: float) -> DiagnosticStatus:
    """``<node>: kinematics``: whether the consumer of ``wire_strain`` (the
    kinematics node, ``subscribers`` of it) answers it on ``sections``; ``now`` [steady s]."""
    watch = p.kinematics
    st = p.status(OK, 'kinematics')
    seen = watch.sections_seen
    publishing = now - watch.last_strain_pub < KINEMATICS_TIMEOUT
    if seen is None:
        st.message = 'no sections from a kinematics node yet'
    elif publishing and now - seen > KINEMATICS_TIMEOUT:
        st.level = WARN
        st.message = (f'kinematics lost: no sections for {now - seen:.1f} s while '
                      f'wire_strain is published ({subscribers} subscriber(s) on '
                      f'wire_strain)')
    elif subscribers == 0:
        st.level = WARN
        st.message = 'kinematics lost: no subscriber on wire_strain'
    else:
        st.message = 'kinematics answers wire_strain'
    st.values = [KeyValue(key='wire_strain_subscribers', value=str(subscribers)),
                 KeyValue(key='sections_age_s',
                          value='nan' if seen is None else f'{now - seen:.3f}')]
    return st


def diagnostic_array(p: ControllerParts, node: DiagnosticStatus, out: LoopOutput | None,
                     currents: np.ndarray, subscribers: int, now: float, stamp: Any
                     ) -> DiagnosticArray:
    """The array of one publication, stamped ``stamp`` (builtin_interfaces/Time): ``node``
    (:func:`node_status`), every wire (:func:`wire_status`) and the kinematics (last,
    :func:`kinematics_status`); ``out``, ``currents``, ``subscribers`` and ``now`` as there."""
    level = wire_level(p)
    arr = DiagnosticArray()
    arr.header.stamp = stamp
    arr.status = ([node] + [wire_status(p, j, level, out, currents)
                            for j in range(len(p.description.wire_ids))]
                  + [kinematics_status(p, subscribers, now)])
    return arr


def wire_level(p: ControllerParts) -> int:
    """The level of every wire status: ERROR while the input as a whole is unusable (stale,
    or no usable message yet), else OK (each wire then on its own)."""
    return ERROR if p.inputs.stale or p.inputs.unusable else OK
