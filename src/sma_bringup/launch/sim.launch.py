"""The whole graph on the simulated robot, for full ROS 2 installs (``ros2 launch``).

``ros2 launch sma_bringup sim.launch.py robot:=goergen_3wire scenario:=circle record:=run1``

Arguments:

- ``robot`` -- shipped robot id (``goergen_3wire``, ``fish_3segment``, ``atbr_tendril``); its
  parameter file ``share/sma_bringup/config/<robot>.yaml`` configures every node.
- ``scenario`` -- scenario of :mod:`sma_bringup.scenarios` published on ``setpoint/sections``
  (``circle``, ``point_to_point``; ``steady_swimming``, ``turning``, ``c_start``;
  ``trial_a`` ... ``trial_f``); empty (default) for none.
- ``record`` -- bag directory to record the contract topics into; empty (default) for none.

Without ``ros2 launch`` (a PyPI-only install) the same graph is ``ros2 run sma_bringup sim``,
which also stops the nodes in a safe order. DDS discovery follows the environment: set
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` to keep it on this machine.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

#: Topics recorded with ``record:=DIR`` (the topic contract, docs/DESIGN.md).
RECORD_TOPICS = ['wire_states', 'current_command', 'wire_strain', 'sections', 'tip_pose',
                 'backbone', 'markers', 'sim/sections', 'sim/tip_pose', '/diagnostics',
                 'setpoint/sections']

ARGUMENTS = {
    'robot': ('goergen_3wire', 'shipped robot id: goergen_3wire | fish_3segment | atbr_tendril'),
    'scenario': ('', "scenario published on setpoint/sections ('' = none), e.g. circle, "
                     'steady_swimming, trial_a'),
    'record': ('', "bag directory for the contract topics ('' = no recording)"),
}


def generate_launch_description() -> LaunchDescription:
    robot = LaunchConfiguration('robot')
    scenario = LaunchConfiguration('scenario')
    record = LaunchConfiguration('record')
    params = PathJoinSubstitution([FindPackageShare('sma_bringup'), 'config',
                                   [robot, '.yaml']])
    common = [params, {'robot': robot}]
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, (default, text) in ARGUMENTS.items()),
        Node(package='sma_driver', executable='driver', name='sma_driver', output='screen',
             parameters=[*common, {'backend': 'sim'}]),
        Node(package='sma_control', executable='controller', name='sma_controller',
             output='screen', parameters=common),
        Node(package='sma_kinematics', executable='kinematics', name='sma_kinematics',
             output='screen', parameters=common),
        Node(package='sma_bringup', executable='scenario', name='sma_scenario', output='screen',
             arguments=['--robot', robot, '--scenario', scenario],
             condition=IfCondition(PythonExpression(["'", scenario, "' != ''"]))),
        Node(package='sma_bringup', executable='record', name='sma_bag_recorder',
             output='screen', arguments=['-o', record, '--topics', *RECORD_TOPICS],
             condition=IfCondition(PythonExpression(["'", record, "' != ''"]))),
    ])
