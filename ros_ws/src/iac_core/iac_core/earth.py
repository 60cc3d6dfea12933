"""WGS84 Earth: geodetic/geocentric/ECEF conversions, local NED frames, ECI<->ECEF.

Frames
------
* ECEF: Earth-centred, Earth-fixed, rotating with the Earth at ``OMEGA_EARTH_RADPS`` about +z.
* ECI: here the inertial frame that coincides with ECEF at t = 0 (rotation angle theta = omega t);
  precession, nutation and polar motion are ignored (irrelevant over a capture maneuver).
* NED: North-East-Down at a point, defined by the *geodetic* latitude/longitude (normal to the ellipsoid).

All functions are vectorized: scalars or arrays of matching shape; positions have a trailing axis of 3.
Formulas: Hofmann-Wellenhof et al., GNSS (2008), sec. 10.2; the inverse uses a fixed-count
fixed-point iteration on latitude that converges to < 1e-12 rad in 5 steps for |h| < 1000 km.
"""
import math
from dataclasses import dataclass

import numpy as np

from .constants import OMEGA_EARTH_RADPS, WGS84_A_M, WGS84_E2
from .errors import StateError

_GEODETIC_ITERATIONS = 6


def ecef_from_geodetic(lat_rad, lon_rad, alt_m):
    """Geodetic latitude, longitude [rad] and height above the WGS84 ellipsoid [m] -> ECEF position [m]."""
    lat = np.asarray(lat_rad, dtype=float)
    lon = np.asarray(lon_rad, dtype=float)
    h = np.asarray(alt_m, dtype=float)
    s, c = np.sin(lat), np.cos(lat)
    n = WGS84_A_M / np.sqrt(1.0 - WGS84_E2 * s * s)
    return np.stack(((n + h) * c * np.cos(lon), (n + h) * c * np.sin(lon), (n * (1.0 - WGS84_E2) + h) * s), axis=-1)


def _geodetic(x, y, z, sin, cos, sqrt, atan2, hypot):
    """The fixed-point iteration of :func:`geodetic_from_ecef` on arrays or on Python floats (functions passed in)."""
    p = hypot(x, y)
    lon = atan2(y, x)
    lat = atan2(z, p * (1.0 - WGS84_E2))
    for _ in range(_GEODETIC_ITERATIONS):
        s = sin(lat)
        n = WGS84_A_M / sqrt(1.0 - WGS84_E2 * s * s)
        lat = atan2(z + WGS84_E2 * n * s, p)
    s, c = sin(lat), cos(lat)
    h = p * c + z * s - WGS84_A_M * sqrt(1.0 - WGS84_E2 * s * s)
    return lat, lon, h


_VECTOR_FUNCS = (np.sin, np.cos, np.sqrt, np.arctan2, np.hypot)
# one point: Python floats (numpy calls on 1-element arrays cost more than the arithmetic). math.sin/cos/sqrt are
# correctly rounded like numpy's; atan2/hypot use numpy's own (math's differ in the last bit), so both paths give
# identical numbers (tests/unit/test_fast_paths.py)
_SCALAR_FUNCS = (math.sin, math.cos, math.sqrt, lambda y, x: float(np.arctan2(y, x)),
                 lambda x, y: float(np.hypot(x, y)))


def geodetic_from_ecef(r_ecef_m):
    """ECEF position [m] (..., 3) -> (geodetic latitude [rad], longitude [rad], height above ellipsoid [m])."""
    r = np.asarray(r_ecef_m, dtype=float)
    if r.shape == (3,) or r.shape == (1, 3):
        x, y, z = r.reshape(3).tolist()
        out = _geodetic(x, y, z, *_SCALAR_FUNCS)
        return tuple(np.float64(v) for v in out) if r.ndim == 1 else tuple(np.array([v]) for v in out)
    return _geodetic(r[..., 0], r[..., 1], r[..., 2], *_VECTOR_FUNCS)


def geocentric_from_ecef(r_ecef_m):
    """ECEF position [m] -> (geocentric latitude [rad], longitude [rad], geocentric radius [m])."""
    r = np.asarray(r_ecef_m, dtype=float)
    radius = np.linalg.norm(r, axis=-1)
    lat_gc = np.arctan2(r[..., 2], np.hypot(r[..., 0], r[..., 1]))
    lon = np.arctan2(r[..., 1], r[..., 0])
    return lat_gc, lon, radius


