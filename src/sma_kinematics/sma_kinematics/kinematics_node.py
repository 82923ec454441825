"""The ``sma_kinematics`` node: self-sensed wire strains in, the robot's shape out.

Subscribes ``wire_strain`` (sensor_msgs/JointState, ``position`` = strain [1] of each wire
relative to its austenite length, ``name`` = wire ids in any order). For every valid message it
publishes, stamped with the input's stamp:

* ``tip_pose`` (geometry_msgs/PoseStamped) -- first, to keep the strain -> tip latency low;
* ``sections`` (sensor_msgs/JointState) -- ``<section>/kappa`` [1/m], ``<section>/phi`` [rad],
  ``<section>/length`` [m] for every section, base to tip.

Both come from preallocated messages, in the ``wire_strain`` callback, which does nothing else.
The display outputs are published by timers, from the last valid input (its stamp, its shape),
once per new input at most:

* ``backbone`` (nav_msgs/Path) -- poses sampled along the backbone, base to tip, every
  ``backbone_period`` seconds;
* ``markers`` (visualization_msgs/MarkerArray) -- every ``markers_period`` seconds.

A period of 0 publishes that output in the callback, after ``tip_pose``, for every input. Both
are kept serialized (:mod:`sma_kinematics.serialized`): an update writes numbers into the bytes
instead of converting hundreds of message fields, so a timer callback holds the executor for
a fraction of a millisecond.

and ``/diagnostics`` (one status for the node) every ``diagnostics_period`` seconds. Invalid
input (unknown, missing or duplicate names, wrong lengths, inf, strains no configuration can
produce) is dropped with a throttled warning and counted; the node never dies on input.

A NaN strain is a wire that is not measured (no sensing current: e-stop, a driver that is not
active, a fault; the controller says so). Its section's shape is unknown: ``sections`` carries
NaN for its kappa, phi and length, ``tip_pose`` NaN position and orientation (every frame from
that section to the tip is unknown), ``backbone`` is published once empty and ``markers`` once
as DELETEALL, so that no viewer shows a stale robot, and the diagnostics status is WARN
``shape unknown`` until every wire is measured again.

All kinematics is in :mod:`sma_kinematics.mappings` (one ``StrainSolver`` built at start) and
:mod:`sma_kinematics.transforms`; message conversion in :mod:`sma_kinematics.messages` and
:mod:`sma_kinematics.markers`; the parameters in :mod:`sma_kinematics.kinematics_parameters`.
"""

from __future__ import annotations

import sys
import time
from typing import Any, Callable, Sequence

import numpy as np

from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rclpy.serialization import serialize_message

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from sma_common import run_node
from sma_common.parameters import integers_as_doubles, status_name
from sma_description.errors import RobotDescriptionError

from .arc import Arc
from .kinematics_parameters import declare_kinematics_parameters, updated_config
from .mappings import StrainSolver
from .markers import MarkerBuilder
from .messages import (REJECT_REASONS, InputRejected, PathBuffer, PoseBuffer, SectionsBuffer,
                       WireStrainDecoder)
from .serialized import SerializedMessage
from .transforms import robot_transforms, sample_backbone

NODE_NAME = 'sma_kinematics'
WARN_THROTTLE = 2.0        # s, at most one input warning per this period
TIMING_WINDOW = 1000       # callbacks whose processing times the diagnostics summarise
#: Counters of the diagnostics: every reason an input is dropped, plus unexpected errors.
DROP_REASONS = REJECT_REASONS + ('internal_error',)


