"""The backend registry: names from entry points (and run-time registrations), lazy import."""

from __future__ import annotations

import pytest

from sma_hardware_interface import (BACKEND_GROUP, Backend, BackendUnavailable, Health,
                                    HealthLevel, Sample, backend_class, create_backend,
                                    i2c_bus_factory, register_backend, register_i2c_bus,
                                    reset_faults)
from sma_hardware_interface import registry


class FakeBackend:
    """The smallest backend: one channel that reads what it was given."""

    channel_count = 1

    def __init__(self, description, gain: float = 1.0):
        self.description, self.gain, self.current = description, gain, 0.0

    def open(self) -> None:
        pass

    def set_currents(self, currents) -> None:
        self.current = float(currents[0])

    def sample(self) -> Sample:
        import numpy as np
        return Sample(np.array([5.0]), np.array([self.current * self.gain]), np.array([0.0]))

    def health(self) -> Health:
        return Health(HealthLevel.OK, 'fake')

    def close(self) -> None:
        pass


@pytest.fixture(autouse=True)
def clean_registry(monkeypatch):
    monkeypatch.setattr(registry, '_ADDED', {registry.BACKEND_GROUP: {},
                                             registry.I2C_BUS_GROUP: {}})


def test_a_registered_backend_is_imported_and_constructed_with_its_params():
    register_backend('fake', f'{__name__}:FakeBackend')
    assert backend_class('fake') is FakeBackend
    b = create_backend('fake', 'robot', gain=2.0)
    assert isinstance(b, Backend) and (b.description, b.gain) == ('robot', 2.0)
    assert 'fake' in registry.registered(BACKEND_GROUP)


def test_unknown_backend_is_a_key_error_listing_the_known_ones():
    register_backend('fake', f'{__name__}:FakeBackend')
    with pytest.raises(KeyError, match=r"unknown backend 'can'; known: .*'fake'"):
        backend_class('can')


def test_a_documented_backend_that_is_not_installed_names_its_package(monkeypatch):
    monkeypatch.setattr(registry, 'entry_points', lambda group: [])
    with pytest.raises(BackendUnavailable, match="backend 'sim' is not installed: it comes "
                                                 "with package 'sma_sim_hw'"):
        backend_class('sim')
    with pytest.raises(BackendUnavailable, match="emulated I2C bus 'emulated' is not installed"):
        i2c_bus_factory('emulated')


def test_a_backend_whose_module_is_missing_is_unavailable_and_an_import_error():
    register_backend('ghost', 'sma_hardware_interface.ghost:GhostBackend')
    with pytest.raises(BackendUnavailable, match="backend 'ghost' is not available"):
        backend_class('ghost')
    with pytest.raises(ImportError):        # BackendUnavailable is also an ImportError
        backend_class('ghost')


def test_a_backend_whose_class_is_missing_is_unavailable():
    register_backend('nameless', f'{__name__}:NoSuchClass')
    with pytest.raises(BackendUnavailable, match="has no attribute 'NoSuchClass'"):
        backend_class('nameless')


def test_i2c_buses_have_their_own_group():
    register_i2c_bus('bench', f'{__name__}:FakeBackend')
    assert i2c_bus_factory('bench') is FakeBackend
    with pytest.raises(KeyError):
        backend_class('bench')


def test_reset_faults_of_a_backend_without_latches_is_empty():
    assert reset_faults(FakeBackend(None)) == []

    class Latching(FakeBackend):
        def reset_faults(self):
            return ('w1: open circuit cleared',)
    assert reset_faults(Latching(None)) == ['w1: open circuit cleared']
