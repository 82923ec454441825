"""LinkModel: delays, jitter, order and loss, against their definitions."""

from __future__ import annotations

import numpy as np
import pytest
from sma_sim_hw.link import LinkConfig, LinkModel


def test_ideal_link_passes_everything_at_once():
    link = LinkModel(LinkConfig())
    assert LinkConfig().ideal
    assert link.command_time(1.25) == 1.25
    link.record(1.0, 'a')
    link.record(1.001, 'b')
    assert link.sample(1.001) == 'b'


def test_command_latency_and_jitter_keep_order():
    link = LinkModel(LinkConfig(command_latency=0.03, jitter=0.02), seed=3)
    times = [link.command_time(0.001 * k) for k in range(2000)]
    delays = np.array(times) - 0.001 * np.arange(2000)
    assert np.all(np.diff(times) >= 0.0)                 # never overtakes
    assert delays.min() >= 0.03 - 1e-12 and delays.max() <= 0.05 + 1e-12
    assert 0.04 < delays.mean() < 0.05     # uniform jitter (mean 0.04 s), raised by order


def test_measurement_latency_shows_the_past():
    link = LinkModel(LinkConfig(measurement_latency=0.02))
    for k in range(100):
        link.record(0.001 * k, k)
    assert link.sample(0.099) == 79                      # the step at 0.079 s
    assert LinkModel(LinkConfig(measurement_latency=0.02)).sample(0.0) is None


def test_samples_never_go_back_in_time_under_jitter():
    link = LinkModel(LinkConfig(measurement_latency=0.005, jitter=0.02), seed=1)
    got = []
    for k in range(3000):
        link.record(0.001 * k, k)
        s = link.sample(0.001 * k)
        if s is not None:
            got.append(s)
    assert got and np.all(np.diff(got) >= 0)
    lag = 2999 - got[-1]
    assert 5 <= lag <= 25


def test_sample_loss_rate_and_seed():
    cfg = LinkConfig(sample_loss=0.2)
    a, b = LinkModel(cfg, seed=7), LinkModel(cfg, seed=7)
    for link in (a, b):
        link.record(0.0, 1)
    got_a = [a.sample(0.0) for _ in range(5000)]
    got_b = [b.sample(0.0) for _ in range(5000)]
    assert got_a == got_b                                 # seeded
    lost = sum(g is None for g in got_a)
    assert a.lost == lost and 0.18 < lost / 5000 < 0.22


@pytest.mark.parametrize('kwargs, match', [
    ({'command_latency': -0.01}, 'command_latency must be in'),
    ({'measurement_latency': float('nan')}, 'measurement_latency must be in'),
    ({'jitter': 2.0}, 'jitter must be in'),
    ({'command_latency': 0.8, 'jitter': 0.3}, 'plus the jitter'),
    ({'sample_loss': 1.0}, r'sample_loss must be in \[0, 1\)'),
])
def test_bad_config_is_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        LinkConfig(**kwargs)
