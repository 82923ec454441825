"""``~/autotune`` of the controller node: an open-loop step on one wire, FOPDT fit, tuning rule.

A run starts from the service thread (:meth:`Autotuner.serve`, which blocks until the run
ends), is driven sample by sample by the control thread (:meth:`Autotuner.step`) and ends
there (identification and the new gains) or, when the samples stop, in the input watch
(:meth:`Autotuner.finish` with an error). One run at a time: a concurrent call is refused at
once with the reason. The run holds ``kp``, ``ti``, ``td`` and the ``autotune_*`` parameters
(:data:`AUTOTUNE_HELD`), whose changes are refused until it ends; a fit outside the physical
bounds of the wire (:func:`sma_control.identification.check_fopdt`) is refused and the gains
stay.

Locking: one ``threading.Lock`` guards the current run and every field of it (start,
record, finishing, result, the settings it holds). It is never held while calling out of the
class, except for the ``on_start`` hook (the control thread clearing the setpoints), so the
gains can be set through the node's parameter callbacks (which ask :meth:`check_hold`)
without deadlock: the run is then marked ``finishing`` and no longer holds them.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol

import numpy as np

from .controller_parameters import ControllerSettings
from .errors import ControlConfigError, ControlError
from .identification import StepData, check_fopdt, fit_fopdt, tune
from .types import FopdtModel

AUTOTUNE_THREADS = 4            # threads serving ~/autotune: a concurrent call is refused at once
#: parameters a running ~/autotune holds (refused until it ends): its own settings, and the
#: gains it will set
AUTOTUNE_HELD = frozenset({'kp', 'ti', 'td', 'autotune_wire', 'autotune_base', 'autotune_step',
                           'autotune_settle', 'autotune_duration', 'autotune_rule'})


class Logger(Protocol):
    """The two severities the autotuner logs at (an rclpy logger fits)."""

    def info(self, message: str) -> Any: ...

    def error(self, message: str) -> Any: ...


@dataclass
class AutotuneRun:
    """One ``~/autotune`` identification step (every field guarded by the autotuner's lock).

    ``settings`` is the snapshot of the parameters the run holds (``autotune_*`` and the
    rule; ``max_current`` stays live so that lowering it applies at once).
    """

    settings: ControllerSettings
    wire: str
    j: int
    done: threading.Event = field(default_factory=threading.Event)
    start: float | None = None                  # s, stamp of the run's first sample
    t: list[float] = field(default_factory=list)     # s since start
    u: list[float] = field(default_factory=list)     # A, step current
    y: list[float] = field(default_factory=list)     # Ω, measured resistance
    result: tuple[bool, str] = (False, 'autotune did not finish')
    finishing: bool = False                     # identifying and applying (control thread)

    def left(self) -> float:
        """Seconds [s] the run has still to go (its whole length before its first sample)."""
        s = self.settings
        total = s.autotune_settle + s.autotune_duration
        if self.start is None or not self.t:
            return total
        return max(total - self.t[-1], 0.0)


class Autotuner:
    """The ``~/autotune`` runs of one controller node.

    Parameters
    ----------
    loop
        The node's :class:`~sma_control.loop.ControlLoop` (feed-forward flag, setpoints,
        self-sensing maps and nominal slope for the strain units of the gains).
    description
        The robot description (wire ids and current limits).
    nominal_resistance
        Ω per wire (NaN if unknown), the scale of the fit's physical bounds.
    logger
        Where the start and the result of a run are logged.
    set_gains
        Sets ``kp`` [A/strain], ``ti`` [s] (0 = no integral), ``td`` [s] as parameters;
        returns the reasons of the refused ones.
    on_start
        Called by the control thread on a run's first sample (with the lock held): clear the
        node's setpoints.
    on_end
        Called when a run has ended (its result is set).
    """

    def __init__(self, loop: Any, description: Any, nominal_resistance: np.ndarray,
                 logger: Logger, set_gains: Callable[[float, float, float], list[str]],
                 on_start: Callable[[], None], on_end: Callable[[], None]):
        self._loop = loop
        self._description = description
        self._wire_ids = list(description.wire_ids)
        self._nominal_resistance = nominal_resistance
        self._logger = logger
        self._set_gains = set_gains
        self._on_start = on_start
        self._on_end = on_end
        self._lock = threading.Lock()
        self._run: AutotuneRun | None = None
        self.last_result = ''                   # message of the last finished run

    @property
    def run(self) -> AutotuneRun | None:
        """The run in progress, or None."""
        with self._lock:
            return self._run

    def serve(self, settings: ControllerSettings, input_fresh: bool) -> tuple[bool, str]:
        """One ``~/autotune`` call (a service thread): start a run, wait for its result.

        ``settings`` are the node's settings now (the run holds them), ``input_fresh``
        whether valid ``wire_states`` arrive. Returns ``(success, message)``; a call while a
        run is in progress is refused at once.
        """
        with self._lock:
            running = self._run
            if self._loop.feed_forward:
                return False, (f'refused: robot {self._description.id!r} is feed-forward, '
                               f'nothing to tune')
            if running is not None:
                return False, (f'refused: autotune of {running.wire!r} already running '
                               f'(~{running.left():.1f} s left); one run at a time')
            if not input_fresh:
                return False, 'refused: no fresh wire_states (start the driver first)'
            s = settings
            wire = s.autotune_wire or self._wire_ids[0]
            run = AutotuneRun(s, wire, self._wire_ids.index(wire))
            self._run = run                 # the control thread runs the step from here on
        self._logger.info(
            f'autotune {wire!r}: {s.autotune_base:g} A for {s.autotune_settle:g} s, then '
            f'{s.autotune_step:g} A for {s.autotune_duration:g} s (other wires idle, '
            f'setpoints cleared; {sorted(AUTOTUNE_HELD)} held until it ends)')
        limit = s.autotune_settle + s.autotune_duration + 10.0 * s.stale_timeout + 5.0
        if not run.done.wait(timeout=limit):
            with self._lock:
                abandon = self._run is run and not run.finishing
                if abandon:
                    self._run = None
                    run.result = (False, f'autotune {run.wire!r} timed out: wire_states '
                                         f'stopped arriving; gains unchanged')
            if not abandon:
                run.done.wait(timeout=30.0)        # identifying: the result comes
        with self._lock:
            return run.result

    def check_hold(self, changes: Mapping[str, Any]) -> None:
        """Refuse changes of the parameters a run in progress holds.

        Raises
        ------
        ControlConfigError
            Naming the held parameters, the wire and the time left.
        """
        held = sorted(AUTOTUNE_HELD & set(changes))
        with self._lock:
            run = self._run
            if run is None or run.finishing or not held:
                return
            left = run.left()
        raise ControlConfigError(
            f'parameters {held!r} are held by the running autotune of {run.wire!r} until it '
            f'ends (~{left:.1f} s left); set them after')

    def retarget(self, settings: ControllerSettings) -> None:
        """Hand ``settings`` to a run that has not taken a sample yet (a change validated
        just before the run started and applied just after)."""
        with self._lock:
            run = self._run
            if run is not None and run.start is None:
                wire = settings.autotune_wire or self._wire_ids[0]
                run.settings, run.wire, run.j = settings, wire, self._wire_ids.index(wire)

    def step(self, stamp: float, r: np.ndarray, current: ControllerSettings
             ) -> np.ndarray | None:
        """One sample of the open-loop step (control thread): the currents [A per wire], or
        None when no run is in progress.

        ``stamp`` [s] is the sample's, ``r`` the resistances [Ω], ``current`` the node's
        settings now (``max_current`` is live: lowering it during a run applies at once).
        """
        with self._lock:
            run = self._run
            if run is None:
                return None
            s = run.settings
            j = run.j
            if run.start is None:
                run.start = stamp
                self._on_start()
            t = stamp - run.start
            u = s.autotune_base if t < s.autotune_settle else s.autotune_step
            run.t.append(t)
            run.u.append(u)
            run.y.append(float(r[j]))
            ended = t >= s.autotune_settle + s.autotune_duration
        currents = np.zeros(len(self._wire_ids))
        currents[j] = min(u, current.max_current, self._description.wires[j].max_current)
        if ended:
            self.finish(current, run)
            currents[:] = 0.0
        return currents

    def finish(self, current: ControllerSettings, run: AutotuneRun | None = None,
               error: str = '') -> None:
        """End ``run`` (default: the one in progress): identify, check the fit's physical
        bounds and set the gains, or with ``error`` report the failure. ``current`` are the
        node's settings now (the unchanged gains quoted in a failure)."""
        with self._lock:
            run = self._run if run is None else run
            if run is None or self._run is not run or run.finishing:
                return                      # abandoned by the service thread, or done
            run.finishing = True            # the held parameters may now be set by the run
        try:
            self._conclude(run, error, current)
        finally:
            with self._lock:
                self._run = None
            run.done.set()
            self._on_end()

    def _conclude(self, run: AutotuneRun, error: str, s: ControllerSettings) -> None:
        wire = run.wire
        unchanged = (f'gains unchanged (kp = {s.kp:.5g}, ti = {s.ti:.4g} s, '
                     f'td = {s.td:.4g} s)')
        if not error:
            try:
                model, gains, slope = self._identify(run)
            except (ControlError, ValueError) as exc:
                error = str(exc)
        if error:
            message = f'autotune {wire!r} failed: {error}; {unchanged}'
            self._logger.error(message)
            self._record(run, False, message)
            return
        ti_param = 0.0 if math.isinf(gains.ti) else gains.ti
        failed = self._set_gains(float(gains.kp), float(ti_param), float(gains.td))
        rule = run.settings.autotune_rule
        message = (f'wire {wire!r}: FOPDT K = {model.gain:.5g} Ohm/A, L = {model.dead_time:.4g} '
                   f's, T = {model.time_constant:.4g} s (rms {model.rms_residual:.3g} Ohm); '
                   f'dstrain/dR = {slope:.4g} 1/Ohm; {rule}: kp = {gains.kp:.5g} A/strain, '
                   f'ti = {gains.ti:.4g} s, td = {gains.td:.4g} s')
        if failed:
            message += f'; gains NOT set: {failed[0]}'
        else:
            message += '; set as parameters kp, ti, td'
        self._logger.info(f'autotune {message}')
        self._record(run, not failed, message)

    def _record(self, run: AutotuneRun, success: bool, message: str) -> None:
        with self._lock:
            self.last_result = message
            run.result = (success, message)

    def _identify(self, run: AutotuneRun) -> tuple[FopdtModel, Any, float]:
        """FOPDT fit of R(I) on the step, checked against the wire's physical bounds
        (:func:`sma_control.identification.check_fopdt`), converted to strain units for the
        PID; returns the fit [Ω/A, s, s], the gains and |dε/dR| [1/Ω].

        Raises
        ------
        IdentificationError
            If the record cannot be fitted or the fit is outside the bounds.
        """
        t = np.asarray(run.t)
        y = np.asarray(run.y)
        step = StepData(t, np.asarray(run.u), y)
        model = fit_fopdt(step)
        period = float(np.median(np.diff(t))) if t.size > 1 else 0.0
        check_fopdt(model, step, nominal_output=float(self._nominal_resistance[run.j]),
                    sample_period=period)
        sensing = self._loop.config.sensing
        wmap = sensing.maps.get(run.wire) if sensing is not None else None
        r_mid = float(np.nanmean(y[t >= step.t_step]))
        slope = (wmap.slope(r_mid, run.settings.autotune_step) if wmap is not None
                 else math.nan)
        if not (math.isfinite(slope) and slope != 0.0):
            slope = self._loop.config.nominal_slope
        strain_model = FopdtModel(model.gain * abs(slope), model.dead_time, model.time_constant,
                                  model.rms_residual)
        return model, tune(strain_model, run.settings.autotune_rule), abs(slope)
