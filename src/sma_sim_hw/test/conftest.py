"""Fixtures of the sma_sim_hw tests: the fish paper's mock-up (Fig. 6) as a robot description."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from sma_description import RobotDescription, load_robot, parse_robot_description

MOCKUP = Path(__file__).parent / 'config' / 'fish_mockup.yaml'


@pytest.fixture(scope='session')
def fish_mockup() -> RobotDescription:
    """The one-segment mock-up (test/config/fish_mockup.yaml) with the fish_3segment material
    and physics blocks, so the tests check the calibration the shipped robot uses; only its
    transformation strain is the mock-up's overloaded 7 %."""
    raw = yaml.safe_load(MOCKUP.read_text())
    fish = load_robot('fish_3segment')
    raw['material'] = dict(fish.block('material'))
    raw['material']['transformation_strain'] = 0.07
    raw['physics'] = dict(fish.block('physics'))
    return parse_robot_description(raw, source=str(MOCKUP))
