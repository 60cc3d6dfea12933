"""The scenario node graphs (env, vehicle, cable, sensor, guidance nodes) run through scripts/run_sim.py.

* study 1 and study 2 run in processes mode (every node its own OS process) and their bags decode with rosbags;
* determinism: two processes-mode runs, a single-mode run, a batch-mode run (no DDS: it runs on a ROS domain id
  DDS refuses) and the ROS-free emulation of the same cores (tests/support/lockstep_emulation.py) give identical
  payloads on every per-step topic;
* the distributed run matches the monolithic reference (iac_core.monolithic.MonolithicRunner) within the
  tolerances below;
* a guidance node in the loop (iac_guidance.law.MatchDescentGuidance, lock-step) changes the outcome as expected.

Truths: the monolithic reference (a second formulation: one ODE, solve_ivp rtol 1e-10); bit-identity for the
determinism claims (the lock-step computes step k only from step-k inputs).
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
RUN_SIM = ROOT / 'scripts' / 'run_sim.py'
sys.path.insert(0, str(ROOT / 'tests' / 'support'))

from lockstep_emulation import emulate  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]

DURATION_S = 0.5
RIGID = 'cable.model=rigid'   # the monolithic reference of the modal beam needs hours (stiff ball joint, explicit
#                               DOP853); the rigid cable's penalty joint (50 rad/s) keeps the reference at seconds
# Distributed vs monolithic, 1 s of study 2 with the rigid cable at dt = 10 ms. Error sources: the explicit force
# exchange once per macro step (the AC flies the cable force ramp f0 + fdot tau, the CD an impedance linearized about
# its extrapolated path: O(dt^2) local error in the CD force, i.e. O(dt) in the trajectory), the vehicles' RK4 in a
# linearized environment (O(dt^4), O(|dx|^2)), the reference's own tolerance (rtol 1e-10 of |r| = 6.4e6 m: ~0.6 mm).
# Measured: |dr| <= 0.3 mm (AC, CD), |dv| <= 6e-3 m/s (CD), LV 4e-8 m (no coupling) over 2 s. Tolerances: ~3x the
# 2 s values, i.e. they fail if the coupling were off by one step (a one-step shift of the 3 kN cable force on the
# 135 kg CD gives ~0.2 m/s).
POS_TOL_M = 2e-3
VEL_TOL_MPS = 2e-2
LV_POS_TOL_M = 1e-5       # uncoupled: only RK4 (dt^4) and the reference's tolerance
PER_STEP = ('/clock', '/lv/state', '/ac/state', '/cd/state', '/env/sample', '/cable/env_request', '/cable/force',
            '/cable/state', '/sensors/lv_cd_distance')


# A ROS domain id no DDS participant can join (Fast DDS accepts 0..232): a batch run must not need one.
NO_DDS_DOMAIN = '250'


def run_sim(out, *args, timeout=300, env=None):
    r = subprocess.run([sys.executable, str(RUN_SIM), '--out', str(out), '--no-progress', *map(str, args)],
                       capture_output=True, text=True, timeout=timeout, env=dict(os.environ, **(env or {})))
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads((Path(out) / 'summary.json').read_text())


def read_bag(path):
    """{topic: [(t_ns, raw CDR bytes)]} and {topic: msgtype}, with rosbags alone."""
    from rosbags.highlevel import AnyReader
    out, types = {}, {}
    with AnyReader([Path(path)]) as reader:
        for c, t, raw in reader.messages():
            out.setdefault(c.topic, []).append((t, bytes(raw)))
            types[c.topic] = c.msgtype
    return out, types


def decode(path, topic):
    from rosbags.highlevel import AnyReader
    with AnyReader([Path(path)]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(connections=conns)]


def payload_equal(a, b):
    """CDR payloads equal up to the trailing alignment padding (which a writer may omit)."""
    n = min(len(a), len(b))
    return a[:n] == b[:n] and not any(a[n:]) and not any(b[n:])


@pytest.fixture(scope='module')
def study2(tmp_path_factory):
    base = tmp_path_factory.mktemp('study2')
    args = ('--scenario', 'study2_formation', '--duration', DURATION_S, '--set', RIGID)
    runs = {m: run_sim(base / m, *args, '--mode', mode) for m, mode in
            (('processes_a', 'processes'), ('processes_b', 'processes'), ('single', 'single'))}
    runs['batch'] = run_sim(base / 'batch', *args, '--mode', 'batch', env={'ROS_DOMAIN_ID': NO_DDS_DOMAIN})
    return base, runs


def test_study1_processes_bag_decodes(tmp_path):
    s = run_sim(tmp_path, '--scenario', 'study1_ac_cd', '--duration', DURATION_S)
    n = round(DURATION_S / 0.01) + 1
    assert (s['mode'], s['state'], s['exit_status'], s['steps']) == ('processes', 'done', 0, n)
    msgs, types = read_bag(tmp_path / 'bag')
    for topic in ('/clock', '/ac/state', '/cd/state', '/env/sample', '/cable/env_request', '/cable/force',
                  '/cable/state'):
        assert len(msgs[topic]) == n, topic
    assert types['/cable/state'] == 'iac_interfaces/msg/CableState'
    assert yaml.safe_load(decode(tmp_path / 'bag', '/sim/scenario')[0].data)['name'] == 'study1_ac_cd'
    ac, cd = decode(tmp_path / 'bag', '/ac/state'), decode(tmp_path / 'bag', '/cd/state')
    cab = decode(tmp_path / 'bag', '/cable/state')
    assert [m.step for m in cd] == list(range(n)) and cab[-1].model == 'modal_beam'
    # the CD hangs on the 300 m cable: its distance to the AC stays within the (small) elastic deflection
    d = [np.linalg.norm([a.position_ecef.x - c.position_ecef.x, a.position_ecef.y - c.position_ecef.y,
                         a.position_ecef.z - c.position_ecef.z]) for a, c in zip(ac, cd)]
    assert max(abs(x - 300.0) for x in d) < 1.0
    assert all(m.tension_aircraft > 0 for m in cab)


def test_study2_processes_bag_decodes_with_the_distance_sensor(study2):
    base, runs = study2
    s = runs['processes_a']
    assert s['state'] == 'done' and s['steps'] == round(DURATION_S / 0.01) + 1
    dist = decode(base / 'processes_a' / 'bag', '/sensors/lv_cd_distance')
    lv, cd = decode(base / 'processes_a' / 'bag', '/lv/state'), decode(base / 'processes_a' / 'bag', '/cd/state')
    assert len(dist) == len(lv) == s['steps']
    for m, a, b in zip(dist, lv, cd):
        rel = np.array([a.position_ecef.x - b.position_ecef.x, a.position_ecef.y - b.position_ecef.y,
                        a.position_ecef.z - b.position_ecef.z])
        assert m.distance == np.linalg.norm(rel) and (m.target, m.reference) == ('lv', 'cd')
    assert s['min_lv_cd_distance']['min_m'] == pytest.approx(min(m.distance for m in dist), rel=1e-12)
    assert dist[-1].range_rate < 0          # the LV sinks towards the CD


def test_runs_are_deterministic_across_runs_modes_and_the_ros_free_cores(study2):
    base, _ = study2
    bags = {m: read_bag(base / m / 'bag')[0] for m in ('processes_a', 'processes_b', 'single', 'batch')}
    emu = emulate('study2_formation', None, [f'duration_s={DURATION_S}', RIGID])
    for topic in PER_STEP:
        a = bags['processes_a'][topic]
        for other in ('processes_b', 'single', 'batch'):
            b = bags[other][topic]
            assert [t for t, _ in a] == [t for t, _ in b], (topic, other)
            assert all(payload_equal(x, y) for (_, x), (_, y) in zip(a, b)), (topic, other)
        if topic in emu:
            assert len(emu[topic]) == len(a)
            assert all(payload_equal(x, y) for x, (_, y) in zip(emu[topic], a)), (topic, 'emulation')


def test_distributed_matches_the_monolithic_reference(study2):
    from iac_core.assembly import reference_run
    from iac_scenario.loader import load_scenario
    base, _ = study2
    ref = reference_run(load_scenario('study2_formation', [f'duration_s={DURATION_S}', RIGID]))
    for v, pos_tol in (('lv', LV_POS_TOL_M), ('ac', POS_TOL_M), ('cd', POS_TOL_M)):
        msgs = decode(base / 'processes_a' / 'bag', f'/{v}/state')
        x = np.array([[m.position_ecef.x, m.position_ecef.y, m.position_ecef.z, m.velocity_ecef.x,
                       m.velocity_ecef.y, m.velocity_ecef.z] for m in msgs])
        assert x.shape == ref.states[v].shape
        e = x - ref.states[v]
        assert np.max(np.linalg.norm(e[:, :3], axis=1)) < pos_tol, v
        assert np.max(np.linalg.norm(e[:, 3:], axis=1)) < VEL_TOL_MPS, v


# Guidance test geometry: the LV starts 280 m above and ~330 m behind the CD, so within 4 s it sinks through
# the CD's altitude band. Without guidance the AC flies level and the distance grows again after ~1 s (LV ahead in
# height loss, behind in speed); with MatchDescentGuidance the AC pitches down (rate-limited 3 deg/s) to follow the
# LV's sink rate. Emulated (ROS-free cores): final distance 455 m unguided vs 425 m guided.
GUIDANCE_MARGIN_M = 10.0      # the difference is ~30 m: a 10 m margin cannot be met by chance
GUIDED_DURATION_S = 4.0


def test_guidance_node_in_the_loop_closes_the_distance(tmp_path):
    raw = yaml.safe_load((ROOT / 'scenarios' / 'study2_formation.yaml').read_text())
    raw['cable']['model'] = 'rigid'
    raw['duration_s'] = GUIDED_DURATION_S
    raw['vehicles']['lv']['initial'].update(alt_m=10150.0, speed_mps=120.0)
    plain = tmp_path / 'plain.yaml'
    plain.write_text(yaml.safe_dump(raw))
    raw['guidance'] = {'pilot': {'plugin': 'iac_guidance.law:MatchDescentGuidance', 'mode': 'lockstep',
                                 'controls': ['ac']}}
    guided = tmp_path / 'guided.yaml'
    guided.write_text(yaml.safe_dump(raw))
    s0 = run_sim(tmp_path / 'p', '--scenario', plain, '--mode', 'single')
    s1 = run_sim(tmp_path / 'g', '--scenario', guided, '--mode', 'single')
    d0 = decode(tmp_path / 'p' / 'bag', '/sensors/lv_cd_distance')
    d1 = decode(tmp_path / 'g' / 'bag', '/sensors/lv_cd_distance')
    assert d1[-1].distance < d0[-1].distance - GUIDANCE_MARGIN_M
    assert s1['min_lv_cd_distance']['min_m'] < s0['min_lv_cd_distance']['min_m'] - GUIDANCE_MARGIN_M
    assert s1['final_states']['ac']['gamma_deg'] < -2.0 < s0['final_states']['ac']['gamma_deg']
    cmds = decode(tmp_path / 'g' / 'bag', '/ac/command')
    assert len(cmds) == len(d1) and {c.source for c in cmds} == {'pilot'}
    assert cmds[-1].theta < cmds[0].theta      # pitched down to follow the LV
    # the lock-step guidance is deterministic: the run equals the ROS-free emulation
    emu = emulate(str(guided))
    bag = read_bag(tmp_path / 'g' / 'bag')[0]
    for topic in ('/ac/command', '/ac/state', '/sensors/lv_cd_distance'):
        assert all(payload_equal(x, y) for x, (_, y) in zip(emu[topic], bag[topic])), topic
    # batch mode runs the guidance participant too, without DDS: every recorded topic equal to the single run's
    run_sim(tmp_path / 'gb', '--scenario', guided, '--mode', 'batch', env={'ROS_DOMAIN_ID': NO_DDS_DOMAIN})
    batch = read_bag(tmp_path / 'gb' / 'bag')[0]
    assert set(batch) == set(bag)
    for topic in set(PER_STEP) | {'/ac/command'}:
        assert [t for t, _ in batch[topic]] == [t for t, _ in bag[topic]], topic
        assert all(payload_equal(x, y) for (_, x), (_, y) in zip(batch[topic], bag[topic])), topic


def test_free_running_guidance_joins_without_being_awaited(tmp_path):
    """mode: free -- the guidance is not a lock-step participant (the clock master does not wait for it); the AC
    flies the latest command received. The run completes and the commands are recorded."""
    s = run_sim(tmp_path, '--scenario', 'study2_guided', '--mode', 'single', '--duration', DURATION_S,
                '--set', RIGID, '--set', 'guidance.pilot.mode=free')
    assert s['state'] == 'done'
    status = json.loads((tmp_path / 'status.json').read_text())
    assert 'pilot' not in status['participants']
    cmds = decode(tmp_path / 'bag', '/ac/command')
    assert cmds and {c.source for c in cmds} == {'pilot'}


def test_ground_impact_ends_the_run_normally_and_is_recorded(tmp_path):
    """A prescribed vehicle diving at 100 m/s from 50 m (flat Earth) crosses the ground between t = 0.50 s and
    0.51 s (50 m / (100 sin 90 deg) = 0.5 s; the check is at the end of each 10 ms step): the run ends DONE at
    the step after the crossing, with the reason, and the event is on /p/status."""
    raw = {'macro_step_s': 0.01, 'duration_s': 2.0,
           'environment': {'gravity': {'model': 'uniform'}, 'atmosphere': {'model': 'constant'},
                           'flat_earth': {'lat_deg': 45.0, 'lon_deg': 10.0, 'alt_m': 0.0}},
           'vehicles': {'p': {'type': 'prescribed', 'initial': {'lat_deg': 45.0, 'lon_deg': 10.0, 'alt_m': 50.0,
                                                                'speed_mps': 100.0, 'gamma_deg': -90.0,
                                                                'chi_deg': 0.0}}}}
    f = tmp_path / 'dive.yaml'
    f.write_text(yaml.safe_dump(raw))
    s = run_sim(tmp_path / 'run', '--scenario', f, '--mode', 'single')
    assert s['state'] == 'done' and s['exit_status'] == 0
    states = decode(tmp_path / 'run' / 'bag', '/p/state')
    assert states[-1].alt < 0.0 <= states[-2].alt
    assert 0.5 <= states[-1].header.stamp.sec + states[-1].header.stamp.nanosec * 1e-9 <= 0.52
    ev = decode(tmp_path / 'run' / 'bag', '/p/status')
    assert ev and 'ground impact' in ev[0].status[0].message
    assert 'ground impact' in s['message']
