"""iac_runtime: ament_python package, pip-installable in editable mode (scripts/iac_setup.py)."""
from setuptools import find_packages, setup

package_name = 'iac_runtime'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['dds_loopback.xml']},   # the runtime's Fast DDS profile (iac_runtime.dds_profile)
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['pyyaml'],
    zip_safe=False,
    maintainer='IAC simulation team',
    description='Lock-step runtime (clock master, participants, recorder, container) of the IAC simulation.',
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'clock_master = iac_runtime.clock_master:main',
        'recorder = iac_runtime.recorder:main',
        'container = iac_runtime.container:main',
    ]},
)
