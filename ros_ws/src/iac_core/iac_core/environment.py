"""The environment every vehicle and every cable point flies in: one gravity model, one
atmosphere model, a constant wind, Earth rotation on/off, and an optional flat-Earth mode.

``Environment.sample(r_ecef_m)`` is the single entry point used by the vehicle dynamics, the cable
models and the environment node (which serves exactly this record over ROS).

Flat-Earth mode (verification): no rotation, uniform gravity g0 along the local down of an origin
point, and a *fixed* NED frame (the origin's) for every point; altitude is the origin height plus the
height along the origin's up axis; latitude/longitude are the origin's plus the tangent-plane
offsets divided by the WGS84 radii of curvature there.
"""
from dataclasses import dataclass

import numpy as np

from .atmosphere import AtmosphereModel
from .constants import G0_MPS2, OMEGA_EARTH_RADPS, WGS84_A_M, WGS84_E2
from .earth import dcm_ned_from_ecef, ecef_from_geodetic, geodetic_from_ecef
from .errors import ConfigError
from .gravity import GravityModel, UniformGravity


@dataclass(frozen=True)
class EnvSample:
    """Environment at N points (leading axis N; SI units)."""
    lat_rad: np.ndarray               # (N,) geodetic latitude (flat Earth: tangent-plane approximation)
    lon_rad: np.ndarray               # (N,)
    alt_m: np.ndarray                 # (N,) height above the ellipsoid = the atmosphere's geometric altitude
    dcm_ned_from_ecef: np.ndarray     # (N, 3, 3)
    gravitation_ecef_mps2: np.ndarray  # (N, 3) mass attraction only
    gravity_ecef_mps2: np.ndarray     # (N, 3) gravitation + centrifugal (rotating Earth)
    temperature_K: np.ndarray         # (N,)
    pressure_Pa: np.ndarray           # (N,)
    density_kgpm3: np.ndarray         # (N,)
    speed_of_sound_mps: np.ndarray    # (N,)
    dynamic_viscosity_Pas: np.ndarray  # (N,)
    wind_ecef_mps: np.ndarray         # (N, 3) air velocity relative to the Earth surface, in ECEF

    def __len__(self):
        return int(self.alt_m.shape[0])

    def point(self, i):
        """The i-th point as an EnvSample of length 1."""
        return EnvSample(*(np.asarray(getattr(self, f))[i:i + 1] for f in self.__dataclass_fields__))


class Environment:
    """Gravity + atmosphere + wind over a rotating (or flat) Earth."""

    def __init__(self, gravity: GravityModel, atmosphere: AtmosphereModel, wind_ned_mps=(0.0, 0.0, 0.0),
                 earth_rotation=True, flat_earth_origin=None):
        wind = np.asarray(wind_ned_mps, dtype=float).reshape(-1)
        if wind.shape != (3,) or not np.all(np.isfinite(wind)):
            raise ConfigError(f'environment.wind_ned_mps must be 3 finite numbers, got {wind_ned_mps!r}')
        self.gravity = gravity
        self.atmosphere = atmosphere
        self.wind_ned_mps = wind
        self.earth_rotation = bool(earth_rotation) and flat_earth_origin is None
        self.omega_ecef_radps = np.array([0.0, 0.0, OMEGA_EARTH_RADPS if self.earth_rotation else 0.0])
        self.flat_earth_origin = None
        if flat_earth_origin is not None:
            lat0, lon0, h0 = (float(v) for v in flat_earth_origin)
            self.flat_earth_origin = (lat0, lon0, h0)
            self._r0 = ecef_from_geodetic(lat0, lon0, h0)
            self._c0 = dcm_ned_from_ecef(lat0, lon0)
            s = np.sin(lat0)
            w = np.sqrt(1.0 - WGS84_E2 * s * s)
            self._rn = WGS84_A_M / w                            # prime-vertical radius
            self._rm = WGS84_A_M * (1.0 - WGS84_E2) / w**3      # meridian radius

    @classmethod
    def flat_earth(cls, origin_lat_rad, origin_lon_rad, origin_alt_m, atmosphere, g_mps2=G0_MPS2,
                   wind_ned_mps=(0.0, 0.0, 0.0)):
        """Flat, non-rotating Earth with uniform gravity g along the origin's local down."""
        c0 = dcm_ned_from_ecef(origin_lat_rad, origin_lon_rad)
        g_ecef = c0.T @ np.array([0.0, 0.0, g_mps2])
        return cls(UniformGravity(g_ecef), atmosphere, wind_ned_mps, earth_rotation=False,
                   flat_earth_origin=(origin_lat_rad, origin_lon_rad, origin_alt_m))

    def local_frame(self, r_ecef_m):
        """(lat [rad], lon [rad], alt [m], C_ned_from_ecef) at points r (N, 3)."""
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        if self.flat_earth_origin is None:
            lat, lon, alt = geodetic_from_ecef(r)
            return lat, lon, alt, dcm_ned_from_ecef(lat, lon)
        lat0, lon0, h0 = self.flat_earth_origin
        d_ned = (r - self._r0) @ self._c0.T
        lat = lat0 + d_ned[:, 0] / (self._rm + h0)
        lon = lon0 + d_ned[:, 1] / ((self._rn + h0) * np.cos(lat0))
        alt = h0 - d_ned[:, 2]
        return lat, lon, alt, np.broadcast_to(self._c0, (r.shape[0], 3, 3)).copy()

    def sample(self, r_ecef_m):
        """Environment at points r_ecef_m (N, 3) or (3,) -> EnvSample with leading axis N."""
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        lat, lon, alt, c = self.local_frame(r)
        atm = self.atmosphere.sample(alt)
        grav = self.gravity.gravitation_ecef(r)
        gravity = self.gravity.gravity_ecef(r, self.omega_ecef_radps[2]) if self.earth_rotation else grav
        wind_ecef = np.einsum('nji,j->ni', c, self.wind_ned_mps)
        return EnvSample(lat, lon, alt, c, grav, gravity, atm.temperature_K, atm.pressure_Pa,
                         atm.density_kgpm3, atm.speed_of_sound_mps, atm.dynamic_viscosity_Pas, wind_ecef)
