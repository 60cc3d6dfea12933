"""Real-time pacing (run_sim --real-time-factor X): the clock master issues tick k no earlier than
t_0 + t_k / X. Checked here is the guarantee that holds on any machine -- no step begins early, so the stepping
phase lasts at least K dt / X -- and that a run which cannot keep up says so (pacing_late_steps). How closely
X is held (target: within 1 % over 60 s) is measured by scripts/bench.py (case `realtime`), not by a timed test."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.subprocess]


def run(out, *args):
    r = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'run_sim.py'), '--scenario', 'study2_formation',
                        '--out', str(out), '--no-progress', '--set', 'cable.model=rigid', *map(str, args)],
                       capture_output=True, text=True, timeout=300, env=dict(os.environ))
    return r, (json.loads((out / 'summary.json').read_text()) if (out / 'summary.json').exists() else None)


@pytest.mark.parametrize('mode', ['batch', 'single'])
def test_no_step_begins_before_its_wall_time(tmp_path, mode):
    r, s = run(tmp_path, '--mode', mode, '--duration', 0.4, '--real-time-factor', 0.2)
    assert r.returncode == 0, r.stderr[-2000:]
    k_last = s['steps'] - 1
    assert s['wall_time_s'] >= k_last * 0.01 / 0.2          # tick K at t_0 + t_K / X at the earliest
    assert s['real_time_factor'] <= 0.2
    assert s['real_time_factor_target'] == 0.2 and isinstance(s['pacing_late_steps'], int)


def test_a_factor_the_run_cannot_hold_is_reported(tmp_path):
    """1000 x real time: no machine here steps study 2 at 100 kHz, so (almost) every step begins late."""
    r, s = run(tmp_path, '--mode', 'batch', '--duration', 0.2, '--real-time-factor', 1000)
    assert r.returncode == 0, r.stderr[-2000:]
    assert s['pacing_late_steps'] >= s['steps'] // 2
    assert 'could not hold the real-time factor 1000' in r.stderr


def test_bad_factors_are_refused(tmp_path):
    for bad in ('0', '-1', 'nan', '1e9'):
        r, _ = run(tmp_path / bad, '--mode', 'batch', '--real-time-factor', bad)
        assert r.returncode == 2 and '--real-time-factor must be a number in [0.001, 1000]' in r.stderr
    r, _ = run(tmp_path / 'mono', '--mode', 'monolithic', '--real-time-factor', '1')
    assert r.returncode == 2 and 'not to the monolithic reference' in r.stderr
