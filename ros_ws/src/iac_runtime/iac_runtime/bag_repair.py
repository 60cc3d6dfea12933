"""Recover a rosbag2 bag whose writer died: every whole record before the cut is kept, the rest is completed.

A recorder killed with SIGKILL (or a run, or a machine, stopped hard) leaves ``<bag>/<bag>.mcap`` without its
summary and footer and no ``metadata.yaml``; rosbags, ``analyze_bag.py`` and ``play_bag.py`` refuse such a bag.
:func:`recover` (run by ``scripts/run_sim.py`` at the end of every run whose bag is not finalized, and by
``scripts/repair_bag.py``):

* **MCAP**: scans the records from the start (:func:`scan_mcap`): header, schemas, channels, chunks (their length,
  CRC-32 when set and every record inside them checked), unchunked messages, metadata records; it stops at the
  first record that is cut off or invalid (a machine stop can leave zeros or garbage at the end). The readable
  records are rewritten, payloads byte for byte, into a complete MCAP (one chunk per original chunk, message
  indexes, summary, footer), checked by scanning it again, and put in place of the damaged file (``os.replace``).
  What was dropped is reported (``dropped_bytes``, ``reason``).
* **SQLite3**: opening the database replays its write-ahead log (committed transactions only: the database stays
  consistent); the topics, counts and time range are read from it.
* ``metadata.yaml`` is rebuilt as rosbag2 Jazzy writes it (``iac_runtime.bag_writer.metadata_dict``): topics with their
  types, offered QoS profiles and type hashes (from the channel records / topics table), counts, time range,
  ``custom_data`` (from the writer's ``iac_custom_data`` record), ``ros_distro: jazzy``.

A finalized bag (``metadata.yaml`` present and, for MCAP, a complete file) is left alone unless ``force``.
"""
import mmap
import os
import sqlite3
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Tuple

import yaml

from iac_core.errors import ConfigError

from .bag_writer import (CUSTOM_DATA_RECORD, MCAP_MAGIC, OP_CHANNEL, OP_CHUNK, OP_DATA_END, OP_FOOTER, OP_HEADER,
                         OP_MESSAGE, OP_METADATA, OP_SCHEMA, McapFile, TopicInfo, finalize_sqlite, metadata_dict,
                         write_metadata_file)

__all__ = ['BagRepairError', 'McapScan', 'scan_mcap', 'repair_mcap', 'recover', 'is_finalized', 'storage_file']

_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_KNOWN_OPS = set(range(0x01, 0x10))


class BagRepairError(ConfigError):
    """The path is not a bag this module can recover (named, with the reason)."""


def _read_string(buf, pos) -> Tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError('string beyond the record')
    return bytes(buf[pos + 4:end]).decode(), end


