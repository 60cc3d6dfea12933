"""iac_scenario: ament_python package, pip-installable in editable mode (scripts/iac_setup.py)."""
from setuptools import find_packages, setup

package_name = 'iac_scenario'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['pyyaml'],
    zip_safe=False,
    maintainer='IAC simulation team',
    description=('Scenario/config layer of the in-air-capturing simulation: YAML scenario files and --set overrides, '
                 'validated with key-path messages, mapped onto the typed frozen configuration objects of '
                 'iac_core.config.'),
    license='Apache-2.0',
)
