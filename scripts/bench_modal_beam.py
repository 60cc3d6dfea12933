#!/usr/bin/env python3
"""CPU time per ``ModalBeamCable.step`` in the ``bench_cable.py`` loop, first and second order, n_modes 1/2/4.

    .venv/bin/python scripts/bench_modal_beam.py [--rounds 4] [--sim-seconds 2] [--baseline FILE]

The towed configuration of ``bench_cable.py`` (12 km, 260 m/s, 20 ms macro steps, the coupled joint stiffness,
the CD integrated with the returned impedance); ``time.process_time`` around each ``step`` (CPU time: less
sensitive than wall time to other processes on a shared machine, not to cache and memory contention), the
minimum and median over ``--rounds`` runs. ``--baseline FILE``: a modal_beam.py to compare with, e.g.
``git show main:ros_ws/src/iac_core/iac_core/cable/modal_beam.py > /tmp/modal_beam_main.py``; each round runs the
baseline and the current model in fresh processes, alternately, so both see the same machine state.
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # house rule (no ROS used here)
for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')                         # one core

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parent
CASES = [(order, n) for order in ('first', 'second') for n in (1, 2, 4)]


def _worker(module, sim_seconds):
    """One process: the CPU time per step [ms] for every case, as JSON on stdout."""
    sys.path.insert(0, str(ROOT))
    if module:
        import importlib.util
        import iac_core.cable
        spec = importlib.util.spec_from_file_location('iac_core.cable.modal_beam', module)
        mod = importlib.util.module_from_spec(spec)
        sys.modules['iac_core.cable.modal_beam'] = mod
        spec.loader.exec_module(mod)
        iac_core.cable.modal_beam = mod
        iac_core.cable.ModalBeamCable = mod.ModalBeamCable
    import bench_cable as bench
    env, params, eq, ac_at, r_cd0, v_cd0 = bench._setup()
    make = bench.make_cable
    out = {}
    for order, n in CASES:
        acc = [0.0, 0]

        def timed_make(model, p, _order=order, **kw):
            cab = make(model, p, order=_order, **kw)
            step = cab.step

            def timed(*a, **k):
                t0 = time.process_time()
                r = step(*a, **k)
                acc[0] += time.process_time() - t0
                acc[1] += 1
                return r
            cab.step = timed
            return cab
        bench.make_cable = timed_make
        bench._run('modal_beam', 'n_modes', n, env, params, eq, ac_at, r_cd0, v_cd0, 0.02, sim_seconds)
        out[f'{order} {n}'] = 1e3 * acc[0] / acc[1]
    bench.make_cable = make
    print(json.dumps(out))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--rounds', type=int, default=4)
    ap.add_argument('--sim-seconds', type=float, default=2.0)
    ap.add_argument('--baseline', help='a modal_beam.py file to compare with')
    ap.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    ap.add_argument('--module', help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        _worker(a.module, a.sim_seconds)
        return 0
    if a.rounds < 1 or not a.sim_seconds > 0:
        ap.error('--rounds >= 1 and --sim-seconds > 0')
    if a.baseline and not Path(a.baseline).is_file():
        ap.error(f'--baseline: no file {a.baseline}')
    runs = {'current': [], 'baseline': []}
    for _ in range(a.rounds):
        for tag, module in (('baseline', a.baseline), ('current', None)):
            if tag == 'baseline' and not a.baseline:
                continue
            cmd = [sys.executable, __file__, '--worker', '--sim-seconds', repr(a.sim_seconds)]
            if module:
                cmd += ['--module', str(Path(module).resolve())]
            r = subprocess.run(cmd, capture_output=True, text=True, check=True)
            runs[tag].append(json.loads(r.stdout.strip().splitlines()[-1]))
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    print(f'modal_beam step CPU time [ms], min / median of {a.rounds} runs of {a.sim_seconds} s (load {load:.1f})')
    for order, n in CASES:
        key = f'{order} {n}'
        cur = [r[key] for r in runs['current']]
        line = f'  {order:6s} n_modes={n}: current {min(cur):.3f} / {statistics.median(cur):.3f}'
        if runs['baseline']:
            base = [r[key] for r in runs['baseline']]
            line += (f'   baseline {min(base):.3f} / {statistics.median(base):.3f}   ratio of minima '
                     f'{min(cur) / min(base):.2f}')
        print(line)
    return 0


if __name__ == '__main__':
    sys.exit(main())
