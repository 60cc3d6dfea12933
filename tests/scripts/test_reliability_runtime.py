"""Reliability of a run (issue 6), part 2: signals to run_sim, a node that never comes up, bad scenario input
(nothing is started), bad runtime input (NaN/inf commands, commands beyond the limits, a state that becomes
non-finite), ground impact, and two simultaneous runs on different ROS domains.

All through ``scripts/run_sim.py`` in processes mode. Truths: the CLI contract (docs/runtime-contract.md sec. 6: exit
codes 0 / 1 / 2 / 130 / 143 with one line on stderr), the lock-step protocol's definition (t_k = k dt, one message
per data topic and step), the launch vehicle's documented command limits and rate limits (iac_core's lv data:
alpha in [0, 40] deg at <= 5 deg/s, bank rate <= 10 deg/s), the builder's command rule (a non-finite external
command is rejected and the last valid one holds; rate limit, then saturate), POSIX signal semantics, and
determinism (the same scenario records the same payloads: docs/architecture.md, "Determinism").
"""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

import reliability_tools as R
from reliability_tools import DT_NS, Run, bag_steps, domain, run_status_messages  # noqa: F401

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]

FAULT_AFTER_STEPS = 15
STARTUP_TIMEOUT_S = 10.0
# run_sim start -> exit beyond the start-up timeout: the master's own start-up (imports, counted before its
# timeout starts: up to ~8 s with this module's runs in parallel on a loaded 2-core machine) + the master's
# linger for goodbyes (<= 2 s) + the stop grace (2 s) + SIGTERM of the stuck node + margin
SHUTDOWN_MARGIN_S = 20.0


def messages(bag, topic):
    with AnyReader([Path(bag)]) as r:
        conns = [c for c in r.connections if c.topic == topic]
        return [(t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages(connections=conns)]


def raw_payloads(bag):
    out = {}
    with AnyReader([Path(bag)]) as r:
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t, bytes(raw)))
    return out


# ----------------------------------------------------------------------------------------- the runs
# Every run of this module is started by one fixture, N_PARALLEL at a time, each on its own ROS domain and --out
# (most of a run is start-up and waiting): the tests below then check the outcome of the runs they need.
N_PARALLEL = 3


def _signal_case(out, sig):
    run = Run(out, dom=domain(30 + sig))
    res = {'done_before': run.wait_steps(FAULT_AFTER_STEPS)}
    os.killpg(run.p.pid, sig)          # what Ctrl-C does: the signal to run_sim's (foreground) process group
    return run, res


def _never_up_case(out):
    sf = R.write_scenario(out / 'never_up.yaml', R.lv_only(guidance={
        'pilot': {'plugin': 'reliability_tools:NeverUp', 'controls': ['lv']}}))
    run = Run(out / 'out', '--startup-timeout', STARTUP_TIMEOUT_S, scenario=sf, duration=None, dom=domain(40))
    end = time.monotonic() + 60.0
    while time.monotonic() < end:          # until run_sim has started every node (then remember the tree)
        time.sleep(0.2)
        try:
            run.node_pid('pilot')
            run.node_pid('recorder')
            break
        except AssertionError:
            pass
    time.sleep(0.5)
    run.snapshot()
    return run, {}


def _scenario_case(out, dom, raw, *args):
    sf = R.write_scenario(out / 'scenario.yaml', raw)
    return Run(out / 'out', *args, scenario=sf, duration=None, dom=dom), {}


ISO_A = dict(alt_m=3000.0, duration_s=0.5)
ISO_B = dict(alt_m=6000.0, duration_s=0.7)
CASES = {
    'sigint': lambda out: _signal_case(out, signal.SIGINT),
    'sigterm': lambda out: _signal_case(out, signal.SIGTERM),
    'never_up': _never_up_case,
    'bad_commands': lambda out: _scenario_case(out, domain(41), R.lv_only(
        duration_s=0.3, command={'alpha_deg': R.START_ALPHA_DEG, 'mu_deg': 0.0, 'beta_deg': 0.0},
        guidance={'pilot': {'plugin': 'reliability_tools:BadLvCommands', 'controls': ['lv']}})),
    # past the pre-start check (which refuses this LV: its RK4 rate is 2.7e304 1/s; tests/iac_core/test_monitors.py),
    # to exercise the runtime's handling of a state that becomes non-finite during the run
    'non_finite': lambda out: _scenario_case(out, domain(42), R.lv_only(duration_s=0.3,
                                                                        overrides={'mass_kg': 1e-300}),
                                             '--no-stability-check'),
    'ground': lambda out: _scenario_case(out, domain(43), R.lv_only(alt_m=30.0, duration_s=5.0)),
    'iso_alone': lambda out: _scenario_case(out, domain(50), R.lv_only(**ISO_A)),
}
NEEDS = {'test_signal_to_run_sim_stops_cleanly_finalizes_the_bag_and_leaves_no_process': ['sigint', 'sigterm'],
         'test_node_that_never_comes_up_fails_within_the_startup_timeout_naming_it': ['never_up'],
         'test_bad_commands_are_rejected_held_saturated_and_flagged': ['bad_commands'],
         'test_non_finite_state_stops_the_run_naming_the_vehicle_and_time': ['non_finite'],
         'test_ground_impact_ends_the_run_normally_and_is_recorded': ['ground'],
         'test_two_runs_on_different_domains_do_not_interfere': ['iso_alone', 'iso_pair']}


