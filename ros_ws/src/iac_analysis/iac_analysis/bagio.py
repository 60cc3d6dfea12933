"""Read a run's rosbag2 bag with rosbags alone into per-topic numpy time series.

No ROS install is needed: the message definitions come from the bag itself (rosbag2 MCAP stores every
connection's schema; rosbags' SQLite3 writer stores them in the ``topics`` table). Only a bag without any
stored definition falls back to a typestore built from ROS 2 Jazzy's standard types plus the ``.msg`` texts of
``iac_interfaces`` found in the repository or the venv (:func:`interface_typestore`).

Time base: every data message carries the sim time t_k of its lock-step in its ``header.stamp`` (or a top-level
``stamp`` / ``clock`` of type ``builtin_interfaces/Time``); that stamp is used, not the bag (receive) time, so
bags from every mode (processes, single, monolithic) give the same series. A message without a stamp
(``std_msgs/String`` on ``/sim/scenario``) gets the bag timestamp.

Flattening: a message becomes one row of leaf values keyed by the dotted field path, e.g. ``position_ecef.x``,
``header.frame_id``; ``Time`` leaves become float seconds; numeric arrays stay arrays. A topic's column is a
numpy array (N,) for scalars, (N, m) when every row has an array of the same length m, else a list.
"""
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from iac_core.errors import ConfigError

from .typestore import interface_msg_dirs, make_typestore

__all__ = ['BagError', 'TopicSeries', 'BagData', 'read_bag', 'resolve_bag_path', 'interface_typestore',
           'interface_msg_dirs', 'SKIP_BY_DEFAULT', 'flatten_message', 'default_message', 'make_message']

# Topics not needed for the analysis (large or control plane): skipped unless asked for explicitly.
SKIP_BY_DEFAULT = ('/env/sample', '/sim/tick', '/sim/ack', '/sim/register', '/sim/register_ack', '/viz/markers',
                   '/parameter_events', '/rosout')
_SKIP_SUFFIXES = ('/env_request',)
_SKIP_TYPES = ('diagnostic_msgs/msg/DiagnosticArray', 'visualization_msgs/msg/MarkerArray')


class BagError(ConfigError):
    """A bag that cannot be read: missing, not a rosbag2 bag, corrupt or without type definitions."""


@dataclass
class TopicSeries:
    """One topic's messages as columns, sorted by sim time."""
    topic: str
    msgtype: str
    t_ns: np.ndarray                       # (N,) int64 sim time [ns] from the header stamps
    columns: dict = field(default_factory=dict)   # dotted field path -> (N,) / (N, m) array or list
    bag_t_ns: np.ndarray = None            # (N,) int64 bag (write) timestamps [ns]

    @property
    def t(self):
        """(N,) sim time [s]."""
        return self.t_ns.astype(float) * 1e-9

    def __len__(self):
        return int(self.t_ns.shape[0])

    def __getitem__(self, key):
        try:
            return self.columns[key]
        except KeyError:
            raise KeyError(f'{self.topic}: no field {key!r} (have {sorted(self.columns)})') from None

    def get(self, key, default=None):
        return self.columns.get(key, default)

    def vec(self, prefix):
        """(N, 3) array of the x, y, z leaves of a geometry_msgs Vector3/Point field."""
        return np.column_stack([np.asarray(self[f'{prefix}.{c}'], dtype=float) for c in 'xyz'])


