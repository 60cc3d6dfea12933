"""Atmosphere models: the sample record, a constant atmosphere (verification), and the
U.S. Standard Atmosphere 1976 (:class:`Ussa76`, -5 km to 1000 km geometric altitude).

All models are vectorized over geometric altitude ``alt_m`` (scalar or array); build one by name with
:func:`make_atmosphere`.
"""
import math
import os
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError, RangeError

GAMMA_AIR = 1.40
R_AIR_JPKGK = 8.31432e3 / 28.9644          # USSA76 R*/M0 = 287.0531 J/(kg K)
SUTHERLAND_BETA = 1.458e-6                  # kg/(m s K^0.5)
SUTHERLAND_S_K = 110.4


@dataclass(frozen=True)
class AtmosphereSample:
    """Atmospheric state at one or many points (arrays of equal shape, SI)."""
    temperature_K: np.ndarray
    pressure_Pa: np.ndarray
    density_kgpm3: np.ndarray
    speed_of_sound_mps: np.ndarray
    dynamic_viscosity_Pas: np.ndarray


class AtmosphereModel:
    name = 'base'

    def sample(self, alt_m):  # pragma: no cover - abstract
        raise NotImplementedError


class ConstantAtmosphere(AtmosphereModel):
    """The same air everywhere: given density, temperature and pressure. Speed of sound
    a = sqrt(gamma R T) and Sutherland viscosity follow from T (USSA76 constants)."""

    name = 'constant'

    def __init__(self, density_kgpm3=1.225, temperature_K=288.15, pressure_Pa=101325.0):
        for key, val in (('density_kgpm3', density_kgpm3), ('temperature_K', temperature_K),
                         ('pressure_Pa', pressure_Pa)):
            if not (np.isfinite(val) and val >= 0.0):
                raise ConfigError(f'atmosphere.{key} must be finite and >= 0, got {val!r}')
        if temperature_K <= 0.0:
            raise ConfigError(f'atmosphere.temperature_K must be > 0, got {temperature_K!r}')
        self.density_kgpm3 = float(density_kgpm3)
        self.temperature_K = float(temperature_K)
        self.pressure_Pa = float(pressure_Pa)
        self._a = float(np.sqrt(GAMMA_AIR * R_AIR_JPKGK * temperature_K))
        self._mu = float(SUTHERLAND_BETA * temperature_K**1.5 / (temperature_K + SUTHERLAND_S_K))

    def sample(self, alt_m):
        shape = np.shape(alt_m)
        full = lambda v: np.full(shape, v, dtype=float)  # noqa: E731
        return AtmosphereSample(full(self.temperature_K), full(self.pressure_Pa), full(self.density_kgpm3),
                                full(self._a), full(self._mu))


# ---------------------------------------------------------------------------------------------------------
# U.S. Standard Atmosphere 1976 (COESA 1976, NOAA-S/T 76-1562). Equation numbers refer to that document.
# ---------------------------------------------------------------------------------------------------------
USSA76_R_STAR = 8.31432e3          # J/(kmol K), eq. (2) constants
USSA76_M0 = 28.9644                # kg/kmol, sea-level mean molecular weight
USSA76_G0 = 9.80665                # m/s^2
USSA76_R0_M = 6356766.0            # effective Earth radius for geopotential altitude, m
USSA76_P0_PA = 101325.0
USSA76_T0_K = 288.15
USSA76_Z_MIN_M = -5000.0
USSA76_Z_MAX_M = 1000000.0
USSA76_Z_86_M = 86000.0

# Table 4: base geopotential altitude H_b [m'], molecular-scale temperature gradient L_M,b [K/m'].
_H_B = np.array([0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0])
_L_B = np.array([-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3])
_GMR = USSA76_G0 * USSA76_M0 / USSA76_R_STAR          # g0 M0 / R* = 0.034163195 K/m'


def _layer_bases():
    """T_M,b and p_b of each layer from T0, p0 and eqs. (23), (33a), (33b) (the standard's own recursion)."""
    t_b, p_b = [USSA76_T0_K], [USSA76_P0_PA]
    for b in range(len(_H_B) - 1):
        dh = _H_B[b + 1] - _H_B[b]
        t_next = t_b[b] + _L_B[b] * dh
        if _L_B[b] == 0.0:
            p_next = p_b[b] * math.exp(-_GMR * dh / t_b[b])
        else:
            p_next = p_b[b] * (t_b[b] / t_next) ** (_GMR / _L_B[b])
        t_b.append(t_next)
        p_b.append(p_next)
    return np.array(t_b), np.array(p_b)


