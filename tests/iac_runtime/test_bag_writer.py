"""The crash-tolerant bag writer and the repair of bags whose writer died (iac_runtime.bag_writer,
iac_runtime.bag_repair).

Truths: rosbags' own reader (a second, independent MCAP / rosbag2 implementation) must read every bag; the RIHS01
type hashes rosidl generated for each type at build time (``share/<pkg>/msg/<Type>.json``); the writer's contract
(whatever was flushed before the writing process died is recovered, byte for byte, and nothing else); a file cut
at any byte (or followed by garbage, as a machine stop can leave it) recovers exactly the whole chunks before the
cut. The writer is killed for real (SIGKILL of a child process) for both storages.
"""
import json
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from rosbags.highlevel import AnyReader

from iac_analysis.bagio import default_message
from iac_runtime.bag_repair import BagRepairError, is_finalized, recover, scan_mcap
from iac_runtime.bag_writer import BagWriter
from iac_analysis.typestore import make_typestore

ROOT = Path(__file__).resolve().parents[2]
SHARE = Path(sys.prefix) / 'share'
TOPICS = [('/clock', 'rosgraph_msgs/msg/Clock'), ('/lv/state', 'iac_interfaces/msg/VehicleState'),
          ('/sim/scenario', 'std_msgs/msg/String')]
DT_NS = 10_000_000
QOS = [{'history': 'unknown', 'depth': 0, 'reliability': 'reliable', 'durability': 'volatile',
        'deadline': {'sec': 9223372036, 'nsec': 854775807}, 'lifespan': {'sec': 9223372036, 'nsec': 854775807},
        'liveliness': 'automatic', 'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
        'avoid_ros_namespace_conventions': False}]