def _read_map(buf, pos) -> Tuple[Dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    end = pos + 4 + n
    if end > len(buf):
        raise ValueError('map beyond the record')
    out = {}
    p = pos + 4
    while p < end:
        k, p = _read_string(buf, p)
        v, p = _read_string(buf, p)
        out[k] = v
    if p != end:
        raise ValueError('map length mismatch')
    return out, end


@dataclass
class _Message:
    channel_id: int
    log_time: int
    data: memoryview


@dataclass
class McapScan:
    """What :func:`scan_mcap` found. ``valid_end``: offset after the last whole record of the data section."""
    path: Path
    size: int
    complete: bool = False          # data end, summary and footer present: nothing to repair in the file
    valid_end: int = 0
    reason: str = ''                # why the scan stopped before the end of the file ('' when complete)
    schemas: Dict[int, Tuple[str, str, str, bytes]] = field(default_factory=dict)   # id -> name, enc, def, raw
    channels: Dict[int, Tuple[int, str, str, Dict[str, str], bytes]] = field(default_factory=dict)
    counts: Dict[int, int] = field(default_factory=dict)
    t_range: List[int] = field(default_factory=lambda: [2**63 - 1, 0])
    n_chunks: int = 0
    custom_data: Dict[str, str] = field(default_factory=dict)
    serialized_metadata: Optional[str] = None
    unknown_channel_messages: int = 0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


def _chunk_records(body) -> bytes:
    """The (decompressed, CRC-checked) records of a chunk record body; ValueError when it is not whole."""
    if len(body) < 40:
        raise ValueError('chunk record too short')
    _t0, _t1, size = struct.unpack_from('<QQQ', body, 0)
    (crc,) = _U32.unpack_from(body, 24)
    compression, p = _read_string(body, 28)
    (n,) = _U64.unpack_from(body, p)
    p += 8
    if p + n != len(body):
        raise ValueError('chunk records length mismatch')
    data = body[p:p + n]
    if compression == '':
        raw = bytes(data)
    elif compression == 'zstd':
        try:
            from compression import zstd    # Python >= 3.14
        except ImportError:
            from backports import zstd
        raw = zstd.decompress(bytes(data))
    elif compression == 'lz4':
        import lz4.frame
        raw = lz4.frame.decompress(bytes(data))
    else:
        raise ValueError(f'unsupported chunk compression {compression!r}')
    if len(raw) != size:
        raise ValueError(f'chunk size mismatch ({len(raw)} != {size})')
    if crc and zlib.crc32(raw) != crc:
        raise ValueError('chunk CRC mismatch')
    return raw


class _Stop(Exception):
    pass


def _units(mm, scan: McapScan, collect: bool) -> Iterator[Tuple[str, object]]:
    """Walk the data section; yield ('schema'|'channel', id), ('chunk', [messages]), ('message', message).
    Fills ``scan`` (schemas, channels, counts, ...); stops at the first record that is not whole."""
    n = len(mm)
    if n < 8 or mm[:8] != MCAP_MAGIC:
        raise BagRepairError(f'{scan.path}: not an MCAP file (bad magic)')
    pos = 8
    first = True
    while True:
        if pos == n:
            scan.reason = scan.reason or f'the file ends after {pos} bytes without the MCAP summary/footer'
            break
        if pos + 9 > n:
            scan.reason = f'record header cut off at byte {pos}'
            break
        op = mm[pos]
        (length,) = _U64.unpack_from(mm, pos + 1)
        end = pos + 9 + length
        if op == 0 or (0x10 <= op < 0x80) or (first and op != OP_HEADER):
            scan.reason = f'invalid record (opcode 0x{op:02x}) at byte {pos}'
            break
        if end > n:
            scan.reason = f'record (opcode 0x{op:02x}) at byte {pos} cut off ({n - pos - 9} of {length} bytes)'
            break
        body = mm[pos + 9:end]          # a copy: no buffer of the map outlives the scan
        try:
            if op == OP_HEADER:
                profile, _ = _read_string(body, 0)
                if profile != 'ros2':
                    raise BagRepairError(f'{scan.path}: MCAP profile {profile!r}, not a rosbag2 (ros2) file')
            elif op == OP_SCHEMA:
                (sid,) = _U16.unpack_from(body, 0)
                name, p = _read_string(body, 2)
                enc, p = _read_string(body, p)
                (dl,) = _U32.unpack_from(body, p)
                if p + 4 + dl != len(body):
                    raise ValueError('schema length mismatch')
                scan.schemas[sid] = (name, enc, bytes(body[p + 4:]).decode(), bytes(mm[pos:end]))
                yield 'schema', sid
            elif op == OP_CHANNEL:
                cid, sid = struct.unpack_from('<HH', body, 0)
                topic, p = _read_string(body, 4)
                enc, p = _read_string(body, p)
                meta, p = _read_map(body, p)
                if p != len(body):
                    raise ValueError('channel length mismatch')
                scan.channels[cid] = (sid, topic, enc, meta, bytes(mm[pos:end]))
                scan.counts.setdefault(cid, 0)
                yield 'channel', cid
            elif op == OP_MESSAGE:
                m = _message(body, scan)
                if m is not None:
                    yield 'message', m
            elif op == OP_CHUNK:
                raw = _chunk_records(body)
                msgs = _chunk_messages(raw, scan, collect)
                scan.n_chunks += 1
                yield 'chunk', msgs
            elif op == OP_METADATA:
                name, p = _read_string(body, 0)
                meta, _ = _read_map(body, p)
                if name == CUSTOM_DATA_RECORD:
                    scan.custom_data = meta
                elif name == 'rosbag2':
                    scan.serialized_metadata = meta.get('serialized_metadata')
            elif op == OP_DATA_END:
                scan.valid_end = end
                scan.complete = _has_footer(mm)
                scan.reason = '' if scan.complete else 'data end without a complete summary/footer'
                return
            # message indexes, chunk indexes, attachments, statistics, summary offsets: nothing to collect
        except (ValueError, struct.error, UnicodeDecodeError) as exc:
            scan.reason = f'invalid record (opcode 0x{op:02x}) at byte {pos}: {exc}'
            break
        first = False
        pos = end
        scan.valid_end = pos
    return


def _message(body, scan) -> Optional[_Message]:
    if len(body) < 22:
        raise ValueError('message record too short')
    cid, _seq, log_time, _pub = struct.unpack_from('<HIQQ', body, 0)
    if cid not in scan.channels:
        scan.unknown_channel_messages += 1
        return None
    scan.counts[cid] += 1
    tr = scan.t_range
    if log_time < tr[0]:
        tr[0] = log_time
    if log_time > tr[1]:
        tr[1] = log_time
    return _Message(cid, log_time, body[22:])


def _chunk_messages(raw: bytes, scan: McapScan, collect: bool) -> List[_Message]:
    """Messages of a chunk's records (schemas and channels inside it are registered). All or nothing: a record
    that is not whole invalidates the chunk (ValueError) before anything is counted."""
    view = memoryview(raw)
    parsed = []
    p = 0
    while p < len(raw):
        if p + 9 > len(raw):
            raise ValueError('record header cut off inside a chunk')
        op = raw[p]
        (length,) = _U64.unpack_from(raw, p + 1)
        end = p + 9 + length
        if end > len(raw) or op == 0:
            raise ValueError('record cut off inside a chunk')
        parsed.append((op, view[p + 9:end], raw[p:end]))
        p = end
    out = []
    for op, body, rec in parsed:
        if op == OP_SCHEMA:
            (sid,) = _U16.unpack_from(body, 0)
            name, q = _read_string(body, 2)
            enc, q = _read_string(body, q)
            (dl,) = _U32.unpack_from(body, q)
            scan.schemas[sid] = (name, enc, bytes(body[q + 4:q + 4 + dl]).decode(), bytes(rec))
        elif op == OP_CHANNEL:
            cid, sid = struct.unpack_from('<HH', body, 0)
            topic, q = _read_string(body, 4)
            enc, q = _read_string(body, q)
            meta, q = _read_map(body, q)
            scan.channels[cid] = (sid, topic, enc, meta, bytes(rec))
            scan.counts.setdefault(cid, 0)
        elif op == OP_MESSAGE:
            m = _message(body, scan)
            if m is not None and collect:
                out.append(m)
    return out


def _has_footer(mm) -> bool:
    n = len(mm)
    if n < 8 + 29 + 8 or mm[n - 8:] != MCAP_MAGIC:       # magic, ..., footer record (29 bytes), magic
        return False
    f = n - 8 - 29
    return mm[f] == OP_FOOTER and _U64.unpack_from(mm, f + 1)[0] == 20


def _open_map(path: Path):
    f = open(path, 'rb')
    size = os.fstat(f.fileno()).st_size
    if size == 0:
        f.close()
        return None, None
    return f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)


