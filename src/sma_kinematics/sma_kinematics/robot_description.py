"""Deprecated: the robot model and loader moved to :mod:`sma_description`.

This module re-exports them for one release and warns (``DeprecationWarning``) when imported;
import from ``sma_description`` instead.
"""

from __future__ import annotations

import warnings

from sma_description import (DEFAULT_ROBOT, MAX_WIRE_TEMPERATURE_CEILING, MODES,  # noqa: F401
                             SECTION_KINDS, SHIPPED_ROBOTS, Backbone, RobotDescription,
                             RobotDescriptionError, Section, Wire, load_robot,
                             parse_robot_description, robot_description_path)

warnings.warn('sma_kinematics.robot_description is deprecated: import from sma_description',
              DeprecationWarning, stacklevel=2)
