"""The monolithic reference run written as a bag with the distributed run's topics (no ROS, no rclpy).

``write_bag(assembly, out_dir, storage='mcap')`` integrates the assembled scenario (``iac_core.assembly``: the same
assembly the distributed participants are configured from) with ``iac_core.assembly.reference_run``
(``iac_core.monolithic.MonolithicRunner``: every vehicle and the cable in one ODE,
solve_ivp at tight tolerances, the distributed runtime's per-step command history) and writes, at every macro step
t_k, the messages a distributed run records, serialized with rosbags' typestore built from the ``iac_interfaces``
.msg files (the bag stores the definitions, so it decodes with rosbags alone):

| topic | type | content |
|---|---|---|
| ``/clock`` | rosgraph_msgs/Clock | t_k |
| ``/<vehicle>/state`` | iac_interfaces/VehicleState | state and flight quantities at t_k (full environment) |
| ``/cable/state`` | iac_interfaces/CableState | cable outputs at t_k (``substeps`` = 0: continuous model) |
| ``/cable/force`` | iac_interfaces/InterfaceForce | end forces at t_k; no rates, no impedance, no moment |
| ``/sensors/<name>`` | iac_interfaces/RelativeDistance | the scenario's distance sensors |
| ``/sim/scenario``, ``/sim/version`` | std_msgs/String | at t = 0 |
| ``/sim/status`` | iac_interfaces/RunStatus | DONE at t_K |
| ``/<vehicle>/status``, ``/cable/status`` | diagnostic_msgs/DiagnosticArray | the validity monitors' warnings
  (``iac_core.monitors``, the same classes the participants call, on the same per-step outputs): each at its first
  step, the run's list (count, worst value) at t_K (``iac_core.monitors.status_entries``) |

Not written (they have no meaning without the lock-step exchange): ``/env/sample``, ``/cable/env_request``,
``/<vehicle>/command``, the command events of ``/<vehicle>/status``, ``/sim/tick``, ``/sim/ack``. Bag metadata
``custom_data``: iac.scenario_name, iac.software_version, iac.mode = monolithic.
"""
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from iac_analysis.typestore import make_typestore
from iac_core.assembly import Assembly, assemble, reference_run
from iac_core.cable.base import EndForces
from iac_core.config import Storage
from iac_core.constants import NS_PER_S
from iac_core.monitors import attachment_velocity, cable_monitor, vehicle_monitor
from iac_scenario.loader import scenario_yaml

from . import software_version
from . import wire as C
from .markers import MARKER_TOPIC, LocalTangentPlane, markers_from_messages, to_marker_array_rosbags
from .participants.cable import end_of_run_result
from .participants.sensor import DistanceSensorCore
from iac_core.monitors import FINAL, FIRST, status_entries

MARKER_TYPE = 'visualization_msgs/msg/MarkerArray'
DIAG_TYPE = 'diagnostic_msgs/msg/DiagnosticArray'

__all__ = ['write_bag']


def _outputs_at(outputs, k):
    """VehicleOutputs-like object of step k from the runner's per-field arrays."""
    return SimpleNamespace(**{f: (v[k] if np.ndim(v) else v) for f, v in outputs.items()})


def _diagnostic_array(ts, t_ns, entries, hardware_id):
    """A rosbags DiagnosticArray of ``status_entries`` (level WARN)."""
    T = ts.types
    sec, nsec = divmod(int(t_ns), NS_PER_S)
    hdr = T['std_msgs/msg/Header'](stamp=T['builtin_interfaces/msg/Time'](sec=sec, nanosec=nsec), frame_id='')
    level = 1                                         # DiagnosticStatus.WARN
    st = [T['diagnostic_msgs/msg/DiagnosticStatus'](
        level=level, name=e['name'], message=e['message'], hardware_id=hardware_id,
        values=[T['diagnostic_msgs/msg/KeyValue'](key=a, value=b) for a, b in e['values']]) for e in entries]
    return T[DIAG_TYPE](header=hdr, status=st)


