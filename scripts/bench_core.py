#!/usr/bin/env python3
"""Micro-benchmark of the physics core's per-step hot paths (microseconds per call).

Prints, for each hot path of the distributed runtime's macro step, the best (minimum over rounds) and the
median time per call, by default in process CPU time (``--clock wall`` for wall time); the minimum is the robust
figure on a loaded machine. ``--baseline DIR`` times another copy of the package (e.g. an older revision) in turns
with the current one and prints the speed-up. ``--json FILE`` also writes the
numbers as {name: {"min_us": .., "median_us": .., ["baseline_min_us": .., ...]}}.

    .venv/bin/python scripts/bench_core.py [--json FILE] [--repeat 15] [--budget 0.02] [--only TEXT]

Paths: full ``Environment.sample`` (EGM96 degree 8 + USSA76) for 1 and 25 points,
``Environment.sample_with_gradients`` for 1 and 25 points (the environment node's per-step call; also with the
gradients of the 3 vehicle points only),
``LinearizedEnvironment.sample`` (one point; 4 calls per RK4 step), ``dynamics.step`` of LV / AC / CD with a
``LinearizedEnvironment`` (the vehicle nodes' per-step call), the CD with an ``ImpedanceForce`` (cable end),
the same steps with a stub environment (dynamics code alone), ``vehicle_outputs`` of each vehicle, the parts
(gravity, atmosphere, geodetic conversion), and the core work of one study-2 macro step as the distributed runtime
does it (``sample_with_gradients`` of the 25 points, then per vehicle a ``LinearizedEnvironment`` from its point,
``vehicle_outputs`` and ``dynamics.step``).

Timing note: the minimum over rounds of CPU time is the robust figure, but it still depends on the allocator's state
(a fresh array of ~0.1 MB can cost page faults on every call, so the same code can be 2-3x slower in one process
than in another); compare a baseline in the same process (``--baseline``), in both orders.
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # house rule (this script touches no ROS)

import argparse  # noqa: E402
import importlib  # noqa: E402
import importlib.util  # noqa: E402
import inspect  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from types import SimpleNamespace  # noqa: E402

import numpy as np  # noqa: E402

DT_S = 0.02


_CLOCK = time.process_time      # CPU time of this process: robust to other processes on a loaded machine (--clock)


def _batch(fn, budget_s):
    fn()
    t0 = time.perf_counter()
    fn()
    return max(1, int(budget_s / max(time.perf_counter() - t0, 1e-7)))


def timeit(fns, repeat, budget_s):
    """[(min, median) seconds per call] of each fn in ``fns`` over ``repeat`` rounds of ~budget_s batches; the
    functions take turns within each round, so a baseline and the current code see the same machine load."""
    ns = [_batch(fn, budget_s) for fn in fns]
    per = [[] for _ in fns]
    for _ in range(repeat):
        for k, (fn, n) in enumerate(zip(fns, ns)):
            t0 = _CLOCK()
            for _ in range(n):
                fn()
            per[k].append((_CLOCK() - t0) / n)
    return [(min(p), statistics.median(p)) for p in per]


def load_package(pkg='iac_core', path=None):
    """Namespace of the modules the benchmark uses, from the installed ``iac_core`` or (``path``: a directory
    holding another copy of the package, e.g. from ``git archive``) that copy imported as ``pkg``."""
    if path is not None and pkg not in sys.modules:
        spec = importlib.util.spec_from_file_location(pkg, os.path.join(path, '__init__.py'),
                                                      submodule_search_locations=[path])
        mod = importlib.util.module_from_spec(spec)
        sys.modules[pkg] = mod
        spec.loader.exec_module(mod)
    m = {k: importlib.import_module(f'{pkg}.{k}') for k in ('dynamics', 'earth', 'atmosphere', 'coupling',
                                                               'environment', 'gravity', 'vehicles')}
    return SimpleNamespace(dynamics=m['dynamics'], earth=m['earth'], Ussa76=m['atmosphere'].Ussa76,
                           ImpedanceForce=m['coupling'].ImpedanceForce, Environment=m['environment'].Environment,
                           LinearizedEnvironment=m['environment'].LinearizedEnvironment,
                           Egm96Gravity=m['gravity'].Egm96Gravity, GliderCommand=m['vehicles'].GliderCommand,
                           AircraftCommand=m['vehicles'].AircraftCommand, load_vehicle=m['vehicles'].load_vehicle)


class _StubEnv:
    """Returns a fixed EnvSample: the cost of the dynamics code alone."""

    def __init__(self, sample, omega):
        self._s = sample
        self.omega_ecef_radps = omega
        self.earth_rotation = True
        self.flat_earth_origin = None

    def sample(self, r):
        return self._s


def build(P):
    earth = P.earth
    env = P.Environment(P.Egm96Gravity(8), P.Ussa76(), wind_ned_mps=(10.0, 5.0, 0.0))
    lat, lon = math.radians(45.0), math.radians(10.0)
    r_lv = earth.ecef_from_geodetic(lat, lon, 30000.0)
    r_ac = earth.ecef_from_geodetic(lat, lon + 1e-3, 8000.0)
    r_cd = earth.ecef_from_geodetic(lat - 1e-3, lon + 1e-3, 7800.0)
    c = earth.dcm_ned_from_ecef(lat, lon)
    cable = r_ac + np.linspace(0.0, 1.0, 22)[:, None] * (r_cd - r_ac)[None, :]   # cable points, ends included
    pts25 = np.vstack((r_lv, r_ac, r_cd, cable))                                    # 3 vehicles + 22 cable points
    v_lv = c.T @ np.array([600.0, 50.0, 80.0])
    v_ac = c.T @ np.array([200.0, 5.0, 10.0])
    v_cd = c.T @ np.array([198.0, 4.0, 12.0])
    veh = {k: P.load_vehicle(k) for k in ('lv', 'ac', 'cd')}
    cmd = {'lv': P.GliderCommand(0.1, 0.2, 0.0), 'ac': P.AircraftCommand(0.5, 1.0, 0.05, 0.04),
           'cd': P.GliderCommand(0.05, -0.1, 0.01)}
    xs = {'lv': np.concatenate((r_lv, v_lv)), 'ac': np.concatenate((r_ac, v_ac)), 'cd': np.concatenate((r_cd, v_cd))}
    lins, stubs = {}, {}
    for k, x in xs.items():
        s, g = env.sample_with_gradients(x[:3])
        lins[k] = P.LinearizedEnvironment(s, g, x[:3], env.omega_ecef_radps)
        stubs[k] = _StubEnv(s, env.omega_ecef_radps)
    imp = P.ImpedanceForce(f0_ecef_N=c.T @ np.array([-2e4, 0.0, -5e3]), stiffness_Npm=-50.0 * np.eye(3),
                         damping_Nspm=-20.0 * np.eye(3), r0_ecef_m=r_cd, v0_ecef_mps=v_cd)
    stiff = P.ImpedanceForce(f0_ecef_N=c.T @ np.array([-2e4, 0.0, -5e3]), stiffness_Npm=-1e7 * np.eye(3),
                           damping_Nspm=-1e4 * np.eye(3), r0_ecef_m=r_cd, v0_ecef_mps=v_cd)
    return env, pts25, veh, cmd, xs, lins, stubs, imp, stiff


def cases(P):
    """[(name, fn)] of the hot paths with the modules of namespace P (see load_package)."""
    env, pts25, veh, cmd, xs, lins, stubs, imp, stiff = build(P)
    earth, dynamics, LinearizedEnvironment = P.earth, P.dynamics, P.LinearizedEnvironment
    r1 = xs['ac'][:3].copy()
    alt25 = env.local_frame(pts25)[2]
    lin_s, lin_g = env.sample_with_gradients(r1)
    offsets = np.vstack((np.zeros(3), 10.0 * np.eye(3), -10.0 * np.eye(3)))
    pts175 = np.repeat(pts25, 7, axis=0) + np.tile(offsets, (25, 1))
    out = [
        ('Environment.sample 1 pt', lambda: env.sample(r1)),
        ('Environment.sample 25 pts', lambda: env.sample(pts25)),
        ('Environment.sample_with_gradients 1 pt', lambda: env.sample_with_gradients(r1)),
        ('Environment.sample_with_gradients 25 pts', lambda: env.sample_with_gradients(pts25)),
        ('LinearizedEnvironment.sample 1 pt', lambda: lins['ac'].sample(r1 + 1.0)),
        ('LinearizedEnvironment construction', lambda: LinearizedEnvironment(lin_s, lin_g, r1, env.omega_ecef_radps)),
        ('Egm96Gravity.gravitation_ecef 1 pt', lambda: env.gravity.gravitation_ecef(r1)),
        ('Egm96Gravity.gravitation_ecef 175 pts', lambda: env.gravity.gravitation_ecef(pts175)),
        ('Ussa76.sample 1 pt', lambda: env.atmosphere.sample(alt25[:1])),
        ('Ussa76.sample 50 pts', lambda: env.atmosphere.sample(np.concatenate((alt25, alt25)))),
        ('earth.geodetic_from_ecef 1 pt', lambda: earth.geodetic_from_ecef(r1[None, :])),
        ('earth.geodetic_from_ecef 25 pts', lambda: earth.geodetic_from_ecef(pts25)),
    ]
    if 'gradient_points' in inspect.signature(env.sample_with_gradients).parameters:     # not in older copies
        out.insert(4, ('Environment.sample_with_gradients 25 pts, gradients of 3',
                       lambda: env.sample_with_gradients(pts25, gradient_points=(0, 1, 2))))
    for k in ('lv', 'ac', 'cd'):
        out.append((f'dynamics.step {k} LinearizedEnvironment',
                    lambda k=k: dynamics.step(0.0, DT_S, xs[k], veh[k], cmd[k], lins[k])))
    out.append(('dynamics.step cd LinearizedEnvironment + ImpedanceForce',
                lambda: dynamics.step(0.0, DT_S, xs['cd'], veh['cd'], cmd['cd'], lins['cd'], imp)))
    out.append(('dynamics.step cd LinearizedEnvironment + stiff ImpedanceForce',
                lambda: dynamics.step(0.0, DT_S, xs['cd'], veh['cd'], cmd['cd'], lins['cd'], stiff)))
    for k in ('lv', 'ac'):
        out.append((f'dynamics.step {k} stub environment',
                    lambda k=k: dynamics.step(0.0, DT_S, xs[k], veh[k], cmd[k], stubs[k])))
    out.append(('dynamics.step ac full Environment',
                lambda: dynamics.step(0.0, DT_S, xs['ac'], veh['ac'], cmd['ac'], env)))
    out.append(('dynamics.vehicle_outputs ac LinearizedEnvironment',
                lambda: dynamics.vehicle_outputs(0.0, xs['ac'], veh['ac'], cmd['ac'], lins['ac'])))
    out.append(('dynamics.vehicle_outputs lv LinearizedEnvironment',
                lambda: dynamics.vehicle_outputs(0.0, xs['lv'], veh['lv'], cmd['lv'], lins['lv'])))
    f_cd = imp(0.0, xs['cd'])
    out.append(('dynamics.vehicle_outputs cd LinearizedEnvironment + force',
                lambda: dynamics.vehicle_outputs(0.0, xs['cd'], veh['cd'], cmd['cd'], lins['cd'], f_cd)))
    omega = env.omega_ecef_radps

    def macro_step():
        s, g = env.sample_with_gradients(pts25)
        for i, k in enumerate(('lv', 'ac', 'cd')):           # pts25 starts with the three vehicles
            lin = LinearizedEnvironment(s.point(i), g.point(i), xs[k][:3], omega)
            dynamics.vehicle_outputs(0.0, xs[k], veh[k], cmd[k], lin, f_cd if k == 'cd' else None)
            dynamics.step(0.0, DT_S, xs[k], veh[k], cmd[k], lin, imp if k == 'cd' else None)
    out.append(('study-2 macro step: env 25 pts + 3 x (linearize, outputs, step)', macro_step))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--json', metavar='FILE', help='also write the results as JSON')
    ap.add_argument('--repeat', type=int, default=15, help='rounds per case (default 15)')
    ap.add_argument('--budget', type=float, default=0.02, help='seconds per batch (default 0.02)')
    ap.add_argument('--only', default='', help='run only cases whose name contains this text')
    ap.add_argument('--baseline', metavar='DIR', help='another copy of the iac_core package directory (e.g. '
                    '"git archive <rev> ros_ws/src/iac_core/iac_core | tar -x -C /tmp/base"), timed in turns '
                    'with the current one')
    ap.add_argument('--clock', choices=('cpu', 'wall'), default='cpu',
                    help='cpu: process CPU time (default; not inflated by other processes), wall: perf_counter')
    args = ap.parse_args(argv)
    global _CLOCK
    _CLOCK = time.process_time if args.clock == 'cpu' else time.perf_counter
    cur = cases(load_package())
    base = dict(cases(load_package('iac_core_baseline', args.baseline))) if args.baseline else {}
    res = {}
    width = 62
    head = f'{"hot path":<{width}} {"min us":>10} {"median us":>10}'
    print(head + (f' {"base min":>10} {"base med":>10} {"speed-up":>8}' if base else ''), flush=True)
    for name, fn in cur:
        if args.only and args.only not in name:
            continue
        fns = [fn] + ([base[name]] if name in base else [])
        times = timeit(fns, args.repeat, args.budget)
        (lo, med) = times[0]
        res[name] = {'min_us': lo * 1e6, 'median_us': med * 1e6}
        line = f'{name:<{width}} {lo * 1e6:10.1f} {med * 1e6:10.1f}'
        if len(times) > 1:
            blo, bmed = times[1]
            res[name].update(baseline_min_us=blo * 1e6, baseline_median_us=bmed * 1e6)
            line += f' {blo * 1e6:10.1f} {bmed * 1e6:10.1f} {blo / lo:7.1f}x'
        print(line, flush=True)
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump(res, fh, indent=1)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
