#!/usr/bin/env python3
"""Compare a distributed run with the monolithic reference of the same scenario (the coupling error).

    .venv/bin/python scripts/compare_reference.py --scenario <name|path> [--out DIR] [--mode processes|single]
        [--duration S] [--macro-step S] [--set key=value ...] [--sweep] [--steps-ms 2.5,5,10,20]
    .venv/bin/python scripts/compare_reference.py --reference-bag A --distributed-bag B [--out DIR]
    .venv/bin/python scripts/compare_reference.py --plot-sweeps LABEL=sweep.json ... --out FIGURE.png

Runs ``scripts/run_sim.py --mode monolithic`` (the iac_core reference runner, no ROS; ``--reference-mode``
picks another mode, e.g. ``single`` against ``processes`` as a determinism check: the difference must be 0) and
``--mode processes`` (default; or ``single``) with the same scenario, overrides and macro step, reads both bags with
rosbags and
reports per vehicle the position and velocity differences |r_dist - r_ref|, |v_dist - v_ref| over time and the
cable tension differences at both ends (max, final, RMS), with a plot (``comparison.png``).

The scenario is frozen once (overrides applied, validated) into ``<out>/scenario.yaml`` and every run uses that
file. ``--sweep`` repeats this over macro steps (default 2.5, 5, 10, 20 ms), prints the table of max errors per
step (over all vehicles and per vehicle) and the coupling error's observed order (pairwise ln(e2/e1)/ln(h2/h1) and
the least-squares slope), and writes
``sweep.png`` and ``sweep.json``. Results go into docs/verification.md (filled in by hand).

Output (``--out``, default build/compare/<scenario>): ``<tag>/<reference mode>`` and ``<tag>/<mode>`` run
directories (bag, summary.json, logs), ``comparison[_<tag>].png``, ``compare.json``. A failing run or a
missing/corrupt bag: one line on stderr and exit code 2 (1 when a run itself failed).
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # house rule (the runs stay on loopback)

import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # cli.py beside this script
from cli import EXIT_BAD_INPUT, OneLineParser, jsonable  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RUN_SIM = ROOT / 'scripts' / 'run_sim.py'
EXIT_RUN_FAILED = 1
DEFAULT_SWEEP_MS = (2.5, 5, 10, 20)


class CompareError(Exception):
    def __init__(self, msg, code=EXIT_BAD_INPUT):
        super().__init__(msg)
        self.code = code


def _summary_json(o):
    """compare.json content: the comparison without its per-sample arrays."""
    return jsonable(o, arrays=False)


def run_sim(scenario, out, mode, macro_step=None, duration=None, sets=(), domain_id=None, timeout=None,
            quiet=False):
    """Run scripts/run_sim.py; returns its run directory. Raises CompareError with run_sim's one-line reason."""
    cmd = [sys.executable, str(RUN_SIM), '--scenario', str(scenario), '--out', str(out), '--mode', mode,
           '--no-progress']
    if macro_step is not None:
        cmd += ['--macro-step', repr(float(macro_step))]
    if duration is not None:
        cmd += ['--duration', repr(float(duration))]
    for s in sets:
        cmd += ['--set', s]
    if domain_id is not None:
        cmd += ['--domain-id', str(domain_id)]
    t0 = time.monotonic()
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        raise CompareError(f'run_sim --mode {mode} ({out}): no result within {timeout} s', EXIT_RUN_FAILED) from None
    if r.returncode != 0:
        reason = (r.stderr.strip().splitlines() or [f'exit code {r.returncode}'])[-1]
        raise CompareError(f'run_sim --mode {mode} failed ({out}): {reason}', EXIT_RUN_FAILED)
    if not quiet:
        print(f'  {mode:<11s} {out}  ({time.monotonic() - t0:.1f} s wall)', flush=True)
    return Path(out)


def _read(path):
    from iac_analysis.bagio import read_bag
    bag = read_bag(path, topics=None)
    return bag


def compare_runs(ref_path, dist_path, out_dir, tag='', title=None):
    """Read two bags, compare, plot; returns the comparison dict (arrays included)."""
    from iac_analysis.compare import compare_bags
    from iac_analysis.plots import plot_comparison
    ref, dist = _read(ref_path), _read(dist_path)
    cmp = compare_bags(ref, dist)
    name = f'comparison{"_" + tag if tag else ""}.png'
    plot_comparison(cmp, Path(out_dir) / name, title or f'{ref.scenario.get("name", "?")}: {dist_path} vs '
                                                         f'reference {ref_path}')
    cmp['figure'] = name
    return cmp