_T_B, _P_B = _layer_bases()
#: pressure exponent g0 M0 / (R* L_M,b) of each layer (eq. 33a; 1 in place of L for the isothermal layers, which use
#: eq. 33b)
_EXPONENT_B = _GMR / np.where(_L_B == 0.0, 1.0, _L_B)
#: the layer table (H_b, L_M,b, T_M,b, p_b, exponent) as rows, for one gather per evaluation
_LAYERS = np.stack((_H_B, _L_B, _T_B, _P_B, _EXPONENT_B))

# Table 8: M/M0 between 80 and 86 km geometric altitude (0.5 km steps), interpolated linearly in Z.
_MM0_Z = np.arange(80000.0, 86000.0 + 1.0, 500.0)
_MM0 = np.array([1.000000, 0.999996, 0.999989, 0.999971, 0.999941, 0.999909, 0.999870,
                 0.999829, 0.999786, 0.999741, 0.999694, 0.999641, 0.999579])

# Kinetic-temperature profile above 86 km (sec. 1.2.5, eqs. 25-31), geometric Z.
_T7_K = 186.8673          # 86-91 km, isothermal
_TC_K, _A_K, _A_SMALL_M = 263.1905, -76.3232, -19942.9   # 91-110 km elliptical segment
_T10_K, _LK9 = 240.0, 12.0e-3                            # 110-120 km linear segment
_TINF_K, _T12_K, _LAMBDA_PER_M = 1000.0, 360.0, 0.01875e-3   # 120-1000 km exponential segment


def _load_upper_table():
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'data', 'ussa76_upper.csv')
    rows = []
    with open(path, 'r', encoding='utf-8') as fh:
        for raw in fh:
            line = raw.strip()
            if not line or line.startswith('#') or line.startswith('z_m'):
                continue
            z, p, rho, _src = line.split(',')
            rows.append((float(z), float(p), float(rho)))
    tab = np.array(rows)
    if tab[0, 0] != USSA76_Z_86_M or tab[-1, 0] != USSA76_Z_MAX_M or np.any(np.diff(tab[:, 0]) <= 0):
        raise ConfigError(f'{path}: altitudes must rise strictly from 86000 to 1000000 m')
    return tab[:, 0], np.log(tab[:, 1]), np.log(tab[:, 2])


_UP_Z, _UP_LNP, _UP_LNRHO = _load_upper_table()


def geopotential_from_geometric(z_m):
    """Geopotential altitude H = r0 Z / (r0 + Z) [m'] (eq. 18), r0 = 6356766 m."""
    z = np.asarray(z_m, dtype=float)
    return USSA76_R0_M * z / (USSA76_R0_M + z)


def ussa76_kinetic_temperature_upper(z_m):
    """Kinetic temperature [K] above 86 km geometric altitude (eqs. 25-31), z in [86 km, 1000 km]."""
    z = np.asarray(z_m, dtype=float)
    t = np.full(z.shape, _T7_K)
    ell = (z > 91000.0) & (z <= 110000.0)
    u = (z - 91000.0) / _A_SMALL_M
    t = np.where(ell, _TC_K + _A_K * np.sqrt(np.maximum(1.0 - u * u, 0.0)), t)
    lin = (z > 110000.0) & (z <= 120000.0)
    t = np.where(lin, _T10_K + _LK9 * (z - 110000.0), t)
    hi = z > 120000.0
    xi = (z - 120000.0) * (USSA76_R0_M + 120000.0) / (USSA76_R0_M + z)
    t = np.where(hi, _TINF_K - (_TINF_K - _T12_K) * np.exp(-_LAMBDA_PER_M * xi), t)
    return t


