"""Validate before anything starts (issue 12): run_sim builds the whole model before it creates ``--out``, takes a
domain or starts a node; a user mistake exits 2 with one line naming the file and the key path.

Cases of the issue: a duplicate YAML key (before: accepted, the last value won), a CD command alpha of 50 deg
(outside the CD's limits), an AC mass of 1e-300 kg (its equilibrium with the cable overflows), ``--out`` not
created on any of them (before: created first), and a vehicle ``data:`` file given relative to the scenario file
(resolved there, not under ``--out``: the run completes from another working directory).
"""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from reliability_tools import RUN_SIM, STUDY2, Run

pytestmark = [pytest.mark.subprocess]

ROOT = Path(__file__).resolve().parents[2]
AC_DATA = ROOT / 'ros_ws' / 'src' / 'iac_core' / 'iac_core' / 'vehicles' / 'data' / 'ac.yaml'


def _run_sim(tmp_path, scenario, *extra):
    out = tmp_path / 'never' / 'out'
    r = subprocess.run([sys.executable, str(RUN_SIM), '--scenario', str(scenario), '--out', str(out),
                        '--no-progress', *extra], capture_output=True, text=True, timeout=180, cwd=tmp_path)
    return r, out


def test_a_duplicate_key_is_an_error_naming_file_key_and_lines(tmp_path):
    text = STUDY2.read_text()
    assert '\n  cd:\n' in text
    dup = text.replace('\n  cd:\n', '\n  cd:\n    type: cd\n', 1)          # cd's 'type' twice
    sf = tmp_path / 'dup.yaml'
    sf.write_text(dup)
    r, out = _run_sim(tmp_path, sf)
    assert r.returncode == 2, r.stderr
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith(f'run_sim: error: ScenarioError: {sf}: vehicles.cd: duplicate key \'type\' (lines '), last
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not out.parent.exists()


@pytest.mark.parametrize('override, key', [
    ('vehicles.cd.command.alpha_deg=50', 'vehicles.cd.command.alpha_deg: 50 is outside the cd limits'),
    ('vehicles.ac.overrides.mass_kg=1e-300', 'cable: cannot build'),
])
def test_a_model_that_cannot_be_built_is_refused_before_out_is_created(tmp_path, override, key):
    r, out = _run_sim(tmp_path, 'study2_formation', '--set', override)
    assert r.returncode == 2, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert f'{STUDY2}: {key}' in r.stderr, r.stderr
    assert not out.parent.exists()


@pytest.mark.ros
def test_a_data_file_relative_to_the_scenario_file_is_found_from_anywhere(tmp_path):
    d = tmp_path / 'scen'
    d.mkdir()
    shutil.copy(AC_DATA, d / 'my_ac.yaml')
    raw = yaml.safe_load(STUDY2.read_text())
    raw['vehicles']['ac']['data'] = 'my_ac.yaml'             # relative to the scenario file
    raw['duration_s'] = 0.05
    sf = d / 'study2_my_ac.yaml'
    sf.write_text(yaml.safe_dump(raw, sort_keys=False))
    elsewhere = tmp_path / 'elsewhere'
    elsewhere.mkdir()
    run = Run(elsewhere / 'out', scenario=str(sf), duration=None)
    code, last, err = run.finish(timeout=180)
    assert code == 0, err
