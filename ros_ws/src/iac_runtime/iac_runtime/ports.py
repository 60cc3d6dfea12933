"""What a participant subscribes and publishes, declared once (ROS-free).

Each participant kind's module in :mod:`iac_runtime.participants` has a ``ports(config) -> Ports``; the node
subscribes and publishes exactly these (``lockstep.Participant.add_ports``), and the run plan records exactly
these outputs (``iac_runtime.graph``): the node graph is written down in one place. Message types are named
``'pkg/msg/Name'`` (resolved to classes by the node, so this module needs no ROS).
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ['InputRole', 'InputKey', 'InputPort', 'OutputRole', 'OutputPort', 'Ports', 'VEHICLE_STATE',
           'VEHICLE_COMMAND', 'ENV_SAMPLE', 'ENV_REQUEST', 'INTERFACE_FORCE', 'CABLE_STATE', 'RELATIVE_DISTANCE',
           'DIAGNOSTIC_ARRAY']

VEHICLE_STATE = 'iac_interfaces/msg/VehicleState'
VEHICLE_COMMAND = 'iac_interfaces/msg/VehicleCommand'
ENV_SAMPLE = 'iac_interfaces/msg/EnvSample'
ENV_REQUEST = 'iac_interfaces/msg/EnvRequest'
INTERFACE_FORCE = 'iac_interfaces/msg/InterfaceForce'
CABLE_STATE = 'iac_interfaces/msg/CableState'
RELATIVE_DISTANCE = 'iac_interfaces/msg/RelativeDistance'
DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'


class InputRole(enum.StrEnum):
    """What an input is to the participant that receives it."""
    STATE = 'state'              # /<vehicle>/state of the vehicle named by the key's source
    ENV = 'env'                  # /env/sample
    ENV_REQUEST = 'env_request'  # /<requester>/env_request
    FORCE = 'force'              # /<cable>/force
    COMMAND = 'command'          # /<vehicle>/command


@dataclass(frozen=True)
class InputKey:
    """The key of an input in ``on_step``'s ``inputs``: its role and, where several inputs share a role, whose
    it is (e.g. ``InputKey(InputRole.STATE, 'lv')``)."""
    role: InputRole
    source: str = ''


@dataclass(frozen=True)
class InputPort:
    topic: str
    type: str
    key: InputKey
    gated: bool = True           # step k waits for exactly one message stamped t_k (False: the latest is held)
    checked: bool = True         # a gated input only from the run's members (False: an external controller's)


class OutputRole(enum.StrEnum):
    STATE = 'state'
    STATUS = 'status'
    ENV_SAMPLE = 'env_sample'
    ENV_REQUEST = 'env_request'
    FORCE = 'force'
    CABLE_STATE = 'cable_state'
    DISTANCE = 'distance'
    COMMAND = 'command'


@dataclass(frozen=True)
class OutputPort:
    topic: str
    type: str
    role: OutputRole
    source: str = ''             # e.g. the controlled vehicle of a guidance's command output
    per_step: bool = True        # one message per step (False: on events, e.g. /<vehicle>/status)


@dataclass(frozen=True)
class Ports:
    inputs: tuple[InputPort, ...] = ()
    outputs: tuple[OutputPort, ...] = ()

    def output(self, role: OutputRole, source: str = '') -> OutputPort:
        for p in self.outputs:
            if p.role == role and p.source == source:
                return p
        have = [(p.role, p.source) for p in self.outputs]
        raise KeyError(f'no output {role}{"/" + source if source else ""} (have {have})')
