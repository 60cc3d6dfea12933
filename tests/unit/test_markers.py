"""3D view and playback: iac_sim.markers (ENU local tangent plane, MarkerArray data) and scripts/play_bag.py.

Truths: the ENU frame at a geodetic point is defined by the WGS84 ellipsoid normal (up), the local east
(d r / d lon) and north (d r / d lat) directions (Hofmann-Wellenhof et al., GNSS, 2008, sec. 10.2.1), checked
here against iac_core.earth.ecef_from_geodetic moved by known geodetic increments (second formulation); the
playback test receives what play_bag publishes with a plain rclpy subscriber and compares with the bag.
"""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from iac_core.earth import ecef_from_geodetic
from iac_core.errors import StateError
from iac_sim import markers as MK
from iac_sim.analysis.synthetic import SyntheticTruth, write_synthetic_bag

REPO = Path(__file__).resolve().parents[2]
PLAY = REPO / 'scripts' / 'play_bag.py'
LAT, LON, H = math.radians(45.0), math.radians(10.0), 10000.0
# ENU of points moved 1 m up / 10 m along a meridian or parallel: the curvature of the ellipsoid over 10 m
# bends the direction by 10 m / 6.4e6 m = 1.6e-6 rad, i.e. 1.6e-5 m across 10 m; 1e-4 m covers it.
ENU_ATOL_M = 1e-4


@pytest.fixture(scope='module')
def ltp():
    return MK.LocalTangentPlane.at(ecef_from_geodetic(LAT, LON, H))


def test_enu_axes_against_geodetic_increments(ltp):
    assert ltp.position(ecef_from_geodetic(LAT, LON, H)) == pytest.approx(np.zeros(3), abs=1e-9)
    up = ltp.position(ecef_from_geodetic(LAT, LON, H + 1.0))
    assert up == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)
    # 10 m north: d lat = 10 / (M + h) with the meridian radius M; 10 m east: d lon = 10 / ((N + h) cos lat)
    from iac_core.constants import WGS84_A_M, WGS84_E2
    s2 = math.sin(LAT) ** 2
    n_rad = WGS84_A_M / math.sqrt(1 - WGS84_E2 * s2)
    m_rad = WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    north = ltp.position(ecef_from_geodetic(LAT + 10.0 / (m_rad + H), LON, H))
    east = ltp.position(ecef_from_geodetic(LAT, LON + 10.0 / ((n_rad + H) * math.cos(LAT)), H))
    assert north == pytest.approx([0.0, 10.0, 0.0], abs=ENU_ATOL_M)
    assert east == pytest.approx([10.0, 0.0, 0.0], abs=ENU_ATOL_M)
    # rotation is orthonormal, right-handed
    assert ltp.C_enu_ecef @ ltp.C_enu_ecef.T == pytest.approx(np.eye(3), abs=1e-15)
    assert np.linalg.det(ltp.C_enu_ecef) == pytest.approx(1.0, abs=1e-15)


def test_bad_reference_point_raises():
    for bad in ((0.0, 0.0, 0.0), (np.nan, 1.0, 2.0), (1.0, 2.0)):
        with pytest.raises(StateError, match='r_ref_ecef_m'):
            MK.LocalTangentPlane.at(bad)


def _vehicles():
    r_ac = ecef_from_geodetic(LAT, LON, H)
    r_cd = ecef_from_geodetic(LAT, LON - 0.003, H - 150.0)
    v = ecef_from_geodetic(LAT, LON + 1e-4, H) - r_ac       # ~ 7.9 m eastward: a velocity of 7.9 m/s
    return [MK.VehicleMarkerInput('ac', 'ac', r_ac, v), MK.VehicleMarkerInput('cd', 'cd', r_cd, v)], r_ac, r_cd, v


def test_build_markers_content(ltp):
    veh, r_ac, r_cd, v = _vehicles()
    cable = np.stack([r_ac + s * (r_cd - r_ac) for s in np.linspace(0, 1, 7)])
    specs = MK.build_markers(ltp, veh, cable)
    by = {(s.ns, s.id): s for s in specs}
    assert set(by) == {('vehicles', 0), ('vehicles', 1), ('velocity', 0), ('velocity', 1), ('labels', 0),
                       ('labels', 1), ('cable', 0)}
    assert by[('vehicles', 0)].type == MK.SPHERE and by[('cable', 0)].type == MK.LINE_STRIP
    assert by[('vehicles', 1)].position == pytest.approx(tuple(ltp.position(r_cd)), abs=1e-9)
    arrow = by[('velocity', 0)].points
    assert arrow[1] - arrow[0] == pytest.approx(MK.ARROW_TIME_S * ltp.vector(v), abs=1e-9)
    line = by[('cable', 0)].points
    assert line.shape == (7, 3)
    assert line[0] == pytest.approx(ltp.position(r_ac), abs=1e-9)
    assert line[-1] == pytest.approx(ltp.position(r_cd), abs=1e-9)
    assert by[('labels', 1)].text == 'cd'
    bad = [MK.VehicleMarkerInput('x', 'lv', r_ac, np.array([np.nan, 0, 0]))]
    with pytest.raises(StateError, match='x: non-finite'):
        MK.build_markers(ltp, bad)


