"""The environment every vehicle and every cable point flies in: one gravity model, one
atmosphere model, a constant wind, Earth rotation on/off, and an optional flat-Earth mode.

``Environment.sample(r_ecef_m)`` is the single entry point used by the vehicle dynamics, the cable
models and the environment node (which serves exactly this record over ROS).

Flat-Earth mode (verification): no rotation, uniform gravity g0 along the local down of an origin
point, and a *fixed* NED frame (the origin's) for every point; altitude is the origin height plus the
height along the origin's up axis; latitude/longitude are the origin's plus the tangent-plane
offsets divided by the WGS84 radii of curvature there.

Distributed runtime: a vehicle in another process gets ONE environment sample per macro step, at its
position, and integrates RK4 over 10-20 ms. ``Environment.sample_with_gradients`` adds the first
derivatives (gravity gradient tensor, altitude derivatives of the atmosphere) and
:class:`LinearizedEnvironment` evaluates the first-order Taylor expansion about that reference point, so
the error of the environment seen inside the macro step is O(|dr|^2) instead of O(|dr|).
"""
from dataclasses import dataclass

import numpy as np

from .atmosphere import AtmosphereModel
from .constants import G0_MPS2, OMEGA_EARTH_RADPS, WGS84_A_M, WGS84_E2
from .earth import dcm_ned_from_ecef, ecef_from_geodetic, geodetic_from_ecef
from .errors import ConfigError, RangeError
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


#: Central-difference step for the gravity gradient [m]. Truncation error ~ (h/r)^2 ~ 2.5e-12 relative for
#: h = 10 m at the Earth's surface (the shortest field wavelength at degree 8 is ~5000 km; at degree 360
#: ~110 km, still >> h); rounding error ~ eps |g| / h ~ 1e-16 s^-2, i.e. ~3e-11 of the gradient
#: (|dg/dr| ~ 2 GM/r^3 = 3.1e-6 s^-2). A 1 m step would have 10x the rounding error for no gain.
GRAVITY_GRADIENT_STEP_M = 10.0
#: Central-difference step for the altitude derivatives of the atmosphere [m]. The shortest scale is the
#: pressure scale height (>= ~5.5 km below 120 km): truncation ~ h^2/(6 H^2) ~ 5e-9 relative for h = 1 m,
#: rounding ~ eps H / h ~ 1e-12 relative. At a layer base (kink in T, USSA76 table node) the central
#: difference returns the mean of the two one-sided slopes; at the ends of the model's range
#: (-5 km, 1000 km) it becomes one-sided.
ATMOSPHERE_DERIVATIVE_STEP_M = 1.0


@dataclass(frozen=True)
class EnvGradients:
    """First derivatives of the environment at N points (SI).

    ``*_gradient_ecef_ps2[n, i, j] = d g_i / d r_j`` in ECEF [1/s^2]; ``d_X_d_alt_*`` are derivatives with
    respect to the height above the ellipsoid (the atmosphere's geometric altitude).
    """
    gravitation_gradient_ecef_ps2: np.ndarray   # (N, 3, 3)
    gravity_gradient_ecef_ps2: np.ndarray       # (N, 3, 3) gravitation + centrifugal
    d_temperature_d_alt_Kpm: np.ndarray         # (N,)
    d_pressure_d_alt_Papm: np.ndarray           # (N,)
    d_density_d_alt_kgpm4: np.ndarray           # (N,)
    d_speed_of_sound_d_alt_ps: np.ndarray       # (N,)
    d_dynamic_viscosity_d_alt_Paspm: np.ndarray  # (N,)

    def __len__(self):
        return int(self.d_temperature_d_alt_Kpm.shape[0])

    def point(self, i):
        """The i-th point as an EnvGradients of length 1."""
        return EnvGradients(*(np.asarray(getattr(self, f))[i:i + 1] for f in self.__dataclass_fields__))


_ATM_FIELDS = ('temperature_K', 'pressure_Pa', 'density_kgpm3', 'speed_of_sound_mps', 'dynamic_viscosity_Pas')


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

    def sample_with_gradients(self, r_ecef_m):
        """(EnvSample, EnvGradients) at points r_ecef_m (N, 3) or (3,).

        Gravity gradient: central differences of the gravity model with step
        ``GRAVITY_GRADIENT_STEP_M`` along each ECEF axis (one vectorized call for the 6N points); the
        centrifugal part is added analytically (d/dr of -w x (w x r) = diag(w^2, w^2, 0)).
        Atmosphere: central differences in altitude with step ``ATMOSPHERE_DERIVATIVE_STEP_M``, one-sided
        where a step would leave the model's range (``z_min_m``/``z_max_m`` of the model, if it has them).
        """
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        smp = self.sample(r)
        n = r.shape[0]
        h = GRAVITY_GRADIENT_STEP_M
        steps = np.concatenate((np.eye(3) * h, -np.eye(3) * h))               # (6, 3)
        pts = (r[:, None, :] + steps[None, :, :]).reshape(-1, 3)
        gp = self.gravity.gravitation_ecef(pts).reshape(n, 6, 3)
        # column j of the Jacobian: (g(r + h e_j) - g(r - h e_j)) / 2h  -> G[n, i, j]
        grad = np.transpose((gp[:, :3, :] - gp[:, 3:, :]) / (2.0 * h), (0, 2, 1))
        w2 = self.omega_ecef_radps[2] ** 2 if self.earth_rotation else 0.0
        grad_g = grad + np.diag([w2, w2, 0.0])[None, :, :]
        alt = smp.alt_m
        dz = ATMOSPHERE_DERIVATIVE_STEP_M
        lo_lim = getattr(self.atmosphere, 'z_min_m', -np.inf)
        hi_lim = getattr(self.atmosphere, 'z_max_m', np.inf)
        z_lo = np.maximum(alt - dz, lo_lim)
        z_hi = np.minimum(alt + dz, hi_lim)
        atm = self.atmosphere.sample(np.concatenate((z_lo, z_hi)))
        span = z_hi - z_lo
        ders = [(getattr(atm, f)[n:] - getattr(atm, f)[:n]) / span for f in _ATM_FIELDS]
        return smp, EnvGradients(grad, grad_g, *ders)


