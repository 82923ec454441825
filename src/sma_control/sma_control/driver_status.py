"""What the driver says about its currents, read from its ``/diagnostics`` status (no ROS).

The driver node publishes one status named ``<driver node>: driver`` (its fully qualified
name) on every change of its state and every diagnostics period, with the key values
``state`` (lifecycle: active, inactive, unconfigured), ``estop``, ``enabled``, ``watchdog``
(idle, fed, expired) and ``hardware_fault``. While it is not driving the commanded currents,
every wire reads no resistance: the controller then knows why, instead of taking the wires
for broken, and says so.
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Mapping

#: s, a driver status older than this is not trusted (the driver publishes at least every
#: diagnostics period, 1 s by default, and on every change)
STATUS_MAX_AGE = 5.0


def not_driving_reason(values: Mapping[str, str]) -> str:
    """Why a driver with these status ``values`` drives no current ('' when it does)."""
    reasons = []
    if values.get('estop') == 'True':
        reasons.append('e-stop latched')
    if values.get('enabled') == 'False':
        reasons.append('disabled')
    state = values.get('state', 'active')
    if state != 'active':
        reasons.append(f'lifecycle state {state}')
    if values.get('watchdog') == 'expired':
        reasons.append('command watchdog expired')
    if values.get('hardware_fault'):
        reasons.append(f"hardware fault: {values['hardware_fault']}")
    return ', '.join(reasons)


class DriverWatch:
    """The last state of one driver, from the statuses on ``/diagnostics``.

    Parameters
    ----------
    status_name : str
        The driver's status name, ``<fully qualified node name>: driver``.
    """

    def __init__(self, status_name: str):
        self.status_name = status_name
        self.reason = ''                    # why the driver drives no current ('' if it does)
        self.message = ''                   # the driver's own status message
        self._received = -math.inf          # s, when its status last arrived

    def take(self, statuses: Iterable[Any], now: float) -> bool:
        """Read the statuses of one DiagnosticArray received at ``now`` [s] (objects with
        ``name``, ``message`` and ``values``, a sequence of ``key``/``value`` pairs, as
        diagnostic_msgs/DiagnosticStatus); whether the driver started or stopped driving."""
        for status in statuses:
            if status.name == self.status_name:
                self._received = now
                self.message = status.message
                reason = not_driving_reason({kv.key: kv.value for kv in status.values})
                changed, self.reason = reason != self.reason, reason
                return changed
        return False

    def not_driving(self, now: float) -> str:
        """Why the driver drives no current at ``now`` [s]; '' when it does, or when its
        status is unknown or older than :data:`STATUS_MAX_AGE` (then the wires are judged by
        their readings alone)."""
        return self.reason if now - self._received <= STATUS_MAX_AGE else ''

    def summary(self, now: float) -> str:
        """'driving', 'not driving: <why>' or 'no status' (none, or too old) at ``now`` [s]."""
        if now - self._received > STATUS_MAX_AGE:
            return 'no status'
        return f'not driving: {self.reason}' if self.reason else 'driving'
