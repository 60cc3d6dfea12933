"""The recorder participant (iac_runtime.recorder): nothing lost, self-describing, always finalized.

Truths: the lock-step contract (a step is acknowledged only after its messages are written, so every
per-step topic holds the same number of messages, one per completed step, even when the run is interrupted);
rosbag2's own finalization marker (metadata.yaml is written when the writer closes; rosbags refuses a bag
without it); the scenario file and software version given to the recorder must come back verbatim.
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from iac_core.errors import ConfigError
from iac_runtime import skeleton
from iac_runtime.cdr import canonical, padding_ranges
from iac_runtime.participants.config import RecordedTopic
from iac_runtime.supervisor import Supervisor, make_plan

ROOT = Path(__file__).resolve().parents[2]
DT_NS = 10_000_000
PER_STEP = ('/clock', '/lv/state', '/ac/state', '/cd/state', '/env/sample', '/cable/env_request', '/cable/force',
            '/cable/state')
STATE_NAMES = {0: 'waiting', 1: 'running', 2: 'done', 3: 'failed', 4: 'stopped'}


def read(bag):
    msgs = {}
    with AnyReader([Path(bag)]) as r:
        for c, t, raw in r.messages():
            msgs.setdefault(c.topic, []).append((t, r.deserialize(raw, c.msgtype)))
    return msgs


def assert_whole_steps(msgs, n_min):
    """Every per-step topic holds steps 0..n-1, all the same n (nothing lost, no partial step)."""
    counts = {t: len(msgs.get(t, [])) for t in PER_STEP}
    n = counts['/clock']
    assert n >= n_min and set(counts.values()) == {n}, counts
    for t in PER_STEP:
        assert [ts for ts, _ in msgs[t]] == [k * DT_NS for k in range(n)], t
    return n


@pytest.mark.ros
@pytest.mark.subprocess
def test_recorder_finalizes_on_sigint(tmp_path):
    """Ctrl-C on run_sim (processes mode): the bag is closed and holds whole steps only; exit 130."""
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    p = subprocess.Popen([sys.executable, str(ROOT / 'scripts' / 'run_sim.py'), '--scenario', 'skeleton',
                          '--out', str(tmp_path), '--duration', '600', '--no-progress'],
                         env=env, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            try:
                st = json.loads((tmp_path / 'status.json').read_text())
                if st.get('steps_completed', 0) >= 30:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.1)
        else:
            pytest.fail('the run did not reach step 30 within 30 s')
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=20)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
    assert p.returncode == 130, err
    assert 'stopped by SIGINT' in err
    assert (tmp_path / 'bag' / 'metadata.yaml').exists()
    msgs = read(tmp_path / 'bag')
    assert_whole_steps(msgs, 30)
    assert STATE_NAMES[msgs['/sim/status'][-1][1].state] == 'stopped'
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['exit_status'] == 130 and summary['state'] == 'stopped'
    assert set(summary['exit_codes']) == {'clock_master', 'lv', 'ac', 'cd', 'env', 'cable', 'recorder'}
    for pid in json.loads((tmp_path / 'status.json').read_text())['pids'].values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)        # no orphan left behind


@pytest.mark.ros
@pytest.mark.subprocess
def test_recorder_finalizes_when_a_participant_fails(tmp_path):
    specs = skeleton.node_specs(vehicle_params={'cd': {'fail_at_step': 12}})
    plan = make_plan(specs, out_dir=tmp_path, dt_ns=DT_NS, last_step=200, version='test')
    res = Supervisor(plan, tmp_path).run(install_signals=False)
    assert res.state == 'failed' and 'cd' in res.message
    msgs = read(tmp_path / 'bag')
    # cd failed in on_tick of step 12, before publishing its state: step 12 is incomplete and not written
    assert assert_whole_steps(msgs, 12) == 12
    assert STATE_NAMES[msgs['/sim/status'][-1][1].state] == 'failed'


@pytest.mark.ros
@pytest.mark.subprocess
def test_sqlite3_bag_holds_scenario_version_and_metadata(tmp_path):
    """Single mode, SQLite3 storage: scenario text and version topics, custom_data in metadata.yaml."""
    scen = tmp_path / 'scenario.yaml'
    scen.write_text('name: skeleton\n# any text, written verbatim: äöü\n')
    specs = skeleton.node_specs()
    plan = make_plan(specs, out_dir=tmp_path, dt_ns=DT_NS, last_step=10, storage='sqlite3', scenario_file=scen,
                     scenario_name='skeleton', mode='single', version='iac_runtime test-version')
    res = Supervisor(plan, tmp_path, mode='single').run(install_signals=False)
    assert res.state == 'done', res.message
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'sqlite3'
    assert meta['custom_data'] == {'iac.scenario_name': 'skeleton', 'iac.software_version': 'iac_runtime test-version',
                                   'iac.mode': 'single'}
    msgs = read(tmp_path / 'bag')
    assert assert_whole_steps(msgs, 11) == 11
    assert msgs['/sim/scenario'] == [(0, msgs['/sim/scenario'][0][1])]
    assert msgs['/sim/scenario'][0][1].data == scen.read_text()
    assert msgs['/sim/version'][0][1].data == 'iac_runtime test-version'


def test_topic_entries_are_validated():
    assert RecordedTopic('/lv/state', 'iac_interfaces/msg/VehicleState', True).per_step is True
    assert RecordedTopic('/x', 'std_msgs/msg/String', False).per_step is False
    for topic, typ in (('lv/state', 'iac_interfaces/msg/VehicleState'), ('/lv/state', ''),
                       ('/lv/state', 'VehicleState')):
        with pytest.raises(ConfigError, match='recorder topic'):
            RecordedTopic(topic, typ)


def test_canonical_zeroes_exactly_the_padding():
    """CDR (XCDR1) layout by hand for a StepAck with participant 'lv' and error 'x': Time 4..12, uint64 step
    aligned to 8 relative to the header end -> 12..20, uint64 run_id 20..28, string length 28..32, 'lv\\0'
    32..35, pad 35..36, length 36..40, 'x\\0' 40..42; data end 42, padded to 44 as Fast DDS does between
    processes."""
    from rclpy.serialization import serialize_message

    from iac_interfaces.msg import StepAck
    from iac_runtime.lockstep import time_msg
    clean = serialize_message(StepAck(stamp=time_msg(5), step=9, participant='lv', error='x'))
    pads, end = padding_ranges(clean, StepAck)
    assert pads == [(35, 36)] and end == 42
    dirty = bytearray(clean)
    dirty[35] = 0xAB                       # what an uninitialized heap buffer may hold
    out = canonical(bytes(dirty), StepAck)
    assert out == bytes(clean[:35]) + b'\x00' + bytes(clean[36:42]) + b'\x00\x00'
    assert canonical(out, StepAck) == out  # idempotent
