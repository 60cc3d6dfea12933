"""iac_core records <-> iac_interfaces message fields (pure Python: no rclpy, no rosbags needed).

Every ``*_fields`` function returns a plain nested dict ``{field: value}`` of one message (sub-messages as dicts,
arrays as lists/numpy arrays). The nodes publish such a dict as it is (``lockstep.Output.publish_fields``:
``iac_runtime.cdr.fields_encoder`` encodes it straight into canonical CDR, the bytes of ``fill(cls(), fields)``);
two adapters turn it into a message object:

* :func:`fill` sets the fields on an rclpy message instance,
* :func:`to_rosbags` builds a rosbags message dataclass from a typestore (``monolithic_bag``, tests),

so the distributed nodes and the offline (monolithic) bag writer produce identical payloads from identical inputs.
The ``*_from_msg`` functions read any object with the message's attributes (rclpy or rosbags messages alike).

Units and frames: exactly those of the .msg comments (SI, ECEF; angles in rad).
"""
import math

import numpy as np

from iac_core.constants import NS_PER_S
from iac_core.coupling import ImpedanceForce, RampForce
from iac_core.flight import kinematic_flight


# VehicleCommand.mask bits (iac_interfaces/msg/VehicleCommand.msg) and the iac_core command field of each
COMMAND_BITS = {
    'alpha_rad': (1, 'alpha'), 'mu_rad': (2, 'mu'), 'beta_rad': (4, 'beta'), 'throttle': (8, 'throttle'),
    'c_a': (16, 'aero_scale'), 'psi_rad': (32, 'psi'), 'theta_rad': (64, 'theta'), 'phi_rad': (128, 'phi'),
}
_MSG_COMMAND_FIELDS = ('alpha', 'mu', 'beta', 'throttle', 'aero_scale', 'psi', 'theta', 'phi')


