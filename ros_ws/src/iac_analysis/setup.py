"""iac_analysis: ament_python package, pip-installable in editable mode (scripts/iac_setup.py)."""
from setuptools import find_packages, setup

package_name = 'iac_analysis'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['numpy', 'pyyaml', 'matplotlib', 'rosbags'],
    zip_safe=False,
    maintainer='IAC simulation team',
    description=('Offline analysis of recorded runs (ROS-free: rosbags, numpy, matplotlib, iac_core): bag reading with '
                 'the message definitions stored in the bag, metrics, figures, reference comparison.'),
    license='Apache-2.0',
)
