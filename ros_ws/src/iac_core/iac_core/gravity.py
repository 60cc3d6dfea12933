"""Gravity models. Every model gives the *gravitation* (mass attraction only) in ECEF;
``gravity_ecef`` adds the centrifugal acceleration of the rotating Earth, -omega x (omega x r).

Models: ``central`` (GM/r^2), ``j2`` (zonal J2 only), ``egm96`` (spherical harmonics to a chosen
degree/order, evaluated by :mod:`iac_core.egm96`), ``uniform`` (a constant vector, for verification).
All functions are vectorized over a leading axis: r_ecef_m has shape (..., 3).
Build one by name with :func:`make_gravity`.
"""
import os

import numpy as np

from .constants import EGM96_A_M, EGM96_GM_M3PS2, OMEGA_EARTH_RADPS
from .egm96 import SphericalHarmonics, read_coefficients
from .errors import ConfigError

#: The package's EGM96 coefficient file (degree/order 8, fully normalized, tide-free; header cites the source).
EGM96_DEG8_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'data', 'egm96_normalized_deg8.txt')
#: J2 = -sqrt(5) Cbar20 of EGM96 (shared/reference/README.md sec. 2).
EGM96_J2 = 1.0826266835531513e-3


def centrifugal_ecef(r_ecef_m, omega_radps=OMEGA_EARTH_RADPS):
    """Centrifugal acceleration -w x (w x r) for rotation w = (0, 0, omega) [m/s^2]."""
    r = np.asarray(r_ecef_m, dtype=float)
    w2 = omega_radps * omega_radps
    out = np.zeros_like(r)
    out[..., 0] = w2 * r[..., 0]
    out[..., 1] = w2 * r[..., 1]
    return out


class GravityModel:
    """Base class: subclasses implement ``gravitation_ecef``."""

    name = 'base'

    def gravitation_ecef(self, r_ecef_m):  # pragma: no cover - abstract
        raise NotImplementedError

    def gravity_ecef(self, r_ecef_m, omega_radps=OMEGA_EARTH_RADPS):
        """Gravitation plus centrifugal acceleration in the frame rotating at omega [m/s^2]."""
        return self.gravitation_ecef(r_ecef_m) + centrifugal_ecef(r_ecef_m, omega_radps)


class CentralGravity(GravityModel):
    """Point-mass gravitation a = -GM r / |r|^3."""

    name = 'central'

    def __init__(self, gm_m3ps2=EGM96_GM_M3PS2):
        if not (np.isfinite(gm_m3ps2) and gm_m3ps2 > 0):
            raise ConfigError(f'gravity.gm_m3ps2 must be > 0, got {gm_m3ps2!r}')
        self.gm_m3ps2 = float(gm_m3ps2)

    def gravitation_ecef(self, r_ecef_m):
        r = np.asarray(r_ecef_m, dtype=float)
        rn = np.linalg.norm(r, axis=-1, keepdims=True)
        return -self.gm_m3ps2 * r / rn**3


class UniformGravity(GravityModel):
    """A constant gravitation vector [m/s^2] in ECEF, the same everywhere (flat-Earth verification).

    In a uniform field there is no centrifugal term: ``gravity_ecef`` equals ``gravitation_ecef``
    (the flat-Earth environment does not rotate).
    """

    name = 'uniform'

    def __init__(self, g_ecef_mps2):
        g = np.asarray(g_ecef_mps2, dtype=float).reshape(3)
        if not np.all(np.isfinite(g)):
            raise ConfigError(f'gravity.g_ecef_mps2 must be finite, got {g_ecef_mps2!r}')
        self.g_ecef_mps2 = g

    def gravitation_ecef(self, r_ecef_m):
        r = np.asarray(r_ecef_m, dtype=float)
        return np.broadcast_to(self.g_ecef_mps2, r.shape).copy()

    def gravity_ecef(self, r_ecef_m, omega_radps=OMEGA_EARTH_RADPS):
        return self.gravitation_ecef(r_ecef_m)


