"""The guidance participant: loads the scenario's guidance law (:mod:`iac_guidance.law`) and joins the run.

``python -m iac_guidance.guidance_node --ros-args -r __node:=<name> --params-file <file>``; one parameter,
``config_file`` (its :class:`~iac_runtime.participants.config.GuidanceConfig`, written by run_sim).

* ``lockstep`` (:class:`GuidanceNode`, deterministic): a lock-step participant; at step k it receives every
  vehicle's state stamped t_k, calls ``compute(t_k, states)`` and publishes ``/<vehicle>/command`` stamped t_k for
  each controlled vehicle.
* ``free`` (:class:`FreeGuidanceAgent`): not awaited by the clock master; it computes whenever a complete set of
  states of one step has arrived and publishes; the vehicles hold the latest command.

Subscribes: ``/<vehicle>/state`` of every vehicle. Publishes: ``/<vehicle>/command`` of each controlled vehicle.
"""
from __future__ import annotations

from typing import Any

from iac_core.config import GuidanceMode
from iac_interfaces.msg import RunStatus, VehicleCommand, VehicleState
from iac_runtime import qos as Q
from iac_runtime import topics as T
from iac_runtime import wire as C
from iac_runtime.cdr import decoder
from iac_runtime.lockstep import Agent, Participant, config_file_of, participant_main, read_node_config, stamp_ns
from iac_runtime.participants.config import GuidanceConfig
from iac_runtime.participants.guidance import commands_out, ports
from iac_runtime.ports import InputKey, InputRole

from .law import GuidanceLaw, load_law

__all__ = ['GuidanceNode', 'FreeGuidanceAgent', 'make_participant', 'main']


def _law(cfg: GuidanceConfig) -> GuidanceLaw:
    g = cfg.guidance
    return load_law(g.plugin, g.controls, dict(g.parameters), {n: str(t) for n, t in cfg.vehicles.items()})


class GuidanceNode(Participant):
    """Lock-step guidance participant (see the module docstring)."""

    def __init__(self, name: str = 'guidance', **kw: Any):
        super().__init__(name, **kw)
        self.config = read_node_config(self, GuidanceConfig)
        self.law = _law(self.config)
        self.vehicles = list(self.config.vehicles)
        self.pubs = {p.source: pub for p, pub in self.add_ports(ports(self.config)).items()}
        self._keys = [(v, InputKey(InputRole.STATE, v)) for v in self.vehicles]

    def on_step(self, k, t_ns, inputs):
        states = {v: C.StateView(inputs[key]) for v, key in self._keys}
        for v, f in commands_out(self.law, k, t_ns, states, self.name).items():
            self.pubs[v].publish_fields(f)


class FreeGuidanceAgent(Agent):
    """Free-running guidance: computes when all states of one step have arrived; not awaited by the master."""

    def __init__(self, name: str = 'guidance', **kw: Any):
        super().__init__(name, **kw)
        self.config = read_node_config(self, GuidanceConfig)
        self.law = _law(self.config)
        self.vehicles = list(self.config.vehicles)
        self._buf: dict[int, dict[str, Any]] = {}
        for v in self.vehicles:
            self._raw_subscription(T.state_topic(v), VehicleState, lambda b, v=v: self._on_state(v, b),
                                   Q.QOS_STEP_IN)
        self._raw_subscription(T.STATUS, RunStatus, self._on_status, Q.QOS_LATCHED)
        self.pubs = {v: self._publisher(VehicleCommand, T.command_topic(v), Q.QOS_STEP)
                     for v in self.config.guidance.controls}   # framework publisher: in-process delivery in single mode

    def _on_status(self, buf):
        m = decoder(RunStatus)(buf)
        if m.state in (RunStatus.DONE, RunStatus.FAILED, RunStatus.STOPPED):
            self.finish(0, m.message)

    def _on_state(self, v, buf):
        t = stamp_ns(buf)
        got = self._buf.setdefault(t, {})
        got[v] = buf
        if len(got) == len(self.vehicles):
            del self._buf[t]
            for old in [x for x in self._buf if x < t]:
                del self._buf[old]
            dec = decoder(VehicleState)
            states = {n: C.StateView(dec(b)) for n, b in got.items()}
            k = states[self.vehicles[0]].step
            for vv, f in commands_out(self.law, k, t, states, self.name).items():
                self.pubs[vv].publish_fields(f)


def make_participant(name=None, parameter_overrides=None, context=None, use_global_arguments=True):
    """Factory (run_sim single mode / processes mode): lockstep -> GuidanceNode, free -> FreeGuidanceAgent (the
    mode is read from the configuration file before the node is made)."""
    from iac_runtime.participants.config import read_config
    path = config_file_of(parameter_overrides, use_global_arguments)
    mode = read_config(path, GuidanceConfig).guidance.mode if path else GuidanceMode.LOCKSTEP
    cls = GuidanceNode if mode == GuidanceMode.LOCKSTEP else FreeGuidanceAgent
    return cls(name or 'guidance', context=context, parameter_overrides=parameter_overrides,
               use_global_arguments=use_global_arguments)


def main(argv=None):
    return participant_main(make_participant, argv)


if __name__ == '__main__':
    raise SystemExit(main())
