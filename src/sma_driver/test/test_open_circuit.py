"""Unit tests of sma_driver.open_circuit.OpenCircuitDetector, driven directly (no node).

Covered: a commanded current that does not flow (0 A or NaN) is cut strictly after
OPEN_CIRCUIT_TIME and not at it; currents at or below the detection threshold and currents
reaching FLOWING_FRACTION of the command are not judged; a flow restarts the timer; several
channels keep their own timers and are reported once each; a channel the backend holds at zero
(Health.channel_cut) is not judged while held and gets the full time after its revival;
take_backend_cut's mask handling; the latch and its release (~/reset).
"""

import math

import numpy as np

from sma_driver.open_circuit import (COMMANDED, FLOWING_FRACTION, OPEN_CIRCUIT_TIME,
                                     OpenCircuitDetector)

NAN = math.nan
JUST_AFTER = float(np.nextafter(OPEN_CIRCUIT_TIME, 1.0))


class Recorder:
    """The collaborators of track(): a backend whose channel_cut mask the test sets, and the
    on_cut callback; both record their calls."""

    def __init__(self, detector, channel_cut=()):
        self.detector = detector
        self.channel_cut = tuple(channel_cut)
        self.refreshes = []      # times of refresh_backend_cut calls
        self.revived = []        # (time, mask) of non-empty revivals
        self.cuts = []           # (opened, applied, now, open_circuit at the call)
        self.now = None

    def refresh(self):
        self.refreshes.append(self.now)
        revived = self.detector.take_backend_cut(self.channel_cut)
        if revived.any():
            self.revived.append((self.now, revived.copy()))
        return revived

    def on_cut(self, opened, applied, now):
        self.cuts.append((opened.copy(), applied.copy(), now,
                          self.detector.open_circuit.copy()))

    def track(self, applied, measured, now):
        self.now = now
        self.detector.track(np.asarray(applied, dtype=float), np.asarray(measured, dtype=float),
                            now, self.refresh, self.on_cut)


def test_missing_current_is_cut_strictly_after_open_circuit_time_not_at_it():
    det = OpenCircuitDetector(1)
    rec = Recorder(det)
    for t in (0.0, 0.25 * OPEN_CIRCUIT_TIME, 0.5 * OPEN_CIRCUIT_TIME, OPEN_CIRCUIT_TIME):
        rec.track([0.3], [0.0], t)
        assert not det.cut[0] and not det.any_cut and not det.open_circuit[0], t
    assert rec.cuts == [] and rec.refreshes == []
    rec.track([0.3], [0.0], JUST_AFTER)
    assert det.cut[0] and det.any_cut and det.open_circuit[0]
    assert len(rec.cuts) == 1
    opened, applied, now, open_before = rec.cuts[0]
    assert opened.tolist() == [True]
    assert applied.tolist() == [0.3]
    assert now == JUST_AFTER
    assert not open_before[0]            # on_cut runs before open_circuit is updated
    assert rec.refreshes == [JUST_AFTER]   # the backend is asked before the cut


def test_unmeasured_current_nan_counts_as_missing():
    det = OpenCircuitDetector(2)
    rec = Recorder(det)
    rec.track([0.3, 0.3], [NAN, 0.3], 0.0)
    rec.track([0.3, 0.3], [NAN, 0.3], OPEN_CIRCUIT_TIME)
    assert not det.any_cut
    rec.track([0.3, 0.3], [NAN, 0.3], JUST_AFTER)
    assert det.cut.tolist() == [True, False]
    assert det.open_circuit.tolist() == [True, False]


def test_commands_at_or_below_the_threshold_are_never_judged():
    det = OpenCircuitDetector(3)
    rec = Recorder(det)
    applied = [0.0, COMMANDED, 0.5 * COMMANDED]
    for k in range(50):
        rec.track(applied, [0.0, NAN, 0.0], 0.05 * k)     # 2.45 s without any current
    assert not det.any_cut and not det.open_circuit.any()
    assert rec.refreshes == [] and rec.cuts == []
    assert np.isnan(det.missing_since).all()


def test_a_current_reaching_the_flowing_fraction_flows_and_one_just_below_does_not():
    applied = 0.5
    det = OpenCircuitDetector(3)
    rec = Recorder(det)
    at_fraction = FLOWING_FRACTION * applied
    below = float(np.nextafter(at_fraction, 0.0))
    measured = [at_fraction, -applied, below]    # the sign of a reading does not matter
    rec.track([applied] * 3, measured, 0.0)
    rec.track([applied] * 3, measured, JUST_AFTER)
    assert det.cut.tolist() == [False, False, True]
    assert rec.cuts[0][0].tolist() == [False, False, True]