@dataclass
class BagData:
    path: Path
    storage: str                           # 'mcap' | 'sqlite3'
    topics: dict                           # topic -> TopicSeries (the topics read)
    available: dict                        # topic -> msgtype (every topic in the bag)
    message_counts: dict                   # topic -> count (every topic in the bag)
    scenario_text: str = None              # the scenario YAML stored in the bag (/sim/scenario or metadata)
    version: str = None                    # software version stored in the bag
    custom_data: dict = field(default_factory=dict)

    @property
    def scenario(self):
        """The stored scenario as a plain mapping ({} when the bag has none)."""
        if not self.scenario_text:
            return {}
        try:
            d = yaml.safe_load(self.scenario_text)
        except yaml.YAMLError as e:
            raise BagError(f'{self.path}: /sim/scenario: not valid YAML ({str(e).splitlines()[0]})') from None
        return d if isinstance(d, dict) else {}

    def has(self, topic):
        return topic in self.topics and len(self.topics[topic]) > 0

    def __getitem__(self, topic):
        try:
            return self.topics[topic]
        except KeyError:
            raise KeyError(f'{self.path}: topic {topic!r} not read (have {sorted(self.topics)})') from None

    @property
    def vehicle_names(self):
        """Names of the vehicles with a /<name>/state topic of type VehicleState, in scenario order if known."""
        have = [t.split('/')[1] for t, s in self.topics.items()
                if t.count('/') == 2 and t.endswith('/state') and s.msgtype.endswith('/VehicleState')]
        order = list((self.scenario.get('vehicles') or {}).keys())
        return sorted(have, key=lambda n: (order.index(n) if n in order else len(order), n))

    @property
    def cable_names(self):
        return sorted(t.split('/')[1] for t, s in self.topics.items()
                      if t.endswith('/state') and s.msgtype.endswith('/CableState'))

    @property
    def sensor_topics(self):
        return sorted(t for t in self.topics if t.startswith('/sensors/'))


def interface_typestore():
    """A rosbags typestore: ROS 2 Jazzy's standard types + every iac_interfaces message from its .msg text
    (only the standard types when no definitions are found)."""
    dirs = interface_msg_dirs()
    if dirs:
        return make_typestore(dirs[0])
    from rosbags.typesys import Stores, get_typestore
    return get_typestore(Stores.ROS2_JAZZY)


def resolve_bag_path(path):
    """The rosbag2 directory for ``path``: the directory itself, the one bag directory inside a run's output
    directory, or the directory of a given .mcap/.db3 file. Raises BagError naming the path."""
    p = Path(path)
    if not p.exists():
        raise BagError(f'{p}: no such bag (path does not exist)')
    if p.is_file():
        if p.suffix in ('.mcap', '.db3') and (p.parent / 'metadata.yaml').is_file():
            return p.parent
        if p.suffix in ('.mcap', '.db3'):
            raise BagError(f'{p.parent}: bag not finalized (no metadata.yaml: its writer was stopped hard); repair '
                           f'it with scripts/repair_bag.py {p.parent}')
        raise BagError(f'{p}: not a rosbag2 bag (expected a bag directory with metadata.yaml)')
    if (p / 'metadata.yaml').is_file():
        return p
    inner = sorted(d for d in p.iterdir() if d.is_dir() and (d / 'metadata.yaml').is_file())
    if len(inner) == 1:
        return inner[0]
    if len(inner) > 1:
        raise BagError(f'{p}: holds {len(inner)} bags ({", ".join(d.name for d in inner)}); name one')
    if any(f.suffix in ('.mcap', '.db3') for f in p.iterdir()):     # a bag nobody finalized (hard stop)
        raise BagError(f'{p}: bag not finalized (no metadata.yaml: its writer was stopped hard); repair it with '
                       f'scripts/repair_bag.py {p}')
    raise BagError(f'{p}: not a rosbag2 bag (no metadata.yaml)')


def _time_ns(t):
    return int(t.sec) * 1_000_000_000 + int(t.nanosec)


def _is_time(v):
    return dataclasses.is_dataclass(v) and getattr(v, '__msgtype__', '') in (
        'builtin_interfaces/msg/Time', 'builtin_interfaces/msg/Duration')


_PLANS = {}


def _plan(cls, sample):
    """Per message class: list of (field name, kind, sub-plan) with kind 'time' | 'msg' | 'leaf'."""
    plan = _PLANS.get(cls)
    if plan is None:
        plan = []
        for f in dataclasses.fields(cls):
            if str(f.type).startswith('ClassVar'):     # rosbags lists message constants as (ClassVar) fields
                continue
            v = getattr(sample, f.name)
            if _is_time(v):
                plan.append((f.name, 'time', None))
            elif dataclasses.is_dataclass(v):
                plan.append((f.name, 'msg', type(v)))
            else:
                plan.append((f.name, 'leaf', None))
        _PLANS[cls] = plan
    return plan


