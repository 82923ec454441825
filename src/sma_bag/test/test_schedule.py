"""Playback schedule: bag time to wall time at a rate, and precise waiting (fake clock)."""

from __future__ import annotations

import pytest

from sma_bag.schedule import PlaybackSchedule


class FakeClock:
    """A clock that advances only when slept on, or by ``tick`` per reading (busy-waiting)."""

    def __init__(self, tick: float = 1e-5) -> None:
        self.now = 100.0
        self.tick = tick
        self.sleeps: list[float] = []

    def clock(self) -> float:
        self.now += self.tick
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s


@pytest.mark.parametrize('rate', [1.0, 2.0, 0.5])
def test_wall_time_scales_with_rate(rate):
    sched = PlaybackSchedule(rate)
    sched.start(5_000_000_000, wall_time=10.0)
    assert sched.wall_time(5_000_000_000) == 10.0
    assert sched.wall_time(6_000_000_000) == pytest.approx(10.0 + 1.0 / rate, abs=1e-12)
    assert sched.bag_time(10.0 + 1.0 / rate) == 6_000_000_000


def test_wait_sleeps_then_busy_waits_and_is_never_early():
    fake = FakeClock()
    sched = PlaybackSchedule(1.0, clock=fake.clock, sleep=fake.sleep, busy_slice=0.002)
    deadline = fake.now + 0.5
    late = sched.wait_until(deadline)
    assert 0.0 <= late <= 2 * fake.tick
    # coarse sleeps stop busy_slice before the deadline; each at most 50 ms
    assert sum(fake.sleeps) <= 0.5 - 0.002 + 1e-9 and max(fake.sleeps) <= 0.05


def test_wait_stops_early_when_asked():
    fake = FakeClock()
    sched = PlaybackSchedule(1.0, clock=fake.clock, sleep=fake.sleep)
    late = sched.wait_until(fake.now + 10.0, should_stop=lambda: len(fake.sleeps) >= 3)
    assert late < -9.0


@pytest.mark.parametrize('rate', [0.0, -1.0, float('inf'), float('nan')])
def test_bad_rate(rate):
    with pytest.raises(ValueError, match='rate'):
        PlaybackSchedule(rate)
