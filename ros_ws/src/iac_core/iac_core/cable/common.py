"""Contract checks shared by the lumped-mass and rigid cables (``base`` defines the contract): the ends, the macro
step and the model's last ends."""
from typing import Any

import numpy as np

from ..errors import ConfigError, StateError
from .base import CableEnds


def check_ends(ends: CableEnds) -> None:
    """ConfigError unless ``ends`` is a CableEnds (its vectors are checked when it is built)."""
    if not isinstance(ends, CableEnds):
        raise ConfigError(f'cable ends must be a CableEnds, got {type(ends).__name__}')


def check_dt(dt: float) -> None:
    """ConfigError unless the macro step is a finite number > 0."""
    if not (isinstance(dt, (int, float, np.floating, np.integer)) and np.isfinite(dt) and dt > 0):
        raise ConfigError(f'cable step dt must be a finite number > 0 s, got {dt!r}')


def resolve_ends(model: Any, ends: 'CableEnds | None') -> CableEnds:
    """``ends``, or (None) the model's last ends (``model._last_ends`` of a lumped-mass or rigid cable): those of
    the last step, extrapolated to its end (cached)."""
    if ends is None:
        ends = model._last_ends
        if ends is None:
            raise StateError(f'{model.name} cable: no ends yet; call initialize(ends) first')
        if isinstance(ends, tuple):
            ends = ends[0].extrapolate(ends[1])
            model._last_ends = ends
    check_ends(ends)
    return ends
