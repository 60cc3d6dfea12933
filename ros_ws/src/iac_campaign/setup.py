"""iac_campaign: ament_python package, pip-installable in editable mode (scripts/iac_setup.py)."""
from setuptools import find_packages, setup

package_name = 'iac_campaign'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml', 'README.md']),
    ],
    install_requires=['numpy', 'scipy', 'pyyaml', 'matplotlib', 'dask', 'distributed'],
    zip_safe=False,
    maintainer='IAC simulation team',
    description=('Monte Carlo campaigns (ROS-free): campaign specs with dispersions on scenario keys, per-run seeds '
                 'derived from a master seed, runs on dask.distributed, resume and rerun, statistics.'),
    license='Apache-2.0',
)