def write_bag(assembly, out_dir, storage='mcap', bag_name='bag', rtol=None, markers_every_n_steps=10,
              **runner_kw):
    """Run the monolithic reference of ``assembly`` (an ``iac_core.assembly.Assembly``, or a Scenario assembled
    here) and write ``<out_dir>/<bag_name>``.

    Returns {'steps', 'bag', 'wall_s', 'topics', 'messages'}."""
    from .bag_writer import BagWriter
    t0 = time.perf_counter()
    b = assembly if isinstance(assembly, Assembly) else assemble(assembly)
    sc = b.scenario
    ref = reference_run(b, rtol=rtol, **runner_kw)
    ts = make_typestore()
    bag = Path(out_dir) / bag_name
    if bag.exists():
        raise FileExistsError(f'{bag} exists already; choose a new directory')
    # rosbag2 Jazzy metadata, as the recorder's bags (no publishers)
    writer = BagWriter(bag, storage=Storage(storage).value)
    writer.open()
    n_msgs = 0
    try:
        conns = {}

        def conn(topic, typ):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, typ, typestore=ts)
            return conns[topic]

        def write(topic, typ, t_ns, fields):
            nonlocal n_msgs
            writer.write(conn(topic, typ), int(t_ns), ts.serialize_cdr(C.to_rosbags(ts, typ, fields), typ))
            n_msgs += 1

        version = software_version()
        for key, value in (('iac.scenario_name', sc.name), ('iac.software_version', version),
                           ('iac.mode', 'monolithic')):
            writer.set_custom_data(key, value)
        write('/sim/scenario', 'std_msgs/msg/String', 0, {'data': scenario_yaml(sc)})
        write('/sim/version', 'std_msgs/msg/String', 0, {'data': version})
        sensors = [DistanceSensorCore(s.name, *s.between) for s in sc.sensors]
        link = b.cable_link
        co = ref.cable_outputs
        ltp = None
        # the validity monitors of every runner (iac_core.monitors) on the reference's per-step outputs
        vmon = {n: vehicle_monitor(n, v.model) for n, v in b.vehicles.items()}
        cmon = (cable_monitor('cable', sc.cable.model, b.cable_params, b.environment)
                if link is not None and co else None)
        off = b.cable_params.attachment_offset_body_m if cmon is not None else None
        last_k = len(ref.times_ns) - 1

        def write_status(topic, t_ns, entries, who):
            nonlocal n_msgs
            if entries:
                writer.write(conn(topic, DIAG_TYPE), int(t_ns),
                             ts.serialize_cdr(_diagnostic_array(ts, t_ns, entries, who), DIAG_TYPE))
                n_msgs += 1

        for k, t_ns in enumerate(ref.times_ns):
            write('/clock', 'rosgraph_msgs/msg/Clock', t_ns, {'clock': C.stamp(t_ns)})
            msgs = {}
            for name, v in b.vehicles.items():
                x = ref.states[name][k]
                if v.model is None:
                    f = C.prescribed_state_fields(name, k, t_ns, x, b.environment)
                else:
                    o = _outputs_at(ref.outputs[name], k)
                    f = C.vehicle_state_fields(name, str(v.type), k, t_ns, x, o, v.model.mass_kg)
                    mon = vmon[name]
                    entries = status_entries(k, mon.check(k, t_ns / NS_PER_S, o), FIRST)
                    if k == last_k:
                        entries += status_entries(k, mon.warnings(), FINAL)
                    write_status(f'/{name}/status', t_ns, entries, name)
                write(f'/{name}/state', 'iac_interfaces/msg/VehicleState', t_ns, f)
                msgs[name] = C.to_rosbags(ts, 'iac_interfaces/msg/VehicleState', f)
            cable_msg = None
            if link is not None and co:
                out = SimpleNamespace(**{f: co[f][k] for f in co})
                o_ac = ref.outputs[link[0]]
                v_att = attachment_velocity(ref.states[link[0]][k][3:], o_ac['dcm_body_from_ecef'][k],
                                            o_ac['omega_body_radps'][k], off)
                entries = status_entries(k, cmon.check(k, t_ns / NS_PER_S, out, co['force_on_aircraft_ecef_N'][k],
                                                       co['force_on_device_ecef_N'][k], v_att,
                                                       ref.states[link[1]][k][3:]), FIRST)
                if k == last_k:
                    entries += status_entries(k, cmon.warnings(), FINAL)
                write_status('/cable/status', t_ns, entries, 'cable')
                cf = C.cable_state_fields(k, t_ns, 'cable', str(sc.cable.model), out, 0, cmon.potential_J)
                write('/cable/state', 'iac_interfaces/msg/CableState', t_ns, cf)
                cable_msg = C.to_rosbags(ts, 'iac_interfaces/msg/CableState', cf)
                x_cd = ref.states[link[1]][k]
                a_cd = ref.outputs[link[1]]['accel_ecef_mps2'][k]
                res = end_of_run_result(EndForces(co['force_on_aircraft_ecef_N'][k], np.zeros(3),
                                                  co['force_on_device_ecef_N'][k]), out)
                write('/cable/force', 'iac_interfaces/msg/InterfaceForce', t_ns,
                      C.interface_force_fields(k, t_ns, 'cable', link[0], link[1], res, x_cd[:3], x_cd[3:], a_cd))
            for s in sensors:
                write(f'/sensors/{s.name}', 'iac_interfaces/msg/RelativeDistance', t_ns,
                      s.measure(k, t_ns, msgs[s.target], msgs[s.reference]))
            if markers_every_n_steps and k % markers_every_n_steps == 0 and msgs:   # as the recorder does
                states = list(msgs.values())
                if ltp is None:
                    p0 = states[0].position_ecef
                    ltp = LocalTangentPlane.at((p0.x, p0.y, p0.z))
                arr = to_marker_array_rosbags(markers_from_messages(ltp, states, cable_msg), int(t_ns), ts)
                writer.write(conn(MARKER_TOPIC, MARKER_TYPE), int(t_ns), ts.serialize_cdr(arr, MARKER_TYPE))
                n_msgs += 1
        t_end = int(ref.times_ns[-1])
        write('/sim/status', 'iac_interfaces/msg/RunStatus', t_end,
              {'stamp': C.stamp(t_end), 'state': 2, 'message': f'completed {len(ref.times_ns)} steps (monolithic)',
               'step': len(ref.times_ns) - 1, 'last_step': len(ref.times_ns) - 1, 'sim_time': t_end / NS_PER_S,
               'wall_time': time.perf_counter() - t0, 'participants': ['monolithic']})
    finally:
        writer.close()
    return {'steps': int(len(ref.times_ns)), 'bag': str(bag), 'wall_s': time.perf_counter() - t0,
            'topics': sorted(conns), 'messages': n_msgs}


