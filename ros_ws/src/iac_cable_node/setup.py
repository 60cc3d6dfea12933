"""iac_cable_node: ament_python package, pip-installable in editable mode (scripts/iac_setup.py)."""
from setuptools import find_packages, setup

package_name = 'iac_cable_node'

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
    description=('Cable node of the in-air-capturing simulation: integrates the AC-CD cable (modal beam, lumped mass '
                 'or rigid) with iac_core and publishes end forces with the CD-end impedance.'),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'cable_node = iac_cable_node.cable_node:main',
    ]},
)
