"""The graph on a real robot, for full ROS 2 installs (``ros2 launch``).

``ros2 launch sma_bringup hardware.launch.py robot:=fish_3segment backend:=serial
port:=/dev/ttyACM0 baudrate:=115200``

``ros2 launch sma_bringup hardware.launch.py robot:=goergen_3wire backend:=i2c bus:=1``

Arguments:

- ``robot`` -- shipped robot id; its parameter file ``share/sma_bringup/config/<robot>.yaml``
  configures every node (its ``backend: sim`` is replaced by ``backend``).
- ``backend`` -- ``serial`` (the current-source board, PROTOCOL.md of sma_hardware_interface)
  or ``i2c`` (INA219/INA226 monitors and an MCP4728 DAC, I2C.md of sma_driver).
- ``port`` -- serial device (``backend:=serial``), default ``/dev/ttyACM0``.
- ``baudrate`` -- serial baud rate [bit/s], default 115200.
- ``bus`` -- I2C bus number or device path (``backend:=i2c``), default ``1``.
- ``monitor`` -- I2C current monitor chip, ``ina219`` (default) or ``ina226``.

The driver is the safety authority (hard current limits, watchdog, overheat guard, e-stop
service ``sma_driver/estop``); stopping the launch zeroes every channel.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue
from launch_ros.substitutions import FindPackageShare

ARGUMENTS = {
    'robot': ('goergen_3wire', 'shipped robot id: goergen_3wire | fish_3segment | atbr_tendril'),
    'backend': ('serial', 'hardware backend: serial | i2c'),
    'port': ('/dev/ttyACM0', 'serial device of the current-source board (backend serial)'),
    'baudrate': ('115200', 'serial baud rate [bit/s] (backend serial)'),
    'bus': ('1', 'I2C bus number or device path (backend i2c)'),
    'monitor': ('ina219', 'I2C current monitor chip: ina219 | ina226 (backend i2c)'),
}


def generate_launch_description() -> LaunchDescription:
    robot = LaunchConfiguration('robot')
    params = PathJoinSubstitution([FindPackageShare('sma_bringup'), 'config',
                                   [robot, '.yaml']])
    common = [params, {'robot': robot}]
    driver = {
        'backend': LaunchConfiguration('backend'),
        'port': LaunchConfiguration('port'),
        'baudrate': ParameterValue(LaunchConfiguration('baudrate'), value_type=int),
        'bus': ParameterValue(LaunchConfiguration('bus'), value_type=str),
        'monitor': LaunchConfiguration('monitor'),
    }
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, (default, text) in ARGUMENTS.items()),
        Node(package='sma_driver', executable='driver', name='sma_driver', output='screen',
             parameters=[*common, driver]),
        Node(package='sma_control', executable='controller', name='sma_controller',
             output='screen', parameters=common),
        Node(package='sma_kinematics', executable='kinematics', name='sma_kinematics',
             output='screen', parameters=common),
    ])