def scan_mcap(path) -> McapScan:
    """Check an MCAP file record by record (see the module docstring); nothing is changed."""
    path = Path(path)
    scan = McapScan(path, path.stat().st_size)
    f, mm = _open_map(path)
    if mm is None:
        scan.reason = 'the file is empty'
        return scan
    try:
        for _ in _units(mm, scan, collect=False):
            pass
    finally:
        mm.close()
        f.close()
    return scan


def _topics_of(scan: McapScan) -> List[TopicInfo]:
    topics = []
    for cid in sorted(scan.channels):
        sid, topic, enc, meta, _ = scan.channels[cid]
        name, senc, sdef, _ = scan.schemas.get(sid, ('', '', '', b''))
        t = TopicInfo(cid, topic, name, sdef, meta.get('topic_type_hash', ''), senc)
        t.serialization_format = enc
        try:
            qos = yaml.safe_load(meta.get('offered_qos_profiles', '') or '') or []
        except yaml.YAMLError:
            qos = []
        t.offered_qos_profiles = qos if isinstance(qos, list) else []
        t.count = scan.counts.get(cid, 0)
        topics.append(t)
    return topics


def repair_mcap(path) -> dict:
    """Rewrite the readable records of a damaged MCAP into a complete file in its place; returns a report."""
    path = Path(path)
    before = scan_mcap(path)
    if before.complete:
        return {'file': str(path), 'repaired': False, 'messages': before.message_count, 'reason': ''}
    f, mm = _open_map(path)
    tmp = path.with_name(f'.{path.name}.repair')
    if tmp.exists():
        tmp.unlink()
    scan = McapScan(path, before.size)
    out = None
    try:
        out = McapFile(tmp, {})
        emitted_schemas, emitted_channels = set(), set()

        def emit_declarations():
            """Schema and channel records seen so far (also those inside chunks) go before their messages."""
            for sid in [s for s in scan.schemas if s not in emitted_schemas]:
                emitted_schemas.add(sid)
                out.schema_records.append(scan.schemas[sid][3])
                out.pre += scan.schemas[sid][3]
            for cid in [c for c in scan.channels if c not in emitted_channels]:
                emitted_channels.add(cid)
                out.channel_records.append(scan.channels[cid][4])
                out.pre += scan.channels[cid][4]
                out.channel_counts.setdefault(cid, 0)

        if mm is not None:
            for kind, item in _units(mm, scan, collect=True):
                emit_declarations()
                if kind == 'message':
                    out.message(item.channel_id, item.log_time, item.data)
                elif kind == 'chunk':
                    for m in item:
                        out.message(m.channel_id, m.log_time, m.data)
                    out.flush()
        out.flush()
        topics = _topics_of(scan)
        meta = metadata_dict('mcap', path.name, topics, *scan.t_range, scan.custom_data)
        out.close(yaml.safe_dump(meta['rosbag2_bagfile_information'], default_flow_style=False, sort_keys=False)
                  .strip())
        out = None
    except BaseException:
        if out is not None:
            out.abort()
        if tmp.exists():
            tmp.unlink()
        raise
    finally:
        if mm is not None:
            mm.close()
            f.close()
    check = scan_mcap(tmp)
    if not check.complete or check.message_count != scan.message_count:
        tmp.unlink()
        raise BagRepairError(f'{path}: the rewritten file did not verify ({check.message_count} of '
                             f'{scan.message_count} messages, {check.reason or "complete"}); the original is kept')
    os.replace(tmp, path)
    return {'file': str(path), 'repaired': True, 'messages': scan.message_count, 'chunks': scan.n_chunks,
            'dropped_bytes': before.size - before.valid_end, 'reason': before.reason,
            'unknown_channel_messages': scan.unknown_channel_messages}