def _payloads(ts, k):
    """The step-k messages (serialized by rosbags' typestore, i.e. independent of the writer)."""
    clock = ts.types['rosgraph_msgs/msg/Clock']
    tm = ts.types['builtin_interfaces/msg/Time']
    t = k * DT_NS
    c = ts.serialize_cdr(clock(clock=tm(sec=t // 10**9, nanosec=t % 10**9)), 'rosgraph_msgs/msg/Clock')
    v = bytearray(ts.serialize_cdr(default_message(ts, 'iac_interfaces/msg/VehicleState'),
                                   'iac_interfaces/msg/VehicleState'))
    v[4:12] = (t // 10**9).to_bytes(4, 'little') + (t % 10**9).to_bytes(4, 'little')   # header stamp
    return {'/clock': bytes(c), '/lv/state': bytes(v)}


def write_steps(path, n_steps, storage='mcap', close=True):
    ts = make_typestore()
    w = BagWriter(path, storage=storage, offered=lambda topic: (QOS if topic != '/sim/scenario' else [], None))
    w.open()
    conns = {t: w.add_connection(t, ty, typestore=ts) for t, ty in TOPICS}
    w.set_custom_data('iac.scenario_name', 'unit')
    s = ts.types['std_msgs/msg/String']
    w.write(conns['/sim/scenario'], 0, ts.serialize_cdr(s(data='name: unit\n'), 'std_msgs/msg/String'))
    w.flush()
    sent = []
    for k in range(n_steps):
        for topic, data in _payloads(ts, k).items():
            w.write(conns[topic], k * DT_NS, data)
            sent.append((topic, k * DT_NS, data))
        w.flush()
    if close:
        w.close()
    return w, sent


def read_all(bag):
    with AnyReader([Path(bag)]) as r:
        out = []
        for c, t, raw in r.messages():
            r.deserialize(raw, c.msgtype)                    # every message decodes
            out.append((c.topic, t, bytes(raw)))
        return out, {c.topic: c for c in r.connections}


def _rosidl_hash(msgtype):
    pkg, _, name = msgtype.split('/')
    d = json.loads((SHARE / pkg / 'msg' / f'{name}.json').read_text())
    return next(h['hash_string'] for h in d['type_hashes'] if h['type_name'] == msgtype)


@pytest.mark.subprocess
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_closed_bag_reads_back_with_rosbag2_jazzy_metadata(tmp_path, storage):
    _, sent = write_steps(tmp_path / 'bag', 25, storage)
    got, conns = read_all(tmp_path / 'bag')
    data = [m for m in got if m[0] != '/sim/scenario']
    assert sorted(data) == sorted(sent)
    meta = yaml.safe_load((tmp_path / 'bag' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert (meta['version'], meta['ros_distro'], meta['storage_identifier']) == (9, 'jazzy', storage)
    assert meta['message_count'] == len(sent) + 1
    assert meta['custom_data'] == {'iac.scenario_name': 'unit'}
    assert meta['duration']['nanoseconds'] == 24 * DT_NS
    by_topic = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    for topic, msgtype in TOPICS:
        tm = by_topic[topic]['topic_metadata']
        assert tm['type'] == msgtype
        assert tm['type_description_hash'] == _rosidl_hash(msgtype)        # the hash rosidl generated
        assert tm['offered_qos_profiles'] == (QOS if topic != '/sim/scenario' else [])
    assert by_topic['/clock']['message_count'] == 25
    assert conns['/clock'].ext.offered_qos_profiles[0].reliability.name == 'RELIABLE'   # rosbags parses the QoS
    assert is_finalized(tmp_path / 'bag') and recover(tmp_path / 'bag') is None


def _kill_writer_child(path, storage, n_flushed, n_unflushed):
    """A child process writes n_flushed flushed steps and n_unflushed more without flushing, then SIGKILLs itself."""
    code = textwrap.dedent(f"""
        import os, signal, sys
        sys.path.insert(0, {str(Path(__file__).parent)!r})
        from test_bag_writer import write_steps, _payloads
        from iac_analysis.typestore import make_typestore
        w, _ = write_steps({str(path)!r}, {n_flushed}, {storage!r}, close=False)
        ts = make_typestore()
        conns = {{c.topic: c for c in w.topics.values()}}
        for k in range({n_flushed}, {n_flushed + n_unflushed}):
            for topic, data in _payloads(ts, k).items():
                w.write(conns[topic], k * {DT_NS}, data)
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    r = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert r.returncode == -signal.SIGKILL, r.stderr


@pytest.mark.subprocess
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_sigkilled_writer_loses_nothing_it_flushed(tmp_path, storage):
    bag = tmp_path / 'bag'
    _kill_writer_child(bag, storage, n_flushed=40, n_unflushed=7)
    assert not (bag / 'metadata.yaml').exists() and not is_finalized(bag)
    report = recover(bag)
    assert report['repaired'] and report['topics']['/clock'] == 40
    got, _ = read_all(bag)
    _, expected = write_steps(tmp_path / 'truth', 40, storage)
    assert sorted(m for m in got if m[0] != '/sim/scenario') == sorted(expected)    # byte for byte, all 40 steps
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['ros_distro'] == 'jazzy' and meta['custom_data'] == {'iac.scenario_name': 'unit'}
    tm = {t['topic_metadata']['name']: t['topic_metadata'] for t in meta['topics_with_message_count']}
    assert tm['/lv/state']['offered_qos_profiles'] == QOS
    assert tm['/lv/state']['type_description_hash'] == _rosidl_hash('iac_interfaces/msg/VehicleState')
    assert is_finalized(bag) and recover(bag) is None                 # a second recovery changes nothing


def _chunk_ends(path):
    """Byte offsets at which each flush's chunk record ends (its message indexes follow; the repair rebuilds them)."""
    from iac_runtime.bag_repair import _U64
    data = Path(path).read_bytes()
    pos, ends = 8, []
    while pos + 9 <= len(data):
        op = data[pos]
        (n,) = _U64.unpack_from(data, pos + 1)
        pos += 9 + n
        if op == 0x06:                       # the chunk of a flush
            ends.append(pos)
        if op == 0x0F:
            break
    return ends


def test_a_cut_or_garbled_mcap_keeps_exactly_the_whole_steps_before_the_cut(tmp_path):
    """Cut the file of a 12-step bag at many byte positions (and append zeros / garbage, as a machine stop can):
    the repaired bag holds exactly the steps whose chunk is intact (it ends before the cut, or the tail restores
    its bytes exactly -- zeros can), payloads byte for byte."""
    w, sent = write_steps(tmp_path / 'full', 12, close=False)
    w.flush()
    src = tmp_path / 'full' / 'full.mcap'
    ends = _chunk_ends(src)              # ends[0]: the /sim/scenario flush, ends[k+1]: step k
    original = src.read_bytes()
    size = len(original)
    cuts = sorted({9, 20, ends[0] - 1, ends[0], ends[3] - 1, ends[3], ends[3] + 1, ends[7] + 17, size - 1, size,
                   *range(ends[1], ends[2], max(1, (ends[2] - ends[1]) // 7))})
    for i, cut in enumerate(cuts):
        for tail in (b'', b'\x00' * 64, bytes(range(256))):
            bag = tmp_path / f'cut{i}_{len(tail)}'
            bag.mkdir()
            data = original[:cut] + tail
            (bag / f'{bag.name}.mcap').write_bytes(data)
            report = recover(bag)
            whole = sum(1 for e in ends[1:] if data[:e] == original[:e])
            assert report['topics'].get('/clock', 0) == whole, (cut, tail[:4], report)
            got, _ = read_all(bag)
            assert sorted(m for m in got if m[0] != '/sim/scenario') == sorted(
                m for m in sent if m[1] < whole * DT_NS), cut
            assert scan_mcap(bag / f'{bag.name}.mcap').complete


def test_a_rosbags_written_mcap_cut_mid_chunk_is_repaired(tmp_path):
    """A bag of another writer (rosbags' own, 1 MiB chunks, schemas and channels inside the first chunk) cut in
    its last chunk keeps its whole chunks."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    ts = make_typestore()
    w = Writer(tmp_path / 'rb', version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    c = w.add_connection('/lv/state', 'iac_interfaces/msg/VehicleState', typestore=ts)
    n = 0
    while w.storage.bio.tell() < 2_500_000:       # >= 2 whole chunks on disk
        w.write(c, n * DT_NS, _payloads(ts, n)['/lv/state'])
        n += 1
    w.storage.bio.flush()
    f = tmp_path / 'rb' / 'rb.mcap'
    cut = tmp_path / 'cut'
    cut.mkdir()
    (cut / 'cut.mcap').write_bytes(f.read_bytes()[:-100_000])      # inside the last chunk
    report = recover(cut)
    got, _ = read_all(cut)
    assert 0 < len(got) == report['messages'] < n
    assert [t for _, t, _ in got] == [k * DT_NS for k in range(len(got))]    # a prefix of the steps, in order


def test_not_a_bag_is_named(tmp_path):
    (tmp_path / 'x').mkdir()
    with pytest.raises(BagRepairError, match='expected exactly one .mcap or .db3 file, found 0'):
        recover(tmp_path / 'x')
    (tmp_path / 'y').mkdir()
    (tmp_path / 'y' / 'y.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(BagRepairError, match='not an MCAP file'):
        recover(tmp_path / 'y')


@pytest.mark.subprocess
def test_repair_bag_script(tmp_path):
    bag = tmp_path / 'run' / 'bag'
    _kill_writer_child(bag, 'mcap', n_flushed=5, n_unflushed=2)
    script = [sys.executable, str(ROOT / 'scripts' / 'repair_bag.py')]
    r = subprocess.run(script + [str(tmp_path / 'run'), '--check'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and 'not finalized: no metadata.yaml' in r.stdout, r.stdout + r.stderr
    an = subprocess.run([sys.executable, str(ROOT / 'scripts' / 'analyze_bag.py'), str(bag), '--out',
                         str(tmp_path / 'an'), '--no-figures'], capture_output=True, text=True, timeout=120)
    assert an.returncode == 2 and 'repair it with scripts/repair_bag.py' in an.stderr, an.stderr
    r = subprocess.run(script + [str(tmp_path / 'run')], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f'repair_bag: {bag}: 11 messages kept'), r.stdout     # 5 steps x 2 + /sim/scenario
    r = subprocess.run(script + [str(bag / 'bag.mcap'), '--check'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f'repair_bag: {bag}: finalized'
    r = subprocess.run(script + [str(tmp_path / 'nothing')], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.startswith('repair_bag: error: ') and len(r.stderr.splitlines()) == 1
    shutil.rmtree(tmp_path / 'run')
