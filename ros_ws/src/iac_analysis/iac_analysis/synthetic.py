"""Synthetic run bags with known answers (for the analysis tests and for trying the tools without a run).

:func:`write_synthetic_bag` writes a small rosbag2 bag with the topics of a real run (``/clock``,
``/sim/scenario``, ``/sim/status``, ``/<v>/state``, ``/cable/state``, ``/cable/force``,
``/sensors/lv_cd_distance``) through rosbags alone, with iac_interfaces' types registered from their .msg texts
(stored in the bag as a real recorder does). The kinematics are closed-form, so the figures the analysis must
find are known exactly (:class:`SyntheticTruth`):

* AC: straight, unaccelerated ECEF line from 45 N 10 E, h0, heading east at ``v_ac``.
* CD: the AC's position plus a fixed offset (``behind`` west, ``below`` down, in the NED frame at the start) plus
  a vertical oscillation; ``tip_deflection_xz`` = the same oscillation, the sum of the step responses of one
  damped oscillator (omega_n, zeta) started at each excitation, ``z(t) = sum_e H(t - t_e) a_e [1 - exp(-sigma tau)
  (cos(omega_d tau) + sigma/omega_d sin(omega_d tau))]``, ``tau = t - t_e``: after each excitation the signal is
  a constant plus a single damped sinusoid, so the frequency/damping estimates must return (omega_n, zeta).
  ``tip_deflection_xy`` is a second mode (omega_n2, zeta2) started at the first excitation only.
* LV: ``r_cd + d0 up + u (t - t_min) east``: the LV-CD distance is ``sqrt(d0^2 + u^2 (t - t_min)^2)``,
  minimum d0 at t_min (a sample time).
* Cable: constant end forces ``F_ac``, ``F_cd``; the work the vehicles do on the cable is then exactly
  ``W_in(t) = -F_ac . (r_ac(t) - r_ac(0)) - F_cd . (r_cd(t) - r_cd(0))``; the strain energy is set so that the
  cable's energy (kinetic + strain + potential of its points) changes by ``W_in(t) - p_loss t``: the energy
  residual ``W_in - dE`` must be ``+p_loss t`` (a constant dissipated power).
"""
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic, flight_path_angles, geodetic_from_ecef

from .bagio import interface_typestore, make_message
from .metrics import cable_potential_J
from iac_core.constants import OMEGA_EARTH_RADPS

__all__ = ['SyntheticTruth', 'write_synthetic_bag']


@dataclass
class SyntheticTruth:
    dt_s: float = 0.05
    duration_s: float = 30.0
    t_exc_s: tuple = (10.0, 20.0)
    omega_n: float = 1.2            # rad/s, xz mode
    zeta: float = 0.08
    amp_m: tuple = (4.0, -2.5)      # a_e per excitation
    omega_n2: float = 0.7           # xy mode
    zeta2: float = 0.15
    amp2_m: float = 1.5
    lat_deg: float = 45.0
    lon_deg: float = 10.0
    h0_m: float = 10000.0
    v_ac_mps: float = 140.0
    behind_m: float = 250.0
    below_m: float = 150.0
    d0_m: float = 50.0              # min LV-CD distance
    t_min_s: float = 17.5
    u_mps: float = 12.0
    f_ac_N: tuple = (-3000.0, 2000.0, 1000.0)   # cable force on the AC, ECEF
    f_cd_N: tuple = (2500.0, -1500.0, -400.0)   # cable force on the CD, ECEF
    p_loss_W: float = 150.0         # dissipated power: residual = +p_loss t
    cable_mass_kg: float = 500.0
    n_points: int = 5
    tension_ac_N: float = 30000.0
    tension_cd_N: float = 25000.0
    arrays: dict = field(default_factory=dict, repr=False)

    @property
    def t_s(self):
        n = int(round(self.duration_s / self.dt_s))
        return np.arange(n + 1) * self.dt_s

    def scenario(self):
        return {'name': 'synthetic', 'description': 'synthetic bag with known answers', 'macro_step_s': self.dt_s,
                'duration_s': self.duration_s,
                'environment': {'gravity': {'model': 'central'}, 'atmosphere': {'model': 'ussa76'},
                                'earth_rotation': True},
                'vehicles': {'lv': {'type': 'lv', 'command': {'alpha_deg': 18.0}},
                             'ac': {'type': 'ac', 'command': {'throttle': 0.5}},
                             'cd': {'type': 'cd', 'command': {'alpha_deg': 4.0},
                                    'schedule': [{'t_s': self.t_exc_s[0], 'alpha_deg': 8.0},
                                                 {'t_s': self.t_exc_s[1], 'alpha_deg': 4.0, 'mu_deg': 20.0}]}},
                'cable': {'model': 'modal_beam', 'link': ['ac', 'cd'], 'params': {'mass_kg': self.cable_mass_kg}},
                'sensors': {'lv_cd_distance': {'type': 'distance', 'between': ['lv', 'cd']}}}


