#!/usr/bin/env python3
"""Run a scenario of the in-air-capturing simulation and record it.

    run_sim.py --scenario <name|path> --out <dir> [--mode processes|single|monolithic] [--duration S]
               [--macro-step S] [--set key=value ...] [--domain-id N] [--storage mcap|sqlite3]
               [--step-timeout S] [--startup-timeout S] [--stop-grace S]   (docs/reliability.md)

processes (default): every node its own OS process, lock-stepped by the clock master over ROS 2 (loopback only).
single: the same node classes in one process (one wait set). monolithic: the iac_core reference runner without
ROS, writing the same topics into a bag. ``--scenario skeleton`` runs the physics-free lock-step skeleton (same
topology and message sizes as study 2; the benchmark baseline).

Writes <out>/bag (rosbag2, MCAP by default) and <out>/summary.json (scenario, mode, steps, wall time, real-time
factor, final states, min LV-CD distance, exit status); logs of each node in <out>/logs/. Exits 0 on success,
non-zero with a one-line reason on stderr otherwise (130 on Ctrl-C, after finalizing the bag).
Every process of a run gets the loopback-only DDS profile (iac_sim.dds_profile: every socket on 127.0.0.1).
Multi-host runs are an explicit opt-in (docs/architecture.md, "Isolation and multi-host"): IAC_MULTI_HOST=1 with
IAC_MULTI_HOST_INTERFACES and IAC_MULTI_HOST_PEERS.
"""
import argparse
import json
import math
import os
import shutil
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if os.environ.get('IAC_MULTI_HOST') != '1':
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
NS_PER_S = 1_000_000_000
SKELETON = 'skeleton'


class RunError(Exception):
    """A one-line reason the run could not be done."""


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', required=True, help='scenario name (scenarios/<name>.yaml), path, or "skeleton"')
    ap.add_argument('--out', required=True, help='output directory (bag, summary.json, logs)')
    ap.add_argument('--mode', choices=('processes', 'single', 'monolithic'), default='processes')
    ap.add_argument('--duration', type=float, help='override the scenario duration [s]')
    ap.add_argument('--macro-step', type=float, help='override the scenario macro step [s]')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='override a scenario value (dotted key path, YAML value); repeatable')
    ap.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID, else 1 + pid %% 100)')
    ap.add_argument('--storage', choices=('mcap', 'sqlite3'), help='bag storage (default: the scenario\'s, else mcap)')
    ap.add_argument('--step-timeout', type=float, default=5.0, help='a participant silent this long fails the run [s]')
    ap.add_argument('--startup-timeout', type=float, default=60.0, help='all participants must register within [s]')
    ap.add_argument('--stop-grace', type=float, default=5.0,
                    help='after the run ended, time the nodes get to exit by themselves before SIGTERM/SIGKILL [s]')
    ap.add_argument('--no-progress', action='store_true', help='no progress output')
    ap.add_argument('--cable-points', type=int, default=21, help='skeleton only: cable interpolation points')
    ap.add_argument('--remote', default='', metavar='NAMES',
                    help='participants started on another host by scripts/run_remote.py (comma separated; needs '
                         'IAC_MULTI_HOST=1: docs/architecture.md, "Isolation and multi-host")')
    ap.add_argument('--skeleton-fault', action='append', default=[], metavar='VEHICLE:PARAM=STEP',
                    help='skeleton only, for tests: fail_at_step / exit_at_step / mute_at_step of a vehicle')
    args = ap.parse_args(argv)
    if args.domain_id is not None and not 0 <= args.domain_id <= 101:
        ap.error(f'--domain-id must be in 0..101 (Fast DDS default ports), got {args.domain_id}')
    for name in ('step_timeout', 'startup_timeout', 'stop_grace'):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0.1):
            ap.error(f'--{name.replace("_", "-")} must be a finite number >= 0.1 [s], got {v}')
    for name in ('duration', 'macro_step'):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v > 0):
            ap.error(f'--{name.replace("_", "-")} must be a finite number > 0, got {v}')
    return args


def seconds_to_ns(s, what):
    ns = round(s * NS_PER_S)
    if abs(ns - s * NS_PER_S) > 1e-3 * max(1.0, s * NS_PER_S) * 1e-6 or ns <= 0:
        raise RunError(f'{what} = {s} s is not a positive whole number of nanoseconds')
    return int(ns)


def _overrides(args):
    ov = list(args.set)
    if args.duration is not None:
        ov.append(f'duration_s={args.duration!r}')
    if args.macro_step is not None:
        ov.append(f'macro_step_s={args.macro_step!r}')
    return ov


