#!/usr/bin/env python3
"""Analyze a recorded run: figures, summary.json and timeseries.csv from its bag (rosbags alone, no ROS).

    .venv/bin/python scripts/analyze_bag.py <bag> --out <dir> [--settle S] [--no-figures]

``<bag>``: a rosbag2 bag directory (MCAP or SQLite3), a run's output directory holding exactly one bag, or
the bag's .mcap/.db3 file. Works on bags of every mode (processes, single, monolithic): they hold the same
topics. Writes into ``--out``:

* PNG figures (docs/results.md lists them): ``vehicles.png``, ``trajectory.png`` (local tangent plane ENU),
  ``formation.png`` (altitudes, velocities, LV-CD distance; runs with an LV or a distance sensor),
  ``cd_flight.png`` (CD altitude, velocity, flight-path angle, azimuth), ``cable_deflections.png`` (CD-end xy/xz
  bending, lengthening, torsion in the floating frame), ``cable_tension.png``, ``energy_residual.png``;
  dashed vertical lines at the excitation times of the scenario's command schedule (stored in the bag).
* ``summary.json``: key figures (max deflections, oscillation frequency and damping after each excitation, min
  LV-CD distance and its time, the coupling's energy residual, final states); keys in docs/results.md.
* ``timeseries.csv``: the main signals on the step times.

A missing or corrupt bag prints one line on stderr and exits with code 2.
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # house rule (this script uses no ROS)

import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # cli.py beside this script
from cli import EXIT_BAD_INPUT, OneLineParser, jsonable  # noqa: E402

EXIT_FAILED = 1


def analyze(bag_path, out_dir, settle_s=0.0, figures=True):
    """Run the analysis; returns the summary dict (also written to out_dir/summary.json)."""
    import numpy as np

    from iac_analysis.bagio import read_bag
    from iac_analysis.metrics import energy_residual, excitations, summarize, timeseries

    bag = read_bag(bag_path)
    if not bag.vehicle_names:
        from iac_analysis.bagio import BagError
        raise BagError(f'{bag.path}: no /<vehicle>/state topic of type VehicleState (topics: '
                       f'{", ".join(sorted(bag.available)) or "none"})')
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    er = energy_residual(bag, bag.cable_names[0]) if bag.cable_names else None
    summary = summarize(bag, settle_s=settle_s, energy=er)
    if figures:
        from iac_analysis.plots import plot_all
        summary['figures'] = sorted(plot_all(bag, excitations(bag.scenario), out))
    names, table = timeseries(bag, er)
    np.savetxt(out / 'timeseries.csv', table, delimiter=',', header=','.join(names), comments='', fmt='%.10g')
    summary['timeseries_csv'] = 'timeseries.csv'
    (out / 'summary.json').write_text(json.dumps(jsonable(summary), indent=2) + '\n')
    return summary


def main(argv=None):
    ap = OneLineParser(prog='analyze_bag', description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', help='bag directory, run output directory or .mcap/.db3 file')
    ap.add_argument('--out', required=True, help='output directory for figures, summary.json, timeseries.csv')
    ap.add_argument('--settle', type=float, default=0.0,
                    help='skip this long after each excitation before estimating frequency/damping [s]')
    ap.add_argument('--no-figures', action='store_true', help='only summary.json and timeseries.csv')
    a = ap.parse_args(argv)
    if not (a.settle >= 0.0 and math.isfinite(a.settle)):
        ap.error(f'--settle: must be a finite number >= 0 [s], got {a.settle}')
    from iac_core.errors import IacError
    try:
        s = analyze(a.bag, a.out, a.settle, not a.no_figures)
    except IacError as e:
        sys.stderr.write(f'analyze_bag: error: {str(e).splitlines()[0]}\n')
        return EXIT_BAD_INPUT
    out = Path(a.out)
    d = s.get('lv_cd_distance')
    print(f'analyze_bag: {s["bag"]} ({s.get("scenario") or "?"}, {s.get("steps", 0)} steps, '
          f'vehicles {", ".join(s["vehicles"])})')
    rs = s.get('run_status')
    if rs:
        print(f'  run status {rs["state"]}: {rs["message"]}')
    if d:
        print(f'  min LV-CD distance {d["min_m"]:.2f} m at t = {d["t_s"]:.2f} s')
    er = s.get('energy_residual')
    if er:
        rel = er.get('max_relative_residual')
        rel_txt = f'{rel:.3g}' if rel is not None else 'n/a'
        diss = 'in' if er.get('dissipation_included') else 'NOT in'
        print(f'  cable energy balance W_in - dE - W_drag - W_damp (dE incl. the potential): '
              f'{er["final_residual_J"]:.4g} J at the end, max |.| / throughput {rel_txt} '
              f'(throughput {er["final_throughput_J"]:.4g} J; dissipation {diss} the bag)')
    print(f'  figures: {", ".join(s.get("figures", [])) or "none"}')
    print(f'  summary: {out / "summary.json"}  timeseries: {out / "timeseries.csv"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
