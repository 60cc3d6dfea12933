#!/usr/bin/env python3
"""`make sim`: the main job. Runs study 2 (all three vehicles, the CD on the flexible cable) across separate
node processes with `scripts/run_sim.py`, then analyzes its bag with `scripts/analyze_bag.py`, and prints where
the bag, the figures and the summaries are.

    .venv/bin/python scripts/make_sim.py [--out runs/latest] [--scenario study2_formation] [--mode processes]
"""
import argparse
import os
import subprocess
import sys
from pathlib import Path

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

ROOT = Path(__file__).resolve().parent.parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', default='runs/latest', help='output directory (default: runs/latest)')
    ap.add_argument('--scenario', default='study2_formation')
    ap.add_argument('--mode', default='processes', choices=('processes', 'single', 'batch', 'monolithic'))
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE', help='scenario override')
    args = ap.parse_args(argv)
    out = Path(args.out)
    py = sys.executable
    cmd = [py, str(ROOT / 'scripts' / 'run_sim.py'), '--scenario', args.scenario, '--out', str(out),
           '--mode', args.mode]
    for s in args.set:
        cmd += ['--set', s]
    print('make sim: ' + ' '.join(cmd[1:]), flush=True)
    rc = subprocess.call(cmd)
    if rc != 0:
        print(f'make sim: run_sim.py failed (exit {rc}); see {out}/summary.json and {out}/logs', file=sys.stderr)
        return rc
    analysis = out / 'analysis'
    rc = subprocess.call([py, str(ROOT / 'scripts' / 'analyze_bag.py'), str(out), '--out', str(analysis)])
    if rc != 0:
        print(f'make sim: analyze_bag.py failed (exit {rc})', file=sys.stderr)
        return rc
    print('\nmake sim: results')
    print(f'  bag:              {out / "bag"}')
    print(f'  run summary:      {out / "summary.json"}')
    print(f'  analysis summary: {analysis / "summary.json"}')
    print(f'  time series:      {analysis / "timeseries.csv"}')
    for png in sorted(analysis.glob('*.png')):
        print(f'  figure:           {png}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