def resolve(args, out):
    """(specs, dt_ns, last_step, scenario_file, scenario_name, storage, scenario) for the chosen scenario."""
    if args.scenario == SKELETON:
        from iac_sim import skeleton
        dt_ns = seconds_to_ns(args.macro_step or 0.01, '--macro-step')
        dur_ns = seconds_to_ns(args.duration or 10.0, '--duration')
        if args.set:
            raise RunError('--set does not apply to the skeleton scenario')
        text = (f'# lock-step skeleton (no physics)\nname: skeleton\nmacro_step_s: {dt_ns / NS_PER_S!r}\n'
                f'duration_s: {dur_ns / NS_PER_S!r}\ncable_points: {args.cable_points}\n')
        sf = out / 'scenario.yaml'
        sf.write_text(text)
        faults = {}
        for f in args.skeleton_fault:
            try:
                veh, rest = f.split(':', 1)
                key, val = rest.split('=', 1)
                if key not in ('fail_at_step', 'exit_at_step', 'mute_at_step'):
                    raise ValueError
                faults.setdefault(veh, {})[key] = int(val)
            except ValueError:
                raise RunError(f'--skeleton-fault {f!r}: expected VEHICLE:fail_at_step|exit_at_step|mute_at_step=STEP')
        return (skeleton.node_specs(n_points=args.cable_points, vehicle_params=faults), dt_ns, dur_ns // dt_ns,
                sf, 'skeleton', args.storage or 'mcap', None)
    try:
        from iac_sim.scenario import load_scenario
    except ImportError as exc:
        raise RunError(f'scenario loading is not available yet (iac_sim.scenario: {exc})') from None
    scen = load_scenario(args.scenario, _overrides(args))
    sf = out / 'scenario.yaml'
    sf.write_text(scen.to_yaml())
    try:
        from iac_sim.builder import node_specs
    except ImportError:
        node_specs = None
    if args.mode != 'monolithic' and node_specs is None:
        raise RunError('the scenario node graph is not available yet (iac_sim.builder.node_specs missing)')
    specs = node_specs(scen, str(sf)) if node_specs else []
    dt_ns, dur_ns = int(scen.macro_step_ns), int(scen.duration_ns)
    storage = args.storage or getattr(getattr(scen, 'recording', None), 'storage', None) or 'mcap'
    return specs, dt_ns, dur_ns // dt_ns, sf, scen.name, storage, scen


def clear_bag(out):
    """Remove a previous run's bag in out/bag (only a directory that looks like a rosbag2 bag)."""
    bag = out / 'bag'
    if not bag.exists():
        return
    names = {p.name for p in bag.iterdir()}
    if bag.is_dir() and all(n == 'metadata.yaml' or n.endswith(('.mcap', '.db3', '.db3-shm', '.db3-wal'))
                            for n in names):
        shutil.rmtree(bag)
    else:
        raise RunError(f'{bag} exists and is not a bag of a previous run; choose another --out')


def _warm_post_run_imports():
    import numpy  # noqa: F401
    import rosbags.highlevel  # noqa: F401


def bag_summary(bag_path):
    """Final vehicle states and the minimum LV-CD distance, read back from the bag with rosbags."""
    import numpy as np
    from rosbags.highlevel import AnyReader
    final, pos = {}, {}
    types = {}
    with AnyReader([Path(bag_path)]) as reader:
        conns = [c for c in reader.connections if c.msgtype == 'iac_interfaces/msg/VehicleState']
        for c, t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, c.msgtype)
            p = m.position_ecef
            pos.setdefault(m.name, {})[t] = (p.x, p.y, p.z)
            types[m.name] = m.vehicle_type
            final[m.name] = {
                'type': m.vehicle_type, 't_s': t / NS_PER_S, 'step': int(m.step),
                'position_ecef_m': [p.x, p.y, p.z],
                'velocity_ecef_mps': [m.velocity_ecef.x, m.velocity_ecef.y, m.velocity_ecef.z],
                'lat_deg': math.degrees(m.lat_geodetic), 'lon_deg': math.degrees(m.lon), 'alt_m': m.alt,
                'airspeed_mps': m.airspeed, 'mach': m.mach, 'gamma_deg': math.degrees(m.gamma),
                'chi_deg': math.degrees(m.chi), 'alpha_deg': math.degrees(m.alpha), 'load_factor': m.load_factor}
    lvs = [n for n, ty in types.items() if ty == 'lv']
    cds = [n for n, ty in types.items() if ty == 'cd']
    dist = None
    if lvs and cds:
        a, b = pos[lvs[0]], pos[cds[0]]
        common = sorted(set(a) & set(b))
        if common:
            d = np.linalg.norm(np.array([a[t] for t in common]) - np.array([b[t] for t in common]), axis=1)
            i = int(np.argmin(d))
            dist = {'between': [lvs[0], cds[0]], 'min_m': float(d[i]), 't_s': common[i] / NS_PER_S}
    return final, dist


