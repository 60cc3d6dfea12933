"""ROS-free step logic of a guidance participant: a guidance law's commands for one step as VehicleCommand fields.

The law (``iac_guidance.GuidanceLaw``: ``controls`` and ``compute(t_s, states)``) is the user's; this module only
calls it and checks what it returns, so the node (``iac_guidance.guidance_node``) and the ROS-free emulation run
the same code.
"""
from __future__ import annotations

from typing import Any, Mapping

from iac_core.config import GuidanceMode
from iac_core.constants import NS_PER_S
from iac_core.errors import ConfigError

from .. import topics as T
from .. import wire as C
from ..ports import VEHICLE_COMMAND, VEHICLE_STATE, InputKey, InputPort, InputRole, OutputPort, OutputRole, Ports
from .config import GuidanceConfig


def ports(cfg: GuidanceConfig) -> Ports:
    """Subscribes every vehicle's state (gated in lock-step mode); publishes /<vehicle>/command for each
    controlled vehicle (one per step in lock-step mode, on its own schedule when free-running)."""
    lock = cfg.guidance.mode == GuidanceMode.LOCKSTEP
    ins = tuple(InputPort(T.state_topic(v), VEHICLE_STATE, InputKey(InputRole.STATE, v), gated=lock)
                for v in cfg.vehicles)
    outs = tuple(OutputPort(T.command_topic(v), VEHICLE_COMMAND, OutputRole.COMMAND, source=v, per_step=lock)
                 for v in cfg.guidance.controls)
    return Ports(ins, outs)


def commands_out(law: Any, k: int, t_ns: int, states: Mapping[str, C.StateView], source: str) -> dict[str, dict]:
    """{controlled vehicle: VehicleCommand fields} of the law's commands for step k from the states at t_k."""
    out = law.compute(t_ns / NS_PER_S, states) or {}
    unknown = sorted(set(out) - set(law.controls))
    if unknown:
        raise ConfigError(f'guidance {source}: compute() returned commands for {unknown}, which it does not control '
                          f'({list(law.controls)})')
    return {v: C.command_fields(v, k, t_ns, out.get(v, {}), source) for v in law.controls}