def test_a_current_that_flows_once_restarts_the_full_time():
    det = OpenCircuitDetector(2)
    rec = Recorder(det)
    rec.track([0.3, 0.3], [0.0, 0.0], 0.0)
    rec.track([0.3, 0.3], [0.0, 0.3], 0.08)          # channel 1 flows once
    rec.track([0.3, 0.3], [0.3, 0.3], 0.09)          # both flow: every timer restarts
    assert np.isnan(det.missing_since).all()
    rec.track([0.3, 0.3], [0.0, 0.0], 0.1)
    rec.track([0.3, 0.3], [0.0, 0.0], 0.1 + OPEN_CIRCUIT_TIME)
    assert not det.any_cut
    rec.track([0.3, 0.3], [0.0, 0.0], 0.1 + OPEN_CIRCUIT_TIME + 0.001)
    assert det.cut.tolist() == [True, True]


def test_a_flow_on_one_channel_restarts_its_timer_only():
    det = OpenCircuitDetector(2)
    rec = Recorder(det)
    rec.track([0.3, 0.3], [0.0, 0.0], 0.0)
    rec.track([0.3, 0.3], [0.0, 0.3], 0.05)          # channel 1 flows, channel 0 still missing
    rec.track([0.3, 0.3], [0.0, 0.0], 0.06)
    rec.track([0.3, 0.3], [0.0, 0.0], 0.11)
    assert det.cut.tolist() == [True, False]
    rec.track([0.3, 0.3], [0.0, 0.0], 0.06 + OPEN_CIRCUIT_TIME)
    assert det.cut.tolist() == [True, False]
    rec.track([0.3, 0.3], [0.0, 0.0], 0.17)
    assert det.cut.tolist() == [True, True]


def test_channels_have_their_own_timers_and_each_is_reported_once():
    det = OpenCircuitDetector(4)
    rec = Recorder(det)
    applied = [0.3, 0.2, 0.02, 0.4]
    rec.track(applied, [0.0, 0.2, 0.02, 0.4], 0.0)           # channel 0 missing from 0
    rec.track(applied, [0.0, NAN, 0.02, 0.4], 0.05)          # channel 1 missing from 0.05
    rec.track(applied, [0.0, NAN, 0.02, 0.4], 0.11)
    assert det.cut.tolist() == [True, False, False, False]
    assert det.open_circuit.tolist() == [True, False, False, False]
    rec.track(applied, [0.0, NAN, 0.02, 0.4], 0.15)
    assert det.cut.tolist() == [True, False, False, False]
    rec.track(applied, [0.0, NAN, 0.02, 0.4], 0.16)
    assert det.cut.tolist() == [True, True, False, False]
    for t in (0.2, 0.5, 1.0):
        rec.track(applied, [0.0, NAN, 0.02, 0.4], t)
    assert [c[0].tolist() for c in rec.cuts] == [
        [True, False, False, False], [False, True, False, False]]
    assert [c[2] for c in rec.cuts] == [0.11, 0.16]
    assert det.open_circuit.tolist() == [True, True, False, False]


def test_a_cut_channel_stays_cut_and_reported_while_its_current_reads_back():
    det = OpenCircuitDetector(2)
    rec = Recorder(det)
    rec.track([0.3, 0.3], [0.0, 0.3], 0.0)
    rec.track([0.3, 0.3], [0.0, 0.3], 0.2)
    assert det.cut.tolist() == [True, False]
    rec.track([0.0, 0.3], [0.0, 0.3], 0.3)           # the driver writes 0 A into it
    rec.track([0.3, 0.3], [0.3, 0.3], 0.4)           # even a flowing reading does not unlatch
    assert det.cut.tolist() == [True, False] and det.any_cut
    assert det.open_circuit.tolist() == [True, False]
    assert len(rec.cuts) == 1