def _iso_pair(out):
    """A and B started together, on two other domains."""
    a, _ = _scenario_case(out / 'a', domain(52), R.lv_only(**ISO_A))
    b, _ = _scenario_case(out / 'b', domain(51), R.lv_only(**ISO_B))
    ra, rb = a.finish(), b.finish()
    return {'a': dict(zip(('code', 'last', 'err'), ra), out=out / 'a' / 'out'),
            'b': dict(zip(('code', 'last', 'err'), rb), out=out / 'b' / 'out')}


def _execute(name, out):
    if name == 'iso_pair':
        (out / 'a').mkdir()
        (out / 'b').mkdir()
        return _iso_pair(out)
    t0 = time.monotonic()
    run, res = CASES[name](out)
    res['code'], res['last'], res['err'] = run.finish()
    res['elapsed'] = time.monotonic() - t0
    deadline = time.monotonic() + 2.0
    while R.left_over(run.tree, run.pgids) and time.monotonic() < deadline:
        time.sleep(0.1)
    res['left'], res['pgids'] = R.left_over(run.tree, run.pgids), set(run.pgids)
    res['out'] = run.out
    return res


@pytest.fixture(scope='module')
def runs(request, tmp_path_factory):
    from concurrent.futures import ThreadPoolExecutor
    wanted = []
    for item in request.session.items:
        if item.module is request.module:
            for n in NEEDS.get(item.originalname, []):
                if n not in wanted:
                    wanted.append(n)
    # the two study-2 runs do not start together with the start-up-timeout case (whose other nodes must register
    # within the timeout): the short lv-only runs go in between
    order = ['sigint', 'bad_commands', 'non_finite', 'sigterm', 'ground', 'iso_alone', 'iso_pair', 'never_up']
    wanted.sort(key=order.index)
    with ThreadPoolExecutor(N_PARALLEL) as pool:
        futs = {n: pool.submit(_execute, n, tmp_path_factory.mktemp(n)) for n in wanted}
        out = {}
        for n, f in futs.items():
            try:
                out[n] = f.result()
            except BaseException as exc:  # noqa: BLE001 -- reported by the test that needs this run
                out[n] = {'error': exc}
        return out


def result(runs, name):
    r = runs[name]
    if 'error' in r:
        raise r['error']
    return r


# ----------------------------------------------------------------------------------------- signals
@pytest.mark.parametrize('case, sig, code', [('sigint', signal.SIGINT, 130), ('sigterm', signal.SIGTERM, 143)])
def test_signal_to_run_sim_stops_cleanly_finalizes_the_bag_and_leaves_no_process(runs, case, sig, code):
    r = result(runs, case)
    assert r['code'] == code, r['err']
    assert r['last'] == f'run_sim: stopped: stopped by {signal.Signals(sig).name}', r['err']
    assert r['left'] == [] and len(r['pgids']) >= 8, (r['left'], r['pgids'])   # all 8 node groups seen, none left
    bag = r['out'] / 'bag'
    assert (bag / 'metadata.yaml').exists()
    assert bag_steps(bag) >= r['done_before']
    assert run_status_messages(bag)[-1].state == 4        # RunStatus.STOPPED recorded
    s = json.loads((r['out'] / 'summary.json').read_text())
    assert (s['state'], s['exit_status']) == ('stopped', code)


# ----------------------------------------------------------------------------------------- start-up
def test_node_that_never_comes_up_fails_within_the_startup_timeout_naming_it(runs):
    r = result(runs, 'never_up')
    assert r['code'] == 1, r['err']
    assert r['last'] == (f'run_sim: failed: start-up timeout after {STARTUP_TIMEOUT_S:g} s: not registered: '
                         'pilot'), r['err']
    assert STARTUP_TIMEOUT_S < r['elapsed'] < STARTUP_TIMEOUT_S + SHUTDOWN_MARGIN_S, r['elapsed']
    assert r['left'] == [] and len(r['pgids']) >= 5, (r['left'], r['pgids'])   # master, env, lv, pilot, recorder
    assert (r['out'] / 'bag' / 'metadata.yaml').exists()      # finalized (empty) bag


