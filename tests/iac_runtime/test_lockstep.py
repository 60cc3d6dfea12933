"""The lock-step framework across real OS processes, on the physics-free skeleton (iac_runtime.skeleton).

Truths used: the protocol's own definition (docs/architecture.md, "Per-step sequence"): steps 0..K with
t_k = k * dt_ns exactly, one message per data topic and step, stamped t_k; determinism (docs/architecture.md,
"Determinism"): the recorded payloads are a function of the scenario only, so the processes layout and the
single-process layout must record byte-identical payloads. The skeleton's payload at step 0 is closed form
(positions 4.4e6 m + 1000 m * vehicle index), which pins what was recorded to what was computed.
Each test run uses the ROS_DOMAIN_ID that tests/conftest.py chose; children inherit it.
"""
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from iac_runtime import skeleton
from iac_runtime.supervisor import Supervisor, make_plan

DT_NS = 10_000_000
LAST_STEP = 40
PER_STEP_TOPICS = ('/clock', '/lv/state', '/ac/state', '/cd/state', '/env/sample', '/cable/env_request',
                   '/cable/force', '/cable/state')
# Topics whose payload carries wall-clock diagnostics (RunStatus.wall_time): excluded from byte comparisons.
WALL_CLOCK_TOPICS = ('/sim/status',)


def run(out, mode='processes', specs=None, last_step=LAST_STEP, record=True, **kw):
    sup_kw = {k: kw.pop(k) for k in ('start_delays', 'omit') if k in kw}
    plan = make_plan(skeleton.node_specs() if specs is None else specs, out_dir=out, dt_ns=DT_NS,
                     last_step=last_step, record=record, mode=mode, version='test', **kw)
    return Supervisor(plan, out, mode=mode, **sup_kw).run(install_signals=False)


def raw_messages(bag):
    """{topic: [(t_ns, bytes), ...]} read with rosbags."""
    out = {}
    with AnyReader([Path(bag)]) as r:
        for c, t, raw in r.messages():
            out.setdefault(c.topic, []).append((t, bytes(raw)))
    return out


@pytest.fixture(scope='module')
def processes_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('processes')
    return out, run(out)


@pytest.mark.ros
@pytest.mark.subprocess
def test_skeleton_runs_across_processes_and_bag_decodes_with_rosbags_alone(processes_run):
    out, res = processes_run
    assert res.state == 'done', res.message
    assert res.exit_code == 0 and all(c == 0 for c in res.exit_codes.values()), res.exit_codes
    assert len(res.exit_codes) == 7           # clock master, lv, ac, cd, env, cable, recorder: 7 processes
    pids = res.status['pids']
    assert len(set(pids.values())) == 6           # six registered participants, each its own process

    # A typestore built from nothing but the definitions stored in the bag (no ROS, no iac_interfaces).
    from rosbags.rosbag2 import Reader

    from iac_analysis.typestore import typestore_from_bag
    with Reader(out / 'bag') as reader:
        conns = {c.topic: c for c in reader.connections}
        assert set(PER_STEP_TOPICS) <= set(conns)
        ts = get_typestore(Stores.EMPTY)
        types = {}
        for c in conns.values():
            assert c.msgdef.data, f'{c.topic}: no message definition stored'
            types.update(get_types_from_msg(c.msgdef.data, c.msgtype))
        ts.register(types)
        assert set(typestore_from_bag(out / 'bag').types) == set(ts.types)
        seen = {t: [] for t in PER_STEP_TOPICS}
        for c, t, raw in reader.messages():
            msg = ts.deserialize_cdr(raw, c.msgtype)
            if c.topic in seen:
                stamp = msg.clock if c.topic == '/clock' else msg.header.stamp
                assert stamp.sec * 1_000_000_000 + stamp.nanosec == t   # bag time = header stamp = sim time
                seen[c.topic].append((t, msg))
    for topic, msgs in seen.items():
        # nothing lost: exactly one message per step 0..K, at t_k = k * dt
        assert [t for t, _ in msgs] == [k * DT_NS for k in range(LAST_STEP + 1)], topic
        if topic != '/clock':
            assert [int(m.step) for _, m in msgs] == list(range(LAST_STEP + 1)), topic
    lv0 = seen['/lv/state'][0][1]
    cd0 = seen['/cd/state'][0][1]
    assert lv0.position_ecef.x == 4.4e6 and cd0.position_ecef.x == 4.4e6 + 2000.0   # closed-form step 0
    env = seen['/env/sample'][5][1]
    assert list(env.requesters) == ['lv', 'ac', 'cd', 'cable'] and list(env.point_count) == [1, 1, 1, 21]


@pytest.mark.ros
@pytest.mark.subprocess
def test_canonical_bytes_equal_what_dds_delivers_between_processes(processes_run):
    """iac_runtime.cdr.canonical(rclpy serialization) == the bytes a DDS reader in another process received
    (the recorder's bytes in processes mode), for every message type of the run."""
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock

    from iac_runtime.cdr import canonical
    from iac_runtime.lockstep import msg_class
    out, _ = processes_run
    checked = set()
    with AnyReader([out / 'bag']) as r:
        for c, _, raw in r.messages():
            if c.topic in ('/sim/scenario', '/sim/version'):   # written by rosbags itself, not received
                continue
            cls = Clock if c.msgtype == 'rosgraph_msgs/msg/Clock' else msg_class(c.msgtype)
            assert canonical(serialize_message(deserialize_message(raw, cls)), cls) == bytes(raw), c.topic
            checked.add(c.msgtype)
    assert len(checked) == 7


