"""iac_guidance: ament_python package, pip-installable in editable mode (scripts/iac_setup.py)."""
from setuptools import find_packages, setup

package_name = 'iac_guidance'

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
    description=('Guidance API of the in-air-capturing simulation (GuidanceLaw, load_law, the example '
                 'MatchDescentGuidance; ROS-free) and the guidance participant node.'),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'guidance_node = iac_guidance.guidance_node:main',
    ]},
)
