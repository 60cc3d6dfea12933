"""The set-up script's choice between a sourced system ROS 2 Jazzy and the ros-jazzy-* wheels.

No test here needs a system ROS: the detection is a pure function of the environment variables."""
import importlib.util
from pathlib import Path

import pytest

_SPEC = importlib.util.spec_from_file_location(
    'iac_setup', Path(__file__).resolve().parents[2] / 'scripts' / 'iac_setup.py')
iac_setup = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(iac_setup)


def test_no_ros_sourced_uses_wheels():
    assert iac_setup.detect_ros_source({}) == 'wheels'
    assert iac_setup.detect_ros_source({'ROS_DISTRO': ''}) == 'wheels'


def test_sourced_jazzy_uses_system():
    env = {'ROS_DISTRO': 'jazzy', 'AMENT_PREFIX_PATH': '/opt/ros/jazzy'}
    assert iac_setup.detect_ros_source(env) == 'system'


def test_sourced_other_distro_is_refused_with_reason():
    with pytest.raises(iac_setup.SetupError, match="ROS_DISTRO='kilted'.*Jazzy"):
        iac_setup.detect_ros_source({'ROS_DISTRO': 'kilted', 'AMENT_PREFIX_PATH': '/opt/ros/kilted'})


def test_half_sourced_jazzy_is_refused():
    with pytest.raises(iac_setup.SetupError, match='AMENT_PREFIX_PATH'):
        iac_setup.detect_ros_source({'ROS_DISTRO': 'jazzy'})


def test_system_path_drops_ros_wheels_but_keeps_the_rest():
    wheels = iac_setup.requirement_lines('wheels')
    system = iac_setup.requirement_lines('system')
    assert any(line.startswith('ros-jazzy-rclpy') for line in wheels)
    assert not any(line.startswith('ros-jazzy-') for line in system)
    assert any(line.startswith('rosbags') for line in system)
    # Only Jazzy-named ROS wheels are pinned: bare ros-* names resolve to another distribution.
    assert all(line.startswith('ros-jazzy-') for line in wheels if line.startswith('ros-'))


def test_stamp_hash_changes_with_source():
    assert iac_setup.input_hash('wheels') != iac_setup.input_hash('system')
