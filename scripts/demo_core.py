#!/usr/bin/env python3
"""Monolithic demo of the physics core alone (no ROS): the aircraft in a 100 s descent.

The 747-like towing aircraft (AC) starts at 12 km, 260 m/s, heading east at 45 N 10 E and flies a 100 s
continuous descent over the rotating WGS84 Earth (USSA76 atmosphere, EGM96 gravity to degree/order 8). Its
commands are trimmed at t = 0 for a steady descent at gamma = -2 deg (pitch theta and throttle c_s solved so that
dV/dt = 0 and dgamma/dt = 0; c_a = 1, bank 0) and then held. Integrated by the monolithic reference runner
(solve_ivp DOP853, rtol 1e-10).

Prints a summary table (initial/final altitude, speed, Mach, gamma, chi, load factor, throttle) and writes
OUT/summary.json and OUT/trajectory.csv.
"""
import argparse
import json
import math
import os
import sys
import time

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import numpy as np  # noqa: E402
from scipy.optimize import fsolve  # noqa: E402

from iac_core.dynamics import vehicle_outputs  # noqa: E402
from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic  # noqa: E402
from iac_core.environment import Environment  # noqa: E402
from iac_core.monolithic import MonolithicRunner  # noqa: E402
from iac_core.vehicles import AircraftCommand, load_vehicle  # noqa: E402

LAT_DEG, LON_DEG, ALT_M, SPEED_MPS, CHI_DEG, GAMMA0_DEG = 45.0, 10.0, 12000.0, 260.0, 90.0, -2.0
T_END_S, OUTPUT_DT_S = 100.0, 1.0


def make_environment():
    from iac_core.atmosphere import Ussa76
    from iac_core.gravity import Egm96Gravity
    return Environment(Egm96Gravity(degree=8), Ussa76(), earth_rotation=True)


def initial_state():
    lat, lon = math.radians(LAT_DEG), math.radians(LON_DEG)
    g0, c0 = math.radians(GAMMA0_DEG), math.radians(CHI_DEG)
    v_ned = SPEED_MPS * np.array([math.cos(g0) * math.cos(c0), math.cos(g0) * math.sin(c0), -math.sin(g0)])
    return np.concatenate((ecef_from_geodetic(lat, lon, ALT_M), dcm_ned_from_ecef(lat, lon).T @ v_ned)), v_ned


def trim(ac, env, x0, v_ned):
    """(theta, throttle) with zero along-path and zero vertical-plane normal acceleration at t = 0."""
    c_ne = dcm_ned_from_ecef(math.radians(LAT_DEG), math.radians(LON_DEG))
    t_hat = v_ned / np.linalg.norm(v_ned)
    n_hat = np.cross(t_hat, np.cross(np.array([0.0, 0.0, -1.0]), t_hat))   # up, normal to the path
    n_hat /= np.linalg.norm(n_hat)

    def resid(p):
        cmd = AircraftCommand(throttle=p[1], c_a=1.0, psi_rad=math.radians(CHI_DEG), theta_rad=p[0])
        a_ned = c_ne @ vehicle_outputs(0.0, x0, ac, cmd, env).accel_ecef_mps2
        return [a_ned @ t_hat, a_ned @ n_hat]

    sol, info, ok, msg = fsolve(resid, [math.radians(2.0), 0.5], full_output=True, xtol=1e-12)
    if ok != 1:
        raise RuntimeError(f'trim failed: {msg}')
    return AircraftCommand(throttle=float(sol[1]), c_a=1.0, psi_rad=math.radians(CHI_DEG), theta_rad=float(sol[0]))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--out', default='runs/latest', help='output directory (summary.json, trajectory.csv)')
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    t_start = time.perf_counter()
    env = make_environment()
    ac = load_vehicle('ac')
    x0, v_ned = initial_state()
    cmd = trim(ac, env, x0, v_ned)
    runner = MonolithicRunner(env, {'ac': (ac, x0, [(0.0, cmd)])}, rtol=1e-10)
    res = runner.run(T_END_S, OUTPUT_DT_S)
    wall = time.perf_counter() - t_start
    o = res.outputs['ac']
    rows = [('altitude_m', 'alt_geodetic_m', 1.0, '{:.1f}'), ('speed_mps', 'ground_speed_mps', 1.0, '{:.2f}'),
            ('airspeed_mps', 'airspeed_mps', 1.0, '{:.2f}'), ('mach', 'mach', 1.0, '{:.4f}'),
            ('gamma_deg', 'gamma_rad', 180 / math.pi, '{:.3f}'), ('chi_deg', 'chi_rad', 180 / math.pi, '{:.3f}'),
            ('alpha_deg', 'alpha_rad', 180 / math.pi, '{:.3f}'), ('load_factor', 'load_factor', 1.0, '{:.4f}'),
            ('throttle', 'throttle', 1.0, '{:.4f}'), ('thrust_N', 'thrust_N', 1.0, '{:.0f}'),
            ('drag_N', 'drag_N', 1.0, '{:.0f}'), ('dynamic_pressure_Pa', 'dynamic_pressure_Pa', 1.0, '{:.1f}')]
    summary = {'scenario': 'AC 100 s descent from 12 km at 260 m/s (monolithic demo)',
               'environment': {'gravity': 'egm96 degree 8', 'atmosphere': 'ussa76', 'earth_rotation': True},
               'integrator': {'method': 'DOP853', 'rtol': 1e-10, 'rhs_evaluations': res.nfev},
               'trim': {'theta_deg': math.degrees(cmd.theta_rad), 'throttle': cmd.throttle,
                        'psi_deg': math.degrees(cmd.psi_rad), 'c_a': cmd.c_a, 'gamma0_deg': GAMMA0_DEG},
               'initial': {}, 'final': {}, 'aero_clamped_any': bool(np.any(o['aero_clamped'])),
               'wall_time_s': wall}
    print(f'AC monolithic demo: {T_END_S:.0f} s descent, USSA76 + EGM96 deg 8, rotating Earth '
          f'(trim theta {math.degrees(cmd.theta_rad):.3f} deg, throttle {cmd.throttle:.4f})')
    print(f'{"quantity":<22}{"initial":>14}{"final":>14}')
    for label, key, scale, fmt in rows:
        a, b = float(o[key][0]) * scale, float(o[key][-1]) * scale
        summary['initial'][label], summary['final'][label] = a, b
        print(f'{label:<22}{fmt.format(a):>14}{fmt.format(b):>14}')
    print(f'aero table clamped at any output: {summary["aero_clamped_any"]}; rhs evaluations {res.nfev}; '
          f'wall time {wall:.2f} s')
    with open(os.path.join(args.out, 'summary.json'), 'w') as fh:
        json.dump(summary, fh, indent=2)
    cols = ['t_s', 'alt_geodetic_m', 'lat_geodetic_rad', 'lon_rad', 'ground_speed_mps', 'airspeed_mps', 'mach',
            'gamma_rad', 'chi_rad', 'alpha_rad', 'load_factor', 'thrust_N', 'drag_N', 'lift_N']
    data = np.column_stack([o[c] for c in cols])
    np.savetxt(os.path.join(args.out, 'trajectory.csv'), data, delimiter=',', header=','.join(cols), comments='')
    print(f'wrote {os.path.join(args.out, "summary.json")} and trajectory.csv')
    return 0


if __name__ == '__main__':
    sys.exit(main())
