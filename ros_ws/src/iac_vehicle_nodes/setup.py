"""iac_vehicle_nodes: ament_python package, pip-installable in editable mode (scripts/iac_setup.py)."""
from setuptools import find_packages, setup

package_name = 'iac_vehicle_nodes'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['numpy'],
    zip_safe=False,
    maintainer='IAC simulation team',
    description=('Vehicle nodes of the in-air-capturing simulation: one executable per vehicle type (LV, AC, CD, '
                 'prescribed) integrating its 3-DOF state with iac_core; plus the distance sensor.'),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'lv_node = iac_vehicle_nodes.lv_node:main',
        'ac_node = iac_vehicle_nodes.ac_node:main',
        'cd_node = iac_vehicle_nodes.cd_node:main',
        'prescribed_node = iac_vehicle_nodes.prescribed_node:main',
        'distance_sensor = iac_vehicle_nodes.distance_sensor:main',
    ]},
)
