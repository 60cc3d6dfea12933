"""A crash-tolerant rosbag2 writer (MCAP or SQLite3) with the metadata rosbag2 (Jazzy) writes.

Why not rosbags' ``Writer`` as is: its MCAP storage keeps the current chunk (up to 1 MiB) in memory, writes the
schemas and channels into that chunk, and writes the index, footer and ``metadata.yaml`` only at ``close()``; its
SQLite3 storage keeps one transaction open until ``close()``. After a SIGKILL of the recorder (measured on a study-2
run killed at step ~475: 4.3 MB of MCAP without summary or footer, no ``metadata.yaml``) no tool could read the bag,
and the last up-to-1-MiB chunk was lost; an SQLite3 bag lost every message.

This writer makes every :meth:`BagWriter.flush` (the recorder calls it before it acknowledges a step) durable
against the death of the writing process:

* **MCAP**: each flush appends the pending schema and channel records and one chunk (CRC-32 of its records) with
  its message indexes, as one ``write`` to an unbuffered file. A file cut anywhere (kill -9, a full disk, a machine
  stop) holds every flushed chunk whole; ``iac_runtime.bag_repair`` completes it (summary, footer, ``metadata.yaml``).
* **SQLite3**: WAL journal, ``synchronous=NORMAL`` (rosbag2's "resilient" preset), one transaction per flush.

What a bag says about itself, as rosbag2 Jazzy writes it: ``metadata.yaml`` version 9 with ``ros_distro: jazzy``,
per topic the offered QoS profiles of its publishers and the type description hash (RIHS01) -- both taken from the
ROS graph when the first message of a topic is written (``offered``; the publishers' own values, as rosbag2's
recorder does), else the hash rosbags computes from the definition (identical for every type of a run: tested);
the MCAP channels carry ``offered_qos_profiles`` and ``topic_type_hash``, the MCAP's ``rosbag2`` metadata record
the same YAML.
"""
import os
import sqlite3
import struct
import zlib
from io import StringIO
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import yaml

__all__ = ['BagWriter', 'BAG_VERSION', 'ROS_DISTRO', 'MCAP_MAGIC', 'metadata_dict', 'metadata_yaml',
           'qos_from_rclpy', 'graph_lookup', 'TopicInfo', 'CUSTOM_DATA_RECORD']

BAG_VERSION = 9          # rosbag2 metadata version of Jazzy
ROS_DISTRO = 'jazzy'
MCAP_MAGIC = b'\x89MCAP0\r\n'
LIBRARY = 'iac_runtime bag_writer (rosbag2 jazzy layout)'
CHUNK_LIMIT = 1 << 20    # bytes of pending messages that trigger a flush by themselves (the recorder flushes per step)
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_MSG_HEAD = struct.Struct('<BQHIQQ')     # opcode, record length, channel id, sequence, log time, publish time
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX = range(1, 9)
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0B, 0x0C, 0x0D, 0x0E, 0x0F
INFINITE_S, INFINITE_NS = 9223372036, 854775807     # rmw's infinite duration as rosbag2 writes it
# MCAP metadata record (SQLite3: the metadata row) holding custom_data as soon as it is set, so that a bag whose
# writer died keeps it (rosbag2 itself writes custom_data only at close, in the 'rosbag2' record / metadata.yaml)
CUSTOM_DATA_RECORD = 'iac_custom_data'


def _string(s: str) -> bytes:
    b = s.encode()
    return _U32.pack(len(b)) + b


def _record(op: int, body: bytes) -> bytes:
    return bytes((op,)) + _U64.pack(len(body)) + body


