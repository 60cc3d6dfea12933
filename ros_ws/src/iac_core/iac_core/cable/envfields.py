"""Environment fields at a cable's interpolation points, shared by the cable models.

Takes an EnvSample (one per point, or one for all) or an object with ``sample(r_ecef_m)`` and returns the arrays
the distributed loads need, checked for shape and finiteness.
"""
import math

import numpy as np

from ..constants import OMEGA_EARTH_RADPS
from ..errors import ConfigError, StateError


_add_reduce, _or_reduce = np.add.reduce, np.logical_or.reduce
OMEGA_ROTATING = np.array([0.0, 0.0, OMEGA_EARTH_RADPS])
OMEGA_ROTATING.setflags(write=False)
OMEGA_ZERO = np.zeros(3)
OMEGA_ZERO.setflags(write=False)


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


def fast_env_arrays(env, points_ecef_m: np.ndarray, omega_option=None, who: str = 'cable') -> tuple:
    """``env_arrays(env, points, omega_option)``, with a fast path (no copies, one finiteness test) for float64
    arrays of the right shapes; anything else (and any error) goes through ``env_arrays``."""
    if env is not None:
        sample = env.sample(points_ecef_m) if hasattr(env, 'sample') else env
        g = getattr(sample, 'gravity_ecef_mps2', None)
        rho = getattr(sample, 'density_kgpm3', None)
        wind = getattr(sample, 'wind_ecef_mps', None)
        n = points_ecef_m.shape[0]
        if (type(g) is np.ndarray and type(rho) is np.ndarray and type(wind) is np.ndarray
                and g.shape == (n, 3) and rho.shape == (n,) and wind.shape == (n, 3)
                and g.dtype == np.float64 and rho.dtype == np.float64 and wind.dtype == np.float64
                and g.flags.c_contiguous and wind.flags.c_contiguous and rho.flags.c_contiguous
                and math.isfinite(_add_reduce(g, None) + _add_reduce(rho, None) + _add_reduce(wind, None))):
            return g, rho, wind, _fast_omega(env, sample, g, omega_option)
    return env_arrays(env, points_ecef_m, omega_option, who)


def _fast_omega(env, sample, g, omega_option):
    """``omega_from_env(env, sample, omega_option)`` (read-only result), its inference from the sample
    (rotating iff gravity != gravitation somewhere) without the conversions for float64 arrays."""
    if omega_option is None and getattr(env, 'omega_ecef_radps', None) is None:
        gn = getattr(sample, 'gravitation_ecef_mps2', None)
        if type(gn) is np.ndarray and gn.shape == g.shape and gn.dtype == np.float64:
            return OMEGA_ROTATING if _or_reduce(np.abs(g - gn) > 0.0, None) else OMEGA_ZERO
    return omega_from_env(env, sample, omega_option)
