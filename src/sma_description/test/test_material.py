"""The material block: validated once at load, no default for a value that matters."""

from __future__ import annotations

import copy
import dataclasses
import math

import pytest
import yaml

from sma_description import (MaterialError, RobotDescriptionError, load_robot,
                             parse_robot_description, require_material, robot_description_path)
from sma_description.material import NEUTRAL_DEFAULTS, REQUIRED_KEYS, THERMAL_KEYS, Material


def _raw(robot: str = 'goergen_3wire') -> dict:
    return yaml.safe_load(robot_description_path(robot).read_text())


def test_material_error_is_a_robot_description_error_and_a_value_error():
    assert issubclass(MaterialError, RobotDescriptionError)
    assert issubclass(MaterialError, ValueError)


@pytest.mark.parametrize('robot', ['goergen_3wire', 'fish_3segment'])
def test_shipped_material_blocks_are_read_as_written(robot):
    raw = _raw(robot)
    mat = load_robot(robot).material
    assert isinstance(mat, Material)
    for key, value in raw['material'].items():
        assert getattr(mat, key) == pytest.approx(float(value), rel=0, abs=0), key


def test_goergen_guard_constants_are_the_files_not_a_fallback():
    """The robot file says h = 250 W/(m^2 K); nothing may replace it with a default."""
    mat = load_robot('goergen_3wire').material
    assert (mat.density, mat.specific_heat, mat.convection_coefficient) == (6450.0, 837.0, 250.0)


def test_a_robot_without_wire_geometry_needs_no_material():
    d = load_robot('atbr_tendril')
    assert d.material is None


@pytest.mark.parametrize('key', REQUIRED_KEYS)
def test_each_required_key_missing_is_an_error_naming_it(key):
    raw = _raw()
    del raw['material'][key]
    with pytest.raises(MaterialError, match=rf'material\.{key}: missing'):
        parse_robot_description(raw, source='mine.yaml')


def test_guard_constants_are_required():
    assert set(THERMAL_KEYS) <= set(REQUIRED_KEYS)
    assert not set(THERMAL_KEYS) & set(NEUTRAL_DEFAULTS)


@pytest.mark.parametrize('key, value', [
    ('convection_coefficient', 'still air'), ('convection_coefficient', -1.0),
    ('density', math.nan), ('specific_heat', 0.0), ('transformation_strain', 0.5),
    ('resistivity_mixing_exponent', 0.5), ('density', True),
], ids=['text', 'negative', 'nan', 'zero', 'strain', 'exponent', 'bool'])
def test_bad_values_are_errors_naming_the_field_and_value(key, value):
    raw = _raw()
    raw['material'][key] = value
    with pytest.raises(MaterialError, match=rf"material\.{key}: .*{value!r}"
                       if value == value else rf'material\.{key}: .*nan'):
        parse_robot_description(raw, source='mine.yaml')


def test_unknown_key_is_an_error():
    raw = _raw()
    raw['material']['convection_coeficient'] = 250.0
    with pytest.raises(MaterialError, match="unknown key.*'convection_coeficient'"):
        parse_robot_description(raw)


def test_temperatures_out_of_order_are_an_error():
    raw = _raw()
    raw['material']['austenite_finish'] = raw['material']['austenite_start'] - 1.0
    with pytest.raises(MaterialError, match='austenite_start < austenite_finish'):
        parse_robot_description(raw)


def test_neutral_keys_take_their_neutral_values():
    raw = _raw()
    for key in NEUTRAL_DEFAULTS:
        raw['material'].pop(key, None)
    mat = parse_robot_description(raw).material
    assert mat.resistivity_tc_austenite == 0.0 and mat.resistivity_tc_martensite == 0.0
    assert mat.resistivity_mixing_exponent == 1.0


def test_a_temperature_coefficient_needs_its_reference_temperature():
    raw = _raw()
    del raw['material']['reference_temperature']
    assert raw['material']['resistivity_tc_austenite'] != 0.0
    with pytest.raises(MaterialError, match=r'material\.reference_temperature: missing'):
        parse_robot_description(raw)


def test_require_material_names_the_consumer_and_the_wires():
    raw = _raw()
    del raw['material']
    d = parse_robot_description(raw, source='bare.yaml')
    assert d.material is None
    with pytest.raises(MaterialError, match=r"'bare.yaml': material: missing: the physics "
                                            r"needs it for the wires \['w1', 'w2', 'w3'\]"):
        require_material(d, 'the physics')


def test_material_is_frozen():
    mat = load_robot('fish_3segment').material
    with pytest.raises(dataclasses.FrozenInstanceError):
        mat.density = 1.0      # type: ignore[misc]
    assert copy.deepcopy(mat) == mat
