#!/usr/bin/env python3
"""Run a scenario of the in-air-capturing simulation and record it.

    run_sim.py --scenario <name|path> --out <dir> [--mode processes|single|batch|monolithic] [--duration S]
               [--macro-step S] [--set key=value ...] [--domain-id N] [--storage mcap|sqlite3]
               [--step-timeout S] [--startup-timeout S] [--stop-grace S]   (docs/reliability.md)
               [--strict] [--no-stability-check]

processes (default): every node its own OS process, lock-stepped by the clock master over ROS 2 (loopback only).
single: the same node classes in one process (one wait set). batch: the same node classes in one process,
without DDS or an rclpy context (no ROS domain used; the records bit-identical to the other modes').
monolithic: the iac_core reference runner without ROS, writing the same topics into a bag. ``--scenario skeleton``
runs the physics-free lock-step skeleton (same topology and message sizes as study 2; the benchmark baseline).

The scenario is validated once and its models assembled once (the cable equilibrium included); every participant
gets its resolved configuration as <out>/config/<name>.json (one parameter, config_file) and re-reads nothing.
Writes <out>/bag (rosbag2, MCAP by default) and <out>/summary.json (scenario, mode, steps, wall time, real-time
factor, start-up time to the first tick, final states, min LV-CD distance, the cable's energy balance, the validity
monitors' ``warnings``, exit status); logs of each node in <out>/logs/. Exits 0 on success, 2 (one line naming the
key) when the scenario is refused before step 0 -- including a macro step beyond a stability limit of the coupled
system or a vehicle / cable point below the ground (``iac_core.stability``) --, non-zero with a one-line reason on
stderr otherwise (130 on Ctrl-C, after finalizing the bag). The warnings of the validity monitors
(``iac_core.monitors``: load factor, Mach/alpha beyond the aerodynamic tables or past stall, cable compression,
bending, stress, points below the ground, energy residual) are listed at the end; ``--strict`` turns any warning into
a FAILED run (exit 1, the bag finalized).
Multi-host runs are an explicit opt-in (docs/architecture.md): IAC_MULTI_HOST=1 keeps the caller's
ROS_AUTOMATIC_DISCOVERY_RANGE; otherwise discovery is forced to LOCALHOST.
"""
import argparse
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path

T_START = time.time()          # the wall time run_sim started: start-up is measured from here to the first tick
ROOT = Path(__file__).resolve().parent.parent
if os.environ.get('IAC_MULTI_HOST') != '1':
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
SKELETON = 'skeleton'
MODES = ('processes', 'single', 'batch', 'monolithic')


class RunError(Exception):
    """A one-line reason the run could not be done."""


def _seconds_ns(what):
    """argparse type: a time in seconds -> integer ns, parsed once (iac_scenario.loader.parse_seconds_ns)."""
    def parse(text):
        from iac_scenario.loader import parse_seconds_ns
        try:
            return parse_seconds_ns(text, what)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    parse.__name__ = what
    return parse


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', required=True, help='scenario name (scenarios/<name>.yaml), path, or "skeleton"')
    ap.add_argument('--out', required=True, help='output directory (bag, summary.json, logs)')
    ap.add_argument('--mode', choices=MODES, default='processes')
    ap.add_argument('--duration', type=_seconds_ns('--duration'), dest='duration_ns',
                    help='override the scenario duration [s]')
    ap.add_argument('--macro-step', type=_seconds_ns('--macro-step'), dest='macro_step_ns',
                    help='override the scenario macro step [s]')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                    help='override a scenario value (dotted key path, YAML value); repeatable')
    ap.add_argument('--domain-id', type=int,
                    help='ROS_DOMAIN_ID of the run (default: $ROS_DOMAIN_ID, else 1 + pid %% 100)')
    ap.add_argument('--storage', choices=('mcap', 'sqlite3'), help='bag storage (default: the scenario\'s, else mcap)')
    ap.add_argument('--step-timeout', type=float, default=5.0, help='a participant silent this long fails the run [s]')
    ap.add_argument('--startup-timeout', type=float, default=60.0, help='all participants must register within [s]')
    ap.add_argument('--stop-grace', type=float, default=5.0,
                    help='after the run ended, time the nodes get to exit by themselves before SIGTERM/SIGKILL [s]')
    ap.add_argument('--real-time-factor', type=float, metavar='X',
                    help='hold sim time / wall time at X (e.g. 1 for real time: free-running external nodes, '
                         'hardware in the loop); default: as fast as possible')
    ap.add_argument('--no-progress', action='store_true', help='no progress output')
    ap.add_argument('--strict', action='store_true',
                    help='any validity warning (summary.json "warnings") fails the run (exit 1)')
    ap.add_argument('--no-stability-check', action='store_true',
                    help='run past the macro-step stability limits (for measuring them: scripts/stability_sweep.py)')
    ap.add_argument('--cable-points', type=int, default=21, help='skeleton only: cable interpolation points')
    ap.add_argument('--skeleton-fault', action='append', default=[], metavar='VEHICLE:PARAM=STEP',
                    help='skeleton only, for tests: fail_at_step / exit_at_step / mute_at_step of a vehicle')
    args = ap.parse_args(argv)
    if args.domain_id is not None and not 0 <= args.domain_id <= 101:
        ap.error(f'--domain-id must be in 0..101 (Fast DDS default ports), got {args.domain_id}')
    x = args.real_time_factor
    if x is not None:
        if not (math.isfinite(x) and 1e-3 <= x <= 1e3):
            ap.error(f'--real-time-factor must be a number in [0.001, 1000], got {x}')
        if args.mode == 'monolithic':
            ap.error('--real-time-factor paces the lock-step clock: it applies to processes, single and batch mode, '
                     'not to the monolithic reference')
    for name in ('step_timeout', 'startup_timeout', 'stop_grace'):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0.1):
            ap.error(f'--{name.replace("_", "-")} must be a finite number >= 0.1 [s], got {v}')
    return args


