#!/usr/bin/env python3
"""Benchmark of the distributed runtime (one invocation, one machine):

  skeleton    (a) the bare lock-step skeleton: clock master, env, lv/ac/cd, cable, recorder as 7 processes,
                  study 2's topics and message sizes, no physics (scripts/run_sim.py --scenario skeleton)
  processes   (b) study 2 in processes mode with recording
  single      (c) study 2 in single mode (all nodes in one process)
  batch       (e) study 2 in batch mode (single mode without DDS or an rclpy context)
  realtime    (f) study 2 in processes mode paced at --real-time-factor 1 (--realtime-duration s, default 60):
                  the achieved factor and its error (target: within 1 %)
  monolithic  (d) study 2 with the monolithic iac_core reference runner (no ROS)
  skeleton_single  (extra) the skeleton in single mode
  wait_strategies  (extra) round trip between two processes: raw wait set / EventsExecutor / spin_once

Each entry: steps_per_s and real_time_factor over the stepping phase (first tick to last acknowledgement, from
the clock master), cpu_per_step_us (CPU of all processes over the stepping phase / steps), wall_s of the
whole command; or {"available": false, "reason": ...} when that configuration does not run yet.

    bench.py --json runs/latest/bench.json [--duration S] [--skeleton-duration S] [--only a,b,...]

Goals on 2 cores (issue 4): processes >= 0.7 x skeleton, processes >= 500 steps/s, single >= 1500 steps/s.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
STUDY2 = 'study2_formation'


def run_case(name, args, out_root):
    out = Path(out_root) / name
    cmd = [sys.executable, str(ROOT / 'scripts' / 'run_sim.py'), '--out', str(out), '--no-progress', *args]
    t0 = time.monotonic()
    load0 = os.getloadavg()[0]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=3600)
    wall = time.monotonic() - t0
    load = [load0, os.getloadavg()[0]]      # 1-min load average before/after: the machine is shared
    summary_path = out / 'summary.json'
    if r.returncode != 0 or not summary_path.exists():
        lines = [l for l in r.stderr.strip().splitlines() if l.strip()]
        return {'available': False, 'reason': lines[-1] if lines else f'exit {r.returncode}', 'command': cmd[1:],
                'load_avg_1min': load}
    s = json.loads(summary_path.read_text())
    by_process = {}
    for f in sorted((out / 'stats').glob('*.json')):     # per participant, stepping phase (lockstep stats)
        try:
            d = json.loads(f.read_text())
            steps = d.get('steps') or 0
            if steps:
                by_process[f.stem] = {'cpu_per_step_us': d['cpu_s'] / steps * 1e6,
                                      'main_thread_cpu_per_step_us': d.get('cpu_main_thread_s', 0.0) / steps * 1e6}
        except (OSError, ValueError, KeyError):
            continue
    return {'available': True, 'load_avg_1min': load, 'by_process': by_process, 'steps': s.get('steps'),
            'steps_per_s': s.get('steps_per_s'),
            'real_time_factor': s.get('real_time_factor'), 'cpu_per_step_us': s.get('cpu_per_step_us'),
            'macro_step_s': s.get('macro_step_s'), 'sim_time_s': s.get('sim_time_s'),
            'stepping_wall_s': s.get('wall_time_s'), 'wall_s': wall, 'mode': s.get('mode'),
            'startup_s': s.get('startup_s'),
            **({'real_time_factor_target': s['real_time_factor_target'],
                'real_time_factor_error': (s['real_time_factor'] / s['real_time_factor_target'] - 1.0
                                           if s.get('real_time_factor') else None),
                'pacing_late_steps': s.get('pacing_late_steps')} if s.get('real_time_factor_target') else {})}


def wait_strategies(n, domain):
    """Round-trip costs of the three wait strategies (iac_runtime.waitbench, two processes each)."""
    from iac_runtime.waitbench import STRATEGIES
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    out = {}
    for strat in STRATEGIES:
        b = subprocess.Popen([sys.executable, '-m', 'iac_runtime.waitbench', 'b', strat, str(n)], env=env,
                             stdout=subprocess.PIPE, text=True)
        time.sleep(0.3)
        a = subprocess.run([sys.executable, '-m', 'iac_runtime.waitbench', 'a', strat, str(n)], env=env,
                           capture_output=True, text=True, timeout=300)
        b_out, _ = b.communicate(timeout=120)
        try:
            ra, rb = json.loads(a.stdout.strip().splitlines()[-1]), json.loads(b_out.strip().splitlines()[-1])
            out[strat] = {'wall_per_rt_us': ra['wall_per_rt_us'],
                          'cpu_per_rt_us_per_process': (ra['cpu_per_rt_us'] + rb['cpu_per_rt_us']) / 2}
        except (ValueError, IndexError, KeyError):
            out[strat] = {'available': False, 'reason': (a.stderr.strip().splitlines() or ['no output'])[-1]}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--json', required=True, help='output JSON file')
    ap.add_argument('--duration', type=float, default=5.0, help='sim time of the study-2 runs [s]')
    ap.add_argument('--skeleton-duration', type=float, default=10.0, help='sim time of the skeleton runs [s]')
    ap.add_argument('--round-trips', type=int, default=3000, help='round trips per wait-strategy measurement')
    ap.add_argument('--realtime-duration', type=float, default=60.0,
                    help='sim time of the real-time pacing run (--real-time-factor 1) [s]')
    ap.add_argument('--only', default='skeleton,processes,single,batch,monolithic,realtime,skeleton_single,'
                                      'wait_strategies',
                    help='comma-separated subset of the cases')
    ap.add_argument('--domain-id', type=int,
                    help='ROS_DOMAIN_ID for the runs (default: $ROS_DOMAIN_ID or 1 + pid %% 100)')
    args = ap.parse_args(argv)
    domain = (args.domain_id if args.domain_id is not None
              else int(os.environ.get('ROS_DOMAIN_ID') or 1 + os.getpid() % 100))
    dom = ['--domain-id', str(domain)]
    cases = {
        'skeleton': ['--scenario', 'skeleton', '--mode', 'processes', '--duration', str(args.skeleton_duration)],
        'processes': ['--scenario', STUDY2, '--mode', 'processes', '--duration', str(args.duration)],
        'single': ['--scenario', STUDY2, '--mode', 'single', '--duration', str(args.duration)],
        'batch': ['--scenario', STUDY2, '--mode', 'batch', '--duration', str(args.duration)],
        'realtime': ['--scenario', STUDY2, '--mode', 'processes', '--duration', str(args.realtime_duration),
                     '--real-time-factor', '1'],
        'monolithic': ['--scenario', STUDY2, '--mode', 'monolithic', '--duration', str(args.duration)],
        'skeleton_single': ['--scenario', 'skeleton', '--mode', 'single', '--duration', str(args.skeleton_duration)],
    }
    wanted = [c.strip() for c in args.only.split(',') if c.strip()]
    unknown = [c for c in wanted if c not in cases and c != 'wait_strategies']
    if unknown:
        ap.error(f'--only: unknown case(s) {unknown}; choose from {sorted(cases)}')
    try:
        nproc = len(os.sched_getaffinity(0))
    except AttributeError:
        nproc = os.cpu_count()
    result = {'machine': {'cpus': nproc, 'load_avg_at_start': os.getloadavg()}, 'domain_id': domain}
    with tempfile.TemporaryDirectory(prefix='iac_bench_') as tmp:
        for name in wanted:
            print(f'bench: {name} ...', file=sys.stderr, flush=True)
            if name == 'wait_strategies':
                result[name] = wait_strategies(args.round_trips, domain)
                for k, v in result[name].items():
                    print(f'bench: wait strategy {k}: {v}', file=sys.stderr)
                continue
            result[name] = run_case(name, cases[name] + (dom if name not in ('monolithic', 'batch') else []), tmp)
            r = result[name]
            if r['available']:
                print(f'bench: {name}: {r["steps_per_s"] or 0:.0f} steps/s, real-time factor '
                      f'{r["real_time_factor"] or 0:.2f}, CPU/step '
                      f'{(r["cpu_per_step_us"] or 0):.0f} us, load {r["load_avg_1min"][0]:.1f}', file=sys.stderr)
            else:
                print(f'bench: {name}: not available: {r["reason"]}', file=sys.stderr)
    sk, pr, si = (result.get(k, {}) for k in ('skeleton', 'processes', 'single'))
    goals = {}
    if sk.get('available') and pr.get('available'):
        goals['processes_over_skeleton'] = pr['steps_per_s'] / sk['steps_per_s']
        goals['processes_over_skeleton_ok'] = goals['processes_over_skeleton'] >= 0.7
    if pr.get('available'):
        goals['processes_500_ok'] = pr['steps_per_s'] >= 500
    if si.get('available'):
        goals['single_1500_ok'] = si['steps_per_s'] >= 1500
    result['goals'] = goals
    result['machine']['load_avg_at_end'] = os.getloadavg()
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2))
    print(f'bench: wrote {args.json}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
