"""Cable models between the towing aircraft and the capturing device (see docs/cable.md).

Every model implements the contract in :mod:`iac_core.cable.base`. ``make_cable(name, params, **options)``
builds one by name: 'lumped_mass', 'rigid' or 'modal_beam'.

The models and the statics are imported on first use (``iac_core.cable.ModalBeamCable`` etc. still work): the
contract's data types (``base``) cost numpy only, the models scipy; a process that exchanges cable data without
integrating a cable (a vehicle or environment participant) does not pay for scipy at start-up.
"""
import importlib

import numpy as np

from ..config import CABLE_OPTION_LIMITS, CableModelKind
from ..errors import ConfigError
from .base import AircraftEnd, CableEnds, CableModel, CableOutputs, CableParams, CableStepResult, DeviceEnd  # noqa: F401

_LAZY = {'LumpedMassCable': 'lumped_mass', 'ModalBeamCable': 'modal_beam', 'RigidCable': 'rigid',
         'TowedEquilibrium': 'statics', 'towed_equilibrium': 'statics', 'cable_drag_ecef_N': 'drag',
         'cable_drag_jacobian_Nspm': 'drag'}
_MODULES = {'lumped_mass': ('lumped_mass', 'LumpedMassCable'), 'rigid': ('rigid', 'RigidCable'),
            'modal_beam': ('modal_beam', 'ModalBeamCable')}


def __getattr__(name):
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
    return getattr(importlib.import_module(f'{__name__}.{mod}'), name)

CABLE_MODELS = tuple(str(m) for m in CableModelKind)


def check_options(model_name, options):
    """The offered options of a model within ``iac_core.config.CABLE_OPTION_LIMITS`` (the limits the scenario
    loader checks: one table for both). Options not in the table (the rigid cable's ``device_mass_kg``, set by the
    assembly) are left to the model's constructor."""
    from ..config import Choice, IntRange
    limits = CABLE_OPTION_LIMITS[CableModelKind(model_name)]
    for k, v in options.items():
        lim = limits.get(k)
        if lim is None:
            continue
        if isinstance(lim, Choice):
            ok = v in lim.values
        elif isinstance(lim, IntRange):
            ok = isinstance(v, (int, np.integer)) and not isinstance(v, bool) and lim.contains(int(v))
        else:
            ok = isinstance(v, (int, float, np.floating)) and not isinstance(v, bool) and lim.contains(float(v))
        if not ok:
            if isinstance(lim, Choice):
                allowed = str(list(lim.values))
            elif isinstance(lim, IntRange):
                allowed = f'[{lim.lo}, {lim.hi}]' + (' (odd)' if lim.odd else '')
            else:
                allowed = lim.describe()
            raise ConfigError(f'{model_name}.{k} must be in {allowed}, got {v!r}')


def make_cable(model_name, params=None, **options):
    """A cable model by name ('modal_beam', 'lumped_mass', 'rigid') with ``options`` passed to its
    constructor (e.g. ``n_segments`` for 'lumped_mass'; checked by :func:`check_options`); ``params`` defaults to
    ``CableParams()``."""
    if model_name not in CABLE_MODELS:
        raise ConfigError(f'cable.model must be one of {CABLE_MODELS}, got {model_name!r}')
    check_options(model_name, options)
    params = CableParams() if params is None else params
    mod, cls = _MODULES[str(model_name)]
    return getattr(importlib.import_module(f'{__name__}.{mod}'), cls)(params, **options)