class J2Gravity(GravityModel):
    """Central term plus the J2 zonal harmonic (Vallado 2013, eq. 8-28; Montenbruck & Gill 2000, sec. 3.2):

    ``a = -GM r / r^3 [1 + 3/2 J2 (R/r)^2 (1 - 5 z^2/r^2)]`` for x and y,
    ``a_z = -GM z / r^3 [1 + 3/2 J2 (R/r)^2 (3 - 5 z^2/r^2)]``.
    Defaults: EGM96 GM, a and J2 = -sqrt(5) Cbar20 (so it equals ``Egm96Gravity(degree=2, order=0)``).
    """

    name = 'j2'

    def __init__(self, gm_m3ps2=EGM96_GM_M3PS2, a_m=EGM96_A_M, j2=EGM96_J2):
        for key, val in (('gm_m3ps2', gm_m3ps2), ('a_m', a_m)):
            if not (np.isfinite(val) and val > 0):
                raise ConfigError(f'gravity.{key} must be > 0, got {val!r}')
        if not np.isfinite(j2):
            raise ConfigError(f'gravity.j2 must be finite, got {j2!r}')
        self.gm_m3ps2, self.a_m, self.j2 = float(gm_m3ps2), float(a_m), float(j2)

    def gravitation_ecef(self, r_ecef_m):
        r = np.asarray(r_ecef_m, dtype=float)
        r2 = np.sum(r * r, axis=-1, keepdims=True)
        rn = np.sqrt(r2)
        zz = r[..., 2:3] ** 2 / r2
        k = 1.5 * self.j2 * self.a_m**2 / r2
        fac = np.concatenate((np.broadcast_to(1.0 + k * (1.0 - 5.0 * zz), r[..., :2].shape),
                              1.0 + k * (3.0 - 5.0 * zz)), axis=-1)
        return -self.gm_m3ps2 * r / (r2 * rn) * fac


class Egm96Gravity(GravityModel):
    """EGM96 spherical-harmonic gravitation to ``degree`` / ``order`` (default 8/8).

    Coefficients: the package file ``data/egm96_normalized_deg8.txt`` (EGM96, Lemoine et al. 1998,
    NASA/TP-1998-206861; fully normalized, tide-free) or ``coeff_path``, a file of the same
    ``n m C S`` format to any degree. GM = 3.986004415e14 m^3/s^2, a = 6378136.3 m (EGM96's own
    constants; WGS84's GM belongs to the ellipsoid's normal gravity). Evaluation: normalized form of
    Montenbruck & Gill (2000) eq. 3.33 (see :mod:`iac_core.egm96`). ``degree=0`` is the central field.
    Cost at degree 8 (vectorized over points; loops over degree only): ~30 us for 1 point, ~130 us for 175 points
    (scripts/bench_core.py).
    """

    name = 'egm96'

    def __init__(self, degree=8, order=None, coeff_path=None, gm_m3ps2=EGM96_GM_M3PS2, a_m=EGM96_A_M):
        if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or degree < 0:
            raise ConfigError(f'gravity.degree must be an integer >= 0, got {degree!r}')
        if order is None:
            order = degree
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 0 <= order <= degree:
            raise ConfigError(f'gravity.order must be an integer in [0, degree={degree}], got {order!r}')
        path = EGM96_DEG8_PATH if coeff_path is None else os.fspath(coeff_path)
        self.degree, self.order, self.coeff_path = int(degree), int(order), path
        cbar, sbar = read_coefficients(path, self.degree, self.order)
        self.gm_m3ps2, self.a_m = float(gm_m3ps2), float(a_m)
        self._sh = SphericalHarmonics(cbar, sbar, self.gm_m3ps2, self.a_m)

    def gravitation_ecef(self, r_ecef_m):
        return self._sh.gravitation(r_ecef_m)


GRAVITY_MODELS = ('central', 'j2', 'egm96', 'uniform')


def make_gravity(model, degree=8, order=None, coeff_path=None, g_ecef_mps2=None):
    """Gravity model by name: ``central`` | ``j2`` | ``egm96`` (degree, order, coeff_path) |
    ``uniform`` (needs ``g_ecef_mps2``, the constant vector in ECEF)."""
    key = str(model).strip().lower() if isinstance(model, str) else model
    if key == 'central':
        return CentralGravity()
    if key == 'j2':
        return J2Gravity()
    if key == 'egm96':
        return Egm96Gravity(degree=degree, order=order, coeff_path=coeff_path)
    if key == 'uniform':
        if g_ecef_mps2 is None:
            raise ConfigError('gravity.g_ecef_mps2 is required for model "uniform" (3 finite numbers, ECEF m/s^2)')
        return UniformGravity(g_ecef_mps2)
    raise ConfigError(f'gravity.model must be one of {", ".join(GRAVITY_MODELS)}, got {model!r}')