# ----------------------------------------------------------------------------------------------- basics
def stamp(t_ns):
    """Integer nanoseconds -> builtin_interfaces/Time fields."""
    t_ns = int(t_ns)
    return {'sec': t_ns // NS_PER_S, 'nanosec': t_ns % NS_PER_S}


def t_ns_from_stamp(st):
    return int(st.sec) * NS_PER_S + int(st.nanosec)


def header(t_ns, frame_id='ecef'):
    return {'stamp': stamp(t_ns), 'frame_id': frame_id}


def vec3(v):
    return {'x': float(v[0]), 'y': float(v[1]), 'z': float(v[2])}


def vec_from_msg(m):
    return np.array((m.x, m.y, m.z), dtype=float)


def fill(msg, fields):
    """Set a nested field dict on an rclpy message instance (returns msg)."""
    for k, v in fields.items():
        if isinstance(v, dict):
            fill(getattr(msg, k), v)
        else:
            setattr(msg, k, v)
    return msg


def to_rosbags(typestore, typename, fields):
    """Build a rosbags message object of ``typename`` (e.g. 'iac_interfaces/msg/VehicleState') from a field dict.

    Missing fields get the type's zero value; float arrays become float64 numpy arrays (rosbags' convention)."""
    cls = typestore.types[typename]
    fdefs = typestore.fielddefs[typename][1]
    kw = {}
    for name, desc in fdefs:
        kw[name] = _rosbags_value(typestore, desc, fields.get(name, _MISSING))
    return cls(**kw)


_MISSING = object()
_NP_TYPES = {'float64': np.float64, 'float32': np.float32, 'uint8': np.uint8, 'int8': np.int8,
             'uint16': np.uint16, 'int16': np.int16, 'uint32': np.uint32, 'int32': np.int32,
             'uint64': np.uint64, 'int64': np.int64}


def _rosbags_value(ts, desc, value):
    # rosbags field descriptor: (Nodetype, spec). Nodetype BASE=1, NAME=2, ARRAY=3, SEQUENCE=4 (rosbags 0.9+).
    node, spec = desc
    kind = getattr(node, 'name', str(node))
    if kind == 'BASE':
        base = spec[0]
        if value is _MISSING:
            return '' if base == 'string' else (False if base == 'bool' else 0)
        if base == 'string':
            return str(value)
        if base == 'bool':
            return bool(value)
        if base in ('float64', 'float32'):
            return float(value)
        return int(value)
    if kind == 'NAME':
        sub = spec
        return to_rosbags(ts, sub, {} if value is _MISSING else value)
    # ARRAY (fixed) or SEQUENCE
    (inner_node, inner_spec), length = spec
    inner_kind = getattr(inner_node, 'name', str(inner_node))
    if inner_kind == 'BASE' and inner_spec[0] in _NP_TYPES:
        dt = _NP_TYPES[inner_spec[0]]
        if value is _MISSING:
            return np.zeros(length if kind == 'ARRAY' else 0, dtype=dt)
        return np.asarray(value, dtype=dt).reshape(-1)
    if value is _MISSING:
        value = []
    return [_rosbags_value(ts, (inner_node, inner_spec), v) for v in value]


# ----------------------------------------------------------------------------------------------- vehicle state
def vehicle_state_fields(name, vehicle_type, step, t_ns, x, outputs=None, mass_kg=0.0, accel_ecef_mps2=None,
                         interface_force_ecef_N=None, command_saturated=False):
    """VehicleState fields from a state x = [r_ecef_m, v_ecef_mps] and iac_core.dynamics.VehicleOutputs.

    ``outputs`` None (prescribed vehicle): only kinematics (+ geodetic position) are filled."""
    x = np.asarray(x, dtype=float)
    o = outputs
    f = {'header': header(t_ns), 'name': name, 'vehicle_type': vehicle_type, 'step': int(step), 'mass': float(mass_kg),
         'position_ecef': vec3(x[:3]), 'velocity_ecef': vec3(x[3:])}
    acc = accel_ecef_mps2 if accel_ecef_mps2 is not None else (o.accel_ecef_mps2 if o is not None else np.zeros(3))
    f['acceleration_ecef'] = vec3(acc)
    if o is not None:
        f.update({
            'lat_geodetic': o.lat_geodetic_rad, 'lon': o.lon_rad, 'alt': o.alt_geodetic_m,
            'lat_geocentric': o.lat_geocentric_rad, 'radius': o.radius_geocentric_m,
            'velocity_ned': vec3(o.v_ned_mps), 'gamma': o.gamma_rad, 'chi': o.chi_rad,
            'airspeed': o.airspeed_mps, 'mach': o.mach, 'dynamic_pressure': o.dynamic_pressure_Pa,
            'alpha': o.alpha_rad, 'beta': o.beta_rad, 'mu': o.mu_rad, 'cl': o.CL, 'cd': o.CD, 'cy': o.CY,
            'lift': o.lift_N, 'drag': o.drag_N, 'side_force': o.side_force_N, 'thrust': o.thrust_N,
            'load_factor': o.load_factor_total,
            'interface_force_ecef': vec3(o.f_ext_ecef_N if interface_force_ecef_N is None else interface_force_ecef_N),
            'has_body_attitude': vehicle_type == 'ac', 'psi': o.psi_rad, 'theta': o.theta_rad, 'phi': o.phi_rad,
            'dcm_body_from_ecef': np.asarray(o.dcm_body_from_ecef, dtype=float).reshape(9),
            'angular_rate_body': vec3(o.omega_body_radps),
            'aero_clamped': bool(o.aero_clamped), 'command_saturated': bool(command_saturated or o.command_saturated),
        })
    return f


def prescribed_state_fields(name, step, t_ns, x, env):
    """VehicleState of a prescribed (constant-velocity) vehicle: kinematics, geodetic position, air data
    (``iac_core.flight.kinematic_flight``)."""
    fl = kinematic_flight(x, env)
    f = vehicle_state_fields(name, 'prescribed', step, t_ns, x)
    f.update({'lat_geodetic': fl.lat_geodetic_rad, 'lon': fl.lon_rad, 'alt': fl.alt_m,
              'lat_geocentric': fl.lat_geocentric_rad, 'radius': fl.radius_geocentric_m,
              'velocity_ned': vec3(fl.v_ned_mps), 'gamma': fl.gamma_rad, 'chi': fl.chi_rad,
              'airspeed': fl.airspeed_mps, 'mach': fl.mach, 'dynamic_pressure': fl.dynamic_pressure_Pa,
              'dcm_body_from_ecef': np.eye(3).reshape(9)})
    return f


class StateView:
    """What other participants need from a VehicleState message (ECEF arrays)."""
    __slots__ = ('name', 'step', 't_ns', 'x', 'a_ecef_mps2', 'dcm_body_from_ecef', 'omega_body_radps', 'alt_m',
                 'has_body_attitude', 'msg')

    def __init__(self, msg):
        self.msg = msg
        self.name = msg.name
        self.step = int(msg.step)
        self.t_ns = t_ns_from_stamp(msg.header.stamp)
        p, v = msg.position_ecef, msg.velocity_ecef
        self.x = np.array((p.x, p.y, p.z, v.x, v.y, v.z), dtype=float)
        self.a_ecef_mps2 = vec_from_msg(msg.acceleration_ecef)
        self.dcm_body_from_ecef = np.asarray(msg.dcm_body_from_ecef, dtype=float).reshape(3, 3)
        self.omega_body_radps = vec_from_msg(msg.angular_rate_body)
        self.has_body_attitude = bool(msg.has_body_attitude)
        self.alt_m = float(msg.alt)


# ----------------------------------------------------------------------------------------------- commands
def command_fields(name, step, t_ns, command, source='schedule'):
    """VehicleCommand fields from an iac_core command (dataclass) or a dict of iac_core command fields."""
    vals = command if isinstance(command, dict) else {k: getattr(command, k) for k in command.__dataclass_fields__}
    f = {'header': header(t_ns, ''), 'name': name, 'step': int(step), 'source': source}
    mask = 0
    for k, v in vals.items():
        if k not in COMMAND_BITS:
            raise KeyError(f'{k!r} is not a command field (allowed {sorted(COMMAND_BITS)})')
        bit, field = COMMAND_BITS[k]
        mask |= bit
        f[field] = float(v)
    f['mask'] = mask
    return f


def command_from_msg(msg):
    """Dict of the iac_core command fields set in a VehicleCommand (values as sent: may be NaN/inf)."""
    mask = int(msg.mask)
    return {k: float(getattr(msg, field)) for k, (bit, field) in COMMAND_BITS.items() if mask & bit}


# ----------------------------------------------------------------------------------------------- environment
def env_gradient_points(counts):
    """Indices of the points whose gradients an EnvSample carries, given the requesters' point counts: the points
    of the single-point requesters (the vehicles: LinearizedEnvironment expands about one point), in requester
    order; a multi-point requester (the cable samples each of its points) gets none. (EnvSample.msg; the decoding
    side is :func:`env_from_msg`.)"""
    out, a = [], 0
    for c in counts:
        c = int(c)
        if c == 1:
            out.append(a)
        a += c
    return out


def env_sample_fields(step, t_ns, requesters, counts, points, sample, gradients=None, gradient_points=None):
    """EnvSample fields for the batched points (requester i owns counts[i] consecutive points).

    ``gradients`` (EnvGradients of every point, or None): sent for the points ``gradient_points`` (indices, e.g.
    :func:`env_gradient_points`; None: every point)."""
    counts = [int(c) for c in counts]
    first = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(int).tolist() if counts else []
    s = sample
    f = {'header': header(t_ns), 'step': int(step), 'requesters': list(requesters), 'first_point': first,
         'point_count': counts, 'points_ecef': np.asarray(points, dtype=float).reshape(-1),
         'lat': s.lat_rad, 'lon': s.lon_rad, 'alt': s.alt_m,
         'dcm_ned_from_ecef': np.asarray(s.dcm_ned_from_ecef).reshape(-1),
         'gravitation_ecef': np.asarray(s.gravitation_ecef_mps2).reshape(-1),
         'gravity_ecef': np.asarray(s.gravity_ecef_mps2).reshape(-1),
         'temperature': s.temperature_K, 'pressure': s.pressure_Pa, 'density': s.density_kgpm3,
         'speed_of_sound': s.speed_of_sound_mps, 'dynamic_viscosity': s.dynamic_viscosity_Pas,
         'wind_ecef': np.asarray(s.wind_ecef_mps).reshape(-1)}
    if gradients is not None:
        g = gradients
        if gradient_points is None:
            sel = slice(None)
        else:
            sel = list(gradient_points)
            if sel == list(range(len(sel))):        # a leading run of points (the vehicles come first): a view
                sel = slice(0, len(sel))
            else:
                sel = np.asarray(sel, dtype=int)
        f.update({'gravity_gradient_ecef': np.asarray(g.gravity_gradient_ecef_ps2)[sel].reshape(-1),
                  'd_temperature_dalt': np.asarray(g.d_temperature_d_alt_Kpm)[sel],
                  'd_pressure_dalt': np.asarray(g.d_pressure_d_alt_Papm)[sel],
                  'd_density_dalt': np.asarray(g.d_density_d_alt_kgpm4)[sel],
                  'd_speed_of_sound_dalt': np.asarray(g.d_speed_of_sound_d_alt_ps)[sel],
                  'd_dynamic_viscosity_dalt': np.asarray(g.d_dynamic_viscosity_d_alt_Paspm)[sel]})
    for k in ('lat', 'lon', 'alt', 'temperature', 'pressure', 'density', 'speed_of_sound', 'dynamic_viscosity',
              'd_temperature_dalt', 'd_pressure_dalt', 'd_density_dalt', 'd_speed_of_sound_dalt',
              'd_dynamic_viscosity_dalt'):
        if k in f:
            f[k] = np.asarray(f[k], dtype=float).reshape(-1)
    return f


def _requester_points(msg, requester):
    """(first point, point count, index of its first gradient or None) of a requester in an EnvSample message."""
    names = list(msg.requesters)
    try:
        i = names.index(requester)
    except ValueError:
        raise KeyError(f'EnvSample of step {msg.step} has no points for {requester!r} (has {names})') from None
    counts = msg.point_count
    a, n = int(msg.first_point[i]), int(counts[i])
    n_grad = len(msg.d_density_dalt)
    if not n_grad:
        return a, n, None
    if n_grad == len(msg.lat):                # gradients at every point (all single-point requesters, or a
        return a, n, a                        # server that sends them everywhere)
    if n != 1:
        return a, n, None                     # multi-point requesters get no gradients (env_gradient_points)
    return a, n, sum(1 for c in counts[:i] if int(c) == 1)


_F64 = np.float64


def env_from_msg(msg, requester):
    """(EnvSample, EnvGradients or None) of one requester's points from an EnvSample message.

    Gradients: those the message carries for the requester (:func:`env_gradient_points`: single-point requesters),
    else None. Gravitation gradients are not transmitted (only gravity incl. centrifugal); the returned
    EnvGradients holds the gravity gradient in both fields (only ``gravity_gradient_ecef_ps2`` is used by
    LinearizedEnvironment.sample for the dynamics, which use ``gravity_ecef_mps2``)."""
    from iac_core.environment import EnvGradients, EnvSample
    a, n, ga = _requester_points(msg, requester)
    if n == 1:
        return _env_point_from_msg(msg, a, ga, EnvSample, EnvGradients)
    b = a + n
    asarray = np.asarray

    def per(name, lo=a, hi=b):
        return asarray(getattr(msg, name), dtype=_F64)[lo:hi]

    def vec(name, k, lo=a, hi=b):
        return asarray(getattr(msg, name), dtype=_F64)[k * lo:k * hi].reshape((n, 3) if k == 3 else (n, 3, 3))

    smp = EnvSample(per('lat'), per('lon'), per('alt'), vec('dcm_ned_from_ecef', 9), vec('gravitation_ecef', 3),
                    vec('gravity_ecef', 3), per('temperature'), per('pressure'), per('density'),
                    per('speed_of_sound'), per('dynamic_viscosity'), vec('wind_ecef', 3))
    grads = None
    if ga is not None:
        gb = ga + n
        gg = vec('gravity_gradient_ecef', 9, ga, gb)
        grads = EnvGradients(gg, gg, per('d_temperature_dalt', ga, gb), per('d_pressure_dalt', ga, gb),
                             per('d_density_dalt', ga, gb), per('d_speed_of_sound_dalt', ga, gb),
                             per('d_dynamic_viscosity_dalt', ga, gb))
    return smp, grads


_POINT_SCALARS = ('lat', 'lon', 'alt', 'temperature', 'pressure', 'density', 'speed_of_sound', 'dynamic_viscosity')
_POINT_VECTORS = ('gravitation_ecef', 'gravity_ecef', 'wind_ecef')
_POINT_GRADIENTS = ('d_temperature_dalt', 'd_pressure_dalt', 'd_density_dalt', 'd_speed_of_sound_dalt',
                    'd_dynamic_viscosity_dalt')


def _env_point_from_msg(msg, a, ga, EnvSample, EnvGradients):
    """env_from_msg of a requester with one point (index a; gradients at index ga or None): the same arrays, built
    from one gather per kind instead of one slice per field (the vehicles' per-step decode)."""
    array = np.array
    sc = array([getattr(msg, f)[a] for f in _POINT_SCALARS], dtype=_F64)
    i3 = 3 * a
    vec = array([getattr(msg, f)[i3:i3 + 3] for f in _POINT_VECTORS], dtype=_F64)      # (3 vectors, 3)
    c = array(msg.dcm_ned_from_ecef[9 * a:9 * a + 9], dtype=_F64).reshape(1, 3, 3)
    smp = EnvSample(sc[0:1], sc[1:2], sc[2:3], c, vec[0:1], vec[1:2], sc[3:4], sc[4:5], sc[5:6], sc[6:7], sc[7:8],
                    vec[2:3])
    if ga is None:
        return smp, None
    d = array([getattr(msg, f)[ga] for f in _POINT_GRADIENTS], dtype=_F64)
    gg = array(msg.gravity_gradient_ecef[9 * ga:9 * ga + 9], dtype=_F64).reshape(1, 3, 3)
    return smp, EnvGradients(gg, gg, d[0:1], d[1:2], d[2:3], d[3:4], d[4:5])


def linearized_env_from_msg(msg, requester, omega_ecef_radps, r_ref_ecef_m=None):
    """iac_core LinearizedEnvironment about the requester's (single) point of an EnvSample message."""
    from iac_core.environment import LinearizedEnvironment
    smp, grads = env_from_msg(msg, requester)
    if len(smp) != 1 or grads is None:
        from iac_core.errors import StateError
        raise StateError(f'EnvSample of step {msg.step}: requester {requester!r} has {len(smp)} points and '
                       f'{"no " if grads is None else ""}gradients; a LinearizedEnvironment needs one point with '
                       'gradients')
    if r_ref_ecef_m is None:
        a = int(msg.first_point[list(msg.requesters).index(requester)])
        r_ref_ecef_m = np.asarray(msg.points_ecef, dtype=float)[3 * a:3 * a + 3]
    return LinearizedEnvironment(smp, grads, r_ref_ecef_m, omega_ecef_radps)


# ----------------------------------------------------------------------------------------------- cable
def interface_force_fields(step, t_ns, name, aircraft, device, res, ref_r, ref_v, ref_a):
    """InterfaceForce fields from an iac_core CableStepResult and the CD reference path (r0, v0, a0) at t_k."""
    return {'header': header(t_ns), 'step': int(step), 'name': name, 'aircraft': aircraft, 'device': device,
            'force_on_aircraft': vec3(res.force_on_aircraft_ecef_N),
            'moment_on_aircraft': vec3(res.moment_on_aircraft_ecef_Nm),
            'force_on_device': vec3(res.force_on_device_ecef_N),
            'force_rate_aircraft': vec3(res.force_rate_aircraft_ecef_Nps),
            'force_rate_device': vec3(res.force_rate_device_ecef_Nps),
            'stiffness_device': np.asarray(res.stiffness_device_Npm, dtype=float).reshape(9),
            'damping_device': np.asarray(res.damping_device_Nspm, dtype=float).reshape(9),
            'reference_position': vec3(ref_r), 'reference_velocity': vec3(ref_v),
            'reference_acceleration': vec3(ref_a)}


def impedance_from_msg(msg):
    """iac_core.coupling.ImpedanceForce on the CD for the step of an InterfaceForce message."""
    return ImpedanceForce(vec_from_msg(msg.force_on_device),
                          np.asarray(msg.stiffness_device, dtype=float).reshape(3, 3),
                          np.asarray(msg.damping_device, dtype=float).reshape(3, 3),
                          vec_from_msg(msg.reference_position), vec_from_msg(msg.reference_velocity),
                          vec_from_msg(msg.reference_acceleration), vec_from_msg(msg.force_rate_device))


def aircraft_force_from_msg(msg):
    return RampForce(vec_from_msg(msg.force_on_aircraft), vec_from_msg(msg.force_rate_aircraft))


def cable_state_fields(step, t_ns, name, model, outputs, substeps=1, potential_J=math.nan):
    """CableState fields from iac_core.cable.CableOutputs (``potential_J``: the cable's gravitational + centrifugal
    potential energy, ``iac_core.monitors.cable_potential_J``; NaN: not given)."""
    o = outputs
    return {'header': header(t_ns), 'step': int(step), 'name': name, 'model': model,
            'elastic_coordinates': np.asarray(o.elastic_coordinates, dtype=float).reshape(-1),
            'tip_deflection_xy': float(o.tip_deflection_xy_m), 'tip_deflection_xz': float(o.tip_deflection_xz_m),
            'tip_lengthening': float(o.tip_lengthening_m), 'tip_torsion': float(o.tip_torsion_rad),
            'tension_aircraft': float(o.tension_aircraft_N), 'tension_device': float(o.tension_device_N),
            'strain_energy': float(o.strain_energy_J), 'kinetic_energy': float(o.kinetic_energy_J),
            'substeps': int(substeps), 'points_ecef': np.asarray(o.points_ecef_m, dtype=float).reshape(-1),
            'drag_dissipation': float(getattr(o, 'drag_dissipation_W', math.nan)),
            'damping_dissipation': float(getattr(o, 'damping_dissipation_W', math.nan)),
            'potential_energy': float(potential_J),
            'min_axial_force': float(getattr(o, 'min_axial_force_N', math.nan)),
            'max_deflection': float(getattr(o, 'max_deflection_m', math.nan))}


def env_request_fields(step, t_ns, requester, points):
    return {'header': header(t_ns), 'step': int(step), 'requester': requester,
            'points_ecef': np.asarray(points, dtype=float).reshape(-1)}
