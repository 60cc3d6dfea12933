#!/usr/bin/env python3
"""Example: an external guidance law in the loop of the distributed simulation.

    example_guidance.py [--out DIR] [--duration S] [--mode single|processes]

Runs study 2 twice through scripts/run_sim.py -- without guidance (study2_formation) and with the example law
``iac_guidance.law:MatchDescentGuidance`` as a lock-step participant (study2_guided: the aircraft adjusts pitch,
throttle and spoilers to match the launch vehicle's descent) -- and prints the LV-CD distance of both.

Writing your own law: subclass ``iac_guidance.law.GuidanceLaw`` and implement ``compute(t_s, states)``, e.g.

    from iac_guidance.law import GuidanceLaw

    class HoldPitch(GuidanceLaw):
        PARAMETERS = {'theta_deg': (5.0, -15.0, 25.0, 'pitch to hold [deg]')}
        def compute(self, t_s, states):                 # states: {name: iac_runtime.wire.StateView}
            import math
            return {'ac': {'theta_rad': math.radians(self.params['theta_deg'])}}

then name it in a scenario (``guidance: {pilot: {plugin: "my_module:HoldPitch", mode: lockstep, controls: [ac]}}``;
``my_module`` must be importable, e.g. on PYTHONPATH). ``mode: free`` runs it free-running (latest command held).
"""
import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--out', default='runs/example_guidance')
    ap.add_argument('--duration', type=float, default=10.0)
    ap.add_argument('--mode', choices=('single', 'processes'), default='single')
    a = ap.parse_args(argv)
    res = {}
    for scen in ('study2_formation', 'study2_guided'):
        out = Path(a.out) / scen
        r = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'run_sim.py'), '--scenario', scen, '--out', str(out),
                            '--mode', a.mode, '--duration', repr(a.duration), '--no-progress'])
        if r.returncode:
            print(f'example_guidance: {scen} failed (exit {r.returncode})', file=sys.stderr)
            return r.returncode
        s = json.loads((out / 'summary.json').read_text())
        res[scen] = s['min_lv_cd_distance']
        print(f"{scen:18s} min LV-CD distance {s['min_lv_cd_distance']['min_m']:9.1f} m at "
              f"{s['min_lv_cd_distance']['t_s']:6.2f} s; "
              f"AC final gamma {s['final_states']['ac']['gamma_deg']:6.2f} deg")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