def test_rclpy_and_rosbags_marker_arrays_agree(ltp):
    from rclpy.serialization import serialize_message
    from rosbags.typesys import Stores, get_typestore
    veh, r_ac, r_cd, _ = _vehicles()
    specs = MK.build_markers(ltp, veh, np.stack([r_ac, r_cd]))
    t_ns = 12_340_000_000
    msg = MK.to_marker_array(specs, t_ns)
    assert len(msg.markers) == len(specs)
    m0 = msg.markers[0]
    assert m0.header.frame_id == MK.FRAME_ID
    assert (m0.header.stamp.sec, m0.header.stamp.nanosec) == (12, 340_000_000)
    ts = get_typestore(Stores.ROS2_JAZZY)
    rb = MK.to_marker_array_rosbags(specs, t_ns, ts)
    # decode both serializations with the same decoder: identical content (padding bytes may differ)
    a = ts.deserialize_cdr(bytes(serialize_message(msg)), 'visualization_msgs/msg/MarkerArray')
    b = ts.deserialize_cdr(ts.serialize_cdr(rb, 'visualization_msgs/msg/MarkerArray'),
                           'visualization_msgs/msg/MarkerArray')
    assert repr(a) == repr(b)
    cable = [m for m in a.markers if m.ns == 'cable'][0]
    assert len(cable.points) == 2 and cable.type == MK.LINE_STRIP


def test_markers_from_rosbags_state_messages(tmp_path, ltp):
    from iac_sim.analysis.bagio import interface_typestore, make_message
    ts = interface_typestore()
    veh, r_ac, r_cd, v = _vehicles()
    st = [make_message(ts, 'iac_interfaces/msg/VehicleState', name=x.name, vehicle_type=x.vehicle_type,
                       position_ecef=dict(zip('xyz', x.r_ecef_m)), velocity_ecef=dict(zip('xyz', x.v_ecef_mps)))
          for x in veh]
    cs = make_message(ts, 'iac_interfaces/msg/CableState', points_ecef=np.concatenate([r_ac, r_cd]))
    a = MK.markers_from_messages(ltp, st, cs)
    b = MK.build_markers(ltp, veh, np.stack([r_ac, r_cd]))
    assert [(s.ns, s.id, s.position) for s in a] == [(s.ns, s.id, s.position) for s in b]


# ------------------------------------------------------------------------------------------ play_bag
@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    p = tmp_path_factory.mktemp('play') / 'bag'
    tr = write_synthetic_bag(p, SyntheticTruth(duration_s=2.0))
    return p, tr


_LEASES = []


def _domain(offset):
    """A domain no other test session uses (iac_sim.domain_lease), preferably base + offset; held to the end."""
    from iac_sim.domain_lease import acquire
    _LEASES.append(acquire(preferred=(int(os.environ.get('ROS_DOMAIN_ID', '1')) + offset) % 100 + 1))
    return str(_LEASES[-1].domain)


def test_play_bag_republishes_states_clock_and_markers(small_bag):
    """Subscribe like an external tool; play_bag starts once our subscriber is matched."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from iac_interfaces.msg import RelativeDistance, VehicleState
    from rosgraph_msgs.msg import Clock
    from visualization_msgs.msg import MarkerArray
    path, tr = small_bag
    dom = _domain(37)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(dom))
    try:
        node = rclpy.create_node('play_bag_test', context=ctx)
        q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        got = {'cd': [], 'clock': [], 'mk': [], 'dist': []}
        node.create_subscription(VehicleState, '/cd/state', got['cd'].append, q)
        node.create_subscription(Clock, '/clock', got['clock'].append, q)
        node.create_subscription(RelativeDistance, '/sensors/lv_cd_distance', got['dist'].append, q)
        node.create_subscription(MarkerArray, '/viz/markers', got['mk'].append, q)
        env = dict(os.environ, ROS_DOMAIN_ID=dom)
        p = subprocess.Popen([sys.executable, str(PLAY), str(path), '--rate', '0', '--domain-id', dom,
                              '--wait-for-subscriber', '/viz/markers', '--quiet'], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        n = tr.t_s.size
        t_end = time.monotonic() + 30.0
        try:
            while time.monotonic() < t_end and min(len(got['cd']), len(got['mk']), len(got['dist'])) < n:
                ex.spin_once(timeout_sec=0.05)
            rc = p.wait(timeout=20)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        assert rc == 0, p.stderr.read()
        assert len(got['cd']) == n and len(got['dist']) == n and len(got['mk']) == n
        assert len(got['clock']) >= n
        # payloads are the bag's: the CD positions and the distances of the synthetic truth, in order
        np.testing.assert_array_equal([m.position_ecef.x for m in got['cd']], tr.arrays['r_cd'][:, 0])
        np.testing.assert_array_equal([m.distance for m in got['dist']], tr.arrays['distance'])
        assert [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for m in got['cd']] == \
            list(np.round(tr.t_s * 1e9).astype(int))
        mk = got['mk'][-1]
        assert mk.markers[0].header.frame_id == MK.FRAME_ID
        assert {m.ns for m in mk.markers} == {'vehicles', 'velocity', 'labels', 'cable'}
    finally:
        rclpy.shutdown(context=ctx)


def test_play_bag_ctrl_c_is_clean(small_bag):
    path, _ = small_bag
    dom = _domain(53)
    p = subprocess.Popen([sys.executable, str(PLAY), str(path), '--loop', '--rate', '1', '--domain-id', dom],
                         env=dict(os.environ, ROS_DOMAIN_ID=dom), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        time.sleep(3.0)
        assert p.poll() is None
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=15)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert 'interrupted' in out
    assert 'Traceback' not in err


def test_play_bag_missing_bag_exit_2(tmp_path):
    r = subprocess.run([sys.executable, str(PLAY), str(tmp_path / 'none')], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2
    assert r.stderr.count('\n') == 1 and 'no such bag' in r.stderr