def print_comparison(cmp, header):
    print(header)
    print(f'  {"vehicle":<8s} {"max |dr| [m]":>14s} {"final |dr| [m]":>15s} {"max |dv| [m/s]":>15s} '
          f'{"final |dv| [m/s]":>17s}')
    for n, d in cmp['vehicles'].items():
        s = d['stats']
        print(f'  {n:<8s} {s["position_m"]["max"]:14.4e} {s["position_m"]["final"]:15.4e} '
              f'{s["velocity_mps"]["max"]:15.4e} {s["velocity_mps"]["final"]:17.4e}')
    for c, d in cmp['cables'].items():
        for k, s in d['stats'].items():
            print(f'  {c} {k[:-2]:<17s} max |dT| {s["max"]:.4e} N (reference max {s["reference_max_N"]:.4e} N), '
                  f'rms {s["rms"]:.4e} N')


def main(argv=None):
    ap = OneLineParser(prog='compare_reference', description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', help='scenario name (scenarios/<name>.yaml) or path')
    ap.add_argument('--out', help='output directory (default build/compare/<scenario>)')
    ap.add_argument('--mode', choices=('processes', 'single'), default='processes', help='distributed mode')
    ap.add_argument('--reference-mode', choices=('monolithic', 'single', 'processes'), default='monolithic',
                    help='mode of the reference run (default monolithic; single vs processes checks determinism)')
    ap.add_argument('--duration', type=float, help='override the scenario duration [s]')
    ap.add_argument('--macro-step', type=float, help='override the macro step [s] (single comparison)')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE', help='scenario override')
    ap.add_argument('--sweep', action='store_true', help='repeat over macro steps and report the observed order')
    ap.add_argument('--steps-ms', default=','.join(str(x) for x in DEFAULT_SWEEP_MS),
                    help='macro steps of the sweep [ms], comma separated')
    ap.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID for the distributed runs')
    ap.add_argument('--timeout', type=float, default=3600.0, help='per run [s]')
    ap.add_argument('--reference-bag', help='compare two existing bags instead of running (with --distributed-bag)')
    ap.add_argument('--distributed-bag')
    ap.add_argument('--plot-sweeps', nargs='+', metavar='LABEL=SWEEP_JSON',
                    help='one figure of several sweeps (sweep.json of earlier --sweep runs); --out is the PNG')
    a = ap.parse_args(argv)
    from iac_core.errors import IacError
    try:
        return _main(a, ap)
    except CompareError as e:
        sys.stderr.write(f'compare_reference: error: {e}\n')
        return e.code
    except IacError as e:
        sys.stderr.write(f'compare_reference: error: {str(e).splitlines()[0]}\n')
        return EXIT_BAD_INPUT


def _plot_sweeps(a, ap):
    from iac_analysis.plots import plot_sweeps
    sweeps = {}
    for item in a.plot_sweeps:
        label, sep, path = item.partition('=')
        if not sep or not label:
            ap.error(f'--plot-sweeps: LABEL=SWEEP_JSON, got {item!r}')
        try:
            sweeps[label] = json.loads(Path(path).read_text())['runs']
        except (OSError, ValueError, KeyError) as e:
            raise CompareError(f'--plot-sweeps: cannot read the sweep {path}: {e}') from None
    out = Path(a.out or 'build/compare/sweeps.png')
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_sweeps(sweeps, out, 'distributed vs monolithic reference: max difference over the macro step')
    print(f'  plot: {out}')
    return 0


def _main(a, ap):
    if a.plot_sweeps:
        return _plot_sweeps(a, ap)
    if (a.reference_bag is None) != (a.distributed_bag is None):
        ap.error('--reference-bag and --distributed-bag go together')
    if a.reference_bag:
        out = Path(a.out or 'build/compare/bags')
        out.mkdir(parents=True, exist_ok=True)
        cmp = compare_runs(a.reference_bag, a.distributed_bag, out)
        print_comparison(cmp, f'compare_reference: {a.distributed_bag} vs reference {a.reference_bag}')
        (out / 'compare.json').write_text(json.dumps(_summary_json({'runs': [{'reference': a.reference_bag,
                                                                       'distributed': a.distributed_bag,
                                                                       **_brief(cmp)}]}), indent=2) + '\n')
        print(f'  plot: {out / cmp["figure"]}  json: {out / "compare.json"}')
        return 0
    if not a.scenario:
        ap.error('--scenario is required (or --reference-bag with --distributed-bag)')
    for name, v in (('--duration', a.duration), ('--macro-step', a.macro_step)):
        if v is not None and not (math.isfinite(v) and v > 0):
            ap.error(f'{name}: must be a finite number > 0 [s], got {v}')
    stem = Path(a.scenario).stem
    out = Path(a.out or ROOT / 'build' / 'compare' / stem)
    out.mkdir(parents=True, exist_ok=True)
    # Freeze the scenario (overrides applied, validated) once: both runs of every macro step use the same file,
    # even if scenarios/ changes while the comparison runs.
    from iac_scenario.loader import load_scenario, scenario_yaml
    frozen = out / 'scenario.yaml'
    frozen.write_text(scenario_yaml(load_scenario(a.scenario, list(a.set))))
    scenario_arg, sets = frozen, ()
    if a.sweep:
        try:
            steps_ms = [float(x) for x in a.steps_ms.split(',') if x.strip()]
        except ValueError:
            ap.error(f'--steps-ms: comma-separated numbers [ms], got {a.steps_ms!r}')
        if len(steps_ms) < 2 or any(not (x > 0 and math.isfinite(x)) for x in steps_ms):
            ap.error(f'--steps-ms: at least two macro steps > 0 [ms], got {a.steps_ms!r}')
        plan = [(f'dt{x:g}ms', x * 1e-3) for x in steps_ms]
    else:
        plan = [('run', a.macro_step)]
    rows = []
    print(f'compare_reference: scenario {a.scenario}, {a.mode} vs reference {a.reference_mode}, output {out}',
          flush=True)
    for tag, h in plan:
        d = out / tag
        if a.reference_mode == a.mode:
            ap.error(f'--reference-mode and --mode are both {a.mode}')
        ref = run_sim(scenario_arg, d / a.reference_mode, a.reference_mode, h, a.duration, sets,
                      None if a.reference_mode == 'monolithic' else a.domain_id, a.timeout)
        dist = run_sim(scenario_arg, d / a.mode, a.mode, h, a.duration, sets, a.domain_id, a.timeout)
        cmp = compare_runs(ref, dist, out, tag if a.sweep else '')
        if h is None:
            try:
                h = json.loads((dist / 'summary.json').read_text()).get('macro_step_s')
            except (OSError, ValueError):
                h = None
        print_comparison(cmp, f'macro step {h * 1e3:g} ms:' if h else 'scenario macro step:')
        rows.append({'tag': tag, 'macro_step_s': h, 'reference': str(ref), 'distributed': str(dist), **_brief(cmp)})
    result = {'scenario': a.scenario, 'mode': a.mode, 'reference_mode': a.reference_mode, 'overrides': a.set,
              'duration_s': a.duration, 'runs': rows}
    if a.sweep:
        from iac_analysis.compare import observed_order
        from iac_analysis.plots import plot_sweep
        h = [r['macro_step_s'] for r in rows]
        result['observed_order'] = {k: observed_order(h, [r[k] if r[k] is not None else float('nan') for r in rows])
                                    for k in ('max_position_error_m', 'max_velocity_error_mps', 'max_tension_error_N')}
        plot_sweep(rows, out / 'sweep.png', f'{stem}: coupling error vs macro step ({a.mode} vs {a.reference_mode})')
        print('\nmacro step   max |dr| [m]   max |dv| [m/s]   max |dT| [N]')
        for r in rows:
            t = r['max_tension_error_N']
            print(f'{r["macro_step_s"] * 1e3:7.3g} ms  {r["max_position_error_m"]:12.4e}   '
                  f'{r["max_velocity_error_mps"]:12.4e}   {t if t is None else format(t, "12.4e")}')
        names = list(rows[0]['vehicles'])
        result['observed_order_per_vehicle'] = {
            n: observed_order(h, [r['vehicles'][n]['position_m']['max'] or float('nan') for r in rows])
            for n in names if all(n in r['vehicles'] for r in rows)}
        print('\nmax |dr| [m] per vehicle: ' + '  '.join(f'{n:>11s}' for n in names))
        for r in rows:
            print(f'{r["macro_step_s"] * 1e3:7.3g} ms               '
                  + '  '.join(f'{r["vehicles"][n]["position_m"]["max"]:11.4e}' for n in names))
        for n, o in result['observed_order_per_vehicle'].items():
            pw = ', '.join('-' if p is None else f'{p:.2f}' for p in o['pairwise'])
            fit = '-' if o['fit'] is None else f'{o["fit"]:.2f}'
            print(f'observed order of the {n} position error: pairwise [{pw}], least-squares slope {fit}')
        for k, o in result['observed_order'].items():
            pw = ', '.join('-' if p is None else f'{p:.2f}' for p in o['pairwise'])
            fit = '-' if o['fit'] is None else f'{o["fit"]:.2f}'
            print(f'observed order of {k}: pairwise [{pw}], least-squares slope {fit}')
        (out / 'sweep.json').write_text(json.dumps(_summary_json(result), indent=2) + '\n')
        print(f'  plot: {out / "sweep.png"}  json: {out / "sweep.json"}')
    (out / 'compare.json').write_text(json.dumps(_summary_json(result), indent=2) + '\n')
    plots = (str(out / ('comparison' + ('_' + r['tag'] if a.sweep else '') + '.png')) for r in rows)
    print(f'  comparison plots: {", ".join(plots)}')
    return 0


def _brief(cmp):
    s = dict(cmp['summary'])
    s['vehicles'] = {n: d['stats'] for n, d in cmp['vehicles'].items()}
    s['cables'] = {c: d['stats'] for c, d in cmp['cables'].items()}
    s['figure'] = cmp.get('figure')
    return s


if __name__ == '__main__':
    raise SystemExit(main())
