#!/usr/bin/env python3
"""Start named participants of a run on this host, for a run whose clock master runs on another host.

    IAC_MULTI_HOST=1 IAC_MULTI_HOST_INTERFACES=<this host's address> IAC_MULTI_HOST_PEERS=<main host's address> \\
    run_remote.py --scenario <name|path> --out <dir> --participants lv,cd --domain-id N --run-id R [--duration S]
                  [--macro-step S] [--set key=value ...]

The main host runs ``run_sim.py --remote lv,cd --run-id R`` with the same scenario arguments, domain and run id (and
the multi-host variables with the addresses swapped); this command builds the same plan, starts only the named
participants as processes (logs in ``<dir>/logs/``) and returns when they have finished: they register with the main
host's clock master, step with it and stop on its final status. Start it within the main host's
``--startup-timeout``. Exit 0 when every participant finished normally, 1 when one failed (one line naming it), 2
for bad arguments, 130 / 143 on SIGINT / SIGTERM (the participants are stopped). Design: docs/architecture.md,
"Isolation and multi-host"; iac_runtime.remote.
"""
import argparse
import importlib.util
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _run_sim_module():
    spec = importlib.util.spec_from_file_location('iac_run_sim', ROOT / 'scripts' / 'run_sim.py')
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--scenario', required=True, help='the scenario of the run (as given to run_sim.py)')
    ap.add_argument('--out', required=True, help='output directory on this host (logs, params)')
    ap.add_argument('--participants', required=True, help='comma-separated participant names to start here')
    ap.add_argument('--domain-id', type=int, required=True, help='ROS_DOMAIN_ID of the run (as on the main host)')
    ap.add_argument('--run-id', type=int, required=True, help='the run identity (run_sim.py --run-id on the main host)')
    ap.add_argument('--duration', dest='duration', help='as given to run_sim.py [s]')
    ap.add_argument('--macro-step', dest='macro_step', help='as given to run_sim.py [s]')
    ap.add_argument('--set', action='append', default=[], metavar='KEY=VALUE', help='as given to run_sim.py')
    ap.add_argument('--cable-points', type=int, default=21, help='skeleton only, as given to run_sim.py')
    ap.add_argument('--no-stability-check', action='store_true', help='as given to run_sim.py')
    a = ap.parse_args(argv)
    if not 1 <= a.run_id < 2 ** 63:
        ap.error(f'--run-id must be in 1..{2 ** 63 - 1}, got {a.run_id}')
    if not 0 <= a.domain_id <= 101:
        ap.error(f'--domain-id must be in 0..101 (Fast DDS default ports), got {a.domain_id}')
    from iac_scenario.loader import parse_seconds_ns
    for opt in ('duration', 'macro_step'):     # exact integer ns, as run_sim.py parses them
        text = getattr(a, opt)
        try:
            setattr(a, f'{opt}_ns', None if text is None else parse_seconds_ns(text, f'--{opt.replace("_", "-")}'))
        except ValueError as e:
            ap.error(str(e))
    a.mode, a.storage, a.skeleton_fault = 'processes', None, []
    return a


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    out = Path(args.out).resolve()
    try:
        from iac_runtime.dds_profile import settings_from_env
        from iac_runtime.remote import check_remote_names, run_participants
        from iac_runtime.supervisor import make_plan
        settings_from_env()
        rs = _run_sim_module()
        r = rs.resolve(args, out)
        out.mkdir(parents=True, exist_ok=True)
        r.write()
        plan = make_plan(r.specs, out_dir=out, dt_ns=r.dt_ns, last_step=r.last_step, storage=r.storage,
                         scenario_file=r.scenario_file, scenario_name=r.name, mode='processes', run_id=args.run_id)
        names = check_remote_names(plan, args.participants.split(','), '--participants')
        if not names:
            raise rs.RunError('--participants: name at least one participant')
        code, msg = run_participants(plan, names, out, domain_id=args.domain_id)
    except Exception as exc:  # noqa: BLE001 -- user mistakes (ConfigError, ScenarioError, RunError): one line
        text = str(exc).splitlines()[0] if str(exc) else ''
        print(f'run_remote: error: {type(exc).__name__}: {text}', file=sys.stderr)
        return 2
    state = 'done' if code == 0 else ('stopped' if code in (130, 143) else 'failed')
    print(f'run_remote: {state}: {msg}', file=sys.stderr)
    return code


if __name__ == '__main__':
    os.environ.setdefault('PYTHONUNBUFFERED', '1')
    sys.exit(main())
