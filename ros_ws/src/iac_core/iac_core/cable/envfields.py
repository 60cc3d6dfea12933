"""Environment fields at a cable's interpolation points, shared by the cable models.

Takes an EnvSample (one per point, or one for all) or an object with ``sample(r_ecef_m)`` and returns the arrays
the distributed loads need, checked for shape and finiteness.
"""
import math

import numpy as np

from ..constants import OMEGA_EARTH_RADPS
from ..errors import ConfigError, StateError


def _finite(a):
    return math.isfinite(float(np.sum(a)))



def omega_from_env(env, sample, omega_option=None):
    """Earth rotation vector [rad/s, ECEF] for the Coriolis term of cable nodes.

    Order: ``env.omega_ecef_radps`` (an Environment), the explicit option, else inferred from the
    sample: a centrifugal part (gravity != gravitation) means a rotating Earth (w = (0, 0, OMEGA_EARTH))."""
    w = getattr(env, 'omega_ecef_radps', None)
    if w is not None:
        return np.asarray(w, dtype=float).reshape(3)
    if omega_option is not None:
        return np.asarray(omega_option, dtype=float).reshape(3)
    cf = np.asarray(sample.gravity_ecef_mps2) - np.asarray(sample.gravitation_ecef_mps2)
    return np.array([0.0, 0.0, OMEGA_EARTH_RADPS if np.any(np.abs(cf) > 0.0) else 0.0])


def env_arrays(env, points_ecef_m, omega_option=None, who='cable'):
    """(gravity (n,3), density (n,), wind (n,3), omega (3,)) for n points from an EnvSample (length n or 1)
    or an object with ``sample(r)``; raises StateError on non-finite values."""
    n = points_ecef_m.shape[0]
    if env is None:
        raise ConfigError(f'{who} env must be an EnvSample or an object with sample(r_ecef_m), got None')
    sample = env.sample(points_ecef_m) if hasattr(env, 'sample') else env
    try:
        g = np.asarray(sample.gravity_ecef_mps2, dtype=float).reshape(-1, 3)
        rho = np.asarray(sample.density_kgpm3, dtype=float).reshape(-1)
        wind = np.asarray(sample.wind_ecef_mps, dtype=float).reshape(-1, 3)
    except AttributeError as exc:
        raise ConfigError(f'{who} env must be an EnvSample or have sample(r): {exc}') from None
    out = []
    for name, a, shape in (('gravity_ecef_mps2', g, (n, 3)), ('density_kgpm3', rho, (n,)),
                           ('wind_ecef_mps', wind, (n, 3))):
        if a.shape[0] == 1 and n != 1:
            a = np.broadcast_to(a, shape)
        if a.shape != shape:
            raise ConfigError(f'{who} env.{name} has {a.shape[0]} points, expected 1 or {n} '
                              '(one per interpolation point)')
        if not _finite(a):
            raise StateError(f'{who} env.{name} is not finite')
        out.append(np.ascontiguousarray(a))
    out.append(omega_from_env(env, sample, omega_option))
    return tuple(out)
