"""iac_core: ament_python package that is also pip-installable (pip install -e ros_ws/src/iac_core)."""
from setuptools import find_packages, setup

package_name = 'iac_core'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'iac_core': ['data/*', 'vehicles/data/*']},
    include_package_data=True,
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['numpy', 'scipy', 'pyyaml'],
    zip_safe=False,
    maintainer='IAC simulation team',
    description='Pure-Python physics core of the in-air-capturing simulation (no ROS).',
    license='Apache-2.0',
)