class Ussa76(AtmosphereModel):
    """U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562) over geometric altitude -5 km .. 1000 km.

    * Z <= 86 km: the standard's exact layer equations in geopotential altitude H = r0 Z/(r0+Z)
      (r0 = 6356766 m): molecular-scale temperature T_M = T_M,b + L_M,b (H - H_b) (eq. 23),
      p = p_b (T_M,b / T_M)^(g0 M0 / (R* L_M,b)) (eq. 33a) or p_b exp(-g0 M0 (H - H_b)/(R* T_M,b))
      (eq. 33b), rho = p M0 / (R* T_M) (eq. 42), layer base values from T0 = 288.15 K, p0 = 101325 Pa.
      Kinetic temperature T = T_M M/M0 with the standard's M/M0 table (Table 8) between 80 and 86 km
      (T = T_M below 80 km). Speed of sound a = sqrt(gamma R* T_M / M0) (eq. 50, gamma = 1.4),
      dynamic viscosity mu = beta T^1.5 / (T + S) (eq. 51, beta = 1.458e-6, S = 110.4 K).
    * Z > 86 km: kinetic temperature from the standard's closed-form profile (eqs. 25-31: isothermal
      186.8673 K to 91 km, elliptical to 110 km, +12 K/km to 120 km, exponential to T_inf = 1000 K);
      pressure and density from the standard's Table I (``data/ussa76_upper.csv``; see its header),
      interpolated linearly in ln p and ln rho.
    * **Extrapolation above 86 km:** the standard defines speed of sound and viscosity only up to
      86 km. Above, this model returns a = sqrt(gamma R T) (R = R*/M0, gamma = 1.4) and Sutherland's
      mu(T) evaluated with the *kinetic* temperature: continuous in form, but not physical values of the
      rarefied, dissociated gas (use them only where the flow is effectively free-molecular anyway).
    Outside [-5000, 1e6] m, or for NaN, :class:`RangeError`.
    """

    name = 'ussa76'
    z_min_m = USSA76_Z_MIN_M
    z_max_m = USSA76_Z_MAX_M

    def _check(self, alt_m):
        z = np.asarray(alt_m, dtype=float)
        bad = ~((z >= USSA76_Z_MIN_M) & (z <= USSA76_Z_MAX_M))        # NaN is bad too
        if np.any(bad):
            val = float(z[bad].flat[0]) if z.ndim else float(z)
            raise RangeError(f'atmosphere.alt_m = {val!r} m is outside the USSA76 range '
                             f'[{USSA76_Z_MIN_M:.0f}, {USSA76_Z_MAX_M:.0f}] m (geometric altitude)')
        return z

    def sample(self, alt_m):
        z = self._check(alt_m)
        low = z <= USSA76_Z_86_M
        n_low = int(np.count_nonzero(low))
        # each branch is evaluated only if some point needs it (results are selected elementwise below)
        if n_low:
            # --- lower atmosphere (evaluated on a clipped altitude) ---
            zl = z if n_low == low.size else np.minimum(z, USSA76_Z_86_M)
            h = geopotential_from_geometric(zl)
            b = np.maximum(np.searchsorted(_H_B, h, side='right') - 1, 0)        # layer index 0..6
            hb, lb, tb, pb, ex = _LAYERS[:, b]
            tm = tb + lb * (h - hb)
            iso = lb == 0.0
            p_grad = pb * (tb / tm) ** ex
            p_low = np.where(iso, pb * np.exp(-_GMR * (h - hb) / tb), p_grad)
            rho_low = p_low * USSA76_M0 / (USSA76_R_STAR * tm)
            # M/M0 = 1 below the table (80 km): T = T_M there (tm * 1.0 == tm)
            t_low = tm * np.interp(zl, _MM0_Z, _MM0, left=1.0, right=_MM0[-1]) if zl.max() >= _MM0_Z[0] else tm
            a_low = np.sqrt(GAMMA_AIR * USSA76_R_STAR * tm / USSA76_M0)
        if n_low < low.size:
            # --- upper atmosphere ---
            zu = np.minimum(np.maximum(z, USSA76_Z_86_M), USSA76_Z_MAX_M)
            t_up = ussa76_kinetic_temperature_upper(zu)
            p_up = np.exp(np.interp(zu, _UP_Z, _UP_LNP))
            rho_up = np.exp(np.interp(zu, _UP_Z, _UP_LNRHO))
            a_up = np.sqrt(GAMMA_AIR * R_AIR_JPKGK * t_up)
        if n_low == low.size:
            t, p, rho, a = t_low, p_low, rho_low, a_low
        elif n_low == 0:
            t, p, rho, a = t_up, p_up, rho_up, a_up
        else:
            t, p, rho, a = (np.where(low, t_low, t_up), np.where(low, p_low, p_up), np.where(low, rho_low, rho_up),
                            np.where(low, a_low, a_up))
        mu = SUTHERLAND_BETA * t**1.5 / (t + SUTHERLAND_S_K)
        shape = np.shape(alt_m)
        f = lambda v: np.asarray(v, dtype=float).reshape(shape)  # noqa: E731
        return AtmosphereSample(f(t), f(p), f(rho), f(a), f(mu))


ATMOSPHERE_MODELS = ('ussa76', 'constant')


def make_atmosphere(model, **kw):
    """Atmosphere model by name: ``ussa76`` (no parameters) | ``constant`` (density_kgpm3, temperature_K,
    pressure_Pa)."""
    key = model.strip().lower() if isinstance(model, str) else model
    if key == 'ussa76':
        if kw:
            raise ConfigError(f'atmosphere model "ussa76" takes no parameters, got {sorted(kw)}')
        return Ussa76()
    if key == 'constant':
        allowed = {'density_kgpm3', 'temperature_K', 'pressure_Pa'}
        extra = set(kw) - allowed
        if extra:
            raise ConfigError(f'atmosphere model "constant": unknown parameters {sorted(extra)}, '
                              f'allowed {sorted(allowed)}')
        return ConstantAtmosphere(**kw)
    raise ConfigError(f'atmosphere.model must be one of {", ".join(ATMOSPHERE_MODELS)}, got {model!r}')
