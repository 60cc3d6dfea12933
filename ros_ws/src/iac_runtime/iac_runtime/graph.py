"""The node graph of a run (ROS-free): which participants a scenario has, the configuration each is handed, and
how each is started.

* :func:`participant_configs` turns the one model assembly (``iac_core.assembly.assemble``) into one frozen
  configuration per participant (:mod:`iac_runtime.participants.config`): the environment, every vehicle, the
  cable, the sensors and the guidance participants, in this order.
* :func:`node_specs` turns them into :class:`NodeSpec`s: the node module of each participant kind (the node
  packages' executables, named here as data, once: :data:`NODE_MODULES`) and the topics it publishes (from the
  participant kind's ``ports``, the same declaration the node subscribes and publishes with).
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

from iac_core.assembly import Assembly
from iac_core.config import GuidanceMode, VehicleType, freeze

from .participants import cable as cable_p
from .participants import env as env_p
from .participants import guidance as guidance_p
from .participants import sensor as sensor_p
from .participants import vehicle as vehicle_p
from .participants.config import (CableConfig, CableEndRole, EndsState, EnvConfig, GuidanceConfig, ParticipantConfig,
                                  RecordedTopic, SensorConfig, VehicleConfig)
from . import topics as T
from .ports import VEHICLE_COMMAND, Ports

__all__ = ['NodeRole', 'TopicSpec', 'NodeSpec', 'NODE_MODULES', 'VEHICLE_MODULES', 'participant_configs',
           'ports_of', 'node_specs', 'CABLE_NAME', 'ENV_NAME']

ENV_NAME = 'env'
CABLE_NAME = 'cable'

#: The executable module of each participant (``python -m <module>``; single mode: its ``make_participant``).
VEHICLE_MODULES = {VehicleType.LV: 'iac_vehicle_nodes.lv_node', VehicleType.AC: 'iac_vehicle_nodes.ac_node',
                   VehicleType.CD: 'iac_vehicle_nodes.cd_node',
                   VehicleType.PRESCRIBED: 'iac_vehicle_nodes.prescribed_node'}
NODE_MODULES = {EnvConfig: 'iac_env_node.env_node', CableConfig: 'iac_cable_node.cable_node',
                SensorConfig: 'iac_vehicle_nodes.distance_sensor', GuidanceConfig: 'iac_guidance.guidance_node'}


class NodeRole(enum.StrEnum):
    PARTICIPANT = 'participant'     # lock-stepped: the clock master waits for its acknowledgement every step
    CLOCK_MASTER = 'clock_master'
    RECORDER = 'recorder'
    FREE = 'free'                   # free-running (a free guidance): not awaited by the clock master
    EXTERNAL = 'external'           # a controller the user starts (scenario: external: true): not started, not
    #                                 awaited by the clock master; its command topics are recorded


@dataclass(frozen=True)
class TopicSpec:
    """One output topic of a node: name, type ('pkg/msg/Name') and whether it carries one message per step."""
    topic: str
    type: str
    per_step: bool = True

    def recorded(self) -> RecordedTopic:
        return RecordedTopic(self.topic, self.type, self.per_step)


@dataclass
class NodeSpec:
    """How run_sim starts one participant.

    processes mode: ``python -m <module> --ros-args -r __node:=<name> --params-file <out>/params/<name>.yaml``;
    single mode: ``importlib.import_module(module).make_participant(name, parameter_overrides=..., context=...)``.
    ``config``: the participant's frozen configuration, written by the supervisor to ``<out>/config/<name>.json``
    and passed as the one parameter ``config_file``; ``params``: other ROS parameters (the clock master's, the
    skeleton's). ``outputs`` lists the topics the recorder records for this node."""
    name: str
    module: str
    params: dict = field(default_factory=dict)
    outputs: list = field(default_factory=list)   # [TopicSpec]
    role: NodeRole = NodeRole.PARTICIPANT
    config: Any = None


def _vehicle_config(assembly: Assembly, name: str) -> VehicleConfig:
    b = assembly.vehicles[name]
    sc = assembly.scenario
    link = assembly.cable_link or (None, None)
    role = CableEndRole.AIRCRAFT if name == link[0] else (CableEndRole.DEVICE if name == link[1] else None)
    f0 = assembly.initial_forces.get(name)
    g = sc.guidance_of(name)
    return VehicleConfig(name, sc.macro_step_ns, b.spec, sc.environment, tuple(float(x) for x in b.x0),
                         None if f0 is None else tuple(float(x) for x in f0), role, CABLE_NAME,
                         None if g is None else g.mode)


def _cable_config(assembly: Assembly) -> CableConfig:
    sc = assembly.scenario
    return CableConfig(CABLE_NAME, sc.macro_step_ns, sc.cable.model, sc.cable.init, assembly.cable_params,
                       assembly.cable_options, tuple(assembly.cable_link),
                       tuple(float(x) for x in assembly.cable.get_state()), EndsState.of(assembly.ends0),
                       sc.environment)


def participant_configs(assembly: Assembly) -> list[ParticipantConfig]:
    """One configuration per participant of the assembled scenario (env, vehicles in file order, cable, sensors,
    guidance). Take them from a fresh assembly: the cable's initial state is read from its model."""
    sc = assembly.scenario
    out: list[ParticipantConfig] = [
        EnvConfig(ENV_NAME, sc.macro_step_ns, sc.environment, sc.vehicle_names,
                  (CABLE_NAME,) if sc.cable is not None else ())]
    out += [_vehicle_config(assembly, v.name) for v in sc.vehicles]
    if sc.cable is not None:
        out.append(_cable_config(assembly))
    out += [SensorConfig(s.name, sc.macro_step_ns, s) for s in sc.sensors]
    vtypes = freeze(dict(sc.vehicle_types()))
    out += [GuidanceConfig(g.name, sc.macro_step_ns, g, vtypes) for g in sc.guidance if not g.external]
    return out


def external_specs(scenario: Any) -> list[NodeSpec]:
    """The scenario's external controllers (``external: true``) as NodeSpecs of role EXTERNAL: nothing is started
    for them; the recorder records their command topics (one per step in lock-step mode), and a lock-step run
    starts only once their ``/<vehicle>/command`` publishers and ``/<vehicle>/state`` subscriptions of the
    vehicles they control are matched (``params['publishes' / 'subscribes']``; the clock master counts them)."""
    out = []
    for g in scenario.guidance:
        if g.external:
            lock = g.mode == GuidanceMode.LOCKSTEP
            outs = [TopicSpec(T.command_topic(v), VEHICLE_COMMAND, lock) for v in g.controls]
            waits = {'subscribes': [T.state_topic(v) for v in g.controls] if lock else [],
                     'publishes': [t.topic for t in outs] if lock else []}     # free-running: nobody waits
            out.append(NodeSpec(g.name, '', waits, outs, NodeRole.EXTERNAL, None))
    return out


_PORTS = {VehicleConfig: vehicle_p.ports, CableConfig: cable_p.ports, EnvConfig: env_p.ports,
          SensorConfig: sensor_p.ports, GuidanceConfig: guidance_p.ports}


def ports_of(cfg: ParticipantConfig) -> Ports:
    """What the participant of ``cfg`` subscribes and publishes (the node uses the same declaration)."""
    return _PORTS[type(cfg)](cfg)


def node_module(cfg: ParticipantConfig) -> str:
    if isinstance(cfg, VehicleConfig):
        return VEHICLE_MODULES[cfg.vehicle.type]
    return NODE_MODULES[type(cfg)]


def node_specs(configs: list[ParticipantConfig]) -> list[NodeSpec]:
    """The participants as NodeSpecs (without clock master and recorder, which ``supervisor.make_plan`` adds).
    A free-running guidance has role FREE (the clock master does not wait for it)."""
    specs = []
    for cfg in configs:
        free = isinstance(cfg, GuidanceConfig) and cfg.guidance.mode == GuidanceMode.FREE
        outs = [TopicSpec(p.topic, p.type, p.per_step) for p in ports_of(cfg).outputs]
        specs.append(NodeSpec(cfg.name, node_module(cfg), {}, outs, NodeRole.FREE if free else NodeRole.PARTICIPANT,
                              cfg))
    return specs
