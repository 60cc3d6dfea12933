#!/usr/bin/env python3
"""Query the simulation environment (USSA76 atmosphere + EGM96 gravity) at one point.

    .venv/bin/python scripts/env_query.py --lat-deg 45 --lon-deg 10 --alt-m 12000 [--degree 8] [--json]
    .venv/bin/python scripts/env_query.py --ecef-m 6378136.3 0 0 --json

The position is either geodetic WGS84 (latitude, longitude, height above the ellipsoid; that height is
used as the atmosphere's geometric altitude) or ECEF. Gravity is EGM96 to ``--degree`` (default 8, the
package's coefficient file; ``--coeff-path`` for a user file of the same ``n m C S`` format); gravity =
gravitation + centrifugal of the rotating Earth. ``--json`` prints one JSON object with keys
``atmosphere`` {temperature_K, pressure_Pa, density_kgpm3, speed_of_sound_mps, dynamic_viscosity_Pas},
``gravitation_ecef_mps2``, ``gravity_ecef_mps2``, ``gravity_ned_mps2``, ``position_ecef_m``.
Bad input prints one line on stderr and exits with code 2.
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # house rule (this script uses no ROS)

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402

from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # cli.py beside this script
from cli import EXIT_BAD_INPUT, OneLineParser  # noqa: E402


def _fail(message):
    sys.stderr.write(f'env_query: error: {message}\n')
    sys.exit(EXIT_BAD_INPUT)


def _finite(name):
    def conv(text):
        try:
            val = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'{name} must be a number, got {text!r}') from None
        if not math.isfinite(val):
            raise argparse.ArgumentTypeError(f'{name} must be finite, got {text!r}')
        return val
    return conv


def _degree(text):
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'--degree must be an integer >= 0, got {text!r}') from None
    if val < 0:
        raise argparse.ArgumentTypeError(f'--degree must be an integer >= 0, got {text!r}')
    return val


def _is_number(text):
    try:
        float(text)
    except ValueError:
        return False
    return True


def parse_args(argv):
    p = OneLineParser(prog='env_query', description=__doc__.split('\n\n')[0])
    p.add_argument('--lat-deg', type=_finite('--lat-deg'), help='geodetic latitude [deg], -90..90')
    p.add_argument('--lon-deg', type=_finite('--lon-deg'), help='longitude [deg], -360..360')
    p.add_argument('--alt-m', type=_finite('--alt-m'), help='height above the WGS84 ellipsoid [m]')
    p.add_argument('--ecef-m', type=_finite('--ecef-m'), nargs=3, metavar=('X', 'Y', 'Z'),
                   help='ECEF position [m] (instead of --lat-deg/--lon-deg/--alt-m)')
    p.add_argument('--degree', type=_degree, default=8, help='EGM96 degree and order (default 8)')
    p.add_argument('--coeff-path', default=None, help='EGM96 coefficient file "n m C S" (default: package file)')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    # argparse takes '-1e6' for an option flag (its negative-number test knows no exponents): hide the
    # leading '-' of every numeric token behind a space, which float() ignores.
    args = p.parse_args([' ' + a if a.startswith('-') and _is_number(a) else a for a in argv])
    geo = [args.lat_deg, args.lon_deg, args.alt_m]
    if args.ecef_m is not None and any(v is not None for v in geo):
        p.error('give either --ecef-m X Y Z or --lat-deg/--lon-deg/--alt-m, not both')
    if args.ecef_m is None:
        if any(v is None for v in geo):
            p.error('need a position: --lat-deg, --lon-deg and --alt-m together, or --ecef-m X Y Z')
        if not -90.0 <= args.lat_deg <= 90.0:
            p.error(f'--lat-deg = {args.lat_deg!r} outside [-90, 90] deg')
        if not -360.0 <= args.lon_deg <= 360.0:
            p.error(f'--lon-deg = {args.lon_deg!r} outside [-360, 360] deg')
    return args


def query(args):
    """(record, info): the --json object (exactly the keys of the docstring) and, for the table, the
    geodetic position and the gravity degree."""
    import numpy as np

    from iac_core import earth
    from iac_core.atmosphere import Ussa76
    from iac_core.environment import Environment
    from iac_core.gravity import Egm96Gravity

    if args.ecef_m is not None:
        r = np.array(args.ecef_m, dtype=float)
    else:
        r = earth.ecef_from_geodetic(math.radians(args.lat_deg), math.radians(args.lon_deg), args.alt_m)
    env = Environment(Egm96Gravity(degree=args.degree, coeff_path=args.coeff_path), Ussa76())
    s = env.sample(r)
    g_ned = s.dcm_ned_from_ecef[0] @ s.gravity_ecef_mps2[0]
    info = {'lat_deg': math.degrees(float(s.lat_rad[0])), 'lon_deg': math.degrees(float(s.lon_rad[0])),
            'alt_m': float(s.alt_m[0]), 'degree': args.degree}
    return {
        'position_ecef_m': [float(v) for v in r],
        'atmosphere': {f: float(getattr(s, f)[0]) for f in ('temperature_K', 'pressure_Pa', 'density_kgpm3',
                                                             'speed_of_sound_mps', 'dynamic_viscosity_Pas')},
        'gravitation_ecef_mps2': [float(v) for v in s.gravitation_ecef_mps2[0]],
        'gravity_ecef_mps2': [float(v) for v in s.gravity_ecef_mps2[0]],
        'gravity_ned_mps2': [float(v) for v in g_ned],
    }, info


def _table(rec, geo):
    vec = lambda v: '  '.join(f'{x: .9e}' for x in v)  # noqa: E731
    atm = rec['atmosphere']
    lines = [
        f'position ECEF [m]            {vec(rec["position_ecef_m"])}',
        f'geodetic lat, lon [deg]      {geo["lat_deg"]:.9f}  {geo["lon_deg"]:.9f}',
        f'altitude (ellipsoid) [m]     {geo["alt_m"]:.3f}',
        'atmosphere (USSA76)',
        f'  temperature [K]            {atm["temperature_K"]:.6g}',
        f'  pressure [Pa]              {atm["pressure_Pa"]:.6g}',
        f'  density [kg/m^3]           {atm["density_kgpm3"]:.6g}',
        f'  speed of sound [m/s]       {atm["speed_of_sound_mps"]:.6g}',
        f'  dynamic viscosity [Pa s]   {atm["dynamic_viscosity_Pas"]:.6g}',
        f'gravity (EGM96 degree {geo["degree"]})',
        f'  gravitation ECEF [m/s^2]   {vec(rec["gravitation_ecef_mps2"])}',
        f'  gravity ECEF [m/s^2]       {vec(rec["gravity_ecef_mps2"])}',
        f'  gravity NED [m/s^2]        {vec(rec["gravity_ned_mps2"])}',
    ]
    return '\n'.join(lines)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    from iac_core.errors import IacError
    try:
        rec, info = query(args)
    except IacError as exc:
        _fail(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
    print(json.dumps(rec) if args.json else _table(rec, info))
    return 0


if __name__ == '__main__':
    sys.exit(main())
