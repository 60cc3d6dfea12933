#!/usr/bin/env python3
"""Benchmark of the cable models (iac_core.cable) on one core.

Default towed configuration: AC in level flight at 12 km, 260 m/s (heading north, 45 deg N), the 300 m /
500 kg steel cable, the CD at the towed static equilibrium offset (device drag 5000 N, weight 1323.90 N) and
moving with the AC; macro step 0.02 s. The environment (USSA76, J2 gravity, rotating Earth) is sampled once
per macro step at the model's interpolation points *outside* the timed region (in the distributed runtime
the sample comes from the environment node); its cost is printed separately. The CD is a 135 kg point mass
with a quadratic drag, integrated with the returned impedance (also outside the timed region).

Prints and (with --json FILE) writes, per model (lumped_mass, rigid, modal_beam if importable):

    {model: {real_time_factor, wall_s_per_sim_s, substeps_per_macro_step, resolution, scaling: {N: {...}}}}

real_time_factor = simulated seconds per wall second at the default resolution; lumped_mass runs at
min(dt, its stable coupling limit max_macro_step_s), reported as macro_step_s. Scaling: lumped_mass
segments 10/20/40/80, modal_beam modes 1/2/4, rigid load points 11/21/41. Goal (issue 3): >= 50x.

    bench_cable.py [--json FILE] [--sim-seconds S] [--dt S]
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # house rule (no ROS used here)
for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')                         # one core

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / 'ros_ws' / 'src' / 'iac_core'))

from iac_core.atmosphere import Ussa76  # noqa: E402
from iac_core.cable import make_cable, towed_equilibrium  # noqa: E402
from iac_core.cable.base import AircraftEnd, CableEnds, CableParams, DeviceEnd, cable_frame  # noqa: E402
from iac_core.cable.statics import equilibrium_points_ecef  # noqa: E402
from iac_core.coupling import ImpedanceForce  # noqa: E402
from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic  # noqa: E402
from iac_core.environment import Environment  # noqa: E402
from iac_core.gravity import make_gravity  # noqa: E402

LAT, LON, ALT, V = math.radians(45.0), math.radians(10.0), 12000.0, 260.0
DEVICE_DRAG_N, DEVICE_WEIGHT_N = 5000.0, 1323.90
DEFAULTS = {'lumped_mass': ('n_segments', 20, [10, 20, 40, 80]),
            'modal_beam': ('n_modes', 1, [1, 2, 4]),
            'rigid': ('n_points', 21, [11, 21, 41])}


class _Device:
    """The CD as a point mass (135 kg) with a quadratic drag (5000 N at 260 m/s), gravity and Coriolis,
    integrated over each macro step with the cable's impedance force (trapezoidal, implicit in K, C)."""

    def __init__(self, r, v, env, n_inner=2):
        self.m, self.r, self.v, self.env, self.n_inner = 135.0, r.copy(), v.copy(), env, n_inner
        self.k_drag = DEVICE_DRAG_N / V**2
        self.a = self._other(self.r, self.v) / self.m

    def _other(self, r, v):
        s = self.env.sample(r[None, :])
        w = self.env.omega_ecef_radps
        vr = v - s.wind_ecef_mps[0]
        return (-self.k_drag * np.linalg.norm(vr) * vr + self.m * s.gravity_ecef_mps2[0]
                - 2.0 * self.m * np.cross(w, v))

    def end(self):
        return DeviceEnd(self.r, self.v, self.a)

    def advance(self, res, dt):
        imp = ImpedanceForce(res.force_on_device_ecef_N, res.stiffness_device_Npm, res.damping_device_Nspm,
                             self.r.copy(), self.v.copy(), self.a.copy(), res.force_rate_device_ecef_Nps)
        k, c, m, h = imp.stiffness_Npm, imp.damping_Nspm, self.m, dt / self.n_inner
        r, v = self.r.copy(), self.v.copy()
        for j in range(self.n_inner):
            fo = self._other(r, v)
            f0 = imp(j * h, np.concatenate((r, v))) + fo
            a1 = imp.affine_part((j + 1) * h) + fo
            v1 = np.linalg.solve(m * np.eye(3) - 0.5 * h * c - 0.25 * h * h * k,
                                 m * v + 0.5 * h * f0 + 0.5 * h * (a1 + k @ (r + 0.5 * h * v)))
            r, v = r + 0.5 * h * (v + v1), v1
        self.r, self.v = r, v
        self.a = (imp(dt, np.concatenate((r, v))) + self._other(r, v)) / m


def _setup():
    env = Environment(make_gravity('j2'), Ussa76(), earth_rotation=True)
    r0 = ecef_from_geodetic(LAT, LON, ALT)
    s0 = env.sample(r0[None, :])
    c_ne = dcm_ned_from_ecef(LAT, LON)
    eq = towed_equilibrium(V, float(s0.density_kgpm3[0]), DEVICE_DRAG_N, DEVICE_WEIGHT_N, CableParams(),
                           gravity_mps2=float(np.linalg.norm(s0.gravity_ecef_mps2[0])))
    params = CableParams(phi_rad=eq.phi_chord_rad)
    v_ac = c_ne.T @ np.array([V, 0.0, 0.0])
    r_att0, v_att0, _ = cable_frame(params, AircraftEnd(r0, v_ac, c_ne))
    r_cd0 = equilibrium_points_ecef(params, r_att0, v_att0, env, [params.length_m], equilibrium=eq)[0][0]

    def ac_at(t):
        return AircraftEnd(r0 + v_ac * t, v_ac, c_ne)
    return env, params, eq, ac_at, r_cd0, v_ac