def flatten_message(msg, prefix='', out=None):
    """Dotted-path -> leaf value mapping of a rosbags message (Time leaves -> float seconds; sequences of
    messages, e.g. MarkerArray.markers, are kept as lists of objects)."""
    if out is None:
        out = {}
    for name, kind, _ in _plan(type(msg), msg):
        v = getattr(msg, name)
        if kind == 'leaf':
            out[prefix + name] = v
        elif kind == 'msg':
            flatten_message(v, f'{prefix}{name}.', out)
        else:
            out[prefix + name] = (v.sec * 1_000_000_000 + v.nanosec) * 1e-9
    return out


def _stamp_ns(msg, bag_ns):
    h = getattr(msg, 'header', None)
    if h is not None and hasattr(h, 'stamp'):
        return _time_ns(h.stamp)
    for name in ('stamp', 'clock'):
        v = getattr(msg, name, None)
        if v is not None and _is_time(v):
            return _time_ns(v)
    return bag_ns


def _columns(rows):
    keys = list(rows[0]) if rows else []
    cols = {}
    for k in keys:
        vals = [r.get(k) for r in rows]
        v0 = vals[0]
        if isinstance(v0, np.ndarray):
            shapes = {v.shape for v in vals}
            cols[k] = np.stack(vals) if len(shapes) == 1 else vals
        elif isinstance(v0, (bool, np.bool_)):
            cols[k] = np.asarray(vals, dtype=bool)
        elif isinstance(v0, (int, np.integer)) and not isinstance(v0, bool):
            cols[k] = np.asarray(vals, dtype=np.int64) if all(isinstance(v, (int, np.integer)) for v in vals) \
                else np.asarray(vals, dtype=float)
        elif isinstance(v0, (float, np.floating)):
            cols[k] = np.asarray(vals, dtype=float)
        elif isinstance(v0, str):
            cols[k] = np.asarray(vals, dtype=object)
        else:
            cols[k] = vals
    return cols


def _wanted(topic, msgtype, topics):
    if topics is not None:
        return topic in topics
    return topic not in SKIP_BY_DEFAULT and not topic.endswith(_SKIP_SUFFIXES) and msgtype not in _SKIP_TYPES


def read_bag(path, topics=None):
    """Read a rosbag2 bag into :class:`BagData`.

    ``topics``: the topics to decode (default: every topic except :data:`SKIP_BY_DEFAULT`, the
    ``*/env_request`` topics and diagnostics / marker arrays). ``/sim/scenario`` and ``/sim/version`` are always read.
    Raises :class:`BagError` (one-line message naming the path and the reason) on a missing, corrupt or
    undecodable bag.
    """
    from rosbags.highlevel import AnyReader

    bag = resolve_bag_path(path)
    try:
        meta = yaml.safe_load((bag / 'metadata.yaml').read_text())
        info = meta['rosbag2_bagfile_information']
        storage = str(info.get('storage_identifier', '?'))
    except Exception as e:   # noqa: BLE001  (any parse problem is a corrupt bag)
        raise BagError(f'{bag}: corrupt metadata.yaml ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ""})'
                       ) from None
    want = None if topics is None else set(topics) | {'/sim/scenario', '/sim/version'}
    rows, stamps, bag_stamps, types = {}, {}, {}, {}
    try:
        reader = AnyReader([bag])
        try:
            reader.open()
        except Exception as e:  # noqa: BLE001
            if 'no type definitions' in str(e):
                reader = AnyReader([bag], default_typestore=interface_typestore())
                reader.open()
            else:
                raise
        with _closing(reader):
            available = {c.topic: c.msgtype for c in reader.connections}
            counts = {}
            for c in reader.connections:
                counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
            conns = [c for c in reader.connections if _wanted(c.topic, c.msgtype, want)]
            for c in conns:
                rows.setdefault(c.topic, [])
                stamps.setdefault(c.topic, [])
                bag_stamps.setdefault(c.topic, [])
                types[c.topic] = c.msgtype
            for conn, ts, raw in reader.messages(connections=conns):
                msg = reader.deserialize(raw, conn.msgtype)
                rows[conn.topic].append(flatten_message(msg))
                stamps[conn.topic].append(_stamp_ns(msg, ts))
                bag_stamps[conn.topic].append(ts)
            custom = dict(reader.readers[0].metadata.custom or {}) if hasattr(reader.readers[0], 'metadata') else {}
    except BagError:
        raise
    except Exception as e:  # noqa: BLE001  (rosbags/mcap raise many types on corrupt files)
        reason = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise BagError(f'{bag}: cannot read bag ({type(e).__name__}: {reason})') from None

    series = {}
    for topic, r in rows.items():
        t_ns = np.asarray(stamps[topic], dtype=np.int64)
        order = np.argsort(t_ns, kind='stable')
        r = [r[i] for i in order]
        series[topic] = TopicSeries(topic, types[topic], t_ns[order], _columns(r),
                                    np.asarray(bag_stamps[topic], dtype=np.int64)[order])
    scen = _last_string(series.get('/sim/scenario')) or custom.get('scenario') or custom.get('scenario_yaml')
    ver = (_last_string(series.get('/sim/version')) or custom.get('iac.software_version') or custom.get('version')
           or custom.get('software_version'))
    return BagData(bag, storage, series, available, counts, scen, ver, custom)


