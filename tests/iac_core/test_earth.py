"""WGS84 conversions: closed-form round trips and textbook values (WGS84, NIMA TR8350.2)."""
import numpy as np
import pytest

from iac_core import earth
from iac_core.constants import WGS84_A_M, WGS84_B_M, OMEGA_EARTH_RADPS

# Round trip tolerance: 6 fixed-point iterations converge to ~1e-15 rad; 1e-6 m leaves margin for rounding.
ROUND_TRIP_M = 1e-6


def test_equator_and_pole_positions():
    r = earth.ecef_from_geodetic(np.array([0.0, np.pi / 2]), np.array([0.0, 0.0]), np.array([0.0, 0.0]))
    np.testing.assert_allclose(r[0], [WGS84_A_M, 0, 0], atol=1e-9)
    np.testing.assert_allclose(r[1], [0, 0, WGS84_B_M], atol=1e-6)


@pytest.mark.parametrize('lat_deg,lon_deg,alt_m', [(0, 0, 0), (45, 10, 12000), (-89.999, 170, 1e6),
                                                   (89.9999999, -30, -5000), (30, -120, 400e3)])
def test_geodetic_round_trip(lat_deg, lon_deg, alt_m):
    r = earth.ecef_from_geodetic(np.radians(lat_deg), np.radians(lon_deg), alt_m)
    lat, lon, h = earth.geodetic_from_ecef(r)
    r2 = earth.ecef_from_geodetic(lat, lon, h)
    assert np.linalg.norm(r2 - r) < ROUND_TRIP_M
    assert abs(h - alt_m) < ROUND_TRIP_M


def test_ned_frame_is_orthonormal_and_down_is_ellipsoid_normal():
    lat, lon = np.radians(45.0), np.radians(10.0)
    c = earth.dcm_ned_from_ecef(lat, lon)
    np.testing.assert_allclose(c @ c.T, np.eye(3), atol=1e-15)
    # Down is minus the ellipsoid normal: moving along -down by 1 m raises h by 1 m.
    r0 = earth.ecef_from_geodetic(lat, lon, 1000.0)
    r1 = r0 - c[2]
    assert abs(earth.geodetic_from_ecef(r1)[2] - 1001.0) < 1e-6


def test_geocentric_latitude_relation():
    # tan(lat_gc) = (1 - e^2) tan(lat) on the ellipsoid surface (h = 0)
    lat = np.radians(45.0)
    r = earth.ecef_from_geodetic(lat, 0.0, 0.0)
    lat_gc, _, rad = earth.geocentric_from_ecef(r)
    from iac_core.constants import WGS84_E2
    assert abs(np.tan(lat_gc) - (1 - WGS84_E2) * np.tan(lat)) < 1e-14
    assert abs(rad - np.linalg.norm(r)) < 1e-9


def test_eci_ecef_round_trip_and_velocity_transport():
    r = np.array([7e6, 1e5, 2e5])
    v = np.array([10.0, 7000.0, -3.0])
    r_i, v_i = earth.eci_from_ecef(1234.5, r, v)
    r2, v2 = earth.ecef_from_eci(1234.5, r_i, v_i)
    np.testing.assert_allclose(r2, r, atol=1e-7)
    np.testing.assert_allclose(v2, v, atol=1e-9)
    # A point at rest on the Earth moves at omega x r inertially
    _, v_rest = earth.eci_from_ecef(0.0, r, np.zeros(3))
    np.testing.assert_allclose(v_rest, np.cross([0, 0, OMEGA_EARTH_RADPS], r), atol=1e-12)


def test_flight_path_angles():
    g, c = earth.flight_path_angles(np.array([100.0, 100.0, -100.0 * np.sqrt(2)]))
    assert abs(g - np.pi / 4) < 1e-15 and abs(c - np.pi / 4) < 1e-15