class Resolved:
    """What a run is made of, resolved once: the node specs (with every participant's configuration), the
    macro step (integer ns), the last step index, the resolved scenario file, its name, the storage, and (scenario
    runs) the validated Scenario and its model assembly."""

    def __init__(self, specs, dt_ns, last_step, scenario_file, name, storage, scenario=None, assembly=None):
        self.specs, self.dt_ns, self.last_step = specs, int(dt_ns), int(last_step)
        self.scenario_file, self.name, self.storage = scenario_file, name, storage
        self.scenario, self.assembly = scenario, assembly


def _skeleton(args, out):
    from iac_core.constants import NS_PER_S
    from iac_runtime import skeleton
    dt_ns = args.macro_step_ns or 10_000_000
    dur_ns = args.duration_ns or 10 * NS_PER_S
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
    return Resolved(skeleton.node_specs(n_points=args.cable_points, vehicle_params=faults), dt_ns, dur_ns // dt_ns,
                    sf, 'skeleton', args.storage or 'mcap')


def resolve(args, out):
    """Validate the scenario once (iac_scenario), assemble its models once (iac_core.assembly: the cable
    equilibrium included) and derive every participant's configuration. The guidance plugins are loaded by their
    own nodes (a plugin that hangs or fails is attributed to its node alone); the monolithic mode, which runs no
    guidance, checks that they load (iac_guidance.law.check_guidance)."""
    if args.scenario == SKELETON:
        return _skeleton(args, out)
    from iac_core.assembly import assemble
    from iac_guidance.law import check_guidance
    from iac_runtime.graph import external_specs, node_specs, participant_configs
    from iac_scenario.loader import Timing, load_scenario, scenario_yaml
    scen = load_scenario(args.scenario, args.set, Timing(args.macro_step_ns, args.duration_ns))
    ext = [g.name for g in scen.guidance if g.external]
    if ext and args.mode == 'batch':
        raise RunError(f'guidance {", ".join(ext)}: an external controller is a node outside the run, and batch mode '
                       'has no DDS; use --mode processes or single')
    sf = out / 'scenario.yaml'
    sf.write_text(scenario_yaml(scen))
    if args.mode == 'monolithic':
        check_guidance(scen)
    assembly = assemble(scen, check_stability=not args.no_stability_check)
    specs = [] if args.mode == 'monolithic' else node_specs(participant_configs(assembly)) + external_specs(scen)
    return Resolved(specs, scen.macro_step_ns, scen.n_steps, sf, scen.name, args.storage or str(scen.recording.storage),
                    scen, assembly)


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


def bag_summary(bag_path, vehicle_types, sensor_topics=()):
    """(final vehicle states, the minimum LV-CD distance) read back from the bag with the analysis
    (``iac_analysis``: ``final_states``, ``lv_cd_distance`` -- the same figures analyze_bag reports)."""
    from iac_analysis.bagio import read_bag
    from iac_analysis.metrics import final_states, lv_cd_distance, min_distance
    bag = read_bag(bag_path, topics=[f'/{n}/state' for n in vehicle_types] + list(sensor_topics))
    final = {n: dict(d, type=vehicle_types[n]) for n, d in final_states(bag).items() if n in vehicle_types}
    lvs = [n for n, t in vehicle_types.items() if t == 'lv']
    cds = [n for n, t in vehicle_types.items() if t == 'cd']
    dist = None
    if lvs and cds:
        got = lv_cd_distance(bag, lvs[0], cds[0])
        if got is not None:
            m = min_distance(got[0], got[1])
            if m is not None:
                dist = {'between': [lvs[0], cds[0]], 'min_m': m['min_m'], 't_s': m['t_s'], 'source': got[2]}
    return final, dist


