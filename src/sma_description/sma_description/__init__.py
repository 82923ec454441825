"""Robot descriptions of SMA-driven continuum robots (pure Python: yaml, no ROS).

The model (:mod:`.model`), its validating loader and the shipped robots (:mod:`.loader`,
``robots/*.yaml``), the wire material shared by the physics and the driver's overheat guard
(:mod:`.material`), the section topology (:mod:`.topology`) and the errors (:mod:`.errors`).
Every package of the workspace reads robots through here.
"""

from __future__ import annotations

from .errors import MaterialError, RobotDescriptionError
from .loader import (DEFAULT_ROBOT, SHIPPED_ROBOTS, load_robot, parse_robot_description,
                     robot_description_path)
from .material import Material, parse_material, require_material
from .model import (MAX_WIRE_TEMPERATURE_CEILING, MODES, SECTION_KINDS, Backbone,
                    RobotDescription, Section, Wire)
from .topology import SectionLayout, SectionTopology, section_layouts

__all__ = ['Backbone', 'DEFAULT_ROBOT', 'MAX_WIRE_TEMPERATURE_CEILING', 'MODES', 'Material',
           'MaterialError', 'RobotDescription', 'RobotDescriptionError', 'SECTION_KINDS',
           'SHIPPED_ROBOTS', 'Section', 'SectionLayout', 'SectionTopology', 'Wire',
           'load_robot', 'parse_material', 'parse_robot_description', 'require_material',
           'robot_description_path', 'section_layouts']
