"""Gravity models. Every model gives the *gravitation* (mass attraction only) in ECEF;
``gravity_ecef`` adds the centrifugal acceleration of the rotating Earth, -omega x (omega x r).

Models: ``central`` (GM/r^2), ``j2`` (zonal J2 only), ``egm96`` (spherical harmonics to a chosen
degree/order, added by the EGM96 module), ``uniform`` (a constant vector, for verification).
All functions are vectorized over a leading axis: r_ecef_m has shape (..., 3).
"""
import numpy as np

from .constants import EGM96_GM_M3PS2, OMEGA_EARTH_RADPS
from .errors import ConfigError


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
