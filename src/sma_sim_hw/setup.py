from glob import glob

from setuptools import find_packages, setup

package_name = 'sma_sim_hw'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', '**/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='SMA continuum robot maintainers',
    maintainer_email='maintainers@sma-continuum.org',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'rig = sma_sim_hw.rig:main',
            'virtual_board = sma_sim_hw.virtual_board:main',
            'avr_board = sma_sim_hw.avr_board:main',
        ],
        # the driver's simulated hardware, found by name: backend:=sim, and bus:=emulated of
        # the i2c backend
        'sma_hardware_interface.backends': [
            'sim = sma_sim_hw.sim_backend:SimBackend',
        ],
        'sma_hardware_interface.i2c_buses': [
            'emulated = sma_sim_hw.i2c.rig:emulated_bus',
        ],
    },
)
