from setuptools import find_packages, setup

package_name = 'sma_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', '**/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='SMA continuum robot maintainers',
    maintainer_email='maintainers@sma-continuum.org',
    description=open('package.xml').read().split('<description>')[1].split('</description>')[0],
    license='Apache-2.0',
    tests_require=['pytest'],
    # sma_common.testing needs pytest; nothing else of the package does
    extras_require={'test': ['pytest']},
    entry_points={
        # the graph-test harness (fixture ros_graph) for the tests of every package
        'pytest11': [
            'sma_ros_graph = sma_common.testing.graph',
        ],
    },
)