def _osc(t, t_exc, amps, wn, zeta):
    """Sum of the step responses of one damped oscillator started at each t_e (z, dz/dt continuous):
    a [1 - exp(-sigma tau) (cos(omega_d tau) + sigma/omega_d sin(omega_d tau))]."""
    sig, wd = zeta * wn, wn * math.sqrt(1.0 - zeta ** 2)
    z = np.zeros_like(t)
    zd = np.zeros_like(t)
    for te, a in zip(t_exc, amps):
        tau = t - te
        m = tau >= 0
        e = np.exp(-sig * tau[m])
        z[m] += a * (1.0 - e * (np.cos(wd * tau[m]) + sig / wd * np.sin(wd * tau[m])))
        zd[m] += a * wn ** 2 / wd * e * np.sin(wd * tau[m])
    return z, zd


def _vstate(ts, name, vtype, k, t_ns, r, v):
    lat, lon, h = geodetic_from_ecef(r)
    C = dcm_ned_from_ecef(lat, lon)
    v_ned = C @ v
    g, chi = flight_path_angles(v_ned)
    x = {'header.stamp.sec': t_ns // 10 ** 9, 'header.stamp.nanosec': t_ns % 10 ** 9, 'header.frame_id': 'ecef',
         'name': name, 'vehicle_type': vtype, 'step': k, 'mass': 1000.0,
         'position_ecef.x': r[0], 'position_ecef.y': r[1], 'position_ecef.z': r[2],
         'velocity_ecef.x': v[0], 'velocity_ecef.y': v[1], 'velocity_ecef.z': v[2],
         'lat_geodetic': float(lat), 'lon': float(lon), 'alt': float(h), 'radius': float(np.linalg.norm(r)),
         'velocity_ned.x': v_ned[0], 'velocity_ned.y': v_ned[1], 'velocity_ned.z': v_ned[2],
         'gamma': float(g), 'chi': float(chi), 'airspeed': float(np.linalg.norm(v)), 'mach': 0.5}
    return make_message(ts, 'iac_interfaces/msg/VehicleState', **x)