@pytest.mark.ros
@pytest.mark.subprocess
def test_single_process_layout_records_identical_payloads(processes_run, tmp_path):
    """Determinism: same scenario, other process layout (all nodes in one process, in-process delivery)."""
    out_p, res_p = processes_run
    res_s = run(tmp_path, mode='single')
    assert res_s.state == 'done', res_s.message
    a, b = raw_messages(out_p / 'bag'), raw_messages(tmp_path / 'bag')
    assert set(a) == set(b)
    for topic in sorted(set(a) - set(WALL_CLOCK_TOPICS)):
        assert len(a[topic]) == len(b[topic]), topic
        assert a[topic] == b[topic], f'{topic}: payloads differ between processes and single mode'


@pytest.mark.ros
@pytest.mark.subprocess
def test_handshake_tolerates_late_joiners(tmp_path):
    """env starts first, the clock master 1 s later, lv 2 s after env: the run still completes all steps."""
    specs = skeleton.node_specs(vehicles=('lv',), cable=None)
    res = run(tmp_path, specs=specs, last_step=20, record=False, start_delays={'clock_master': 1.0, 'lv': 2.0})
    assert res.state == 'done', res.message
    assert res.status['steps_completed'] == 21


@pytest.mark.ros
@pytest.mark.subprocess
def test_silent_participant_is_named(tmp_path):
    specs = skeleton.node_specs(vehicles=('lv',), cable=None, vehicle_params={'lv': {'mute_at_step': 5}})
    res = run(tmp_path, specs=specs, last_step=50, record=False, step_timeout_s=1.0)
    assert res.state == 'failed' and res.exit_code != 0
    assert res.message == 'step 5: no acknowledgement within 1 s from: lv'


@pytest.mark.ros
@pytest.mark.subprocess
def test_participant_that_never_registers_is_named(tmp_path):
    specs = skeleton.node_specs(vehicles=('lv',), cable=None)
    res = run(tmp_path, specs=specs, last_step=5, record=False, startup_timeout_s=2.0, omit={'lv'})
    assert res.state == 'failed'
    assert 'start-up timeout after 2 s' in res.message and 'not registered: lv' in res.message


@pytest.mark.ros
@pytest.mark.subprocess
def test_master_that_dies_takes_nobody_hostage(tmp_path):
    """A clock master that fails at start-up (dt_ns = 0 violates its range): the run fails naming it, promptly,
    and every participant process is stopped (none is left waiting for ticks)."""
    import time
    specs = skeleton.node_specs(vehicles=('lv',), cable=None)
    plan = make_plan(specs, out_dir=tmp_path, dt_ns=DT_NS, last_step=5, record=False, version='test')
    plan[0].params['dt_ns'] = 0
    t0 = time.monotonic()
    res = Supervisor(plan, tmp_path).run(install_signals=False)
    assert res.state == 'failed'
    assert res.message == ('clock_master exited with code 1: clock_master: parameter dt_ns = 0 outside the '
                              'allowed range [1, 3600000000000]')
    assert all(c is not None for c in res.exit_codes.values())   # every child reaped
    assert time.monotonic() - t0 < 15.0   # start-up (~2-4 s) + 0.5 s grace + SIGTERM handling, not a timeout


@pytest.mark.ros
@pytest.mark.subprocess
def test_participant_error_stops_the_run_and_names_it(tmp_path):
    specs = skeleton.node_specs(vehicles=('lv',), cable=None, vehicle_params={'lv': {'fail_at_step': 3}})
    res = run(tmp_path, specs=specs, last_step=50, record=False)
    assert res.state == 'failed' and res.exit_code != 0
    assert 'lv' in res.message and 'step 3' in res.message and 'injected failure' in res.message


@pytest.mark.parametrize('participant, error', [('lv', ''), ('recorder', 'StateError: x'), ('abc', 'e'),
                                                ('cable', ''), ('a' * 37, 'ü' * 5)])
def test_struct_parsers_match_rclpy_serialization(participant, error):
    """The fast tick/ack parsers against rclpy's own CDR serializer (the truth for the byte layout)."""
    from rclpy.serialization import serialize_message

    from iac_interfaces.msg import StepAck, StepTick
    from iac_runtime.lockstep import GOODBYE_STEP, parse_ack, parse_tick, time_msg
    for run_id in (0, 1, 2**63 - 1):
        b = serialize_message(StepAck(stamp=time_msg(123456789012), step=GOODBYE_STEP, participant=participant,
                                      error=error, run_id=run_id))
        assert parse_ack(b) == (GOODBYE_STEP, participant, error, run_id)
        b = serialize_message(StepTick(stamp=time_msg(70), step=7, t_ns=70, dt_ns=10, last_step=2**40,
                                       run_id=run_id))
        assert parse_tick(b) == (7, 70, 10, 2**40, run_id)
