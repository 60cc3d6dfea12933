"""A lock-step skeleton without physics: the process topology, topics and message sizes of study 2
(clock master, environment, vehicles lv/ac/cd, cable, recorder) with cheap deterministic payloads.

Used by scripts/bench.py (the baseline the real runtime is compared to) and by the integration tests of the
lock-step and the recorder. Payloads are closed-form functions of the step index and of the inputs stamped
t_k, so two runs must record identical bytes whatever the process layout.

Modules: ``python -m iac_runtime.skeleton vehicle|env|cable --ros-args -r __node:=<name> --params-file f``.
"""
import os
import sys

import numpy as np
from rclpy.parameter import Parameter

from iac_core.errors import StateError
from iac_interfaces.msg import CableState, EnvRequest, EnvSample, InterfaceForce, VehicleState

from . import topics as T
from .wire import header as header_fields, vec3
from .graph import NodeSpec, TopicSpec
from .lockstep import Participant, participant_main

VEHICLE_TYPES = ('lv', 'ac', 'cd')


class SkeletonVehicle(Participant):
    """Publishes /<name>/state at t_k; gated on /env/sample (+ /<cable>/force for the cable ends)."""

    def __init__(self, name='vehicle', **kw):
        super().__init__(name, **kw)
        self.vehicle_type = self.declare('vehicle_type', 'lv', 'lv | ac | cd')
        self.cable = self.declare('cable', '', 'cable name if this vehicle is a cable end')
        self.index = self.declare('index', 0, 'deterministic payload seed', lo=0, hi=1000)
        # fault injection for the tests of the supervisor and the clock master (-1 = off)
        self.fail_at_step = self.declare('fail_at_step', -1, 'raise an error at this step', lo=-1)
        self.exit_at_step = self.declare('exit_at_step', -1, 'exit the process (code 3) at this step', lo=-1)
        self.mute_at_step = self.declare('mute_at_step', -1, 'stop acknowledging from this step', lo=-1)
        self.pub = self.add_output(T.state_topic(self.name), VehicleState)
        self.add_input(T.ENV_SAMPLE, EnvSample, 'env')
        if self.cable:
            self.add_input(T.cable_force_topic(self.cable), InterfaceForce, 'force')
        self.x = np.array([4.4e6 + 1e3 * self.index, 7.0e5, 4.6e6, 140.0, 1.0, -2.0])

    def on_tick(self, k, t_ns):
        if k == self.exit_at_step:
            print(f'error: {self.name}: injected exit at step {k}', file=sys.stderr, flush=True)
            os._exit(3)
        if k == self.fail_at_step:
            raise StateError(f'{self.name}: injected failure at step {k}')
        if k == self.mute_at_step:
            self.ack_enabled = False
        # field dicts encoded straight to CDR, as the real nodes publish (Output.publish_fields)
        self.pub.publish_fields({
            'header': header_fields(t_ns), 'step': k, 'name': self.name, 'vehicle_type': self.vehicle_type,
            'mass': 1000.0 * (self.index + 1), 'position_ecef': vec3(self.x[:3]), 'velocity_ecef': vec3(self.x[3:]),
            'alt': float(self.x[2] - 4.49e6), 'airspeed': float(np.linalg.norm(self.x[3:]))})

    def on_step(self, k, t_ns, inputs):
        if self.is_last_step(k):
            return
        env = inputs['env']
        g = env.gravity_ecef[0] if len(env.gravity_ecef) else 0.0
        f = inputs['force'].force_on_device.x if 'force' in inputs else 0.0
        dt = self.dt_ns * 1e-9
        self.x[:3] += self.x[3:] * dt
        self.x[3] += (1e-3 * g + 1e-6 * f) * dt