# ----------------------------------------------------------------------------------------- bad scenario input
STUDY2 = R.STUDY2


@pytest.mark.parametrize('override, path, allowed', [
    ('vehicles.lv.wings=2', 'vehicles.lv.wings', 'unknown key'),                                 # unknown key
    ('duration_s=long', 'duration_s', 'must be a number'),                                       # wrong type
    ('vehicles.lv.overrides.mass_kg=-1', 'vehicles.lv.overrides.mass_kg', '(0, 1e+07] [kg]'),    # negative mass
    ('cable.params.length_m=0', 'cable.params.length_m', '(0, 100000] [m]'),                     # zero cable length
    ('vehicles.ac.initial.alt_m=-1', 'vehicles.ac.initial.alt_m', 'below the ground'),
    ('vehicles.lv.initial.alt_m=2e6', 'vehicles.lv.initial.alt_m', 'outside the ussa76 atmosphere model'),
    ('macro_step_s=0', 'macro_step_s', '(0, 86400] [s]'),
    ('macro_step_s=1.5e-9', 'macro_step_s', 'whole number of clock ticks (1 ns)'),
])
def test_bad_scenario_gives_one_precise_line_and_starts_nothing(tmp_path, override, path, allowed):
    out = tmp_path / 'out'
    (out / 'bag').mkdir(parents=True)       # a previous run's bag must survive a rejected scenario
    (out / 'bag' / 'metadata.yaml').write_text('previous')
    before = time.monotonic()
    r = subprocess.run([sys.executable, str(R.RUN_SIM), '--scenario', 'study2_formation', '--out', str(out),
                        '--set', override, '--no-progress'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr                          # one line
    assert lines[0].startswith(f'run_sim: error: ScenarioError: {STUDY2}: {path}: '), lines[0]
    assert allowed in lines[0], lines[0]
    # nothing was started: no params/logs/stats (the supervisor creates them before spawning), no status, no
    # resolved scenario; the previous bag is untouched
    assert sorted(p.name for p in out.iterdir()) == ['bag'], list(out.iterdir())
    assert (out / 'bag' / 'metadata.yaml').read_text() == 'previous'
    assert time.monotonic() - before < 30


def test_missing_field_in_a_scenario_file_is_named(tmp_path):
    raw = R.lv_only()
    del raw['vehicles']['lv']['initial']['speed_mps']
    sf = R.write_scenario(tmp_path / 'missing.yaml', raw)
    r = subprocess.run([sys.executable, str(R.RUN_SIM), '--scenario', str(sf), '--out', str(tmp_path / 'out'),
                        '--no-progress'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    assert r.stderr.strip() == (f'run_sim: error: ScenarioError: {sf}: vehicles.lv.initial.speed_mps: '
                                'missing required field')
    assert list((tmp_path / 'out').iterdir()) == []


# ----------------------------------------------------------------------------------------- bad runtime input
def test_bad_commands_are_rejected_held_saturated_and_flagged(runs):
    """NaN / inf commands: rejected, reported on /lv/status, the last valid command holds; a command beyond the
    40 deg alpha limit: rate limited (5 deg/s = 0.05 deg per 10 ms step), then saturated at 40 deg and flagged."""
    r = result(runs, 'bad_commands')
    assert r['code'] == 0, r['err']
    bag = r['out'] / 'bag'
    n = bag_steps(bag, min_topics=4)                      # /clock, /env/sample, /lv/state, /lv/command
    assert n == 31
    states = [m for _, m in messages(bag, '/lv/state')]
    for m in states:                                     # nothing non-finite ever reached the state
        assert all(math.isfinite(v) for v in (m.position_ecef.x, m.velocity_ecef.z, m.alpha, m.mu, m.lift))
    mu_deg = [math.degrees(m.mu) for m in states]
    alpha_deg = [math.degrees(m.alpha) for m in states]
    # the valid bank command is reached after step 0 and holds through the rejected steps 5 and 6 (state at
    # t_6 and t_7) -- exactly (the rejected command changes nothing)
    assert mu_deg[0] == 0.0
    assert all(m == pytest.approx(R.VALID_MU_DEG, abs=1e-12) for m in mu_deg[1:])
    assert mu_deg[R.NAN_STEP + 1] == mu_deg[R.NAN_STEP] and mu_deg[R.INF_STEP + 1] == mu_deg[R.NAN_STEP]
    # the inf step also carried a (valid-looking) alpha: the whole command was rejected, alpha did not move
    assert alpha_deg[R.INF_STEP + 1] == alpha_deg[R.INF_STEP]
    events = [(int(s.values[0].value), s.level, s.message) for _, a in messages(bag, '/lv/status') for s in a.status]
    rejected = [(k, msg) for k, lvl, msg in events if 'rejected' in msg]
    assert [k for k, _ in rejected] == [R.NAN_STEP, R.INF_STEP], events
    assert all('non-finite' in msg and 'last valid command holds' in msg for _, msg in rejected)
    assert all(lvl == 2 for k, lvl, msg in events if 'rejected' in msg)          # DiagnosticStatus.ERROR
    # saturation: alpha rises at the rate limit to exactly 40 deg and stays there; flagged once beyond the limit
    assert max(alpha_deg) == pytest.approx(40.0, abs=1e-9)
    k_sat = next(k for k, lvl, msg in events if 'saturated' in msg)
    assert k_sat == R.SATURATE_FROM_STEP + 2           # 39.9 -> 39.95 -> 40.0 (rate limited) -> 40.05 saturated
    flags = [m.command_saturated for m in states]
    assert not any(flags[:k_sat + 1]) and all(flags[k_sat + 1:])   # state at t_k: the command of step k-1


def test_non_finite_state_stops_the_run_naming_the_vehicle_and_time(runs):
    """A launch vehicle of 1e-300 kg: its acceleration overflows within the first step."""
    r = result(runs, 'non_finite')
    rc, last, err = r['code'], r['last'], r['err']
    assert rc == 1, err
    assert last.startswith('run_sim: failed: participant "lv" failed at step 0: StateError: vehicle lv: state '
                           'became invalid while integrating from t = 0 s (step 0): '), last
    assert 'inf' in last
    assert r['left'] == []
    assert (r['out'] / 'bag' / 'metadata.yaml').exists()
    st = run_status_messages(r['out'] / 'bag')[-1]
    assert st.state == 3 and 'vehicle lv' in st.message                    # FAILED, recorded


def test_ground_impact_ends_the_run_normally_and_is_recorded(runs):
    """LV 30 m above the ellipsoid, descending at 142 m/s on a -20 deg path (48.6 m/s down): impact ~0.6-0.8 s."""
    r = result(runs, 'ground')
    rc, last, err = r['code'], r['last'], r['err']
    assert rc == 0, err
    assert r['left'] == []
    s = json.loads((r['out'] / 'summary.json').read_text())
    assert s['state'] == 'done' and s['exit_status'] == 0
    bag = r['out'] / 'bag'
    n = bag_steps(bag, min_topics=3)
    states = [m for _, m in messages(bag, '/lv/state')]
    k_imp = n - 1                                          # the final step is the first one below the ground
    assert states[k_imp].alt <= 0.0 < states[k_imp - 1].alt
    t_imp = k_imp * DT_NS / 1e9
    assert 0.5 < t_imp < 1.0                               # 30 m / 48.6 m/s = 0.62 s plus the path curving down
    reason = f'lv: ground impact at t = {t_imp:.3f} s (step {k_imp})'
    assert s['message'] == f'completed {n} steps; ended early: {reason}'
    assert last.startswith('run_sim: done: ') and last.endswith(f'ended early: {reason}')
    assert s['steps'] == n
    final = run_status_messages(bag)[-1]
    assert final.state == 2 and final.message == s['message']                      # DONE, recorded
    events = [st.message for _, a in messages(bag, '/lv/status') for st in a.status]
    assert reason in events


# ----------------------------------------------------------------------------------------- isolation
def test_two_runs_on_different_domains_do_not_interfere(runs):
    """Run A on its own domain, and A again together with B (other scenario, same topic names) on two other
    domains: A's payloads are byte-identical to the lone run, B records only its own vehicle (a shared domain
    would deliver two /lv/state per step to each recorder: a protocol error that fails the run)."""
    alone, pair = result(runs, 'iso_alone'), result(runs, 'iso_pair')
    assert alone['code'] == 0, alone['err']
    assert pair['a']['code'] == 0 and pair['b']['code'] == 0, (pair['a']['err'], pair['b']['err'])
    pa, p0 = raw_payloads(pair['a']['out'] / 'bag'), raw_payloads(alone['out'] / 'bag')
    assert set(pa) == set(p0)
    for topic in set(pa) - {'/sim/status'}:                # /sim/status carries wall-clock time
        assert pa[topic] == p0[topic], topic
    assert bag_steps(pair['b']['out'] / 'bag', min_topics=3) == 71
    alt_b = [m.alt for _, m in messages(pair['b']['out'] / 'bag', '/lv/state')]
    assert alt_b[0] == pytest.approx(6000.0, abs=1e-6) and min(alt_b) > 5000.0
