"""3D view: iac_runtime.markers (ENU local tangent plane, MarkerArray data); the playback is tested in
tests/scripts/test_play_bag.py.

Truths: the ENU frame at a geodetic point is defined by the WGS84 ellipsoid normal (up), the local east
(d r / d lon) and north (d r / d lat) directions (Hofmann-Wellenhof et al., GNSS, 2008, sec. 10.2.1), checked
here against iac_core.earth.ecef_from_geodetic moved by known geodetic increments (second formulation).
"""
import math

import numpy as np
import pytest

from iac_core.earth import ecef_from_geodetic
from iac_core.errors import StateError
from iac_runtime import markers as MK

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
    from iac_analysis.bagio import interface_typestore, make_message
    ts = interface_typestore()
    veh, r_ac, r_cd, v = _vehicles()
    st = [make_message(ts, 'iac_interfaces/msg/VehicleState', name=x.name, vehicle_type=x.vehicle_type,
                       position_ecef=dict(zip('xyz', x.r_ecef_m)), velocity_ecef=dict(zip('xyz', x.v_ecef_mps)))
          for x in veh]
    cs = make_message(ts, 'iac_interfaces/msg/CableState', points_ecef=np.concatenate([r_ac, r_cd]))
    a = MK.markers_from_messages(ltp, st, cs)
    b = MK.build_markers(ltp, veh, np.stack([r_ac, r_cd]))
    assert [(s.ns, s.id, s.position) for s in a] == [(s.ns, s.id, s.position) for s in b]