def _run(model, option, value, env, params, eq, ac_at, r_cd0, v_cd0, dt, sim_s):
    opts = {option: value}
    if model == 'modal_beam':     # the ball-joint stiffness the macro-step coupling needs (docs/cable.md, Coupling)
        from iac_core.cable.modal_beam import coupled_joint_stiffness_Npm
        opts['joint_stiffness_Npm'] = coupled_joint_stiffness_Npm(135.0, dt)
    cab = make_cable(model, params, **opts)
    dt = min(dt, 0.999 * getattr(cab, 'max_macro_step_s', math.inf))   # lumped_mass: its stable coupling limit
    if model == 'lumped_mass':      # nodes on the towed equilibrium shape, the CD at its end
        dev = _Device(r_cd0, v_cd0, env)
        cab.initialize(CableEnds(ac_at(0.0), dev.end()), env, mode='equilibrium', equilibrium=eq)
    else:   # straight cable along the equilibrium chord (phi), the CD at its tip (+ the beam's static stretch)
        r_att, _, c_ce = cable_frame(params, ac_at(0.0))
        stretch = 0.5 * (eq.tension_aircraft_N + eq.tension_device_N) / params.ea_N if model == 'modal_beam' else 0.0
        dev = _Device(r_att + params.length_m * (1.0 + stretch) * c_ce[0], v_cd0, env)
        cab.initialize(CableEnds(ac_at(0.0), dev.end()), env, mode='straight')
    n = int(round(sim_s / dt))
    warm = 5
    wall = 0.0
    wall_env = 0.0
    res = None
    for k in range(n + warm):
        ends = CableEnds(ac_at(k * dt), dev.end())
        t0 = time.perf_counter()
        sample = env.sample(cab.interpolation_points_ecef(ends))
        t1 = time.perf_counter()
        res = cab.step(k * dt, dt, ends, sample)
        t2 = time.perf_counter()
        dev.advance(res, dt)
        if k >= warm:
            wall += t2 - t1
            wall_env += t1 - t0
    return {'wall_s_per_sim_s': wall / (n * dt), 'real_time_factor': n * dt / wall, 'macro_step_s': dt,
            'substeps_per_macro_step': int(res.substeps), 'env_sample_wall_s_per_sim_s': wall_env / (n * dt),
            'tension_aircraft_N': res.outputs.tension_aircraft_N}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--json', help='write the results to this file')
    ap.add_argument('--sim-seconds', type=float, default=4.0, help='simulated seconds per measurement')
    ap.add_argument('--dt', type=float, default=0.02, help='macro step [s]')
    args = ap.parse_args(argv)
    if hasattr(os, 'sched_setaffinity'):
        try:
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        except OSError:
            pass
    env, params, eq, ac_at, r_cd0, v_cd0 = _setup()
    import timeit
    a = np.ones((21, 3))
    op_us = min(timeit.repeat(lambda: a[1:] - a[:-1], number=20000, repeat=5)) / 20000 * 1e6
    out = {}
    print(f'cable bench: macro step {args.dt} s, {args.sim_seconds} s simulated per point, towed at 12 km, '
          f'{V} m/s (equilibrium: CD {eq.device_behind_m:.1f} m behind, {eq.device_below_m:.1f} m below, '
          f'T_ac {eq.tension_aircraft_N:.0f} N); machine: a small numpy op {op_us:.2f} us, load '
          f'{os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan"):.1f}')
    for model, (option, default, values) in DEFAULTS.items():
        try:
            make_cable(model, params)
        except ImportError as exc:
            print(f'{model:12s} not available ({exc})')
            continue
        scaling = {}
        for v in values:
            try:
                r = _run(model, option, v, env, params, eq, ac_at, r_cd0, v_cd0, args.dt, args.sim_seconds)
            except Exception as exc:   # report, do not hide: a model that fails in the default loop
                print(f'{model:12s} {option}={v}: FAILED {type(exc).__name__}: {exc}')
                scaling[str(v)] = {'failed': f'{type(exc).__name__}: {exc}'}
                continue
            scaling[str(v)] = {k: r[k] for k in ('wall_s_per_sim_s', 'real_time_factor', 'substeps_per_macro_step',
                                                 'macro_step_s')}
            print(f'{model:12s} {option}={v:<3d} dt {r["macro_step_s"]:.4f} s  wall/sim {r["wall_s_per_sim_s"]:.4f} s/s'
                  f'  RTF {r["real_time_factor"]:7.1f}'
                  f'  substeps {r["substeps_per_macro_step"]:3d}'
                  f'  (env sampling {r["env_sample_wall_s_per_sim_s"]:.4f} s/s)'
                  f'  T_ac {r["tension_aircraft_N"]:.0f} N')
        d = scaling[str(default)]
        out[model] = dict(d, resolution={option: default}, scaling=scaling, goal_real_time_factor=50.0,
                          meets_goal=bool(d.get('real_time_factor', 0.0) >= 50.0), numpy_op_us=op_us,
                          load_average=os.getloadavg()[0] if hasattr(os, 'getloadavg') else None)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=2))
        print(f'wrote {args.json}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
