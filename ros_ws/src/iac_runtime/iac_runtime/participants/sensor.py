"""ROS-free step logic of the distance-sensor participant (the paper's LV-CD distance sensor): the distance
between two vehicles from their states stamped t_k (RelativeDistance fields), once per step."""
from __future__ import annotations

from typing import Any

import numpy as np

from iac_core.earth import dcm_ned_from_ecef

from .. import topics as T
from .. import wire as C
from ..ports import RELATIVE_DISTANCE, VEHICLE_STATE, InputKey, InputPort, InputRole, OutputPort, OutputRole, Ports
from .config import SensorConfig


def ports(cfg: SensorConfig) -> Ports:
    """Subscribes /<target>/state and /<reference>/state (both gated); publishes /sensors/<sensor>."""
    target, reference = cfg.sensor.between
    return Ports((InputPort(T.state_topic(target), VEHICLE_STATE, InputKey(InputRole.STATE, target)),
                  InputPort(T.state_topic(reference), VEHICLE_STATE, InputKey(InputRole.STATE, reference))),
                 (OutputPort(T.sensor_topic(cfg.sensor.name), RELATIVE_DISTANCE, OutputRole.DISTANCE),))


class DistanceSensorCore:
    """Distance between two vehicles from their states at t_k (RelativeDistance fields)."""

    def __init__(self, name: str, target: str, reference: str):
        self.name, self.target, self.reference = name, target, reference

    @classmethod
    def from_config(cls, cfg: SensorConfig) -> DistanceSensorCore:
        return cls(cfg.sensor.name, *cfg.sensor.between)

    def measure(self, k: int, t_ns: int, target_msg: Any, reference_msg: Any) -> dict:
        a, b = C.StateView(target_msg), C.StateView(reference_msg)
        dr = a.x[:3] - b.x[:3]
        dv = a.x[3:] - b.x[3:]
        d = float(np.linalg.norm(dr))
        rate = float(dr @ dv / d) if d > 0 else 0.0
        c = dcm_ned_from_ecef(float(reference_msg.lat_geodetic), float(reference_msg.lon))
        return {'header': C.header(t_ns), 'step': int(k), 'sensor': self.name, 'target': self.target,
                'reference': self.reference, 'distance': d, 'range_rate': rate,
                'relative_position_ecef': C.vec3(dr), 'relative_velocity_ecef': C.vec3(dv),
                'relative_position_ned': C.vec3(c @ dr)}