def dcm_ned_from_ecef(lat_rad, lon_rad):
    """Rotation matrix C (..., 3, 3) with v_ned = C @ v_ecef at geodetic latitude/longitude [rad]."""
    lat = np.asarray(lat_rad, dtype=float)
    lon = np.asarray(lon_rad, dtype=float)
    sl, cl = np.sin(lat), np.cos(lat)
    so, co = np.sin(lon), np.cos(lon)
    nsl, ncl = -sl, -cl
    c = np.empty((lat.shape if lat.shape == lon.shape else np.broadcast_shapes(lat.shape, lon.shape)) + (3, 3))
    c[..., 0, 0], c[..., 0, 1], c[..., 0, 2] = nsl * co, nsl * so, cl          # north
    c[..., 1, 0], c[..., 1, 1], c[..., 1, 2] = -so, co, 0.0                     # east
    c[..., 2, 0], c[..., 2, 1], c[..., 2, 2] = ncl * co, ncl * so, nsl          # down
    return c


def omega_earth_ecef_radps(rotating=True):
    """Earth rotation vector in ECEF [rad/s] (zero when ``rotating`` is False)."""
    return np.array([0.0, 0.0, OMEGA_EARTH_RADPS if rotating else 0.0])


def dcm_ecef_from_eci(t_s, omega_radps=OMEGA_EARTH_RADPS):
    """Rotation C with r_ecef = C @ r_eci at time t [s]; ECI coincides with ECEF at t = 0."""
    th = omega_radps * float(t_s)
    c, s = np.cos(th), np.sin(th)
    return np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])


def eci_from_ecef(t_s, r_ecef_m, v_ecef_mps=None, omega_radps=OMEGA_EARTH_RADPS):
    """ECEF position (and velocity relative to the rotating Earth) -> ECI position (and inertial velocity)."""
    c = dcm_ecef_from_eci(t_s, omega_radps).T
    r = np.asarray(r_ecef_m, dtype=float)
    r_eci = r @ c.T
    if v_ecef_mps is None:
        return r_eci
    w = np.array([0.0, 0.0, omega_radps])
    v_in = np.asarray(v_ecef_mps, dtype=float) + np.cross(w, r)
    return r_eci, v_in @ c.T


def ecef_from_eci(t_s, r_eci_m, v_eci_mps=None, omega_radps=OMEGA_EARTH_RADPS):
    """ECI position (and inertial velocity) -> ECEF position (and velocity relative to the rotating Earth)."""
    c = dcm_ecef_from_eci(t_s, omega_radps)
    r = np.asarray(r_eci_m, dtype=float) @ c.T
    if v_eci_mps is None:
        return r
    w = np.array([0.0, 0.0, omega_radps])
    v = np.asarray(v_eci_mps, dtype=float) @ c.T - np.cross(w, r)
    return r, v


def flight_path_angles(v_ned_mps):
    """NED velocity -> (flight-path angle gamma [rad], positive up; azimuth chi [rad] from north, east positive)."""
    v = np.asarray(v_ned_mps, dtype=float)
    vh = np.hypot(v[..., 0], v[..., 1])
    return np.arctan2(-v[..., 2], vh), np.arctan2(v[..., 1], v[..., 0])


@dataclass(frozen=True)
class LocalTangentPlane:
    """ENU plane at a reference point: origin r_ref_ecef_m, rotation C_enu_ecef (3, 3)."""
    r_ref_ecef_m: np.ndarray
    lat_rad: float
    lon_rad: float
    alt_m: float
    C_enu_ecef: np.ndarray

    @classmethod
    def at(cls, r_ref_ecef_m):
        r = np.asarray(r_ref_ecef_m, dtype=float).reshape(-1)
        if r.shape != (3,) or not np.all(np.isfinite(r)) or np.linalg.norm(r) < 1.0:
            raise StateError(f'r_ref_ecef_m: must be a finite ECEF position (3,) away from the Earth centre, got {r}')
        lat, lon, h = geodetic_from_ecef(r)
        C_ned = dcm_ned_from_ecef(lat, lon)
        C_enu = np.stack([C_ned[1], C_ned[0], -C_ned[2]])
        return cls(r.copy(), float(lat), float(lon), float(h), C_enu)

    def position(self, r_ecef_m):
        """ECEF positions (..., 3) -> ENU [m] relative to the reference point."""
        return (np.asarray(r_ecef_m, dtype=float) - self.r_ref_ecef_m) @ self.C_enu_ecef.T

    def vector(self, v_ecef):
        """ECEF vectors (..., 3) -> ENU components."""
        return np.asarray(v_ecef, dtype=float) @ self.C_enu_ecef.T