class KinematicsNode(Node):
    """Forward kinematics from wire strains (see the module docstring).

    Raises
    ------
    RobotDescriptionError
        If the ``robot`` parameter names no valid robot description.
    ValueError
        If ``base_frame_id`` is empty.
    rclpy.exceptions.ParameterException
        If a parameter override has the wrong type or lies outside its range.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.description, self.config, self.hardware_id = declare_kinematics_parameters(self)
        self._decoder = WireStrainDecoder(self.description.wire_ids)
        # The library's inverse with the robot's pseudo-inverses computed once.
        self._solve = StrainSolver(self.description)
        self._dropped = dict.fromkeys(DROP_REASONS, 0)
        self._received = 0
        self._published = 0
        self._markers_sent = 0
        self._last_drop = ''
        self._dropped_reported = 0
        self._received_reported = 0
        self._last_solution: tuple | None = None     # (strains, arcs, tips, unknown) of the last
        self._latest: tuple | None = None            # (stamp, strains, arcs, tips) published
        self._unknown: tuple[int, ...] = ()           # sections of the last input not measured
        self._unknown_inputs = 0
        self._display_cleared = False
        # Number of the input each display output last showed (``_published`` counts inputs).
        self._shown = {'backbone': 0, 'markers': 0}
        self._display_timers: dict[str, Any] = {}
        # Processing time [s] of the last TIMING_WINDOW valid inputs: to tip_pose, and whole;
        # and of the last TIMING_WINDOW backbone/markers timer callbacks that published.
        self._to_tip = np.full(TIMING_WINDOW, np.nan)
        self._whole = np.full(TIMING_WINDOW, np.nan)
        self._display = np.full(TIMING_WINDOW, np.nan)
        self._display_count = 0
        self._build_buffers()

        out = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)
        self._pub_tip = self.create_publisher(PoseStamped, 'tip_pose', out)
        self._pub_sections = self.create_publisher(JointState, 'sections', out)
        self._pub_backbone = self.create_publisher(Path, 'backbone', out)
        self._pub_markers = self.create_publisher(
            MarkerArray, 'markers',
            QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2,
                       reliability=ReliabilityPolicy.RELIABLE))
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', out)
        # Best effort: takes both best-effort and reliable publishers; a stale strain is
        # worth less than the next one.
        self._sub = self.create_subscription(JointState, 'wire_strain', self._on_wire_strain,
                                             qos_profile_sensor_data)
        self._diag_timer = self.create_timer(self.config.diagnostics_period,
                                             self._publish_diagnostics)
        self._start_display_timers()
        self.add_pre_set_parameters_callback(integers_as_doubles(self))
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        self.get_logger().info(
            f'robot {self.description.id!r}: {len(self.description.wire_ids)} wires, '
            f'{len(self.description.section_ids)} sections; frame '
            f'{self.config.base_frame_id!r}; listening on '
            f'{self.resolve_topic_name("wire_strain")!r}')

    # parameters -----------------------------------------------------------------------------
    def _validate_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        for p in params:
            if p.name == 'base_frame_id' and not p.value:
                return SetParametersResult(
                    successful=False, reason=f'base_frame_id must not be empty, got {p.value!r}')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: Sequence[Parameter]) -> None:
        changes = {p.name: p.value for p in params}
        self.config = updated_config(self.config, changes)
        if {'base_frame_id', 'backbone_samples'} & changes.keys():
            self._build_buffers()
        if 'diagnostics_period' in changes:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(self.config.diagnostics_period,
                                                 self._publish_diagnostics)
        if {'backbone_period', 'markers_period', 'publish_markers'} & changes.keys():
            self._start_display_timers()

    def _build_buffers(self) -> None:
        """(Re)build the reusable output messages for the current description and config."""
        d, c = self.description, self.config
        n_straight = sum(1 for s in d.sections if s.straight_before > 0.0)
        self._tip = PoseBuffer(c.base_frame_id)
        self._sections = SectionsBuffer(d.section_ids)
        self._path = PathBuffer(c.base_frame_id,
                                1 + len(d.sections) * c.backbone_samples + n_straight)
        self._path_bytes = SerializedMessage(self._path.msg, serialize_message,
                                             self._path.fields(), self._path.headers())
        self._markers = MarkerBuilder(d, c.base_frame_id, c.backbone_samples)
        self._markers_bytes = SerializedMessage(self._markers.msg, serialize_message,
                                                self._markers.fields(), self._markers.headers())

    def _start_display_timers(self) -> None:
        """(Re)create the backbone and markers timers for the current periods."""
        for timer in self._display_timers.values():
            self.destroy_timer(timer)
        self._display_timers = {}
        c = self.config
        for what, period, publish in (('backbone', c.backbone_period, True),
                                      ('markers', c.markers_period, c.publish_markers)):
            if publish and period > 0.0:
                self._display_timers[what] = self.create_timer(
                    period, self._display_callback(what))

    def _display_callback(self, what: str) -> Callable[[], None]:
        """Timer callback of ``backbone`` or ``markers``: the last input, if not shown yet."""
        publish = self._publish_backbone if what == 'backbone' else self._publish_markers

        def on_timer() -> None:
            if self._latest is None or self._shown[what] == self._published or self._unknown:
                return       # nothing new since the last one: a held shape is not re-sent
            start = time.perf_counter()
            self._shown[what] = self._published
            try:
                publish()
            except Exception as exc:  # noqa: BLE001 -- a callback must never stop the spin
                if self.context.ok():
                    self._drop('internal_error', f'{what}: {type(exc).__name__}: {exc}')
                return
            self._display[self._display_count % TIMING_WINDOW] = time.perf_counter() - start
            self._display_count += 1
        return on_timer

    # input ----------------------------------------------------------------------------------
    def _on_wire_strain(self, msg: JointState) -> None:
        start = time.perf_counter()
        self._received += 1
        try:
            strains = self._decoder.decode(msg.name, msg.position)
            last = self._last_solution
            if last is not None and np.array_equal(strains, last[0], equal_nan=True):
                # A held shape (the tendril holds after heating): same strains, same answer.
                arcs, tips, unknown = last[1], last[2], last[3]
            else:
                # a section with an unmeasured wire (NaN strain) is unknown: NaN arc, and
                # NaN frames from it to the tip
                arcs, unknown = self._solve.partial(strains)
                tips = self._transforms(arcs, unknown)
                self._last_solution = (strains, arcs, tips, unknown)
        except InputRejected as exc:
            self._drop(exc.reason, str(exc))
            return
        except (ValueError, ArithmeticError) as exc:
            self._drop('inconsistent', str(exc))
            return
        try:
            stamp = msg.header.stamp
            self._pub_tip.publish(self._tip.fill(stamp, tips[-1]))
            slot = self._published % TIMING_WINDOW
            self._to_tip[slot] = time.perf_counter() - start
            self._pub_sections.publish(self._sections.fill(stamp, arcs))
            self._published += 1
            self._latest = (stamp, strains, arcs, tips)
            self._note_unknown(unknown)
            c = self.config
            if unknown:
                self._clear_display()
            elif c.backbone_period == 0.0:
                self._shown['backbone'] = self._published
                self._publish_backbone()
            if c.publish_markers and c.markers_period == 0.0:
                self._shown['markers'] = self._published
                self._publish_markers()
            self._whole[slot] = time.perf_counter() - start
        except Exception as exc:  # noqa: BLE001 -- a callback must never stop the spin
            if not self.context.ok():
                # SIGINT/SIGTERM shut the context down while a message was in flight: its
                # publishers are gone, which is no input error (not counted, not logged).
                return
            self._drop('internal_error', f'{type(exc).__name__}: {exc}')

    # display outputs -------------------------------------------------------------------------
    def _publish_backbone(self) -> None:
        """``backbone`` of the last valid input, from its serialized template."""
        stamp, _, arcs, _ = self._latest
        frames = sample_backbone(self.description, arcs, self.config.backbone_samples)
        self._pub_backbone.publish(self._path_bytes.update(stamp, self._path.values(frames)))

    def _publish_markers(self) -> None:
        """``markers`` of the last valid input, from its serialized template."""
        stamp, strains, arcs, tips = self._latest
        self._pub_markers.publish(self._markers_bytes.update(
            stamp, self._markers.values(arcs, tips, strains)))
        self._markers_sent += 1

    def _transforms(self, arcs: list, unknown: tuple[int, ...]) -> np.ndarray:
        """Section tip transforms of ``arcs``; NaN from the first ``unknown`` section on."""
        if not unknown:
            return robot_transforms(self.description, arcs)
        sections = self.description.sections
        tips = robot_transforms(self.description, [
            Arc(0.0, 0.0, sections[i].length) if i in unknown else a
            for i, a in enumerate(arcs)])
        tips[unknown[0]:] = np.nan
        return tips

    def _note_unknown(self, unknown: tuple[int, ...]) -> None:
        """Count and log the inputs whose shape is partly unknown (unmeasured wires)."""
        if unknown:
            self._unknown_inputs += 1
        if unknown != self._unknown:
            ids = [self.description.section_ids[i] for i in unknown]
            if unknown:
                self.get_logger().warning(
                    f'shape unknown: sections {ids!r} have wires without sensing current '
                    f'(NaN wire_strain); sections and tip_pose carry NaN for them, backbone and '
                    f'markers are cleared')
            else:
                self.get_logger().info('shape measured again: every wire carries its strain')
            self._unknown = unknown
            self._display_cleared = False
            self._publish_diagnostics()

    def _clear_display(self) -> None:
        """Once per unknown spell: an empty ``backbone`` and a DELETEALL ``markers``, so that
        a viewer shows no stale robot."""
        if self._display_cleared:
            return
        self._display_cleared = True
        self._pub_backbone.publish(Path(header=Header(frame_id=self.config.base_frame_id,
                                                      stamp=self._latest[0])))
        if self.config.publish_markers:
            self._pub_markers.publish(MarkerArray(markers=[Marker(
                header=Header(frame_id=self.config.base_frame_id, stamp=self._latest[0]),
                action=Marker.DELETEALL)]))

    def _drop(self, reason: str, text: str) -> None:
        self._dropped[reason] += 1
        self._last_drop = f'{reason}: {text}'
        self.get_logger().warning(f'dropped a wire_strain message ({reason}): {text}',
                                  throttle_duration_sec=WARN_THROTTLE)

    # diagnostics ----------------------------------------------------------------------------
    def diagnostic_status(self) -> DiagnosticStatus:
        """The node's status: inputs received, published, dropped (by reason) since start."""
        dropped = sum(self._dropped.values())
        new_drops = dropped - self._dropped_reported
        new_inputs = self._received - self._received_reported
        self._dropped_reported, self._received_reported = dropped, self._received
        unknown = [self.description.section_ids[i] for i in self._unknown]
        if new_drops:
            level = DiagnosticStatus.WARN
            message = (f'dropped {new_drops} of {new_inputs} wire_strain messages in the last '
                       f'{self.config.diagnostics_period:g} s; last: {self._last_drop}')
        elif unknown:
            level = DiagnosticStatus.WARN
            message = (f'shape unknown: sections {unknown!r} have wires without sensing '
                       f'current (published as NaN)')
        elif self._received == 0:
            level, message = DiagnosticStatus.OK, 'waiting for wire_strain'
        else:
            level, message = DiagnosticStatus.OK, 'running'
        values = [('robot', self.description.id), ('received', self._received),
                  ('published', self._published), ('dropped', dropped),
                  *((f'dropped_{r}', n) for r, n in self._dropped.items()),
                  ('markers_published', self._markers_sent), ('last_drop', self._last_drop),
                  ('shape', 'unknown' if unknown else 'measured'),
                  ('unknown_sections', ' '.join(unknown)),
                  ('unknown_inputs', self._unknown_inputs),
                  *self._timing_values()]
        return DiagnosticStatus(
            level=level, name=status_name(self.get_fully_qualified_name(), 'kinematics'),
            message=message[:400], hardware_id=self.hardware_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in values])

    def _timing_values(self) -> list[tuple[str, str]]:
        """p50/p99 [ms] of the in-node processing time over the last valid inputs (to
        ``tip_pose``, whole ``wire_strain`` callback) and of the display timer callbacks."""
        out = []
        for name, window in (('to_tip', self._to_tip), ('callback', self._whole),
                             ('display', self._display)):
            done = window[np.isfinite(window)]
            for q in (50, 99):
                value = f'{1e3 * np.percentile(done, q):.3f}' if done.size else 'n/a'
                out.append((f'{name}_p{q}_ms', value))
        return out

    def _publish_diagnostics(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._pub_diag.publish(msg)


def main(args: list[str] | None = None) -> int:
    """Run the node; exit code 0 on Ctrl-C or SIGTERM, 2 on a bad robot description or
    parameter."""
    return run_node(NODE_NAME, args, KinematicsNode,
                    (RobotDescriptionError, ValueError, TypeError, ParameterException),
                    lambda node: node.config.executor)


if __name__ == '__main__':
    sys.exit(main())
