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

The environment protocol (what ``dynamics`` and the cable models call): ``sample(r_ecef_m) -> EnvSample``,
``omega_ecef_radps`` and ``flat_earth_origin``; any object with these stands in for an Environment. Optional
fast path for one point on Python floats, same numbers as ``sample`` (``LinearizedEnvironment`` has it; without
it the callers take one ``sample`` per evaluation):

* ``point_values(r) -> (density, speed of sound, wind (3), C_ned_from_ecef rows, gravity (3))`` (the
  integrators' per-stage environment, ``dynamics``);
* ``output_values(r) -> (lat, lon, alt, density, speed of sound, wind (3), C_ned_from_ecef rows, gravity (3))``
  (``dynamics.vehicle_outputs``).
"""
import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .atmosphere import AtmosphereModel
from .constants import G0_MPS2, OMEGA_EARTH_RADPS, WGS84_A_M, WGS84_E2
from .earth import dcm_ned_from_ecef, ecef_from_geodetic, geodetic_from_ecef
from .errors import ConfigError, RangeError
from .gravity import GravityModel, UniformGravity, centrifugal_ecef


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
        """The i-th point as an EnvSample of length 1 (a sample of one point is its own point 0)."""
        return _point_of(self, i)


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
_STEPS_CACHE: dict = {}


def _gradient_steps(h):
    """The 6 displacements +h e_j, -h e_j (6, 3) of the central differences (built once per step size)."""
    steps = _STEPS_CACHE.get(h)
    if steps is None:
        steps = _STEPS_CACHE[h] = np.concatenate((np.eye(3) * h, -np.eye(3) * h))
    return steps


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
        """The i-th point as an EnvGradients of length 1 (gradients of one point are their own point 0)."""
        return _point_of(self, i)


def _point_of(record, i):
    """The i-th point of an EnvSample / EnvGradients as a record of length 1 (views of its arrays)."""
    names = record.__dataclass_fields__
    if i == 0 and all(type(getattr(record, f)) is np.ndarray and getattr(record, f).shape[:1] == (1,) for f in names):
        return record               # frozen record of one point: slicing would give views of the same data
    return type(record)(*(np.asarray(getattr(record, f))[i:i + 1] for f in names))


_ATM_FIELDS = ('temperature_K', 'pressure_Pa', 'density_kgpm3', 'speed_of_sound_mps', 'dynamic_viscosity_Pas')


class Environment:
    """Gravity + atmosphere + wind over a rotating (or flat) Earth."""

    def __init__(self, gravity: GravityModel, atmosphere: AtmosphereModel, wind_ned_mps: Any = (0.0, 0.0, 0.0),
                 earth_rotation: bool = True, flat_earth_origin: Any = None, turbulence: Any = None):
        wind = np.asarray(wind_ned_mps, dtype=float).reshape(-1)
        if wind.shape != (3,) or not np.all(np.isfinite(wind)):
            raise ConfigError(f'environment.wind_ned_mps must be 3 finite numbers, got {wind_ned_mps!r}')
        self.gravity = gravity
        self.atmosphere = atmosphere
        self.wind_ned_mps = wind
        # turbulence: an iac_core.turbulence.TurbulenceField (a pure function of (t, r)) added to the wind, or None.
        # The environment is sampled at its time t_s (0 unless made by at(t_s)): the environment node serves the
        # field at t_k to the vehicles and the cable points alike.
        self.turbulence = turbulence
        self.t_s = 0.0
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

    def at(self, t_s: float) -> 'Environment':
        """This environment at sim time t_s [s] (what ``sample`` adds of the turbulence field); without turbulence
        the environment does not depend on time and ``at`` returns it unchanged."""
        if self.turbulence is None:
            return self
        env = copy.copy(self)
        env.t_s = float(t_s)
        return env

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

    def _gravity(self, r, grav):
        """Gravity (gravitation + centrifugal) at r (N, 3) given the gravitation there."""
        if not self.earth_rotation:
            return grav
        if type(self.gravity).gravity_ecef is GravityModel.gravity_ecef:      # the base-class sum: reuse grav
            return grav + centrifugal_ecef(r, self.omega_ecef_radps[2])
        return self.gravity.gravity_ecef(r, self.omega_ecef_radps[2])

    def _assemble(self, r, frame, grav, atm, n):
        """EnvSample from the local frame, the gravitation and an atmosphere sample whose first n entries are r's."""
        lat, lon, alt, c = frame
        if self.wind_ned_mps.any():
            wind_ecef = np.matmul(self.wind_ned_mps, c)          # C^T w per point: sum_j w_j C[n, j, i]
        else:
            wind_ecef = np.zeros((r.shape[0], 3))
        if self.turbulence is not None:
            wind_ecef = wind_ecef + self.turbulence.velocity_ecef_mps(self.t_s, r, alt)
        fields = [getattr(atm, f) for f in _ATM_FIELDS]
        if fields[0].shape[0] != n:
            fields = [v[:n] for v in fields]
        return EnvSample(lat, lon, alt, c, grav, self._gravity(r, grav), *fields, wind_ecef)

    def sample(self, r_ecef_m):
        """Environment at points r_ecef_m (N, 3) or (3,) -> EnvSample with leading axis N."""
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        frame = self.local_frame(r)
        atm = self.atmosphere.sample(frame[2])          # first: its RangeError is the message for a bad point
        return self._assemble(r, frame, self.gravity.gravitation_ecef(r), atm, r.shape[0])

    def sample_with_gradients(self, r_ecef_m, gradient_points=None):
        """(EnvSample, EnvGradients) at points r_ecef_m (N, 3) or (3,).

        Gravity gradient: central differences of the gravity model with step
        ``GRAVITY_GRADIENT_STEP_M`` along each ECEF axis; the centrifugal part is added analytically
        (d/dr of -w x (w x r) = diag(w^2, w^2, 0)).
        Atmosphere: central differences in altitude with step ``ATMOSPHERE_DERIVATIVE_STEP_M``, one-sided
        where a step would leave the model's range (``z_min_m``/``z_max_m`` of the model, if it has them).
        ``gradient_points``: indices (or a boolean mask of length N) of the points whose gradients are needed;
        None: every point. The EnvGradients still has N entries; the other points' are NaN and cost nothing, the
        listed points' equal those of a call without ``gradient_points``.
        Cost: one vectorized gravitation call for the N + 6M points (r and the 6 perturbations of each of the M
        gradient points) and one atmosphere call for the N + 2M altitudes; each point's values do not depend on the
        batch, so the EnvSample equals ``sample(r)``.
        """
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        n = r.shape[0]
        sel = None if gradient_points is None else _point_indices(gradient_points, n)
        frame = self.local_frame(r)
        alt = frame[2]
        alt_g = alt if sel is None else alt[sel]
        m = alt_g.shape[0]
        dz = ATMOSPHERE_DERIVATIVE_STEP_M
        lo_lim = getattr(self.atmosphere, 'z_min_m', -np.inf)
        hi_lim = getattr(self.atmosphere, 'z_max_m', np.inf)
        z_lo = np.maximum(alt_g - dz, lo_lim)
        z_hi = np.minimum(alt_g + dz, hi_lim)
        atm = self.atmosphere.sample(np.concatenate((alt, z_lo, z_hi)))     # (RangeError first, as in sample)
        span = z_hi - z_lo
        fields = np.stack([getattr(atm, f) for f in _ATM_FIELDS])             # (5, N + 2M)
        ders = (fields[:, n + m:] - fields[:, n:n + m]) / span
        h = GRAVITY_GRADIENT_STEP_M
        steps = _gradient_steps(h)                                              # (6, 3)
        r_g = r if sel is None else r[sel]
        pts = np.concatenate((r, (r_g[:, None, :] + steps[None, :, :]).reshape(-1, 3)))
        g_all = self.gravity.gravitation_ecef(pts)
        grav = g_all[:n]
        gp = g_all[n:].reshape(m, 6, 3)
        # column j of the Jacobian: (g(r + h e_j) - g(r - h e_j)) / 2h  -> G[n, i, j]
        grad = np.transpose((gp[:, :3, :] - gp[:, 3:, :]) / (2.0 * h), (0, 2, 1))
        w2 = self.omega_ecef_radps[2] ** 2 if self.earth_rotation else 0.0
        grad_g = grad + np.diag([w2, w2, 0.0])[None, :, :]
        if sel is not None:                             # N entries, NaN where no gradient was asked for
            full = np.full((2, n, 3, 3), np.nan)
            full[0, sel], full[1, sel] = grad, grad_g
            grad, grad_g = full[0], full[1]
            d_full = np.full((len(_ATM_FIELDS), n), np.nan)
            d_full[:, sel] = ders
            ders = d_full
        return self._assemble(r, frame, grav, atm, n), EnvGradients(grad, grad_g, *ders)


def _point_indices(points, n):
    """Indices (or a boolean mask of length n) -> integer index array into n points (ConfigError otherwise)."""
    p = np.asarray(points)
    if p.dtype == bool:
        if p.shape != (n,):
            raise ConfigError(f'gradient_points: a boolean mask must have {n} entries, got shape {p.shape}')
        return np.flatnonzero(p)
    if p.size == 0:
        return np.zeros(0, dtype=np.intp)
    if p.dtype.kind not in 'iu':
        raise ConfigError(f'gradient_points must be point indices or a boolean mask, got {points!r}')
    p = p.astype(np.intp).reshape(-1)
    if p.min() < 0 or p.max() >= n:
        raise ConfigError(f'gradient_points must be indices in [0, {n}), got {p.tolist()}')
    return p


#: Order of the scalar outputs of the first-order expansion (LinearizedEnvironment): geodetic lat, lon, alt,
#: gravitation (3), gravity (3), then the atmosphere fields of ``_ATM_FIELDS``.
_LIN_LAT, _LIN_LON, _LIN_ALT, _LIN_GRAV, _LIN_GRAVITY, _LIN_ATM = 0, 1, 2, 3, 6, 9
_LIN_SIZE = 14
_ATM_GRADIENT_FIELDS = ('d_temperature_d_alt_Kpm', 'd_pressure_d_alt_Papm', 'd_density_d_alt_kgpm4',
                        'd_speed_of_sound_d_alt_ps', 'd_dynamic_viscosity_d_alt_Paspm')


def _finite3(value):
    """value as a float array of shape (3,) if it is 3 finite numbers, else None."""
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.shape != (3,):
        return None
    return a if all(map(math.isfinite, a.tolist())) else None


class LinearizedEnvironment:
    """First-order Taylor expansion of an Environment about one reference point (distributed runtime).

    ``sample(r)`` returns an EnvSample at points r (M, 3) with

    * ``gravitation(r) = g0 + G0 (r - r_ref)``, ``gravity(r) = gg0 + Gg0 (r - r_ref)``;
    * altitude ``alt = alt_ref - [C_ref (r - r_ref)]_down`` (the local NED down axis of the reference);
      latitude/longitude ``lat_ref + dn/(R_M + h)``, ``lon_ref + de/((R_N + h) cos lat_ref)``;
    * each atmosphere quantity ``X = X_ref + dX/dalt (alt - alt_ref)``;
    * wind and the NED dcm held at the reference values.

    All of these are affine in ``d = r - r_ref``: the constructor folds them into one table,
    ``X_k(r) = X_k,ref + (J_0k d_0 + J_1k d_1 + J_2k d_2)`` for the 14 scalar outputs (lat, lon, alt, gravitation,
    gravity, the 5 atmosphere fields), which ``sample`` evaluates elementwise (and, for one point, on Python
    floats with the same operations in the same order, so both give identical numbers).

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
        r_ref = _finite3(r_ref_ecef_m)
        if r_ref is None:
            raise ConfigError(f'LinearizedEnvironment.r_ref_ecef_m must be 3 finite numbers, got {r_ref_ecef_m!r}')
        w = _finite3(omega_ecef_radps)
        if w is None:
            raise ConfigError(f'LinearizedEnvironment.omega_ecef_radps must be 3 finite numbers, got '
                              f'{omega_ecef_radps!r}')
        if not (np.isfinite(max_displacement_m) and max_displacement_m > 0):
            raise ConfigError(f'LinearizedEnvironment.max_displacement_m must be > 0, got {max_displacement_m!r}')
        self.ref = sample
        self.gradients = gradients
        self.r_ref_ecef_m = r_ref
        self.omega_ecef_radps = w
        wl = w.tolist()
        self.earth_rotation = (wl[0] != 0.0 or wl[1] != 0.0 or wl[2] != 0.0) if earth_rotation is None \
            else bool(earth_rotation)
        self.max_displacement_m = float(max_displacement_m)
        cl = np.asarray(sample.dcm_ned_from_ecef, dtype=float).reshape(3, 3).tolist()
        lat0 = float(sample.lat_rad[0])
        h0 = float(sample.alt_m[0])
        s = math.sin(lat0)
        wq = math.sqrt(1.0 - WGS84_E2 * s * s)
        self._rm = rm = WGS84_A_M * (1.0 - WGS84_E2) / wq**3 + h0
        self._rn = rn = (WGS84_A_M / wq + h0) * math.cos(lat0)
        g = gradients
        # base[k] = X_k,ref (column order _LIN_*); jac[j][k] = d X_k / d r_j; built on Python floats (the one-point
        # path and dynamics' per-stage evaluation use these lists), the arrays of the vectorized path from them on
        # first use (_arrays)
        base = [lat0, float(sample.lon_rad[0]), h0]
        base += np.asarray(sample.gravitation_ecef_mps2, dtype=float).reshape(3).tolist()
        base += np.asarray(sample.gravity_ecef_mps2, dtype=float).reshape(3).tolist()
        base += [float(getattr(sample, f)[0]) for f in _ATM_FIELDS]
        d_alt = [float(getattr(g, f)[0]) for f in _ATM_GRADIENT_FIELDS]
        gr = np.asarray(g.gravitation_gradient_ecef_ps2, dtype=float).reshape(3, 3).tolist()
        gg = np.asarray(g.gravity_gradient_ecef_ps2, dtype=float).reshape(3, 3).tolist()
        jac = []
        for j in range(3):
            down = -cl[2][j]
            jac.append([cl[0][j] / rm,                 # d lat = d_north / (R_M + h)
                        cl[1][j] / rn,                 # d lon = d_east / ((R_N + h) cos lat)
                        down,                          # d alt = -d_down
                        gr[0][j], gr[1][j], gr[2][j], gg[0][j], gg[1][j], gg[2][j]]
                       + [down * da for da in d_alt])
        self._base_l, self._jac_l = base, jac
        # (X_ref, dX/dr_0, dX/dr_1, dX/dr_2) of density, speed of sound and the gravity components (point_values)
        self._pv = tuple((base[k], jac[0][k], jac[1][k], jac[2][k]) for k in (
            _LIN_ATM + 2, _LIN_ATM + 3, _LIN_GRAVITY, _LIN_GRAVITY + 1, _LIN_GRAVITY + 2))
        self._r_ref_l = r_ref.tolist()
        self._c_rows = cl
        self._wind_l = np.asarray(sample.wind_ecef_mps, dtype=float).reshape(3).tolist()
        self._array_cache = None

    def _arrays(self):
        """(base (14,), jac (3, 14), C_ned_from_ecef (3, 3), wind (1, 3)) as arrays for the vectorized path, built
        from the float tables on first use (the per-stage and output paths of ``dynamics`` need none of them)."""
        a = self._array_cache
        if a is None:
            a = self._array_cache = (np.array(self._base_l), np.array(self._jac_l), np.array(self._c_rows),
                                     np.array([self._wind_l]))
        return a

    def _distance_error(self, bad):
        return RangeError(f'LinearizedEnvironment: |r - r_ref| = {float(bad)!r} m outside the allowed range '
                          f'[0, {self.max_displacement_m}] m')

    def _displacement(self, r_ecef_m):
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        d = r - self.r_ref_ecef_m
        dist = np.linalg.norm(d, axis=1)
        if not np.all(dist <= self.max_displacement_m):
            raise self._distance_error(dist[~(dist <= self.max_displacement_m)][0])
        return d

    def _expand(self, r_ecef_m):
        """The 14 expanded outputs at points r -> array (M, 14) (column order ``_LIN_*``)."""
        r = np.asarray(r_ecef_m, dtype=float)
        if r.shape == (3,) or r.shape == (1, 3):           # one point: Python floats, same operations
            rr = self._r_ref_l
            x, y, z = r.reshape(3).tolist()
            d0, d1, d2 = x - rr[0], y - rr[1], z - rr[2]
            dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            if not dist <= self.max_displacement_m:
                raise self._distance_error(dist)
            j0, j1, j2 = self._jac_l
            return np.array([[b + (a0 * d0 + a1 * d1 + a2 * d2)
                              for b, a0, a1, a2 in zip(self._base_l, j0, j1, j2)]])
        d = self._displacement(r)
        base, j = self._arrays()[:2]
        return base + (d[:, 0:1] * j[0] + d[:, 1:2] * j[1] + d[:, 2:3] * j[2])

    def point_values(self, r):
        """(density, speed of sound, wind (3), dcm rows (3x3), gravity (3)) at one point r (3 floats) as Python
        floats: the per-stage environment of ``dynamics`` (same expansion and operations as ``sample``)."""
        rr = self._r_ref_l
        d0, d1, d2 = r[0] - rr[0], r[1] - rr[1], r[2] - rr[2]
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not dist <= self.max_displacement_m:
            raise self._distance_error(dist)
        (b, a0, a1, a2), (c, e0, e1, e2), (g0, h0, h1, h2), (g1, i0, i1, i2), (g2, k0, k1, k2) = self._pv
        return (b + (a0 * d0 + a1 * d1 + a2 * d2), c + (e0 * d0 + e1 * d1 + e2 * d2), self._wind_l, self._c_rows,
                (g0 + (h0 * d0 + h1 * d1 + h2 * d2), g1 + (i0 * d0 + i1 * d1 + i2 * d2),
                 g2 + (k0 * d0 + k1 * d1 + k2 * d2)))

    def output_values(self, r):
        """(lat, lon, alt, density, speed of sound, wind (3), dcm rows (3x3), gravity (3)) at one point r (3 floats)
        as Python floats: what ``dynamics.vehicle_outputs`` reads (same expansion and operations as ``sample``)."""
        rr = self._r_ref_l
        d0, d1, d2 = r[0] - rr[0], r[1] - rr[1], r[2] - rr[2]
        dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not dist <= self.max_displacement_m:
            raise self._distance_error(dist)
        j0, j1, j2 = self._jac_l
        v = [b + (a0 * d0 + a1 * d1 + a2 * d2) for b, a0, a1, a2 in zip(self._base_l, j0, j1, j2)]
        return (v[_LIN_LAT], v[_LIN_LON], v[_LIN_ALT], v[_LIN_ATM + 2], v[_LIN_ATM + 3], self._wind_l, self._c_rows,
                v[_LIN_GRAVITY:_LIN_GRAVITY + 3])

    def local_frame(self, r_ecef_m):
        """(lat [rad], lon [rad], alt [m], C_ned_from_ecef) at points r (M, 3), linearized."""
        out = self._expand(r_ecef_m)
        return (out[:, _LIN_LAT], out[:, _LIN_LON], out[:, _LIN_ALT],
                self._arrays()[2][None, :, :].repeat(out.shape[0], axis=0))

    def sample(self, r_ecef_m):
        """EnvSample at points r_ecef_m (M, 3) or (3,) from the first-order expansion."""
        out = self._expand(r_ecef_m)
        m = out.shape[0]
        _, _, c, wind = self._arrays()
        return EnvSample(out[:, _LIN_LAT], out[:, _LIN_LON], out[:, _LIN_ALT],
                         c[None, :, :].repeat(m, axis=0), out[:, _LIN_GRAV:_LIN_GRAV + 3],
                         out[:, _LIN_GRAVITY:_LIN_GRAVITY + 3], out[:, _LIN_ATM], out[:, _LIN_ATM + 1],
                         out[:, _LIN_ATM + 2], out[:, _LIN_ATM + 3], out[:, _LIN_ATM + 4],
                         wind.repeat(m, axis=0))
