"""scripts/run_sim.py as a user runs it: summary.json, exit codes with one-line reasons, no orphans.

Truths: the skeleton's closed-form step-0 payload (vehicle i at x = 4.4e6 m + 1000 m * i, so lv (i = 0) and
cd (i = 2) start exactly 2000 m apart, and the skeleton moves them apart only through the tiny force and
gravity terms); the CLI contract in the script's docstring (exit 0 / non-zero with one line on stderr).
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]

ROOT = Path(__file__).resolve().parents[2]
RUN_SIM = ROOT / 'scripts' / 'run_sim.py'
# The skeleton's vehicles move with identical velocities; the force/gravity terms change them by < 1e-3 m/s^2
# over 0.5 s, i.e. the distance changes by < 1 mm: the closest approach is the initial 2000 m within 1 mm.
DIST_TOL_M = 1e-3


def run_sim(*args, timeout=120):
    return subprocess.run([sys.executable, str(RUN_SIM), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=dict(os.environ))


def test_single_mode_writes_bag_and_summary(tmp_path):
    domain = int(os.environ['ROS_DOMAIN_ID'])
    r = run_sim('--scenario', 'skeleton', '--out', tmp_path, '--mode', 'single', '--duration', '0.5',
                '--domain-id', domain)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / 'summary.json').read_text())
    assert (s['scenario'], s['mode'], s['state'], s['exit_status'], s['domain_id']) == (
        'skeleton', 'single', 'done', 0, domain)
    assert s['steps'] == 51 and s['sim_time_s'] == pytest.approx(0.5, abs=1e-12)
    assert s['wall_time_s'] > 0 and s['real_time_factor'] == pytest.approx(0.5 / s['wall_time_s'])
    assert set(s['final_states']) == {'lv', 'ac', 'cd'}
    assert s['final_states']['lv']['t_s'] == pytest.approx(0.5, abs=1e-12)
    d = s['min_lv_cd_distance']
    assert d['between'] == ['lv', 'cd'] and d['min_m'] == pytest.approx(2000.0, abs=DIST_TOL_M)
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()
    assert 'progress:' in r.stderr                     # not a TTY: periodic progress lines
    # a second run into the same --out replaces the previous bag
    r2 = run_sim('--scenario', 'skeleton', '--out', tmp_path, '--mode', 'single', '--duration', '0.2')
    assert r2.returncode == 0, r2.stderr
    assert json.loads((tmp_path / 'summary.json').read_text())['steps'] == 21


def test_early_child_exit_is_named_and_nothing_is_left_running(tmp_path):
    r = run_sim('--scenario', 'skeleton', '--out', tmp_path, '--duration', '5', '--skeleton-fault',
                'ac:exit_at_step=10', '--no-progress')
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last == 'run_sim: failed: ac exited with code 3 before the run ended: ac: injected exit at step 10'
    s = json.loads((tmp_path / 'summary.json').read_text())
    assert s['exit_status'] == 1 and s['exit_codes']['ac'] == 3
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()            # recorder finalized
    pids = json.loads((tmp_path / 'status.json').read_text())['pids']
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


@pytest.mark.parametrize('args, reason', [
    (['--duration', '-1'], '--duration must be a finite number > 0'),
    (['--domain-id', '250'], '--domain-id must be in 0..101'),
    (['--set', 'duration_s=1'], '--set does not apply to the skeleton scenario'),
    (['--skeleton-fault', 'lv:explode=3'], "--skeleton-fault 'lv:explode=3'"),
])
def test_bad_arguments_fail_with_one_line(tmp_path, args, reason):
    r = run_sim('--scenario', 'skeleton', '--out', tmp_path, *args)
    assert r.returncode == 2
    assert reason in r.stderr.strip().splitlines()[-1]
