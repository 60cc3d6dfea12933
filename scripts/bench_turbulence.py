#!/usr/bin/env python3
"""Cost of one turbulence evaluation: the environment's per-macro-step call at ~25 points (3 vehicles + the
cable's points). Prints microseconds per call (best and median of the repeats; the best is the cost on an idle
machine, the median what a shared machine gives).

    .venv/bin/python scripts/bench_turbulence.py [--points 25] [--repeat 30] [--number 200]
"""
import argparse
import math
import os
import sys
import timeit

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'ros_ws', 'src', 'iac_core'))
from iac_core import earth  # noqa: E402
from iac_core.turbulence import FT_M, GustConfig, TurbulenceConfig, TurbulenceField  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--points', type=int, default=25)
    ap.add_argument('--repeat', type=int, default=30)
    ap.add_argument('--number', type=int, default=200)
    args = ap.parse_args(argv)
    lat0, lon0 = math.radians(45.0), math.radians(10.0)
    rng = np.random.default_rng(0)
    n = args.points
    gust = GustConfig(amplitude_mps=5.0, length_m=100.0, direction_ned=(0, 0, -1), penetration_ned=(1, 0, 0))
    print(f'turbulence evaluation, {n} points, best / median of {args.repeat} x {args.number} calls [us per call]')
    print(f'{"case":<54} {"n_modes":>7} {"best":>8} {"median":>8}')
    cases = [('aloft (10 km), velocity_ltp_mps', 10000.0, 'ltp', ()),
             ('aloft (10 km), velocity_ecef_mps (alt_m given)', 10000.0, 'ecef_alt', ()),
             ('aloft (10 km), velocity_ecef_mps (geodetic alt)', 10000.0, 'ecef', ()),
             ('aloft (10 km), velocity_ecef_mps (alt given) + 1 gust', 10000.0, 'ecef_alt', (gust,)),
             ('low altitude (300 ft), velocity_ltp_mps', 300.0 * FT_M, 'ltp', ()),
             ('mixed (half low, half aloft), velocity_ltp_mps', None, 'ltp', ())]
    for n_modes in (96, 192, 384):
        for label, alt, path, gusts in cases:
            f = TurbulenceField(TurbulenceConfig(model='dryden', severity='moderate', seed=1, n_modes=n_modes,
                                                 gusts=gusts), lat0, lon0, 10000.0, (10.0, 5.0, 0.0))
            d = rng.uniform(-300.0, 300.0, (n, 3))
            if alt is None:
                h = np.where(np.arange(n) % 2 == 0, 10000.0, 300.0 * FT_M)
            else:
                h = np.full(n, alt)
            if path == 'ltp':
                def call(f=f, d=d, h=h):
                    return f.velocity_ltp_mps(12.3, d, h)
            else:
                r = earth.ecef_from_geodetic(lat0 + d[:, 0] / 6.4e6, lon0 + d[:, 1] / 4.5e6, h)
                alt = h if path == 'ecef_alt' else None      # the environment has the heights already

                def call(f=f, r=r, alt=alt):
                    return f.velocity_ecef_mps(12.3, r, alt)
            call()
            times = np.array(timeit.repeat(call, number=args.number, repeat=args.repeat)) / args.number * 1e6
            print(f'{label:<54} {n_modes:>7} {times.min():8.1f} {np.median(times):8.1f}')


if __name__ == '__main__':
    main()