def run_checks(bag_path, has_cable, with_energy=True):
    """(warnings, energy balance summary or None) of a recorded run: the validity monitors' warnings from the
    status topics and the cable's energy balance (``iac_analysis.metrics``: ``run_warnings``, ``energy_residual``;
    ``with_energy`` false: the warnings only -- a failed run reports fast, its balance is analyze_bag's)."""
    from iac_analysis.bagio import read_bag
    from iac_analysis.metrics import energy_residual, run_warnings
    warnings = run_warnings(bag_path)
    energy = None
    if has_cable and with_energy:
        bag = read_bag(bag_path, topics=['/cable/force', '/cable/state'] + [f'/{n}/state' for n in has_cable])
        er = energy_residual(bag)
        energy = er['summary'] if er is not None else None
    return warnings, energy


def _warning_line(w):
    count = f'{w["count"]} steps' if w.get('count', -1) >= 0 else 'count unknown (run ended early)'
    worst = w.get('worst')
    worst = f'{worst:.6g}' if worst is not None else '?'
    return (f'  {w["source"]}: {w["kind"]} from step {w["first_step"]} (t = {w["first_t_s"]:.3f} s), {count}, worst '
            f'{worst} {w["unit"]}, limit {w["limit"]:.6g} {w["unit"]}')


def run_monolithic(r, out):
    from iac_runtime.monolithic_bag import write_bag
    t0 = time.monotonic()
    res = write_bag(r.assembly, out, storage=r.storage)
    return {'state': 'done', 'message': 'monolithic reference run', 'exit_code': 0,
            'status': {'steps_completed': res.get('steps'), 'wall_s': time.monotonic() - t0}}


def run_distributed(args, r, out, domain, summary):
    from iac_core.constants import NS_PER_S
    from iac_runtime.supervisor import Progress, Supervisor, make_plan, run_cpu_per_step_us
    plan = make_plan(r.specs, out_dir=out, dt_ns=r.dt_ns, last_step=r.last_step, storage=r.storage,
                     scenario_file=r.scenario_file, scenario_name=r.name, mode=args.mode,
                     step_timeout_s=args.step_timeout, startup_timeout_s=args.startup_timeout,
                     real_time_factor=args.real_time_factor or 0.0)
    progress = Progress(r.last_step * r.dt_ns / NS_PER_S, enabled=not args.no_progress)
    sup = Supervisor(plan, out, mode=args.mode, domain_id=domain, progress=progress, stop_grace_s=args.stop_grace)
    res = sup.run()
    summary['exit_codes'] = res.exit_codes
    summary['cpu_total_s'] = res.cpu_total_s
    summary['cpu_per_step_us'] = run_cpu_per_step_us(res.stats, res.status.get('steps_completed'))
    t_tick = res.status.get('first_tick_unix_s')
    summary['startup_s'] = t_tick - T_START if t_tick else None
    if args.real_time_factor:
        summary['real_time_factor_target'] = args.real_time_factor
        summary['pacing_late_steps'] = res.status.get('pacing_late_steps')
    return {'state': res.state, 'message': res.message, 'exit_code': res.exit_code, 'status': res.status}