class SkeletonEnv(Participant):
    """Gated on every vehicle state and every env request; publishes one batched /env/sample."""

    def __init__(self, name='env', **kw):
        super().__init__(name, **kw)
        self.vehicles = self.declare_list('vehicles', Parameter.Type.STRING_ARRAY, 'vehicle names')
        self.requesters = self.declare_list('requesters', Parameter.Type.STRING_ARRAY,
                                            'extra requesters (env_request topics)')
        for v in self.vehicles:
            self.add_input(T.state_topic(v), VehicleState, v)
        for r in self.requesters:
            self.add_input(T.env_request_topic(r), EnvRequest, r)
        self.pub = self.add_output(T.ENV_SAMPLE, EnvSample)

    def on_step(self, k, t_ns, inputs):
        pts = [np.array([inputs[v].position_ecef.x, inputs[v].position_ecef.y, inputs[v].position_ecef.z])
               for v in self.vehicles]
        counts = [1] * len(self.vehicles)
        for r in self.requesters:
            p = np.asarray(inputs[r].points_ecef, dtype=float).reshape(-1, 3)
            pts.extend(p)
            counts.append(len(p))
        r = np.vstack(pts)
        n = len(r)
        rn = np.linalg.norm(r, axis=1)
        g = -3.986e14 * r / rn[:, None] ** 3
        alt = rn - 6.371e6
        rho = 1.225 * np.exp(-alt / 8500.0)
        one = np.ones(n)
        eye = np.tile(np.eye(3).reshape(-1), n)
        nv = len(self.vehicles)          # gradients at the vehicles' points only, as the real env node sends
        self.pub.publish_fields({
            'header': header_fields(t_ns), 'step': k, 'requesters': self.vehicles + self.requesters,
            'first_point': [int(c) for c in np.concatenate(([0], np.cumsum(counts)[:-1]))],
            'point_count': counts, 'points_ecef': r.reshape(-1), 'lat': 0.7 * one, 'lon': 0.17 * one, 'alt': alt,
            'dcm_ned_from_ecef': eye, 'gravitation_ecef': g.reshape(-1), 'gravity_ecef': g.reshape(-1),
            'temperature': 288.15 - 0.0065 * alt, 'pressure': 101325.0 * rho / 1.225, 'density': rho,
            'speed_of_sound': 340.0 * one, 'dynamic_viscosity': 1.8e-5 * one, 'wind_ecef': np.zeros(3 * n),
            'gravity_gradient_ecef': 1e-6 * eye[:9 * nv], 'd_temperature_dalt': -0.0065 * one[:nv],
            'd_pressure_dalt': -12.0 * one[:nv], 'd_density_dalt': -rho[:nv] / 8500.0,
            'd_speed_of_sound_dalt': -0.004 * one[:nv], 'd_dynamic_viscosity_dalt': -1e-10 * one[:nv]})


class SkeletonCable(Participant):
    """Publishes /<name>/env_request at t_k; gated on the AC and CD states and /env/sample; publishes
    /<name>/force and /<name>/state."""

    def __init__(self, name='cable', **kw):
        super().__init__(name, **kw)
        self.aircraft = self.declare('aircraft', 'ac', 'AC vehicle name')
        self.device = self.declare('device', 'cd', 'CD vehicle name')
        self.n_points = self.declare('n_points', 21, 'interpolation points', lo=2, hi=10000)
        self.add_input(T.state_topic(self.aircraft), VehicleState, 'ac')
        self.add_input(T.state_topic(self.device), VehicleState, 'cd')
        self.add_input(T.ENV_SAMPLE, EnvSample, 'env')
        self.req_pub = self.add_output(T.env_request_topic(self.name), EnvRequest)
        self.force_pub = self.add_output(T.cable_force_topic(self.name), InterfaceForce)
        self.state_pub = self.add_output(T.cable_state_topic(self.name), CableState)
        self.q = np.zeros(12)
        self.points = np.linspace([4.4e6, 7.0e5, 4.6e6], [4.4e6 - 300.0, 7.0e5, 4.6e6 - 50.0], self.n_points)

    def on_tick(self, k, t_ns):
        self.req_pub.publish_fields({'header': header_fields(t_ns), 'step': k, 'requester': self.name,
                                     'points_ecef': self.points.reshape(-1)})

    def on_step(self, k, t_ns, inputs):
        ac, cd = inputs['ac'], inputs['cd']
        d = np.array([cd.position_ecef.x - ac.position_ecef.x, cd.position_ecef.y - ac.position_ecef.y,
                      cd.position_ecef.z - ac.position_ecef.z])
        rho = np.asarray(inputs['env'].density)[-self.n_points:]
        f = 1e3 * d / max(np.linalg.norm(d), 1.0) * (1.0 + float(rho.mean()))
        self.q = 0.99 * self.q + 1e-3 * np.sin(k * 0.01 + np.arange(12))
        h = header_fields(t_ns)
        self.force_pub.publish_fields({
            'header': h, 'step': k, 'name': self.name, 'aircraft': self.aircraft, 'device': self.device,
            'force_on_aircraft': vec3(f), 'force_on_device': vec3(-f),
            'stiffness_device': -1e4 * np.eye(3).reshape(-1), 'damping_device': -1e2 * np.eye(3).reshape(-1),
            'reference_position': {'x': cd.position_ecef.x, 'y': cd.position_ecef.y, 'z': cd.position_ecef.z},
            'reference_velocity': {'x': cd.velocity_ecef.x, 'y': cd.velocity_ecef.y, 'z': cd.velocity_ecef.z}})
        self.state_pub.publish_fields({
            'header': h, 'step': k, 'name': self.name, 'model': 'skeleton', 'elastic_coordinates': self.q,
            'tension_aircraft': float(np.linalg.norm(f)), 'tension_device': float(np.linalg.norm(f)),
            'substeps': 1, 'points_ecef': self.points.reshape(-1)})


