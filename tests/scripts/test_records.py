"""Records that survive (issue 12): bag metadata as rosbag2 Jazzy writes it, and a bag after a hard stop of the
whole run (every process SIGKILLed at once: nobody finalizes anything) repaired by ``scripts/repair_bag.py``.

Truths: the type hashes rosidl generated for each message type at build time (``share/<pkg>/msg/<Type>.json``), the
QoS profiles the runtime's publishers use (``iac_runtime.topics``: reliable + volatile for data, transient local for
``/sim/status``) as the ROS graph reports them for a remote publisher (history and depth are not part of the DDS
discovery data: rosbag2 records them as ``unknown`` / 0), rosbags' reader (an independent MCAP/rosbag2
implementation), and the lock-step protocol (every per-step topic holds the steps 0..n-1). The kill -9 of the
recorder alone is in test_reliability.py (run_sim completes that bag by itself).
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

from reliability_tools import ROOT, Run, bag_steps, descendants, domain, left_over

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]
SHARE = Path(sys.prefix) / 'share'
NO_PUBLISHER = {'/sim/scenario', '/sim/version', '/viz/markers'}     # written by the recorder itself


def rosidl_hash(msgtype):
    pkg, _, name = msgtype.split('/')
    d = json.loads((SHARE / pkg / 'msg' / f'{name}.json').read_text())
    return next(h['hash_string'] for h in d['type_hashes'] if h['type_name'] == msgtype)


@pytest.mark.parametrize('mode, storage', [('processes', 'mcap'), ('single', 'sqlite3')])
def test_bag_metadata_is_what_rosbag2_jazzy_writes(tmp_path, mode, storage):
    run = Run(tmp_path / 'out', '--mode', mode, '--storage', storage, duration=0.2, dom=domain(62))
    code, last, err = run.finish()
    assert code == 0, err
    bag = tmp_path / 'out' / 'bag'
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert (meta['version'], meta['ros_distro'], meta['storage_identifier']) == (9, 'jazzy', storage)
    assert meta['custom_data']['iac.mode'] == mode
    topics = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert {'/clock', '/lv/state', '/cd/state', '/env/sample', '/cable/force', '/sim/status'} <= set(topics)
    for name, t in topics.items():
        tm = t['topic_metadata']
        assert tm['type_description_hash'] == rosidl_hash(tm['type']), name
        qos = tm['offered_qos_profiles']
        if name in NO_PUBLISHER:
            assert qos == [], name
            continue
        assert len(qos) == 1, (name, qos)                         # one publisher per topic in a run
        durability = 'transient_local' if name == '/sim/status' else 'volatile'
        assert {k: qos[0][k] for k in ('history', 'depth', 'reliability', 'durability', 'liveliness')} == {
            'history': 'unknown', 'depth': 0, 'reliability': 'reliable', 'durability': durability,
            'liveliness': 'automatic'}, name
        assert qos[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}, name    # infinite, as rmw writes it
    with AnyReader([bag]) as r:                                   # rosbags reads the same from the storage file
        by_topic = {c.topic: c for c in r.connections}
        assert by_topic['/sim/status'].ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'
        assert by_topic['/lv/state'].digest == rosidl_hash('iac_interfaces/msg/VehicleState')
    assert bag_steps(bag) == 21


def test_whole_run_killed_then_repaired_is_readable_by_every_tool(tmp_path):
    """SIGKILL of run_sim and every node at the same moment: the bag has no metadata.yaml and an MCAP without
    summary; repair_bag.py makes it readable by rosbags, analyze_bag.py and play_bag.py with every step written."""
    run = Run(tmp_path / 'out', duration=30.0, dom=domain(63))
    try:
        done = run.wait_steps(40)
        tree = descendants(run.p.pid)
        groups = {pgid for pgid, _ in tree.values()} | {run.p.pid}
        for g in groups:                                           # everything at once (no graceful path at all)
            try:
                os.killpg(g, signal.SIGKILL)
            except ProcessLookupError:
                pass
        run.p.wait(timeout=30)
    finally:
        if run.p.poll() is None:
            os.killpg(run.p.pid, signal.SIGKILL)
        run.lease.release()
    end = time.monotonic() + 10
    while left_over(run.tree, run.pgids) and time.monotonic() < end:
        time.sleep(0.1)
    bag = tmp_path / 'out' / 'bag'
    assert not (bag / 'metadata.yaml').exists()
    an = [sys.executable, str(ROOT / 'scripts' / 'analyze_bag.py'), str(bag), '--out', str(tmp_path / 'an'),
          '--no-figures']
    r = subprocess.run(an, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and 'repair it with scripts/repair_bag.py' in r.stderr, r.stderr
    r = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'repair_bag.py'), str(tmp_path / 'out')],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and 'metadata.yaml rebuilt' in r.stdout, r.stdout + r.stderr
    n = bag_steps(bag)                                            # rosbags: whole steps 0..n-1 on every topic
    assert n >= done, (n, done)                                   # every step completed before the kill
    r = subprocess.run(an, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    from iac_runtime.domain_lease import acquire
    with acquire(preferred=domain(64)) as lease:
        r = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'play_bag.py'), str(bag), '--rate', '0',
                            '--domain-id', str(lease.domain)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    published = int(r.stdout.split('play_bag: published ', 1)[1].split()[0])
    assert published >= 9 * n, r.stdout                          # /clock + 8 data topics per step, at least
