from glob import glob

from setuptools import find_packages, setup

package_name = 'sma_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', '**/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml') + glob('config/*.json')),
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
            'sim = sma_bringup.sim:main',
            'record = sma_bringup.record:main',
            'play = sma_bringup.play:main',
            'recover = sma_bringup.recover:main',
            'info = sma_bringup.info:main',
            'scenario = sma_bringup.scenario_node:main',
            'demo = sma_bringup.demo:main',
            'report = sma_bringup.report:main',
            'foxglove = sma_bringup.foxglove.bridge_main:main',
            'robot = sma_bringup.robot:main',
        ],
    },
)