def _vehicle_types(r):
    if r.scenario is None:       # the skeleton's vehicles
        return {'lv': 'lv', 'ac': 'ac', 'cd': 'cd'}
    return {v.name: str(v.type) for v in r.scenario.vehicles}


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    out = Path(args.out).resolve()
    try:
        from iac_core.constants import NS_PER_S
        out.mkdir(parents=True, exist_ok=True)
        domain = args.domain_id
        if args.mode in ('batch', 'monolithic'):
            domain = None      # no DDS in these modes: no domain is used (summary.json: null)
        elif domain is None:
            domain = int(os.environ['ROS_DOMAIN_ID']) if os.environ.get('ROS_DOMAIN_ID') else 1 + os.getpid() % 100
        # validate the scenario before touching anything in --out (a bad scenario starts nothing, deletes nothing)
        r = resolve(args, out)
        clear_bag(out)
        if (out / 'summary.json').exists():
            (out / 'summary.json').unlink()
        summary = {'scenario': r.name, 'scenario_file': str(r.scenario_file), 'mode': args.mode, 'domain_id': domain,
                   'macro_step_s': r.dt_ns / NS_PER_S, 'duration_s': r.last_step * r.dt_ns / NS_PER_S,
                   'bag': str(out / 'bag'), 'storage': r.storage}
        if args.mode == 'monolithic':
            if r.assembly is None:
                raise RunError('the skeleton has no monolithic form')
            res = run_monolithic(r, out)
        else:
            res = run_distributed(args, r, out, domain, summary)
        st = res['status']
        steps = st.get('steps_completed') or 0
        wall = st.get('wall_s') or 0.0
        sim = max(steps - 1, 0) * r.dt_ns / NS_PER_S
        summary.update({'state': res['state'], 'message': res['message'], 'exit_status': res['exit_code'],
                        'steps': steps, 'sim_time_s': sim, 'wall_time_s': wall,
                        'steps_per_s': steps / wall if wall > 0 else None,
                        'real_time_factor': sim / wall if wall > 0 else None})
        if (out / 'bag' / 'metadata.yaml').exists():
            try:
                sensors = [x.topic for x in r.scenario.sensors] if r.scenario is not None else []
                summary['final_states'], summary['min_lv_cd_distance'] = bag_summary(out / 'bag', _vehicle_types(r),
                                                                                     sensors)
            except Exception as exc:  # noqa: BLE001 -- report, do not hide the run's own status
                summary['bag_error'] = f'{type(exc).__name__}: {exc}'
                if res['exit_code'] == 0:
                    res['exit_code'] = summary['exit_status'] = 1
                    res['message'] = summary['message'] = f'bag unreadable: {exc}'
        if (out / 'bag' / 'metadata.yaml').exists() and r.scenario is not None and 'bag_error' not in summary:
            try:
                link = list(r.scenario.cable.link) if r.scenario.cable is not None else []
                summary['warnings'], summary['energy_balance'] = run_checks(out / 'bag', link,
                                                                            with_energy=res['exit_code'] == 0)
            except Exception as exc:  # noqa: BLE001 -- report, do not hide the run's own status
                summary['bag_error'] = f'checks: {type(exc).__name__}: {exc}'
                summary['warnings'] = None
        warns = summary.get('warnings') or []
        eb = summary.get('energy_balance')
        if eb is not None:
            rel = eb.get('max_relative_residual')
            judged = (f'max {rel:.3g} (threshold {eb["threshold"]:g})' if rel is not None else
                      'not judged (the cable model does not report its dissipation)'
                      if not eb.get('dissipation_reported', True) else 'not judged (throughput below 1e4 J)')
            print(f'run_sim: cable energy balance (W_in - dE - W_drag - W_damp, dE incl. the potential) / throughput: '
                  f'{judged}, final residual {eb["final_residual_J"]:.4g} J of {eb["final_throughput_J"]:.4g} J',
                  file=sys.stderr)
        if warns:
            print(f'run_sim: {len(warns)} validity warning(s) (summary.json "warnings"):', file=sys.stderr)
            for w in warns:
                print(_warning_line(w), file=sys.stderr)
            if args.strict and res['exit_code'] == 0:
                res['exit_code'] = summary['exit_status'] = 1
                res['state'] = summary['state'] = 'failed'
                res['message'] = summary['message'] = (f'--strict: {len(warns)} validity warning(s): '
                                                       + ', '.join(f'{w["source"]} {w["kind"]}' for w in warns))
        elif args.strict and summary.get('warnings') is None and res['exit_code'] == 0 and r.scenario is not None:
            res['exit_code'] = summary['exit_status'] = 1
            res['state'] = summary['state'] = 'failed'
            res['message'] = summary['message'] = '--strict: the warnings could not be read from the bag'
        (out / 'summary.json').write_text(json.dumps(summary, indent=2, default=str))
        if res['exit_code'] != 0:
            print(f'run_sim: {res["state"]}: {res["message"]}', file=sys.stderr)
        else:
            early = f'; {res["message"]}' if 'ended early' in (res.get('message') or '') else ''
            print(f'run_sim: done: {steps} steps, {wall:.2f} s wall, real-time factor '
                  f'{summary["real_time_factor"] or 0:.2f}; {out / "summary.json"}{early}', file=sys.stderr)
            if summary.get('pacing_late_steps'):
                print(f'run_sim: warning: the run could not hold the real-time factor '
                      f'{args.real_time_factor:g}: {summary["pacing_late_steps"]} steps began more than one '
                      f'macro step late', file=sys.stderr)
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
