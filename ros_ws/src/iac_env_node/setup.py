"""iac_env_node: ament_python package, pip-installable in editable mode (scripts/iac_setup.py)."""
from setuptools import find_packages, setup

package_name = 'iac_env_node'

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
    description=('Environment node of the in-air-capturing simulation: serves gravity and atmosphere samples (with '
                 'gradients) to every lock-step participant, plus the GetEnvironment service.'),
    license='Apache-2.0',
    entry_points={'console_scripts': [
        'env_node = iac_env_node.env_node:main',
    ]},
)
