"""Turbulence served by the environment node (environment.turbulence), end to end in batch mode.

Truths: the field is a pure function of (t, r) (iac_core.turbulence, verified against MIL-F-8785C /
MIL-HDBK-1797 in tests/iac_core/test_turbulence.py). Here: every wind the environment node served in the bag
equals the mean wind plus that field evaluated independently -- built from the resolved scenario recorded in the
bag, at the step's time t_k and the served points -- for the vehicles and every cable point alike; the same seed
gives the same bag, another seed another wind; the vehicles fly through it (their airspeed differs from the calm
run's); the monolithic reference refuses it with the reason."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bag_messages import messages

ROOT = Path(__file__).resolve().parents[2]
RUN_SIM = ROOT / 'scripts' / 'run_sim.py'
pytestmark = [pytest.mark.subprocess]

DURATION = '0.3'
TURB = ('environment.turbulence={model: dryden, severity: severe, seed: %d, '
        'gusts: [{amplitude_mps: 6.0, length_m: 60.0, direction_ned: [0, 0, -1], penetration_ned: [0, 1, 0], '
        'start_position_ned_m: [0, 20, 0]}]}')
# The served wind is the environment's own evaluation of the same field: equal to round-off (float64 sums of
# 192 modes of ~1 m/s: ~1e-15 m/s; 1e-9 m/s leaves room for a different summation order, and is 1e9 x smaller than
# the field itself).
WIND_TOL_MPS = 1e-9


def run(out, *sets):
    args = [sys.executable, str(RUN_SIM), '--scenario', 'study2_formation', '--mode', 'batch', '--duration',
            DURATION, '--out', str(out), '--no-progress', '--set', 'cable.model=lumped_mass']
    for s in sets:
        args += ['--set', s]
    r = subprocess.run(args, capture_output=True, text=True, timeout=600, env=dict(os.environ))
    assert r.returncode == 0, r.stderr[-2000:]
    return out / 'bag'


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    base = tmp_path_factory.mktemp('turb')
    return {'calm': run(base / 'calm'), 'a': run(base / 'a', TURB % 3), 'b': run(base / 'b', TURB % 3),
            'c': run(base / 'c', TURB % 4)}


def test_served_wind_is_the_field_at_t_k_for_vehicles_and_cable_points(bags):
    from iac_core.assembly import build_environment
    from iac_scenario.loader import scenario_from_text
    text = messages(bags['a'], '/sim/scenario')[0][0].data
    spec = scenario_from_text(text, '<bag>').environment
    assert spec.turbulence is not None and spec.turbulence.origin == (45.0, 9.99239, 11500.0)   # the LV's start
    field = build_environment(spec).turbulence
    wind0 = np.asarray(spec.wind_ned_mps)
    samples = messages(bags['a'], '/env/sample')
    assert len(samples) == round(float(DURATION) / 0.01) + 1
    biggest = 0.0
    for m, _ in samples:
        t = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        r = np.asarray(m.points_ecef).reshape(-1, 3)
        c = np.asarray(m.dcm_ned_from_ecef).reshape(-1, 3, 3)
        want = np.einsum('nji,j->ni', c, wind0) + field.velocity_ecef_mps(t, r, np.asarray(m.alt))
        got = np.asarray(m.wind_ecef).reshape(-1, 3)
        assert np.max(np.abs(got - want)) < WIND_TOL_MPS, t
        biggest = max(biggest, float(np.max(np.linalg.norm(got, axis=1))))
    assert set(samples[0][0].requesters) == {'lv', 'ac', 'cd', 'cable'} and samples[0][0].point_count[-1] > 1
    assert biggest > 1.0        # severe turbulence at 10 km: sigma ~ 4-5 m/s; a silent no-op would be 0


def test_same_seed_same_bag_other_seed_other_wind_and_the_vehicles_feel_it(bags):
    a, b, c = (messages(bags[k], '/env/sample') for k in 'abc')
    assert [x[1] for x in a] == [x[1] for x in b]
    assert any(np.any(x[0].wind_ecef != y[0].wind_ecef) for x, y in zip(a, c))
    calm = messages(bags['calm'], '/cd/state')
    turb = messages(bags['a'], '/cd/state')
    d = max(abs(x[0].airspeed - y[0].airspeed) for x, y in zip(calm, turb))
    assert d > 0.5, d           # the CD's airspeed follows the gusting air (m/s)


def test_the_monolithic_reference_refuses_turbulence():
    from iac_core.assembly import reference_run
    from iac_core.errors import ConfigError
    from iac_scenario.loader import load_scenario
    s = load_scenario('study2_formation', ['duration_s=0.1', 'cable.model=rigid', TURB % 1])
    with pytest.raises(ConfigError, match='monolithic reference does not model turbulence'):
        reference_run(s)
