"""Typed errors of iac_core. Every user-facing mistake raises a subclass of :class:`IacError`
whose message names the field, the value and the allowed range."""


class IacError(Exception):
    """Base class of every error raised on purpose by iac_core."""


class ConfigError(IacError, ValueError):
    """A parameter or data file holds an invalid value (names the field and the allowed range)."""


class ScenarioError(ConfigError):
    """A scenario (file, override or assembly of its models) is invalid. The message names the file, the key path
    and what is allowed: ``<file>: <key.path>: <what is wrong>``."""


class RangeError(IacError, ValueError):
    """An input lies outside the domain of a model (e.g. altitude outside the atmosphere model)."""


class CommandError(IacError, ValueError):
    """A vehicle command is not finite or not of the expected form."""


class StateError(IacError, ArithmeticError):
    """A state became non-finite or otherwise invalid during integration."""


def require_finite(name, value):
    """Raise StateError/ConfigError-free check: return value as float array, raise CommandError if not finite."""
    import numpy as np
    arr = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise CommandError(f'{name} must be finite, got {value!r}')
    return arr
