"""The simulator's ground truth as the driver publishes it (backend ``sim``), no rclpy.

* ``sim/sections`` (sensor_msgs/JointState): ``<section>/kappa`` [1/m], ``<section>/phi``
  [rad], ``<section>/length`` [m] of every section, base to tip;
* ``sim/tip_pose`` (geometry_msgs/PoseStamped): the tip in the robot's base frame [m];
* ``sim/wires`` (sensor_msgs/JointState): ``<wire>/current`` the true current [A],
  ``<wire>/applied`` the current the physics is given [A], ``<wire>/temperature`` the true wire
  temperature [K].

One message of each is kept and overwritten in place. The quaternion is the plain-float
Shepperd method of :func:`sma_kinematics.messages.quaternion_from_matrix` (microseconds, where
scipy's Rotation costs tens of them).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from numpy.typing import ArrayLike
from sensor_msgs.msg import JointState
from sma_description import RobotDescription
from sma_kinematics.messages import quaternion_from_matrix, section_joint_names, set_pose
from sma_kinematics.transforms import tip_transform

from .message_fields import copy_stamp, float_field


class SimTruthMessages:
    """The three ground-truth messages of one robot (see the module docstring).

    Attributes
    ----------
    sections, tip, wires : JointState, PoseStamped, JointState
        The ``sim/sections``, ``sim/tip_pose`` and ``sim/wires`` messages, filled by
        :meth:`fill_wires` and :meth:`fill_shape`.
    """

    def __init__(self, description: RobotDescription) -> None:
        self.description = description
        self.n = len(description.wire_ids)
        self.sections = JointState()
        self.sections.name = section_joint_names(description.section_ids)
        self._sections_position = float_field(self.sections, 'position',
                                              3 * len(description.section_ids))
        self.tip = PoseStamped()
        self.tip.header.frame_id = description.base_frame
        self.wires = JointState()
        self.wires.name = [f'{w}/{f}' for f in ('current', 'applied', 'temperature')
                           for w in description.wire_ids]
        self._wires_position = float_field(self.wires, 'position', 3 * self.n)

    def fill_wires(self, stamp: Any, truth: Any, applied: ArrayLike) -> JointState:
        """``sim/wires`` of ``truth`` (a ``SimTruth``) and the ``applied`` currents [A]."""
        copy_stamp(self.wires.header.stamp, stamp)
        n = self.n
        self._wires_position[:n] = truth.current
        self._wires_position[n:2 * n] = applied
        self._wires_position[2 * n:] = truth.temperature
        return self.wires

    def fill_shape(self, stamp: Any, truth: Any) -> tuple[JointState, PoseStamped]:
        """``sim/sections`` and ``sim/tip_pose`` of ``truth``'s arcs."""
        arcs = [tuple(a) for a in truth.arcs]
        t = tip_transform(self.description, arcs)
        copy_stamp(self.sections.header.stamp, stamp)
        self._sections_position[:] = np.asarray(arcs, dtype=float).reshape(-1)
        copy_stamp(self.tip.header.stamp, stamp)
        set_pose(self.tip.pose, t[:3, 3].tolist(), quaternion_from_matrix(t))
        return self.sections, self.tip