def _string_map(d: Dict[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in d.items())
    return _U32.pack(len(body)) + body


class TopicInfo:
    """What a bag records about one topic (rosbags-compatible ``Connection`` attributes)."""
    __slots__ = ('id', 'topic', 'msgtype', 'msgdef', 'msgdef_encoding', 'digest', 'offered_qos_profiles',
                 'serialization_format', 'count', 'written', 'looked_up')

    def __init__(self, id_, topic, msgtype, msgdef, digest, msgdef_encoding='ros2msg'):
        self.id, self.topic, self.msgtype, self.msgdef, self.digest = id_, topic, msgtype, msgdef, digest
        self.msgdef_encoding = msgdef_encoding
        self.offered_qos_profiles: List[dict] = []   # rosbag2 v9 dicts (history, depth, ...)
        self.serialization_format = 'cdr'
        self.count = 0
        self.written = False    # its schema/channel (MCAP) or topic row (SQLite3) is in the file
        self.looked_up = False  # offered QoS / type hash taken from the graph

    def __repr__(self):
        return f'TopicInfo({self.id}, {self.topic!r}, {self.msgtype!r}, {self.count} messages)'


# ----------------------------------------------------------------------------------------------- QoS and graph
def _duration(ns: int) -> dict:
    ns = int(ns)
    if ns >= INFINITE_S * 1_000_000_000 + INFINITE_NS or ns < 0:
        return {'sec': INFINITE_S, 'nsec': INFINITE_NS}
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown', 4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown', 4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'}


def qos_from_rclpy(q) -> dict:
    """rosbag2 v9 ``offered_qos_profiles`` entry of an rclpy QoSProfile (as the graph reports a publisher's)."""
    return {'history': _HISTORY.get(int(q.history), 'unknown'), 'depth': int(q.depth),
            'reliability': _RELIABILITY.get(int(q.reliability), 'unknown'),
            'durability': _DURABILITY.get(int(q.durability), 'unknown'),
            'deadline': _duration(q.deadline.nanoseconds), 'lifespan': _duration(q.lifespan.nanoseconds),
            'liveliness': _LIVELINESS.get(int(q.liveliness), 'unknown'),
            'liveliness_lease_duration': _duration(q.liveliness_lease_duration.nanoseconds),
            'avoid_ros_namespace_conventions': bool(q.avoid_ros_namespace_conventions)}


def graph_lookup(node) -> Callable[[str], Tuple[List[dict], Optional[str]]]:
    """topic -> (offered QoS of its publishers, their RIHS01 type hash or None), from an rclpy node's graph."""
    def lookup(topic):
        try:
            infos = node.get_publishers_info_by_topic(topic)
        except Exception:  # noqa: BLE001 -- node shutting down: record without
            return [], None
        hashes = [str(i.topic_type_hash) for i in infos if str(i.topic_type_hash).startswith('RIHS01_')]
        return [qos_from_rclpy(i.qos_profile) for i in infos], (hashes[0] if hashes else None)
    return lookup


def _qos_yaml(profiles: List[dict]) -> str:
    """The offered_qos_profiles string of an MCAP channel / SQLite3 topic row (a YAML list, as rosbag2 Jazzy)."""
    if not profiles:
        return ''
    return yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False).strip()