class LinearizedEnvironment:
    """First-order Taylor expansion of an Environment about one reference point (distributed runtime).

    ``sample(r)`` returns an EnvSample at points r (M, 3) with

    * ``gravitation(r) = g0 + G0 (r - r_ref)``, ``gravity(r) = gg0 + Gg0 (r - r_ref)``;
    * altitude ``alt = alt_ref - [C_ref (r - r_ref)]_down`` (the local NED down axis of the reference);
      latitude/longitude ``lat_ref + dn/(R_M + h)``, ``lon_ref + de/((R_N + h) cos lat_ref)``;
    * each atmosphere quantity ``X = X_ref + dX/dalt (alt - alt_ref)``;
    * wind and the NED dcm held at the reference values.

    The error against the full Environment is O(|r - r_ref|^2) (second-order small: the curvature of the
    ellipsoid, of the gravity field and of the atmosphere's profile); tested in test_environment.py.
    Displacements beyond ``max_displacement_m`` raise RangeError: the expansion is for one macro step.
    """

    flat_earth_origin = None

    def __init__(self, sample, gradients, r_ref_ecef_m, omega_ecef_radps, earth_rotation=None,
                 max_displacement_m=10000.0):
        if len(sample) != 1 or len(gradients) != 1:
            raise ConfigError(f'LinearizedEnvironment needs a sample and gradients of length 1, got '
                              f'{len(sample)} and {len(gradients)} (use .point(i))')
        r_ref = np.asarray(r_ref_ecef_m, dtype=float).reshape(-1)
        if r_ref.shape != (3,) or not np.all(np.isfinite(r_ref)):
            raise ConfigError(f'LinearizedEnvironment.r_ref_ecef_m must be 3 finite numbers, got {r_ref_ecef_m!r}')
        w = np.asarray(omega_ecef_radps, dtype=float).reshape(-1)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise ConfigError(f'LinearizedEnvironment.omega_ecef_radps must be 3 finite numbers, got '
                              f'{omega_ecef_radps!r}')
        if not (np.isfinite(max_displacement_m) and max_displacement_m > 0):
            raise ConfigError(f'LinearizedEnvironment.max_displacement_m must be > 0, got {max_displacement_m!r}')
        self.ref = sample
        self.gradients = gradients
        self.r_ref_ecef_m = r_ref
        self.omega_ecef_radps = w
        self.earth_rotation = bool(np.any(w != 0.0)) if earth_rotation is None else bool(earth_rotation)
        self.max_displacement_m = float(max_displacement_m)
        self._c = np.asarray(sample.dcm_ned_from_ecef, dtype=float)[0]
        lat0 = float(sample.lat_rad[0])
        h0 = float(sample.alt_m[0])
        s = np.sin(lat0)
        wq = np.sqrt(1.0 - WGS84_E2 * s * s)
        self._rm = WGS84_A_M * (1.0 - WGS84_E2) / wq**3 + h0
        self._rn = (WGS84_A_M / wq + h0) * np.cos(lat0)

    def _displacement(self, r_ecef_m):
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        d = r - self.r_ref_ecef_m
        dist = np.linalg.norm(d, axis=1)
        if not np.all(dist <= self.max_displacement_m):
            bad = float(dist[~(dist <= self.max_displacement_m)][0])
            raise RangeError(f'LinearizedEnvironment: |r - r_ref| = {bad!r} m outside the allowed range '
                             f'[0, {self.max_displacement_m}] m')
        return d

    def local_frame(self, r_ecef_m):
        """(lat [rad], lon [rad], alt [m], C_ned_from_ecef) at points r (M, 3), linearized."""
        d = self._displacement(r_ecef_m)
        d_ned = d @ self._c.T
        lat = self.ref.lat_rad[0] + d_ned[:, 0] / self._rm
        lon = self.ref.lon_rad[0] + d_ned[:, 1] / self._rn
        alt = self.ref.alt_m[0] - d_ned[:, 2]
        return lat, lon, alt, np.broadcast_to(self._c, (d.shape[0], 3, 3)).copy()

    def sample(self, r_ecef_m):
        """EnvSample at points r_ecef_m (M, 3) or (3,) from the first-order expansion."""
        d = self._displacement(r_ecef_m)
        lat, lon, alt, c = self.local_frame(r_ecef_m)
        m = d.shape[0]
        g = self.gradients
        ref = self.ref
        grav = ref.gravitation_ecef_mps2[0] + d @ g.gravitation_gradient_ecef_ps2[0].T
        gravity = ref.gravity_ecef_mps2[0] + d @ g.gravity_gradient_ecef_ps2[0].T
        dalt = alt - ref.alt_m[0]
        atm = [getattr(ref, f)[0] + getattr(g, gf)[0] * dalt for f, gf in zip(
            _ATM_FIELDS, ('d_temperature_d_alt_Kpm', 'd_pressure_d_alt_Papm', 'd_density_d_alt_kgpm4',
                          'd_speed_of_sound_d_alt_ps', 'd_dynamic_viscosity_d_alt_Paspm'))]
        wind = np.broadcast_to(ref.wind_ecef_mps[0], (m, 3)).copy()
        return EnvSample(lat, lon, alt, c, grav, gravity, *atm, wind)