ROLES = {'vehicle': SkeletonVehicle, 'env': SkeletonEnv, 'cable': SkeletonCable}


def node_specs(vehicles=VEHICLE_TYPES, cable='cable', n_points=21, vehicle_params=None):
    """NodeSpecs of the skeleton run (without clock master and recorder, which run_sim/bench add).

    cable=None: no cable node (and no env request). vehicle_params: {name: extra params} (fault injection)."""
    specs = []
    has_cable = cable is not None and 'ac' in vehicles and 'cd' in vehicles
    for i, v in enumerate(vehicles):
        params = {'role': 'vehicle', 'vehicle_type': v if v in VEHICLE_TYPES else 'lv', 'index': i,
                  'cable': cable if has_cable and v in ('ac', 'cd') else ''}
        params.update((vehicle_params or {}).get(v, {}))
        specs.append(NodeSpec(v, 'iac_runtime.skeleton', params,
                              [TopicSpec(T.state_topic(v), 'iac_interfaces/msg/VehicleState')]))
    specs.append(NodeSpec('env', 'iac_runtime.skeleton', {'role': 'env', 'vehicles': list(vehicles),
                                                      'requesters': [cable] if has_cable else []},
                          [TopicSpec(T.ENV_SAMPLE, 'iac_interfaces/msg/EnvSample')]))
    if has_cable:
        specs.append(NodeSpec(cable, 'iac_runtime.skeleton', {'role': 'cable', 'aircraft': 'ac', 'device': 'cd',
                                                          'n_points': n_points},
                              [TopicSpec(T.env_request_topic(cable), 'iac_interfaces/msg/EnvRequest'),
                               TopicSpec(T.cable_force_topic(cable), 'iac_interfaces/msg/InterfaceForce'),
                               TopicSpec(T.cable_state_topic(cable), 'iac_interfaces/msg/CableState')]))
    return specs


def make_participant(name=None, parameter_overrides=None, context=None, use_global_arguments=True, role=None):
    """Factory for run_sim/container: the role comes from the 'role' parameter (or the argument)."""
    if role is None:
        role = next((p.value for p in (parameter_overrides or []) if p.name == 'role'), None)
    if role is None:
        role = _role_from_argv()
    cls = ROLES[role]
    kw = dict(context=context, parameter_overrides=parameter_overrides, use_global_arguments=use_global_arguments)
    p = cls(name or role, **kw)
    p.declare('role', role, 'skeleton role')
    return p


def _role_from_argv():
    for a in sys.argv[1:]:
        if a in ROLES:
            return a
        if a == '--ros-args':
            break
    raise SystemExit('usage: python -m iac_runtime.skeleton vehicle|env|cable --ros-args ... '
                     '(or a params file with role: vehicle|env|cable)')


def main(argv=None):
    argv = list(sys.argv if argv is None else argv)
    return participant_main(lambda: make_participant(role=_role_from_params(argv)), argv)


def _role_from_params(argv):
    """The role from argv (positional) or from the params file's 'role' entry."""
    for a in argv[1:]:
        if a in ROLES:
            return a
        if a == '--ros-args':
            break
    if '--params-file' in argv:
        import yaml
        with open(argv[argv.index('--params-file') + 1]) as f:
            data = yaml.safe_load(f) or {}
        for v in data.values():
            role = (v or {}).get('ros__parameters', {}).get('role')
            if role:
                return role
    return _role_from_argv()


if __name__ == '__main__':
    raise SystemExit(main())