def _last_string(s):
    if s is None or len(s) == 0 or 'data' not in s.columns:
        return None
    return str(s.columns['data'][-1])


class _closing:
    def __init__(self, reader):
        self.reader = reader

    def __enter__(self):
        return self.reader

    def __exit__(self, *exc):
        try:
            self.reader.close()
        except Exception:  # noqa: BLE001
            pass
        return False


def default_message(typestore, typename):
    """A rosbags message object of ``typename`` with every field at its zero value (recursively)."""
    cls = typestore.types[typename]
    kw = {}
    fdefs = typestore.fielddefs[typename][1]
    for (name, desc) in fdefs:
        kind = desc[0]
        # rosbags NodeType: BASE=1, NAME=2, ARRAY=3, SEQUENCE=4
        if kind == 1:
            base = desc[1][0]
            kw[name] = '' if base == 'string' else (False if base == 'bool' else
                                                    (0.0 if base.startswith('float') else 0))
        elif kind == 2:
            kw[name] = default_message(typestore, desc[1])
        elif kind == 3:
            sub, n = desc[1]
            if sub[0] == 1 and sub[1][0] not in ('string',):
                kw[name] = np.zeros(n, dtype=_np_dtype(sub[1][0]))
            else:
                kw[name] = [default_message(typestore, sub[1]) if sub[0] == 2 else '' for _ in range(n)]
        else:
            sub = desc[1][0]
            if sub[0] == 1 and sub[1][0] not in ('string',):
                kw[name] = np.zeros(0, dtype=_np_dtype(sub[1][0]))
            else:
                kw[name] = []
    return cls(**kw)


def _np_dtype(base):
    return {'bool': np.bool_, 'byte': np.uint8, 'char': np.uint8, 'uint8': np.uint8, 'int8': np.int8,
            'uint16': np.uint16, 'int16': np.int16, 'uint32': np.uint32, 'int32': np.int32,
            'uint64': np.uint64, 'int64': np.int64, 'float32': np.float32, 'float64': np.float64,
            'octet': np.uint8}.get(base, np.float64)


def make_message(typestore, typename, **values):
    """A rosbags message of ``typename``: every field zero, then ``values`` set; keys may be dotted paths
    (``position_ecef.x``) or nested mappings ({'position_ecef': {'x': 1.0}}); sequences of floats are
    converted to numpy arrays for numeric array fields."""
    msg = default_message(typestore, typename)
    for key, v in values.items():
        _set_path(msg, key.split('.'), v)
    return msg


def _set_path(obj, parts, v):
    for p in parts[:-1]:
        obj = getattr(obj, p)
    name = parts[-1]
    cur = getattr(obj, name)
    if isinstance(v, dict) and dataclasses.is_dataclass(cur):
        for k, x in v.items():
            _set_path(cur, [k], x)
        return
    if isinstance(cur, np.ndarray):
        v = np.asarray(v, dtype=cur.dtype).reshape(-1)
        if cur.size and v.size != cur.size:
            raise ValueError(f'{name}: fixed array of {cur.size} values, got {v.size}')
    elif isinstance(cur, float):
        v = float(v)
    elif isinstance(cur, bool):
        v = bool(v)
    elif isinstance(cur, int):
        v = int(v)
    setattr(obj, name, v)
