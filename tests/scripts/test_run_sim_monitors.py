"""run_sim and the monitors: refusals before step 0 (exit 2, one line naming the limit), the warnings in
summary.json and on the console, ``--strict`` failing a run that warns (exit 1, bag finalized)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN_SIM = ROOT / 'scripts' / 'run_sim.py'

pytestmark = [pytest.mark.subprocess]


def _run(out, *args, timeout=300):
    return subprocess.run([sys.executable, str(RUN_SIM), '--out', str(out), *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=dict(os.environ))


@pytest.mark.parametrize('args, reason', [
    (('--scenario', 'study2_formation', '--macro-step', '0.05'),
     'macro_step_s: 0.05 s exceeds the stability limit of the modal-beam ball-joint exchange'),
    (('--scenario', 'study2_formation', '--set', 'vehicles.ac.initial.alt_m=20', '--set', 'cable.model=rigid'),
     'vehicles.cd.initial: cd starts 44.'),
])
def test_refused_before_step_0_with_one_line(tmp_path, args, reason):
    """Issue 10: ``study2_formation --macro-step 0.05`` ran to 8 km/s and 5.5e8 N and ended "done" (exit 0); an AC
    at 20 m started the CD 44 m below the ground. Both are refused before any node starts."""
    r = _run(tmp_path / 'o', *args, '--mode', 'single')
    assert r.returncode == 2, r.stderr[-1500:]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and reason in lines[0], lines
    assert not (tmp_path / 'o' / 'bag').exists()


@pytest.mark.ros
def test_warnings_reach_the_summary_and_strict_fails_the_run(tmp_path):
    """The AC at 285 m/s (Mach 0.97, beyond its table's 0.9) over 0.1 s, rigid cable: the warning is in
    summary.json and on the console; with --strict the same run is FAILED (exit 1) and its bag is finalized."""
    args = ('--scenario', 'study1_ac_cd', '--mode', 'single', '--duration', '0.1', '--no-progress',
            '--set', 'vehicles.ac.initial.speed_mps=285', '--set', 'cable.model=rigid')
    r = _run(tmp_path / 'a', *args)
    assert r.returncode == 0, r.stderr[-1500:]
    s = json.loads((tmp_path / 'a' / 'summary.json').read_text())
    w = {(x['source'], x['kind']): x for x in s['warnings']}
    assert ('ac', 'mach_range') in w and w[('ac', 'mach_range')]['count'] == 11
    assert w[('ac', 'mach_range')]['limit'] == 0.9 and w[('ac', 'mach_range')]['first_step'] == 0
    assert 'validity warning(s)' in r.stderr and 'ac: mach_range from step 0' in r.stderr
    assert s['energy_balance']['balance'].startswith('residual = W_in - dE - W_drag - W_damp')
    r = _run(tmp_path / 'b', *args, '--strict')
    assert r.returncode == 1, r.stderr[-1500:]
    s = json.loads((tmp_path / 'b' / 'summary.json').read_text())
    assert s['state'] == 'failed' and s['exit_status'] == 1 and '--strict' in s['message']
    assert (tmp_path / 'b' / 'bag' / 'metadata.yaml').exists() and s['warnings']


@pytest.mark.ros
def test_healthy_run_reports_no_warning_and_a_closed_balance(tmp_path):
    r = _run(tmp_path / 'h', '--scenario', 'study2_formation', '--mode', 'single', '--duration', '1.0',
             '--no-progress', '--strict')
    assert r.returncode == 0, r.stderr[-1500:]
    s = json.loads((tmp_path / 'h' / 'summary.json').read_text())
    assert s['warnings'] == []
    eb = s['energy_balance']
    assert eb['max_relative_residual'] < eb['threshold'] / 4 and eb['dissipation_included']
