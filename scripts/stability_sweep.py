#!/usr/bin/env python3
"""Measure the macro step at which a scenario's coupled run goes unstable (the evidence behind
``iac_core.stability``'s rules; docs/verification.md, "Stability limit of the macro step").

    stability_sweep.py --scenario study1_ac_cd --duration 100 [--set cable.model=lumped_mass] --steps 0.01 0.02 0.05
                       [--bisect N] [--factor 3] [--no-check]

Runs ``run_sim.py --mode single`` per macro step (``--no-check``: with ``--no-stability-check``, i.e. past the
pre-start refusal, to see what would happen) and reads the bag: a run is *unstable* when it fails (non-finite or
invalid state) or its largest cable tension exceeds ``--factor`` x that of the first (smallest) step. With
``--bisect N`` the interval between the largest stable and the smallest unstable step is bisected N times.
Prints one line per run: macro step, exit status, max tension [N], max CD speed [m/s], verdict.
"""
import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def run_one(args, dt, out):
    cmd = [sys.executable, str(ROOT / 'scripts' / 'run_sim.py'), '--scenario', args.scenario, '--out', str(out),
           '--mode', 'single', '--macro-step', repr(dt), '--no-progress']
    n = max(1, int(args.duration / dt + 1e-9))          # a whole number of macro steps (the loader's rule)
    cmd += ['--duration', repr(round(n * dt, 9))]
    for s in args.set:
        cmd += ['--set', s]
    if args.no_check:
        cmd += ['--no-stability-check']
    p = subprocess.run(cmd, capture_output=True, text=True)
    t_max, v_max = float('nan'), float('nan')
    bag = out / 'bag'
    if (bag / 'metadata.yaml').exists():
        import numpy as np
        from iac_analysis.bagio import read_bag
        b = read_bag(bag, topics=['/cable/state', '/cd/state'])
        if b.has('/cable/state'):
            c = b['/cable/state']
            vals = np.abs(np.concatenate((np.asarray(c['tension_aircraft'], float),
                                          np.asarray(c['tension_device'], float))))
            t_max = float(np.nanmax(vals)) if np.any(np.isfinite(vals)) else float('inf')
        if b.has('/cd/state'):
            v_max = float(np.nanmax(np.linalg.norm(b['/cd/state'].vec('velocity_ecef'), axis=1)))
    reason = (p.stderr.strip().splitlines() or [''])[-1]
    return p.returncode, t_max, v_max, reason


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', required=True)
    ap.add_argument('--set', action='append', default=[])
    ap.add_argument('--steps', type=float, nargs='+', required=True, help='macro steps [s], ascending')
    ap.add_argument('--duration', type=float, required=True,
                    help='simulated time [s] (rounded down to a whole number of macro steps per run)')
    ap.add_argument('--bisect', type=int, default=0)
    ap.add_argument('--factor', type=float, default=3.0)
    ap.add_argument('--no-check', action='store_true', help='run past the pre-start stability check')
    args = ap.parse_args(argv)
    results = {}
    base = None
    with tempfile.TemporaryDirectory(prefix='iac_sweep_') as tmp:
        def measure(dt):
            nonlocal base
            rc, t_max, v_max, reason = run_one(args, dt, Path(tmp) / f'dt_{dt:.6f}')
            if rc == 2:        # refused before step 0 (the stability check, or a bad value): no verdict
                print(f'dt {dt:.6f} s  refused: {reason}', flush=True)
                return None
            if base is None:
                base = t_max
            unstable = rc != 0 or not (t_max <= args.factor * base)
            results[dt] = bool(unstable)
            print(f'dt {dt:.6f} s  exit {rc}  max tension {t_max:.6g} N  max CD speed {v_max:.6g} m/s  '
                  f'{"UNSTABLE" if unstable else "stable"}' + (f'  [{reason}]' if rc else ''), flush=True)
            return unstable
        for dt in args.steps:
            measure(dt)
        stable = [d for d, u in results.items() if u is False]
        unstable = [d for d, u in results.items() if u is True]
        for _ in range(args.bisect):
            if not stable or not unstable:
                break
            lo, hi = max(stable), min(d for d in unstable if d > max(stable)) if any(
                d > max(stable) for d in unstable) else (None, None)
            if lo is None:
                break
            mid = round(0.5 * (lo + hi), 4)      # 0.1 ms resolution
            verdict = measure(mid)
            if verdict is None:
                break
            (unstable if verdict else stable).append(mid)
        lo = max(stable) if stable else None
        hi = min((d for d in unstable if lo is None or d > lo), default=None)
        print(json.dumps({'scenario': args.scenario, 'set': args.set, 'largest_stable_s': lo,
                          'smallest_unstable_s': hi}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