def storage_file(bag_dir) -> Path:
    """The bag's one .mcap or .db3 file (BagRepairError naming the directory otherwise)."""
    bag_dir = Path(bag_dir)
    if not bag_dir.is_dir():
        raise BagRepairError(f'{bag_dir}: no such bag directory')
    files = sorted(p for p in bag_dir.iterdir() if p.suffix in ('.mcap', '.db3') and p.is_file())
    if len(files) != 1:
        raise BagRepairError(f'{bag_dir}: expected exactly one .mcap or .db3 file, found '
                             f'{len(files)}' + (f' ({", ".join(p.name for p in files)})' if files else ''))
    return files[0]


def is_finalized(bag_dir) -> bool:
    """metadata.yaml is present and (MCAP) the storage file is complete."""
    bag_dir = Path(bag_dir)
    if not (bag_dir / 'metadata.yaml').is_file():
        return False
    f = storage_file(bag_dir)
    if f.suffix == '.mcap':
        fh, mm = _open_map(f)
        if mm is None:
            return False
        try:
            return _has_footer(mm)
        finally:
            mm.close()
            fh.close()
    return not Path(str(f) + '-wal').exists()


def _recover_sqlite(path: Path) -> Tuple[dict, dict]:
    conn = sqlite3.connect(str(path), isolation_level=None)
    try:
        conn.execute('PRAGMA journal_mode=WAL')          # replays a leftover write-ahead log (committed data)
        topics = []
        for tid, name, typ, fmt, qos, digest in conn.execute(
                'SELECT id, name, type, serialization_format, offered_qos_profiles, type_description_hash '
                'FROM topics ORDER BY id'):
            t = TopicInfo(tid, name, typ, '', digest or '')
            t.serialization_format = fmt
            try:
                q = yaml.safe_load(qos or '') or []
            except yaml.YAMLError:
                q = []
            t.offered_qos_profiles = q if isinstance(q, list) else []
            topics.append(t)
        by_id = {t.id: t for t in topics}
        t0, t1 = 2**63 - 1, 0
        for tid, n, lo, hi in conn.execute('SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages '
                                           'GROUP BY topic_id'):
            if tid in by_id:
                by_id[tid].count = n
                t0, t1 = min(t0, lo), max(t1, hi)
        custom = {}
        row = conn.execute('SELECT metadata FROM metadata ORDER BY id DESC LIMIT 1').fetchone()
        if row:
            try:
                custom = (yaml.safe_load(row[0]) or {}).get('custom_data') or {}
            except yaml.YAMLError:
                custom = {}
        meta = metadata_dict('sqlite3', path.name, topics, t0, t1, custom)
        text = yaml.safe_dump(meta['rosbag2_bagfile_information'], default_flow_style=False, sort_keys=False)
        conn.execute('BEGIN')
        conn.execute('DELETE FROM metadata')
        conn.execute('INSERT INTO metadata(metadata_version, metadata) VALUES (?, ?)',
                     (meta['rosbag2_bagfile_information']['version'], text.strip()))
        conn.execute('COMMIT')
        finalize_sqlite(conn)
    except sqlite3.DatabaseError as exc:
        raise BagRepairError(f'{path}: SQLite3 database unreadable ({exc})') from None
    finally:
        conn.close()
    return meta, {'file': str(path), 'repaired': True, 'messages': meta['rosbag2_bagfile_information']
                  ['message_count'], 'dropped_bytes': 0, 'reason': 'not finalized'}


