"""scripts/campaign.py end to end: a 4-run campaign of study 2 on a 2-worker dask LocalCluster (batch mode),
then resume (only what is missing runs) and rerun (one run repeated exactly), and a folder of another spec refused.

Truths: determinism of the batch runs (a run repeated with its recorded seed and values gives the same final
states, bit for bit) and the campaign's bookkeeping (every run accounted for; the statistics recomputed from the
runs' own metrics.json)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = ROOT / 'scripts' / 'campaign.py'
pytestmark = [pytest.mark.subprocess]

SPEC = """name: t4
scenario: study2_formation
runs: 4
master_seed: 99
set: {duration_s: 0.2, cable.model: rigid}
dispersions:
  vehicles.lv.initial.alt_m: {dist: normal, mean: 11500.0, std: 50.0}
  vehicles.lv.initial.speed_mps: {dist: uniform, low: 129.0, high: 133.0}
metrics: [min_lv_cd_distance.min_m, final_states.lv.alt_m]
success: {metric: min_lv_cd_distance.min_m, max: 1666.0}
bags: [2]
"""


def campaign(*args, timeout=600):
    return subprocess.run([sys.executable, str(CAMPAIGN), '--no-figures', *map(str, args)], capture_output=True,
                          text=True, timeout=timeout, env=dict(os.environ))


@pytest.fixture(scope='module')
def done(tmp_path_factory):
    base = tmp_path_factory.mktemp('campaign')
    spec = base / 't4.yaml'
    spec.write_text(SPEC)
    r = campaign('--spec', spec, '--out', base / 'out', '--workers', 2)
    assert r.returncode == 0, r.stderr[-3000:]
    return spec, base / 'out', r


def runs(out):
    return {int(d.name): d for d in sorted((out / 'runs').iterdir())}


def test_every_run_has_its_folder_seed_and_metrics(done):
    spec, out, _ = done
    c = json.loads((out / 'campaign.json').read_text())
    assert (c['n_runs'], c['n_completed'], c['n_failed'], c['n_missing']) == (4, 4, 0, 0)
    folders = runs(out)
    assert sorted(folders) == [0, 1, 2, 3]
    seeds, dists = set(), []
    for i, d in folders.items():
        case = json.loads((d / 'case.json').read_text())
        seeds.add(case['seed'])
        assert case['index'] == i and set(case['values']) == {'vehicles.lv.initial.alt_m',
                                                              'vehicles.lv.initial.speed_mps'}
        assert case['overrides']['cable.model'] == 'rigid'
        scen = (d / 'scenario.yaml').read_text()             # the resolved scenario carries the run's values
        assert repr(case['values']['vehicles.lv.initial.alt_m']) in scen
        m = json.loads((d / 'metrics.json').read_text())
        assert m['state'] == 'done' and m['mode'] == 'batch' and m['domain_id'] is None
        dists.append(m['min_lv_cd_distance.min_m'])
        assert (d / 'bag').exists() == (i == 2)              # only the spec's `bags` keep their bag
    assert len(seeds) == 4
    # the statistics are those of the runs' own metrics
    n_success = sum(x <= 1666.0 for x in dists)
    assert c['n_success'] == n_success and c['success_rate'] == n_success / 4
    lo, hi = c['success_rate_ci95']
    assert 0.0 <= lo <= c['success_rate'] <= hi <= 1.0
    assert c['metrics']['min_lv_cd_distance.min_m']['min'] == min(dists)
    assert c['metrics']['min_lv_cd_distance.min_m']['max'] == max(dists)


def test_resume_runs_only_what_is_missing_and_rerun_repeats_a_run_exactly(done):
    spec, out, _ = done
    folders = runs(out)
    before = json.loads((folders[1] / 'summary.json').read_text())['final_states']
    mtimes = {i: (d / 'metrics.json').stat().st_mtime_ns for i, d in folders.items()}
    r = campaign('--spec', spec, '--out', out)
    assert r.returncode == 0 and 'ran 0 now' in r.stderr, r.stderr[-2000:]
    (folders[3] / 'summary.json').unlink()                  # run 3 lost its result: resume runs it alone
    r = campaign('--spec', spec, '--out', out, '--workers', 1)
    assert r.returncode == 0 and 'ran 1 now' in r.stderr, r.stderr[-2000:]
    assert all((folders[i] / 'metrics.json').stat().st_mtime_ns == mtimes[i] for i in (0, 1, 2))
    r = campaign('--spec', spec, '--out', out, '--rerun', 1, '--workers', 1)
    assert r.returncode == 0 and 'ran 1 now' in r.stderr, r.stderr[-2000:]
    after = json.loads((folders[1] / 'summary.json').read_text())['final_states']
    assert after == before                                  # same seed, same values, same result (bit for bit)
    c = json.loads((out / 'campaign.json').read_text())
    assert (c['n_completed'], c['n_failed']) == (4, 0)


def test_a_folder_of_another_campaign_and_a_bad_spec_are_refused(done, tmp_path):
    spec, out, _ = done
    other = tmp_path / 'other.yaml'
    other.write_text(SPEC.replace('master_seed: 99', 'master_seed: 100'))
    r = campaign('--spec', other, '--out', out)
    assert r.returncode == 2 and 'holds a campaign of another spec' in r.stderr and 'Traceback' not in r.stderr
    bad = tmp_path / 'bad.yaml'
    bad.write_text(SPEC.replace('std: 50.0', 'std: -1.0'))
    r = campaign('--spec', bad, '--out', tmp_path / 'o')
    assert r.returncode == 2 and 'dispersions.vehicles.lv.initial.alt_m.std: must be > 0' in r.stderr
    assert not (tmp_path / 'o').exists()


def _free_port():
    import socket
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def test_a_scheduler_and_two_workers_started_by_hand(done, tmp_path):
    """The multi-machine path on one machine: `dask scheduler` and two `dask worker` processes started by hand
    (loopback only, started and stopped by PID here); the campaign is submitted with --scheduler, and each run
    lands in its folder with the same result as the embedded cluster's run of the same index (its seed and values
    depend on the master seed and the index only)."""
    import signal
    import time
    dask = Path(sys.executable).parent / 'dask'
    port = _free_port()
    addr = f'tcp://127.0.0.1:{port}'
    procs = [subprocess.Popen([str(dask), 'scheduler', '--host', '127.0.0.1', '--port', str(port),
                               '--no-dashboard'], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        time.sleep(3.0)
        for i in range(2):
            procs.append(subprocess.Popen([str(dask), 'worker', addr, '--nthreads', '1', '--nworkers', '1',
                                           '--no-dashboard', '--host', '127.0.0.1', '--name', f'w{i}'],
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                          env=dict(os.environ)))
        spec = tmp_path / 't2.yaml'
        spec.write_text(SPEC.replace('runs: 4', 'runs: 2'))
        r = campaign('--spec', spec, '--out', tmp_path / 'out', '--scheduler', addr)
        assert r.returncode == 0, r.stderr[-3000:]
        c = json.loads((tmp_path / 'out' / 'campaign.json').read_text())
        assert (c['n_runs'], c['n_completed'], c['n_failed']) == (2, 2, 0)
        _, embedded, _ = done                 # the same spec (master seed 99) on the embedded LocalCluster
        for i in (0, 1):
            a = json.loads((runs(tmp_path / 'out')[i] / 'summary.json').read_text())['final_states']
            b = json.loads((runs(embedded)[i] / 'summary.json').read_text())['final_states']
            assert a == b, i
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