def test_a_channel_held_at_zero_by_the_backend_is_not_judged_while_held():
    det = OpenCircuitDetector(3)
    rec = Recorder(det, channel_cut=(False, True, False))
    applied = [0.3, 0.3, 0.02]
    step = 0.01
    t = 0.0
    while t < 1.0:
        rec.track(applied, [0.3, NAN, 0.02], t)
        t += step
    assert not det.any_cut and not det.open_circuit.any()
    assert det.backend_cut.tolist() == [False, True, False]
    assert rec.cuts == []
    # re-checked about once per OPEN_CIRCUIT_TIME while held, not on every tick
    assert 7 <= len(rec.refreshes) <= 10
    gaps = np.diff(rec.refreshes)
    assert (gaps > OPEN_CIRCUIT_TIME).all() and (gaps <= OPEN_CIRCUIT_TIME + 1.5 * step).all()


def test_a_revived_channel_gets_the_full_time_from_its_revival():
    det = OpenCircuitDetector(3)
    rec = Recorder(det, channel_cut=(False, True, False))
    applied = [0.3, 0.3, 0.02]
    step = 0.01
    t = 0.0
    for _ in range(50):                               # held: unmeasured
        rec.track(applied, [0.3, NAN, 0.02], t)
        t += step
    rec.channel_cut = (False, False, False)           # revived; its current never flows
    while not det.cut[1]:
        rec.track(applied, [0.3, 0.0, 0.02], t)
        assert t < 2.0, 'an open circuit after the revival was never cut'
        t += step
    t_cut = t - step
    assert len(rec.revived) == 1
    t_seen, mask = rec.revived[0]
    assert mask.tolist() == [False, True, False]
    assert OPEN_CIRCUIT_TIME < t_cut - t_seen <= OPEN_CIRCUIT_TIME + 1.5 * step
    assert det.cut.tolist() == [False, True, False]
    assert det.backend_cut.tolist() == [False, False, False]


def test_a_revived_channel_whose_current_flows_again_is_not_cut():
    det = OpenCircuitDetector(2)
    rec = Recorder(det, channel_cut=(True, False))
    for k in range(30):
        rec.track([0.3, 0.3], [NAN, 0.3], 0.01 * k)
    rec.channel_cut = ()                              # empty: nothing held any more
    for k in range(30, 40):                           # first samples still read 0 A
        rec.track([0.3, 0.3], [0.0, 0.3], 0.01 * k)
    for k in range(40, 100):
        rec.track([0.3, 0.3], [0.3, 0.3], 0.01 * k)
    assert not det.any_cut and not det.open_circuit.any()
    assert det.backend_cut.tolist() == [False, False]


def test_take_backend_cut_pads_a_short_mask_truncates_a_long_one_and_returns_releases():
    det = OpenCircuitDetector(3)
    assert det.take_backend_cut((True,)).tolist() == [False, False, False]
    assert det.backend_cut.tolist() == [True, False, False]
    assert det.take_backend_cut((True, True, False, True)).tolist() == [False, False, False]
    assert det.backend_cut.tolist() == [True, True, False]
    det.missing_since[:] = [1.0, 2.0, 3.0]
    revived = det.take_backend_cut(())
    assert revived.tolist() == [True, True, False]
    assert det.backend_cut.tolist() == [False, False, False]
    assert np.isnan(det.missing_since[:2]).all() and det.missing_since[2] == 3.0
    assert det.take_backend_cut([]).tolist() == [False, False, False]


def test_release_re_enables_the_cut_channels_and_restarts_their_time():
    det = OpenCircuitDetector(3)
    rec = Recorder(det)
    assert det.release() == []
    applied = [0.3, 0.3, 0.3]
    rec.track(applied, [0.0, 0.3, 0.0], 0.0)
    rec.track(applied, [0.0, 0.3, 0.0], 0.2)
    assert det.cut.tolist() == [True, False, True]
    assert det.release() == [0, 2]
    assert not det.cut.any() and not det.any_cut and not det.open_circuit.any()
    assert np.isnan(det.missing_since).all()
    assert det.release() == []
    # still open after the reset: cut again, but only after a full OPEN_CIRCUIT_TIME
    rec.track(applied, [0.0, 0.3, 0.3], 0.3)
    rec.track(applied, [0.0, 0.3, 0.3], 0.3 + 0.5 * OPEN_CIRCUIT_TIME)
    assert not det.any_cut
    rec.track(applied, [0.0, 0.3, 0.3], 0.3 + 1.01 * OPEN_CIRCUIT_TIME)
    assert det.cut.tolist() == [True, False, False]
    assert len(rec.cuts) == 2
