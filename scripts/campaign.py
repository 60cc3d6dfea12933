#!/usr/bin/env python3
"""Run a Monte Carlo campaign: a scenario with dispersions, many runs, their statistics.

    campaign.py --spec campaigns/<name>.yaml --out DIR [--runs N] [--workers N] [--scheduler tcp://HOST:PORT]
                [--rerun I]

Each run is ``scripts/run_sim.py`` (batch mode by default: no ROS domain, no DDS) with the spec's fixed keys and
the run's dispersed values as ``--set`` overrides; run i's seed is derived from the spec's master seed and i
alone (iac_campaign.sampling). The runs are tasks on dask.distributed: a LocalCluster of --workers processes on
this machine (loopback only) unless --scheduler names one. DIR gets one folder per run (DIR/runs/NNNNN: case.json,
the resolved scenario, summary.json, metrics.json, logs, the bag for the spec's `bags`), DIR/campaign.json
(n_runs, n_completed, n_failed with reasons, success rate and its Wilson 95 % interval, percentiles of the
spec's metrics) and DIR/figures/ (a histogram per metric). A second call with the same spec and DIR runs only the
runs that are missing or failed; --rerun I repeats run I exactly. Exit 0 when every run completed, 1 if some
failed, 2 on a usage or spec error (one line, no traceback), 130 on Ctrl-C.
"""
import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


class _Progress:
    """runs done / to run, failures, ETA: one line, redrawn on a terminal, every 10 % otherwise."""

    def __init__(self, stream=sys.stderr):
        self.stream = stream
        self.tty = stream.isatty()
        self.last_decile = -1

    def __call__(self, k, n, failed, elapsed):
        eta = elapsed / k * (n - k) if k else float('nan')
        line = f'campaign: {k}/{n} runs finished, {failed} failed, {elapsed:.0f} s elapsed, ETA {eta:.0f} s'
        if self.tty:
            self.stream.write('\r' + line + ('\n' if k == n else ''))
        elif k * 10 // n != self.last_decile or k == n:
            self.last_decile = k * 10 // n
            self.stream.write(line + '\n')
        self.stream.flush()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--spec', required=True, help='campaign spec YAML (campaigns/<name>.yaml)')
    ap.add_argument('--out', required=True, help='campaign folder (created; resumed if it holds this campaign)')
    ap.add_argument('--runs', type=int, help="number of runs (default: the spec's runs)")
    ap.add_argument('--workers', type=int, default=2, help='local dask workers (default 2; ignored with --scheduler)')
    ap.add_argument('--scheduler', help='address of a running dask scheduler, e.g. tcp://127.0.0.1:8786')
    ap.add_argument('--rerun', type=int, metavar='I', help='run only run I again (same seed, same values)')
    ap.add_argument('--no-figures', action='store_true', help='skip DIR/figures')
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    from iac_campaign.engine import run_campaign
    from iac_campaign.spec import load_spec
    from iac_core.errors import ConfigError
    t0 = time.monotonic()
    try:
        spec = load_spec(args.spec)
        res = run_campaign(spec, Path(args.out), run_sim=ROOT / 'scripts' / 'run_sim.py', n_runs=args.runs,
                           workers=args.workers, scheduler=args.scheduler, rerun=args.rerun, progress=_Progress())
    except ConfigError as e:
        print(f'campaign: error: {e}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print('campaign: interrupted; run the same command again to resume', file=sys.stderr)
        return 130
    s = res.summary
    if not args.no_figures and spec.metrics:
        from iac_campaign.plots import histograms
        histograms(Path(args.out), spec.metrics, list(range(s['n_runs'])))
    rate = s['success_rate']
    ci = s['success_rate_ci95']
    print(f"campaign: {s['name']}: {s['n_completed']}/{s['n_runs']} completed, {s['n_failed']} failed"
          + (f", success {rate:.3f} (95 % CI {ci[0]:.3f}-{ci[1]:.3f})" if rate is not None else '')
          + f"; ran {len(res.ran)} now in {time.monotonic() - t0:.1f} s; {Path(args.out) / 'campaign.json'}",
          file=sys.stderr)
    return 0 if s['n_failed'] == 0 and s['n_missing'] == 0 else 1


if __name__ == '__main__':
    sys.exit(main())
