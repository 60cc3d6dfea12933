#!/usr/bin/env python3
"""Repair a bag left by a hard stop (kill -9 of the whole run, a machine that lost power): complete a cut MCAP
and rebuild metadata.yaml, keeping every whole record written before the stop.

    .venv/bin/python scripts/repair_bag.py <bag> [--check] [--force]

``<bag>``: a bag directory, a run's output directory holding ``bag/``, or the bag's .mcap/.db3 file. run_sim does
this by itself at the end of a run whose recorder was killed; this script is for bags nobody finalized.

* default: repair if needed (a finalized bag is left alone), print one line: what was kept and what dropped.
* ``--check``: change nothing; exit 0 if the bag is finalized, 1 if it needs a repair (and say why).
* ``--force``: rebuild metadata.yaml (and rewrite a damaged MCAP) even if the bag looks finalized.

Exit codes: 0 done (or finalized), 1 --check found it not finalized, 2 not a bag / cannot be repaired.
Details: iac_runtime.bag_repair (and docs/reliability.md, "A killed recorder").
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # house rule (this script uses no ROS)

import argparse  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

EXIT_NOT_FINALIZED = 1
EXIT_BAD_INPUT = 2


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f'repair_bag: error: {message}\n')


def bag_directory(path: Path) -> Path:
    """The bag directory for a bag directory, a run output directory (``<out>/bag``) or a .mcap/.db3 file."""
    if path.is_file():
        return path.parent
    if path.is_dir() and not any(p.suffix in ('.mcap', '.db3') for p in path.iterdir()) and (path / 'bag').is_dir():
        return path / 'bag'
    return path


def main(argv=None):
    ap = _OneLineParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', help='bag directory, run output directory or .mcap/.db3 file')
    ap.add_argument('--check', action='store_true', help='only report whether the bag needs a repair')
    ap.add_argument('--force', action='store_true', help='rebuild metadata.yaml even if the bag looks finalized')
    a = ap.parse_args(argv)
    from iac_runtime.bag_repair import BagRepairError, is_finalized, recover, scan_mcap, storage_file
    p = Path(a.bag)
    if not p.exists():
        print(f'repair_bag: error: {p}: no such file or directory', file=sys.stderr)
        return EXIT_BAD_INPUT
    bag = bag_directory(p)
    try:
        f = storage_file(bag)
        if a.check:
            if is_finalized(bag):
                print(f'repair_bag: {bag}: finalized')
                return 0
            why = scan_mcap(f).reason if f.suffix == '.mcap' else 'SQLite3 bag without metadata.yaml or with a WAL'
            if not (bag / 'metadata.yaml').is_file():
                why = f'no metadata.yaml; {why}' if f.suffix == '.mcap' else why
            print(f'repair_bag: {bag}: not finalized: {why}')
            return EXIT_NOT_FINALIZED
        report = recover(bag, force=a.force)
    except BagRepairError as exc:
        print(f'repair_bag: error: {exc}', file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:  # noqa: BLE001 -- a damaged file can raise many things: one line
        print(f'repair_bag: error: {bag}: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ""}',
              file=sys.stderr)
        return EXIT_BAD_INPUT
    if report is None:
        print(f'repair_bag: {bag}: finalized, nothing to do')
        return 0
    dropped = report.get('dropped_bytes') or 0
    print(f'repair_bag: {bag}: {report["messages"]} messages kept'
          + (f', {dropped} bytes dropped ({report["reason"]})' if dropped else f' ({report["reason"]})')
          + '; metadata.yaml rebuilt')
    return 0


if __name__ == '__main__':
    sys.exit(main())
