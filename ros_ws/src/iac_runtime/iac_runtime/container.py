"""single and batch modes: every participant of a run plan (clock master, recorder, env, vehicles, cable, guidance)
composed in ONE process and driven by one wait set (``lockstep.Runner``), with in-process delivery between
them (topics leave the process only when an outside subscriber is matched).

``batch`` mode (``--batch``) builds the same agents on ``iac_runtime.localnode.LocalNode`` instead of rclpy nodes:
no ``rclpy.init``, no DDS participant, in-process delivery only (the same step functions and message bytes).

``python -m iac_runtime.container --plan <plan.json> [--batch]``; the plan is what ``scripts/run_sim.py`` writes:
``{"specs": [{"name", "module", "params", "role"}, ...]}``. Every module provides
``make_participant(name, parameter_overrides=None, context=None, use_global_arguments=True)``.
"""
import argparse
import importlib
import json
import os
import sys

import rclpy
from rclpy.signals import SignalHandlerOptions

from .localnode import LocalContext
from .lockstep import parameters_from_dict, run_agents


def build_agents(specs, context=None):
    """Agents of the plan's specs (dicts with name, module, params), in order (context: a LocalContext for batch
    mode, else None: rclpy's default context)."""
    agents = []
    try:
        for s in specs:
            mod = importlib.import_module(s['module'])
            agents.append(mod.make_participant(s['name'], parameter_overrides=parameters_from_dict(s.get('params')),
                                               context=context, use_global_arguments=False))
    except Exception:
        for a in agents:
            a.finish(1, 'start-up failed')
            a.destroy()
        raise
    return agents


def run_plan(specs, context=None):
    """Build and run every agent in this process (rclpy must be initialized unless context is a LocalContext);
    returns the exit code."""
    agents = build_agents(specs, context)
    try:
        return run_agents(agents)
    finally:
        for a in agents:
            a.destroy()


def main(argv=None):
    ap = argparse.ArgumentParser(prog='python -m iac_runtime.container', description=__doc__.split('\n\n')[0])
    ap.add_argument('--plan', required=True, help='run plan JSON written by scripts/run_sim.py')
    ap.add_argument('--batch', action='store_true', help='no DDS, no rclpy context (batch mode)')
    args, _ = ap.parse_known_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with open(args.plan) as f:
        plan = json.load(f)
    if args.batch:
        try:
            return run_plan(plan['specs'], LocalContext())
        except Exception as exc:  # noqa: BLE001 -- one line for run_sim
            print(f'error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}', file=sys.stderr,
                  flush=True)
            return 1
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    try:
        return run_plan(plan['specs'])
    except Exception as exc:  # noqa: BLE001 -- one line for run_sim
        print(f'error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}', file=sys.stderr, flush=True)
        return 1
    finally:
        try:
            rclpy.shutdown()
        except Exception:  # noqa: BLE001
            pass


if __name__ == '__main__':
    raise SystemExit(main())
