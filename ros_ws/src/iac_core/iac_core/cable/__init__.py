"""Cable models between the towing aircraft and the capturing device (see docs/cable.md).

Every model implements the contract in :mod:`iac_core.cable.base`.
"""
from .base import AircraftEnd, CableEnds, CableModel, CableOutputs, CableParams, CableStepResult, DeviceEnd  # noqa: F401