def write_synthetic_bag(path, truth=None, storage='mcap', with_lv=True, with_sensor=True, with_cable=True):
    """Write the synthetic bag to ``path`` (a new directory); returns the :class:`SyntheticTruth` with the
    generated arrays in ``truth.arrays`` (t, r_ac, r_cd, r_lv, distance, z, w_in, residual)."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    tr = truth or SyntheticTruth()
    ts = interface_typestore()
    t = tr.t_s
    n = t.size
    lat0, lon0 = math.radians(tr.lat_deg), math.radians(tr.lon_deg)
    r0 = ecef_from_geodetic(lat0, lon0, tr.h0_m)
    C0 = dcm_ned_from_ecef(lat0, lon0)          # NED <- ECEF at the start
    east, down = C0[1], C0[2]                   # (north = C0[0] is not needed)
    v_ac = tr.v_ac_mps * east
    r_ac = r0 + t[:, None] * v_ac
    z, zd = _osc(t, tr.t_exc_s, tr.amp_m, tr.omega_n, tr.zeta)
    y2, _ = _osc(t, tr.t_exc_s[:1], (tr.amp2_m,), tr.omega_n2, tr.zeta2)
    r_cd = r_ac - tr.behind_m * east + tr.below_m * down - z[:, None] * down
    v_cd = v_ac[None, :] - zd[:, None] * down
    rel = tr.d0_m * (-down)[None, :] + (tr.u_mps * (t - tr.t_min_s))[:, None] * east[None, :]
    r_lv = r_cd + rel
    v_lv = v_cd + tr.u_mps * east
    dist = np.linalg.norm(rel, axis=1)
    f_ac, f_cd = np.asarray(tr.f_ac_N), np.asarray(tr.f_cd_N)
    w_in = -(r_ac - r_ac[0]) @ f_ac - (r_cd - r_cd[0]) @ f_cd
    s = np.linspace(0.0, 1.0, tr.n_points)
    pts = r_ac[:, None, :] + s[None, :, None] * (r_cd - r_ac)[:, None, :]       # straight chord
    u = cable_potential_J(pts.reshape(n, -1), tr.cable_mass_kg, OMEGA_EARTH_RADPS)
    kin = 0.5 * tr.cable_mass_kg * np.sum((0.5 * (v_ac[None, :] + v_cd)) ** 2, axis=1)
    strain = 1e4 + w_in - tr.p_loss_W * t - kin - (u - u[0]) + kin[0]
    tr.arrays = {'t': t, 'r_ac': r_ac, 'r_cd': r_cd, 'r_lv': r_lv, 'distance': dist, 'z': z, 'y2': y2,
                 'w_in': w_in, 'residual': tr.p_loss_W * t}

    path = Path(path)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP if storage == 'mcap'
                else StoragePlugin.SQLITE3) as w:
        def conn(topic, typ):
            return w.add_connection(topic, typ, typestore=ts)
        c_clock = conn('/clock', 'rosgraph_msgs/msg/Clock')
        c_scen = conn('/sim/scenario', 'std_msgs/msg/String')
        c_ver = conn('/sim/version', 'std_msgs/msg/String')
        c_status = conn('/sim/status', 'iac_interfaces/msg/RunStatus')
        vehicles = [('ac', 'ac', r_ac, np.repeat(v_ac[None, :], n, 0)), ('cd', 'cd', r_cd, v_cd)]
        if with_lv:
            vehicles.insert(0, ('lv', 'lv', r_lv, v_lv))
        c_state = {name: conn(f'/{name}/state', 'iac_interfaces/msg/VehicleState') for name, *_ in vehicles}
        if with_cable:
            c_cs = conn('/cable/state', 'iac_interfaces/msg/CableState')
            c_cf = conn('/cable/force', 'iac_interfaces/msg/InterfaceForce')
        if with_sensor and with_lv:
            c_sens = conn('/sensors/lv_cd_distance', 'iac_interfaces/msg/RelativeDistance')
        ser = ts.serialize_cdr
        scen_text = yaml.safe_dump(tr.scenario(), sort_keys=False)
        w.write(c_scen, 0, ser(make_message(ts, 'std_msgs/msg/String', data=scen_text),
                               'std_msgs/msg/String'))
        w.write(c_ver, 0, ser(make_message(ts, 'std_msgs/msg/String', data='synthetic 0'), 'std_msgs/msg/String'))
        for k in range(n):
            t_ns = int(round(t[k] * 1e9))
            hdr = {'header.stamp.sec': t_ns // 10 ** 9, 'header.stamp.nanosec': t_ns % 10 ** 9,
                   'header.frame_id': 'ecef'}
            w.write(c_clock, t_ns, ser(make_message(ts, 'rosgraph_msgs/msg/Clock', **{
                'clock.sec': t_ns // 10 ** 9, 'clock.nanosec': t_ns % 10 ** 9}), 'rosgraph_msgs/msg/Clock'))
            for name, vt, R, V in vehicles:
                w.write(c_state[name], t_ns, ser(_vstate(ts, name, vt, k, t_ns, R[k], V[k]),
                                                 'iac_interfaces/msg/VehicleState'))
            if with_cable:
                cs = make_message(ts, 'iac_interfaces/msg/CableState', **hdr, step=k, name='cable', model='modal_beam',
                                  tip_deflection_xy=y2[k], tip_deflection_xz=z[k], tip_lengthening=0.02,
                                  tip_torsion=0.0, tension_aircraft=tr.tension_ac_N, tension_device=tr.tension_cd_N,
                                  strain_energy=strain[k], kinetic_energy=kin[k], substeps=1,
                                  points_ecef=pts[k].reshape(-1), elastic_coordinates=[0.0, 0.0])
                w.write(c_cs, t_ns, ser(cs, 'iac_interfaces/msg/CableState'))
                cf = make_message(ts, 'iac_interfaces/msg/InterfaceForce', **hdr, step=k, name='cable',
                                  aircraft='ac', device='cd',
                                  force_on_aircraft=dict(zip('xyz', f_ac)), force_on_device=dict(zip('xyz', f_cd)))
                w.write(c_cf, t_ns, ser(cf, 'iac_interfaces/msg/InterfaceForce'))
            if with_sensor and with_lv:
                rd = make_message(ts, 'iac_interfaces/msg/RelativeDistance', **hdr, step=k, sensor='lv_cd_distance',
                                  target='lv', reference='cd', distance=dist[k])
                w.write(c_sens, t_ns, ser(rd, 'iac_interfaces/msg/RelativeDistance'))
        st = make_message(ts, 'iac_interfaces/msg/RunStatus', state=2, message='done', step=n - 1, last_step=n - 1,
                          sim_time=float(t[-1]), **{'stamp.sec': int(round(t[-1] * 1e9)) // 10 ** 9,
                                                    'stamp.nanosec': int(round(t[-1] * 1e9)) % 10 ** 9})
        w.write(c_status, int(round(t[-1] * 1e9)), ser(st, 'iac_interfaces/msg/RunStatus'))
    return tr