def run_monolithic(scen, out, storage):
    try:
        from iac_sim.monolithic_bag import write_bag
    except ImportError as exc:
        raise RunError(f'monolithic mode is not available yet (iac_sim.monolithic_bag: {exc})') from None
    t0 = time.monotonic()
    res = write_bag(scen, out, storage=storage) or {}
    return {'state': 'done', 'message': 'monolithic reference run', 'exit_code': 0,
            'status': {'steps_completed': res.get('steps'), 'wall_s': time.monotonic() - t0}}


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    out = Path(args.out).resolve()
    try:
        from iac_sim.dds_profile import settings_from_env
        settings_from_env()    # IAC_MULTI_HOST settings (docs/architecture.md): checked before anything is created
        out.mkdir(parents=True, exist_ok=True)
        domain = args.domain_id
        if domain is None:
            domain = int(os.environ['ROS_DOMAIN_ID']) if os.environ.get('ROS_DOMAIN_ID') else 1 + os.getpid() % 100
        # validate the scenario before touching anything in --out (a bad scenario starts nothing, deletes nothing)
        specs, dt_ns, last_step, sf, name, storage, scen = resolve(args, out)
        clear_bag(out)
        if (out / 'summary.json').exists():
            (out / 'summary.json').unlink()
        summary = {'scenario': name, 'scenario_file': str(sf), 'mode': args.mode, 'domain_id': domain,
                   'macro_step_s': dt_ns / NS_PER_S, 'duration_s': last_step * dt_ns / NS_PER_S,
                   'bag': str(out / 'bag'), 'storage': storage}
        if args.mode == 'monolithic':
            if scen is None:
                raise RunError('the skeleton has no monolithic form')
            res = run_monolithic(scen, out, storage)
        else:
            from iac_sim.supervisor import Progress, Supervisor, make_plan, run_cpu_per_step_us
            plan = make_plan(specs, out_dir=out, dt_ns=dt_ns, last_step=last_step, storage=storage,
                             scenario_file=sf, scenario_name=name, mode=args.mode,
                             step_timeout_s=args.step_timeout, startup_timeout_s=args.startup_timeout)
            progress = Progress(last_step * dt_ns / NS_PER_S, enabled=not args.no_progress)
            from iac_sim.remote import check_remote_names
            remote = check_remote_names(plan, args.remote.split(','), '--remote', args.mode)   # run elsewhere
            sup = Supervisor(plan, out, mode=args.mode, domain_id=domain, progress=progress,
                             stop_grace_s=args.stop_grace, omit=remote)
            # the post-run bag summary needs numpy and rosbags: imported while the nodes start, their cold import
            # (1-4 s on a loaded machine) no longer delays run_sim's exit after the run ended or failed
            threading.Thread(target=_warm_post_run_imports, daemon=True).start()
            res = sup.run()
            summary['exit_codes'] = res['exit_codes']
            summary['cpu_total_s'] = res['cpu_total_s']
            st = res['status']
            summary['cpu_per_step_us'] = run_cpu_per_step_us(res['stats'], st.get('steps_completed'))
        st = res['status']
        steps = st.get('steps_completed') or 0
        wall = st.get('wall_s') or 0.0
        sim = max(steps - 1, 0) * dt_ns / NS_PER_S
        summary.update({'state': res['state'], 'message': res['message'], 'exit_status': res['exit_code'],
                        'steps': steps, 'sim_time_s': sim, 'wall_time_s': wall,
                        'steps_per_s': steps / wall if wall > 0 else None,
                        'real_time_factor': sim / wall if wall > 0 else None})
        if args.mode != 'monolithic' and (out / 'bag').is_dir():   # a killed recorder: complete its bag
            from iac_sim.bag_repair import recover_after_run
            summary.update(recover_after_run(out / 'bag'))
        if (out / 'bag' / 'metadata.yaml').exists():
            try:
                summary['final_states'], summary['min_lv_cd_distance'] = bag_summary(out / 'bag')
            except Exception as exc:  # noqa: BLE001 -- report, do not hide the run's own status
                summary['bag_error'] = f'{type(exc).__name__}: {exc}'
                if res['exit_code'] == 0:
                    res['exit_code'] = summary['exit_status'] = 1
                    res['message'] = summary['message'] = f'bag unreadable: {exc}'
        (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=str))
        if res['exit_code'] != 0:
            print(f'run_sim: {res["state"]}: {res["message"]}', file=sys.stderr)
        else:
            early = f'; {res["message"]}' if 'ended early' in (res.get('message') or '') else ''
            print(f'run_sim: done: {steps} steps, {wall:.2f} s wall, real-time factor '
                  f'{summary["real_time_factor"] or 0:.2f}; {out / "summary.json"}{early}', file=sys.stderr)
        return res['exit_code']
    except RunError as exc:
        print(f'run_sim: error: {exc}', file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 -- typed iac errors (ConfigError, ...) and anything else: one line
        msg = str(exc).splitlines()[0] if str(exc) else ''
        print(f'run_sim: error: {type(exc).__name__}: {msg}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
