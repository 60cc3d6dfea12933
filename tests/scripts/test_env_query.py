"""scripts/env_query.py through a subprocess with the venv python (issue 2, item 8).

Truth: the README sec. 1 USSA76 check value at 12 km and sec. 2 EGM96 gravitation table and
45N/10E/12 km ENU gravity; bad input -> one line on stderr, exit code 2, no traceback."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.subprocess

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / 'scripts' / 'env_query.py'
KEYS = {'atmosphere', 'gravitation_ecef_mps2', 'gravity_ecef_mps2', 'gravity_ned_mps2', 'position_ecef_m'}
ATM_KEYS = {'temperature_K', 'pressure_Pa', 'density_kgpm3', 'speed_of_sound_mps', 'dynamic_viscosity_Pas'}
# README prints 5-6 digits: rel 1e-4 (see test_atmosphere.py)
REL_PRINTED = 1e-4


def run(*args):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, env=env,
                          timeout=60, cwd=str(ROOT))


def test_json_geodetic_45n_10e_12km():
    p = run('--lat-deg', '45', '--lon-deg', '10', '--alt-m', '12000', '--json')
    assert p.returncode == 0, p.stderr
    rec = json.loads(p.stdout)
    assert set(rec) == KEYS and set(rec['atmosphere']) == ATM_KEYS
    atm = rec['atmosphere']
    assert atm['temperature_K'] == pytest.approx(216.650, rel=REL_PRINTED)
    assert atm['pressure_Pa'] == pytest.approx(19399.4, rel=REL_PRINTED)
    assert atm['density_kgpm3'] == pytest.approx(0.311938, rel=REL_PRINTED)
    assert atm['speed_of_sound_mps'] == pytest.approx(295.070, rel=REL_PRINTED)
    n, e, d = rec['gravity_ned_mps2']
    # README ENU (-7.049e-5, -6.276e-5, -9.769427): half a unit in the last printed digit
    assert abs(e - -7.049e-5) <= 0.5e-8 and abs(n - -6.276e-5) <= 0.5e-8 and abs(-d - -9.769427) <= 0.5e-6
    # gravity = gravitation + centrifugal: w^2 (x, y, 0)
    w2 = 7.292115e-5 ** 2
    x, y, _ = rec['position_ecef_m']
    np.testing.assert_allclose(np.subtract(rec['gravity_ecef_mps2'], rec['gravitation_ecef_mps2']),
                               [w2 * x, w2 * y, 0.0], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize('degree,expected', [('0', (-9.79828762, 0.0, 0.0)),
                                             ('8', (-9.81427931, -6.13919046e-5, 3.14562469e-5))])
def test_json_ecef_and_degree(degree, expected):
    """README sec. 2 table row at (6378136.3, 0, 0): half a unit in the last printed digit (<= 5e-9)."""
    p = run('--ecef-m', '6378136.3', '0', '0', '--degree', degree, '--json')
    assert p.returncode == 0, p.stderr
    g = json.loads(p.stdout)['gravitation_ecef_mps2']
    np.testing.assert_allclose(g, expected, atol=5e-9)


def test_negative_exponent_coordinates_and_table_output():
    p = run('--ecef-m', '-4.4573e6', '-7.859e5', '-4.4958e6')
    assert p.returncode == 0, p.stderr
    assert 'temperature [K]' in p.stdout and 'gravity NED [m/s^2]' in p.stdout
    assert not p.stdout.lstrip().startswith('{')


@pytest.mark.parametrize('args,needle', [
    (('--lat-deg', 'abc', '--lon-deg', '0', '--alt-m', '0'), '--lat-deg must be a number'),
    (('--lat-deg', '91', '--lon-deg', '0', '--alt-m', '0'), 'outside [-90, 90]'),
    (('--lat-deg', 'nan', '--lon-deg', '0', '--alt-m', '0'), 'must be finite'),
    (('--lat-deg', '0', '--lon-deg', '0', '--alt-m', '2e6'), 'outside the USSA76 range'),
    (('--lat-deg', '0', '--lon-deg', '0', '--alt-m', '-6000'), 'outside the USSA76 range'),
    (('--ecef-m', '0', '0', '0'), 'outside the USSA76 range'),
    (('--lat-deg', '0', '--lon-deg', '0'), 'need a position'),
    ((), 'need a position'),
    (('--lat-deg', '0', '--lon-deg', '0', '--alt-m', '0', '--ecef-m', '1', '2', '3'), 'not both'),
    (('--lat-deg', '0', '--lon-deg', '0', '--alt-m', '0', '--degree', '9'), 'missing coefficient n=9'),
    (('--lat-deg', '0', '--lon-deg', '0', '--alt-m', '0', '--degree', 'x'), '--degree must be an integer'),
])
def test_bad_input_one_line_exit_2(args, needle):
    p = run(*args)
    assert p.returncode == 2
    assert p.stdout == ''
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], p.stderr
    assert 'Traceback' not in p.stderr


def test_sets_localhost_discovery():
    assert "os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'" in SCRIPT.read_text()
