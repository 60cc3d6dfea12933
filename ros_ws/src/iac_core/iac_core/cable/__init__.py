"""Cable models between the towing aircraft and the capturing device (see docs/cable.md).

Every model implements the contract in :mod:`iac_core.cable.base`. ``make_cable(name, params, **options)``
builds one by name: 'lumped_mass', 'rigid' or 'modal_beam'.
"""
from .base import AircraftEnd, CableEnds, CableModel, CableOutputs, CableParams, CableStepResult, DeviceEnd  # noqa: F401
from .drag import cable_drag_ecef_N, cable_drag_jacobian_Nspm  # noqa: F401
from .lumped_mass import LumpedMassCable  # noqa: F401
from .rigid import RigidCable  # noqa: F401
from .statics import TowedEquilibrium, towed_equilibrium  # noqa: F401

try:  # written in parallel; keep the package importable without it
    from .modal_beam import ModalBeamCable  # noqa: F401
except ImportError:  # pragma: no cover - only while modal_beam.py does not exist
    pass

CABLE_MODELS = ('modal_beam', 'lumped_mass', 'rigid')


def make_cable(model_name, params=None, **options):
    """A cable model by name ('modal_beam', 'lumped_mass', 'rigid') with ``options`` passed to its
    constructor (e.g. ``n_segments`` for 'lumped_mass'); ``params`` defaults to ``CableParams()``."""
    from ..errors import ConfigError
    params = CableParams() if params is None else params
    if model_name == 'lumped_mass':
        return LumpedMassCable(params, **options)
    if model_name == 'rigid':
        return RigidCable(params, **options)
    if model_name == 'modal_beam':
        from .modal_beam import ModalBeamCable as _Modal
        return _Modal(params, **options)
    raise ConfigError(f'cable.model must be one of {CABLE_MODELS}, got {model_name!r}')