# ----------------------------------------------------------------------------------------------- metadata
def metadata_dict(storage: str, file_name: str, topics: List[TopicInfo], start_ns: int, end_ns: int,
                  custom_data: Optional[Dict[str, str]] = None) -> dict:
    """rosbag2 Jazzy ``metadata.yaml`` content (version 9)."""
    count = sum(t.count for t in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    return {'rosbag2_bagfile_information': {
        'version': BAG_VERSION,
        'storage_identifier': storage,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t.topic, 'type': t.msgtype, 'serialization_format': t.serialization_format,
                                'offered_qos_profiles': list(t.offered_qos_profiles),
                                'type_description_hash': t.digest},
             'message_count': t.count} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{'path': file_name, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': count}],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }}


def metadata_yaml(meta: dict) -> str:
    s = StringIO()
    yaml.safe_dump(meta, s, default_flow_style=False, sort_keys=False)
    return s.getvalue()


def write_metadata_file(bag_dir: Path, meta: dict) -> Path:
    path = Path(bag_dir) / 'metadata.yaml'
    tmp = path.with_name('.metadata.yaml.tmp')
    tmp.write_text(metadata_yaml(meta))
    os.replace(tmp, path)
    return path


# ----------------------------------------------------------------------------------------------- MCAP
class McapFile:
    """Appends rosbag2-profile MCAP records; every :meth:`flush` writes whole records in one write."""

    def __init__(self, path: Path, topics: Dict[int, TopicInfo]):
        self.path = Path(path)
        self.topics = topics
        self.fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC, 0o644)
        self.offset = 0
        self.schema_ids: Dict[str, int] = {}
        self.schema_records: List[bytes] = []
        self.channel_records: List[bytes] = []
        self.chunk_indexes: List[bytes] = []
        self.pre = bytearray()           # schema/channel/metadata records to go before the next chunk
        self.pre_metadata: List[Tuple[int, int, str]] = []    # (position in pre, length, name) of metadata records
        self.metadata_index: List[Tuple[int, int, str]] = []  # (file offset, length, name) of those written
        self.chunk = bytearray()         # message records of the pending chunk
        self.chunk_index: Dict[int, List[Tuple[int, int]]] = {}
        self.chunk_t = [2**63 - 1, 0]
        self.t_range = [2**63 - 1, 0]
        self.channel_counts: Dict[int, int] = {}
        self._write(MCAP_MAGIC + _record(OP_HEADER, _string('ros2') + _string(LIBRARY)))

    def _write(self, data: bytes):
        view = memoryview(data)
        while view:
            n = os.write(self.fd, view)
            view = view[n:]
            self.offset += n

    def declare(self, t: TopicInfo):
        """Schema (once per type) and channel record of topic t, written with the next flush."""
        sid = self.schema_ids.get(t.msgtype)
        if sid is None:
            sid = self.schema_ids[t.msgtype] = len(self.schema_ids) + 1
            rec = _record(OP_SCHEMA, _U16.pack(sid) + _string(t.msgtype) + _string(t.msgdef_encoding)
                          + _string(t.msgdef))
            self.schema_records.append(rec)
            self.pre += rec
        meta = {'offered_qos_profiles': _qos_yaml(t.offered_qos_profiles), 'topic_type_hash': t.digest}
        rec = _record(OP_CHANNEL, _U16.pack(t.id) + _U16.pack(sid) + _string(t.topic)
                      + _string(t.serialization_format) + _string_map(meta))
        self.channel_records.append(rec)
        self.pre += rec
        self.channel_counts.setdefault(t.id, 0)

    def custom_data(self, d: Dict[str, str]):
        rec = _record(OP_METADATA, _string(CUSTOM_DATA_RECORD) + _string_map(d))
        self.pre_metadata.append((len(self.pre), len(rec), CUSTOM_DATA_RECORD))
        self.pre += rec

    def message(self, channel_id: int, t_ns: int, data):
        chunk = self.chunk
        self.chunk_index.setdefault(channel_id, []).append((t_ns, len(chunk)))
        chunk += _MSG_HEAD.pack(OP_MESSAGE, 22 + len(data), channel_id, 0, t_ns, t_ns)
        chunk += data
        ct = self.chunk_t
        if t_ns < ct[0]:
            ct[0] = t_ns
        if t_ns > ct[1]:
            ct[1] = t_ns
        self.channel_counts[channel_id] += 1
        if len(chunk) > CHUNK_LIMIT:
            self.flush()

    def flush(self):
        out = bytearray(self.pre)
        self.metadata_index += [(self.offset + pos, n, name) for pos, n, name in self.pre_metadata]
        self.pre = bytearray()
        self.pre_metadata = []
        if self.chunk:
            records = bytes(self.chunk)
            t0, t1 = self.chunk_t
            body = (_U64.pack(t0) + _U64.pack(t1) + _U64.pack(len(records)) + _U32.pack(zlib.crc32(records))
                    + _string('') + _U64.pack(len(records)) + records)
            chunk_start = self.offset + len(out)
            out += _record(OP_CHUNK, body)
            chunk_end = self.offset + len(out)
            offsets = []
            for cid, entries in self.chunk_index.items():
                entries.sort()               # by log time (the spec's order; a status can be older than its step)
                offsets.append((cid, self.offset + len(out)))
                idx = b''.join(_U64.pack(ts) + _U64.pack(off) for ts, off in entries)
                out += _record(OP_MESSAGE_INDEX, _U16.pack(cid) + _U32.pack(len(idx)) + idx)
            index_len = self.offset + len(out) - chunk_end
            offs = b''.join(_U16.pack(c) + _U64.pack(o) for c, o in offsets)
            self.chunk_indexes.append(_record(OP_CHUNK_INDEX, _U64.pack(t0) + _U64.pack(t1)
                                              + _U64.pack(chunk_start) + _U64.pack(chunk_end - chunk_start)
                                              + _U32.pack(len(offs)) + offs + _U64.pack(index_len) + _string('')
                                              + _U64.pack(len(records)) + _U64.pack(len(records))))
            self.t_range = [min(self.t_range[0], t0), max(self.t_range[1], t1)]
            self.chunk = bytearray()
            self.chunk_index = {}
            self.chunk_t = [2**63 - 1, 0]
        if out:
            self._write(out)

    def close(self, metadata_text: str):
        """Flush, then write the data end, the summary (schemas, channels, chunk indexes, statistics, metadata
        index) and the footer: a complete MCAP."""
        self.flush()
        meta_start = self.offset
        meta = _record(OP_METADATA, _string('rosbag2') + _string_map({'serialized_metadata': metadata_text}))
        out = bytearray(meta)
        out += _record(OP_DATA_END, _U32.pack(0))
        summary_start = self.offset + len(out)
        groups = []

        def group(op, records):
            if records:
                start = self.offset + len(out)
                for r in records:
                    out.extend(r)
                groups.append((op, start, self.offset + len(out) - start))
        group(OP_SCHEMA, self.schema_records)
        group(OP_CHANNEL, self.channel_records)
        group(OP_CHUNK_INDEX, self.chunk_indexes)
        self.metadata_index.append((meta_start, len(meta), 'rosbag2'))
        group(OP_METADATA_INDEX, [_record(OP_METADATA_INDEX, _U64.pack(o) + _U64.pack(n) + _string(name))
                                  for o, n, name in self.metadata_index])
        counts = b''.join(_U16.pack(c) + _U64.pack(n) for c, n in sorted(self.channel_counts.items()))
        t0, t1 = self.t_range if sum(self.channel_counts.values()) else (0, 0)
        group(OP_STATISTICS, [_record(OP_STATISTICS, _U64.pack(sum(self.channel_counts.values()))
                                      + _U16.pack(len(self.schema_records)) + _U32.pack(len(self.channel_records))
                                      + _U32.pack(0) + _U32.pack(len(self.metadata_index))
                                      + _U32.pack(len(self.chunk_indexes))
                                      + _U64.pack(t0) + _U64.pack(t1) + _U32.pack(len(counts)) + counts)])
        offsets_start = self.offset + len(out)
        for op, start, length in groups:
            out += _record(OP_SUMMARY_OFFSET, bytes((op,)) + _U64.pack(start) + _U64.pack(length))
        out += _record(OP_FOOTER, _U64.pack(summary_start) + _U64.pack(offsets_start) + _U32.pack(0))
        out += MCAP_MAGIC
        self._write(out)
        os.fsync(self.fd)
        os.close(self.fd)
        self.fd = None

    def abort(self):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


# ----------------------------------------------------------------------------------------------- SQLite3
SQLITE_SCHEMA = """
CREATE TABLE schema(schema_version INTEGER PRIMARY KEY, ros_distro TEXT NOT NULL);
CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER NOT NULL, metadata TEXT NOT NULL);
CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL,
                    serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL,
                    type_description_hash TEXT NOT NULL);
CREATE TABLE message_definitions(id INTEGER PRIMARY KEY, topic_type TEXT NOT NULL, encoding TEXT NOT NULL,
                                 encoded_message_definition TEXT NOT NULL, type_description_hash TEXT NOT NULL);
CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL,
                      data BLOB NOT NULL);
CREATE INDEX timestamp_idx ON messages (timestamp ASC);
"""
SQLITE_SCHEMA_VERSION = 4     # rosbag2 Jazzy's sqlite3 storage schema
SQLITE_BATCH = 10_000         # pending messages that trigger a commit by themselves


class Sqlite3File:
    """rosbag2 Jazzy sqlite3 layout; WAL + synchronous=NORMAL, one transaction per flush."""

    def __init__(self, path: Path, topics: Dict[int, TopicInfo]):
        self.path = Path(path)
        self.topics = topics
        if self.path.exists():
            raise FileExistsError(self.path)
        self.conn = sqlite3.connect(str(self.path), isolation_level=None)   # explicit transactions
        self.conn.execute('PRAGMA journal_mode=WAL')
        self.conn.execute('PRAGMA synchronous=NORMAL')
        self.conn.executescript(SQLITE_SCHEMA)
        self.conn.execute('INSERT INTO schema(schema_version, ros_distro) VALUES (?, ?)',
                          (SQLITE_SCHEMA_VERSION, ROS_DISTRO))
        self.types_written = set()
        self.pending: List[tuple] = []
        self.t_range = [2**63 - 1, 0]

    def declare(self, t: TopicInfo):
        self.conn.execute('BEGIN')
        if t.msgtype not in self.types_written:
            self.types_written.add(t.msgtype)
            self.conn.execute('INSERT INTO message_definitions(topic_type, encoding, encoded_message_definition, '
                              'type_description_hash) VALUES (?, ?, ?, ?)', (t.msgtype, t.msgdef_encoding,
                                                                            t.msgdef, t.digest))
        self.conn.execute('INSERT INTO topics VALUES (?, ?, ?, ?, ?, ?)',
                          (t.id, t.topic, t.msgtype, t.serialization_format, _qos_yaml(t.offered_qos_profiles),
                           t.digest))
        self.conn.execute('COMMIT')

    def custom_data(self, d: Dict[str, str]):
        self.conn.execute('BEGIN')
        self.conn.execute('DELETE FROM metadata')
        self.conn.execute('INSERT INTO metadata(metadata_version, metadata) VALUES (?, ?)',
                          (BAG_VERSION, yaml.safe_dump({'custom_data': dict(d)}, default_flow_style=False)))
        self.conn.execute('COMMIT')

    def message(self, channel_id: int, t_ns: int, data):
        self.pending.append((channel_id, t_ns, bytes(data)))
        if t_ns < self.t_range[0]:
            self.t_range[0] = t_ns
        if t_ns > self.t_range[1]:
            self.t_range[1] = t_ns
        if len(self.pending) >= SQLITE_BATCH:
            self.flush()

    def flush(self):
        if self.pending:
            self.conn.execute('BEGIN')
            self.conn.executemany('INSERT INTO messages(topic_id, timestamp, data) VALUES (?, ?, ?)', self.pending)
            self.conn.execute('COMMIT')
            self.pending = []

    def close(self, metadata_text: str):
        self.flush()
        self.conn.execute('BEGIN')
        self.conn.execute('DELETE FROM metadata')
        self.conn.execute('INSERT INTO metadata(metadata_version, metadata) VALUES (?, ?)',
                          (BAG_VERSION, metadata_text))
        self.conn.execute('COMMIT')
        finalize_sqlite(self.conn)
        self.conn.close()
        self.conn = None

    def abort(self):
        if self.conn is not None:
            self.conn.close()
            self.conn = None


def finalize_sqlite(conn):
    """Merge the WAL into the database and leave a single .db3 file (rollback journal mode)."""
    conn.execute('PRAGMA wal_checkpoint(TRUNCATE)')
    conn.execute('PRAGMA journal_mode=DELETE')


# ----------------------------------------------------------------------------------------------- the writer
class BagWriter:
    """rosbag2 bag writer; the subset of ``rosbags.rosbag2.Writer``'s API the recorder uses, plus :meth:`flush`.

    ``offered``: topic -> (offered QoS profiles, RIHS01 type hash or None) (:func:`graph_lookup` of the recording
    node), asked once per topic when its first message is written."""

    def __init__(self, path, *, storage: str = 'mcap',
                 offered: Optional[Callable[[str], Tuple[List[dict], Optional[str]]]] = None):
        if storage not in ('mcap', 'sqlite3'):
            raise ValueError(f'storage must be mcap or sqlite3, got {storage!r}')
        storage = str(storage)       # (iac_core.config.Storage is a StrEnum: its plain value in the metadata)
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already, not overwriting')
        self.storage_id = storage
        self.offered = offered
        self.topics: Dict[int, TopicInfo] = {}
        self.custom_data: Dict[str, str] = {}
        self.file = None
        self.file_name = f'{self.path.name}.{"mcap" if storage == "mcap" else "db3"}'
        self._custom_flushed: Dict[str, str] = {}

    def open(self):
        self.path.mkdir(mode=0o755, parents=True)
        cls = McapFile if self.storage_id == 'mcap' else Sqlite3File
        self.file = cls(self.path / self.file_name, self.topics)

    def add_connection(self, topic: str, msgtype: str, *, typestore) -> TopicInfo:
        """Register a topic (its definition and hash from ``typestore``); returns its handle for :meth:`write`."""
        if any(t.topic == topic for t in self.topics.values()):
            raise ValueError(f'topic {topic} added twice')
        msgdef, _ = typestore.generate_msgdef(msgtype, ros_version=2)
        t = TopicInfo(len(self.topics) + 1, topic, msgtype, msgdef, typestore.hash_rihs01(msgtype))
        self.topics[t.id] = t
        return t

    def set_custom_data(self, key: str, value: str):
        if not isinstance(value, str):
            raise TypeError(f'custom_data value must be a string, got {value!r}')
        self.custom_data[key] = value

    def _look_up(self, t: TopicInfo):
        if self.offered is not None:
            qos, digest = self.offered(t.topic)
            if qos or not t.looked_up:
                t.offered_qos_profiles = list(qos)
            if digest:
                t.digest = digest
            t.looked_up = t.looked_up or bool(qos)

    def look_up_offered(self):
        """Take the offered QoS and type hash of every topic not yet in the file from the graph now (the recorder
        calls it when the run starts: every publisher is matched then, some are gone by the end)."""
        for t in self.topics.values():
            if not t.written:
                self._look_up(t)

    def _declare(self, t: TopicInfo):
        if not t.looked_up:
            self._look_up(t)
        self.file.declare(t)
        t.written = True

    def write(self, conn: TopicInfo, timestamp: int, data):
        if not conn.written:
            self._declare(conn)
        self.file.message(conn.id, int(timestamp), data)
        conn.count += 1

    def flush(self):
        """Make everything written so far survive the death of this process (see the module docstring)."""
        if self.custom_data != self._custom_flushed:
            self.file.custom_data(self.custom_data)
            self._custom_flushed = dict(self.custom_data)
        self.file.flush()

    def metadata(self) -> dict:
        t0, t1 = self.file.t_range
        return metadata_dict(self.storage_id, self.file_name, list(self.topics.values()), t0, t1, self.custom_data)

    def close(self):
        """Complete the storage file and write ``metadata.yaml`` (topics without messages are listed too)."""
        for t in self.topics.values():
            if not t.written:
                self._declare(t)
        self.flush()
        meta = self.metadata()
        self.file.close(yaml.safe_dump(meta['rosbag2_bagfile_information'], default_flow_style=False,
                                       sort_keys=False).strip())
        write_metadata_file(self.path, meta)
        self.file = None

    def abort(self):
        if self.file is not None:
            self.file.abort()
            self.file = None
