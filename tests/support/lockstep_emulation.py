"""Test helper: a ROS-free emulation of one lock-step run (the participants' cores in the order of
docs/architecture.md's step sequence, exchanging CDR bytes serialized with rosbags' typestore).

``emulate(scenario, n_steps, overrides)`` -> {topic: [CDR bytes of steps 0..n]}. The cores are built exactly as the
distributed nodes build them: the scenario validated and assembled once, each participant from its configuration
after a round trip through its JSON file form (``iac_runtime.participants.codec``). A ROS run's recorded payloads
can be compared with this (and two emulations with each other).
"""
from iac_analysis.typestore import make_typestore
from iac_core.assembly import assemble
from iac_guidance.law import load_law
from iac_runtime import wire as C
from iac_runtime.graph import participant_configs
from iac_runtime.participants import codec
from iac_runtime.participants.cable import CableCore
from iac_runtime.participants.config import CableConfig, EnvConfig, GuidanceConfig, SensorConfig, VehicleConfig
from iac_runtime.participants.env import EnvCore
from iac_runtime.participants.guidance import commands_out
from iac_runtime.participants.sensor import DistanceSensorCore
from iac_runtime.participants.vehicle import VehicleCore
from iac_scenario.loader import load_scenario

_TS = None


def configs_of(scenario, overrides=None, check_stability=True):
    """The participants' configurations of a scenario, as the nodes read them (after the JSON round trip)."""
    sc = load_scenario(scenario, overrides)
    return sc, [codec.loads(codec.dumps(c)) for c in participant_configs(assemble(sc, check_stability))]


def emulate(scenario, n_steps=None, overrides=None, cores=None, check_stability=True):
    """``cores``: a dict filled with the participants' cores after the run ('vehicles': name -> VehicleCore,
    'cable': CableCore or None), e.g. to read their validity monitors."""
    global _TS
    ts = _TS = _TS or make_typestore()
    sc, cfgs = configs_of(scenario, overrides, check_stability)
    n = sc.n_steps if n_steps is None else n_steps
    out = {}

    def emit(topic, typ, fields):
        tn = f'iac_interfaces/msg/{typ}'
        raw = bytes(ts.serialize_cdr(C.to_rosbags(ts, tn, fields), tn))
        out.setdefault(topic, []).append(raw)
        return ts.deserialize_cdr(raw, tn)

    def of(kind):
        return [c for c in cfgs if isinstance(c, kind)]

    guided = {v: g.name for g in sc.guidance for v in g.controls}
    laws = [(g, load_law(g.guidance.plugin, g.guidance.controls, dict(g.guidance.parameters),
                         {n: str(t) for n, t in g.vehicles.items()})) for g in of(GuidanceConfig)]
    veh = {c.name: VehicleCore(c) for c in of(VehicleConfig)}
    env = EnvCore.from_config(of(EnvConfig)[0])
    cab = CableCore(of(CableConfig)[0]) if of(CableConfig) else None
    sensors = [(s.sensor, DistanceSensorCore.from_config(s)) for s in of(SensorConfig)]
    dt_ns = sc.macro_step_ns
    for k in range(n + 1):
        t = k * dt_ns
        last = k == n
        states = {v: emit(f'/{v}/state', 'VehicleState', c.tick(k, t)) for v, c in veh.items()}
        pts = {v: (s.position_ecef.x, s.position_ecef.y, s.position_ecef.z) for v, s in states.items()}
        cmds = {}
        for g, law in laws:
            views = {v: C.StateView(s) for v, s in states.items()}
            for v, f in commands_out(law, k, t, views, g.name).items():
                cmds[v] = emit(f'/{v}/command', 'VehicleCommand', f)
        if cab is not None:
            pts['cable'] = emit('/cable/env_request', 'EnvRequest', cab.tick(k, t)).points_ecef
        es = emit('/env/sample', 'EnvSample', env.serve(k, t, pts))
        force = None
        if cab is not None:
            ff, sf = cab.step(k, t, states[cab.ac_name], states[cab.cd_name], es, last=last)
            force = emit('/cable/force', 'InterfaceForce', ff)
            emit('/cable/state', 'CableState', sf)
        for s, core in sensors:
            emit(s.topic, 'RelativeDistance', core.measure(k, t, states[s.between[0]], states[s.between[1]]))
        for v, c in veh.items():
            cmd = C.command_from_msg(cmds[v]) if v in cmds else None
            c.step(k, t, es, force if c.needs_force else None, cmd, guided.get(v, ''), last=last)
    if cores is not None:
        cores.update(vehicles=veh, cable=cab)
    return out