def recover(bag_dir, *, force: bool = False) -> Optional[dict]:
    """Make the bag in ``bag_dir`` readable (see the module docstring). Returns None when it was finalized
    already (and not ``force``), else a report: file, repaired, messages, dropped_bytes, reason, topics."""
    bag_dir = Path(bag_dir)
    path = storage_file(bag_dir)
    if not force and is_finalized(bag_dir):
        return None
    if path.suffix == '.mcap':
        report = repair_mcap(path)
        scan = scan_mcap(path)
        meta = None
        if scan.serialized_metadata:
            try:
                meta = {'rosbag2_bagfile_information': yaml.safe_load(scan.serialized_metadata)}
            except yaml.YAMLError:
                meta = None
        if meta is None or not isinstance(meta['rosbag2_bagfile_information'], dict):
            meta = metadata_dict('mcap', path.name, _topics_of(scan), *scan.t_range, scan.custom_data)
    else:
        meta, report = _recover_sqlite(path)
    write_metadata_file(bag_dir, meta)
    info = meta['rosbag2_bagfile_information']
    report['topics'] = {t['topic_metadata']['name']: t['message_count'] for t in info['topics_with_message_count']}
    report['metadata_rebuilt'] = True
    return report


def recover_after_run(bag_dir) -> dict:
    """What run_sim does at the end of a run: recover the bag if its recorder could not finalize it; returns
    {'bag_recovery': report} for summary.json (nothing when the bag was finalized) and says so on stderr."""
    import sys
    try:
        report = recover(bag_dir)
    except Exception as exc:  # noqa: BLE001 -- reported, never hides the run's own outcome
        msg = f'{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ""}'
        print(f'run_sim: the bag could not be recovered: {msg}', file=sys.stderr)
        return {'bag_recovery': {'error': msg}}
    if report is None:
        return {}
    print(f'run_sim: the recorder did not finalize the bag; recovered {report["messages"]} messages '
          f'({report.get("reason") or "not finalized"})', file=sys.stderr)
    return {'bag_recovery': report}
