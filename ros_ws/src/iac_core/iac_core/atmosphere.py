"""Atmosphere models: the sample record, a constant atmosphere (verification), and the
U.S. Standard Atmosphere 1976 (added by the USSA76 module).

All models are vectorized over geometric altitude ``alt_m`` (scalar or array).
"""
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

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
