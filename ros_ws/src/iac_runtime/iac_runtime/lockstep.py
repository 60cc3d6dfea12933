"""Lock-step participants and the wait-set runner that drives them (API: docs/runtime-contract.md).

* :class:`Participant` -- base class of every lock-stepped node (one rclpy ``Node`` each). A subclass declares
  its inputs (``add_input``: step-gated or latest-held) and outputs (``add_output``) and implements
  ``on_tick(k, t_ns)`` (publish what is known at t_k, e.g. the state) and ``on_step(k, t_ns, inputs)``
  (called once every gated input stamped t_k has arrived; publish the step's results). The base class
  registers with the clock master (resend-until-acknowledged), buffers messages by their stamp (so arrival
  order does not matter), acknowledges step k after ``on_step`` returns and stops on the run's final status.
* :class:`Runner` -- one reused raw rcl wait set over every subscription of one or more agents (participants
  and/or the clock master) in this process: the same classes run one per process (``processes`` mode) or
  all in one process (``single`` mode). No executor, no callbacks, no ``spin_once``: the wait set takes the
  serialized bytes (``take_message(raw=True)``) and deserializes only what a participant consumes.
  Measured here against ``rclpy.experimental.EventsExecutor``: see docs/architecture.md ("Wait strategy").
* :func:`participant_main` -- the ``main()`` of a participant module: ``python -m <module> --ros-args
  -r __node:=<name> --params-file <file>``.

Determinism: every data message's first field is a Header (or Time) stamped t_k; a participant computes step
k only from messages stamped t_k (plus its own state), so its outputs do not depend on arrival order,
timing or process layout.
"""
import array
import os
import random
import signal
import struct
import sys
import time
from collections import deque

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header

from iac_core.constants import NS_PER_S
from iac_core.errors import ConfigError, StateError
from iac_interfaces.msg import Register, RegisterAck, RunStatus, StepAck, StepTick

from . import qos as Q
from . import topics as T
from .cdr import CanonicalBytes, decoder, encoder, fields_encoder
from .localnode import LocalNode, is_local
from .params import CONFIG_PARAM, flatten_params

REGISTER_PERIOD_S = 0.1        # resend period of Register until the master answers ready
_HOUSEKEEPING_S = 0.05         # longest blocking wait: bounds the latency of signals and timeouts
_QUEUE_BATCH = 1000            # in-process deliveries between two looks at DDS and housekeeping
FAIL_LINGER_S = 2.0            # a failed participant waits this long for the master's FAILED status
_SUBS_VERSION = [0]            # bumped whenever an agent creates a subscription (the Runner rebuilds its wait set)
GOODBYE_STEP = 2**63           # StepAck.step of a participant's last message ("done, exiting")
END_PREFIX = 'end: '           # StepAck.error starting with this: a normal early end (Participant.request_end)
_STAMP_LE = struct.Struct('<iI')
_STAMP_BE = struct.Struct('>iI')

__all__ = ['GOODBYE_STEP', 'END_PREFIX', 'stamp_ns', 'stamp_of', 'f64_array', 'clock_cdr', 'tick_cdr', 'parse_tick',
           'parse_ack', 'as_msg', 'Output', 'time_msg', 'header', 'Agent', 'Participant', 'Runner', 'participant_main',
           'run_agents', 'parameters_from_dict', 'ParticipantFailed', 'msg_class',
           'read_node_config', 'config_file_of', 'CONFIG_PARAM']


class ParticipantFailed(StateError):
    """A participant (or the lock-step protocol) failed; the message names the participant and the step."""


def stamp_ns(buf):
    """Sim time [ns] of a serialized message whose first field is a Header or a builtin_interfaces/Time.

    CDR layout: 4-byte encapsulation header (byte 1 odd = little endian), then int32 sec, uint32 nanosec.
    """
    sec, nsec = (_STAMP_LE if buf[1] & 1 else _STAMP_BE).unpack_from(buf, 4)
    return sec * NS_PER_S + nsec


_TICK_LE = struct.Struct('<iIQqqQ')
_ACK_HEAD_LE = struct.Struct('<iIQI')
_ACK_STEP = struct.Struct('<iIQ')


class _Tick:
    __slots__ = ('step', 't_ns', 'dt_ns', 'last_step')


def parse_tick(item):
    """(step, t_ns, dt_ns, last_step) of a StepTick (CDR bytes parsed with struct, ~1 us instead of ~15 us)."""
    if isinstance(item, (bytes, bytearray, memoryview)):
        if item[1] & 1:                       # little-endian CDR: fixed layout Time(8) step t_ns dt_ns last_step
            _, _, step, t_ns, dt_ns, last = _TICK_LE.unpack_from(item, 4)
            return step, t_ns, dt_ns, last
        item = deserialize_message(item, StepTick)
    return item.step, item.t_ns, item.dt_ns, item.last_step


def parse_ack(item):
    """(step, participant, error) of a StepAck (CDR bytes parsed with struct)."""
    if isinstance(item, (bytes, bytearray, memoryview)):
        if item[1] & 1:
            _, _, step, n = _ACK_HEAD_LE.unpack_from(item, 4)
            name = bytes(item[24:24 + n - 1]).decode()
            pos = 24 + n
            pos += (4 - (pos - 4) % 4) % 4    # CDR alignment is relative to the end of the 4-byte header
            (m,) = struct.unpack_from('<I', item, pos)
            error = bytes(item[pos + 4:pos + 4 + m - 1]).decode() if m > 1 else ''
            return step, name, error
        item = deserialize_message(item, StepAck)
    return item.step, item.participant, item.error


def f64_array(values):
    """array.array('d') of a numpy array / sequence, for float64[] message fields.

    Measured here: an EnvSample of 24 points built from numpy arrays costs ~285 us to construct and ~78 us to
    serialize; from f64_array(...) ~55 us and ~29 us (rclpy's setters convert numpy arrays element-wise)."""
    return array.array('d', np.ascontiguousarray(values, dtype=np.float64).reshape(-1).tobytes())


def time_msg(t_ns):
    """builtin_interfaces/Time of an integer ns sim time (t_ns >= 0)."""
    t_ns = int(t_ns)
    return Time(sec=t_ns // NS_PER_S, nanosec=t_ns % NS_PER_S)


def header(t_ns, frame_id='ecef'):
    """std_msgs/Header stamped with the sim time t_ns."""
    return Header(stamp=time_msg(t_ns), frame_id=frame_id)


def parameters_from_dict(params):
    """rclpy Parameters from a (nested) dict: nested keys become 'a.b'; tuples become lists.

    Values must be bool, int, float, str or non-empty homogeneous lists of them (ROS parameter types)."""
    out = []
    for k, v in flatten_params(params).items():
        if isinstance(v, tuple):
            v = list(v)
        if isinstance(v, list) and not v:
            continue    # an empty list has no ROS type: left unset (declare_list() reads it as [])
        out.append(Parameter(k, value=v))
    return out


def msg_class(type_name):
    """rclpy message class of 'pkg/msg/Name'."""
    import importlib
    try:
        pkg, kind, name = type_name.split('/')
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise ConfigError(f'unknown message type {type_name!r} (expected pkg/msg/Name of an installed '
                          'interface package)') from None


def read_node_config(agent, expected):
    """Declare ``config_file`` on the agent's node and read its participant configuration (class ``expected``,
    ``iac_runtime.participants.config``); a participant (with a ``dt_ns``) then refuses a clock master with
    another macro step."""
    from .participants.config import read_config
    path = agent.declare(CONFIG_PARAM, '', 'participant configuration written by run_sim (<out>/config/<name>.json)')
    if not path:
        raise ConfigError(f'{agent.name}: parameter {CONFIG_PARAM} is required '
                          '(run_sim writes <out>/config/<name>.json)')
    cfg = read_config(path, expected)
    if cfg.name != agent.name:
        raise ConfigError(f'{agent.name}: {path} configures participant {cfg.name!r}, not {agent.name!r}')
    if hasattr(cfg, 'dt_ns'):
        agent.expected_dt_ns = int(cfg.dt_ns)
    return cfg


def config_file_of(parameter_overrides=None, use_global_arguments=True):
    """The ``config_file`` a node is about to be made with, before the node exists (a factory that picks the node
    class from the configuration): from ``parameter_overrides`` (single mode), else from the ``--params-file``
    on the command line (processes mode); '' if neither has it."""
    for p in parameter_overrides or []:
        if isinstance(p, Parameter) and p.name == CONFIG_PARAM:
            return p.value
    if not use_global_arguments:
        return ''
    import yaml
    argv = sys.argv
    for i, a in enumerate(argv):
        if a == '--params-file' and i + 1 < len(argv):
            with open(argv[i + 1], encoding='utf-8') as f:
                d = yaml.safe_load(f) or {}
            for v in d.values():
                p = (v or {}).get('ros__parameters', {})
                if CONFIG_PARAM in p:
                    return p[CONFIG_PARAM]
    return ''


class _Sub:
    """A raw subscription (or, in a composed process, a local sink) with its handler(item).

    item is the CDR bytes (from DDS, or serialized once for a raw local sink) or the message object itself
    (local delivery to a decoding consumer)."""
    __slots__ = ('sub', 'handler', 'msg_type', 'topic', 'raw', 'agent')

    def __init__(self, sub, handler, topic, msg_type, raw, agent):
        self.sub = sub
        self.handler = handler
        self.msg_type = msg_type
        self.topic = topic
        self.raw = raw
        self.agent = agent


class Output:
    """A publisher. In a composed process (single mode) the Runner wires it to the local subscribers of its
    topic: publish() then queues the message object for the decoding ones and the canonical CDR bytes (encoded
    once, ``iac_runtime.cdr.encoder``) for the raw ones (the recorder), and uses DDS only when a subscriber outside
    the process is matched. Do not mutate a message after publishing it, and treat received messages as
    read-only (local consumers share one object).

    ``publish_fields(fields)`` publishes a message given as a field dict without building the rosidl message
    (the node packages' per-step outputs): encoded once to canonical CDR, sent over DDS as these bytes.

    Whether a subscriber outside the process is matched (``remote``) is cached: the Runner refreshes it every
    housekeeping period (50 ms) and when a participant starts, instead of asking rcl on every publish."""
    __slots__ = ('pub', 'topic', 'msg_type', 'local', 'queue', 'remote', 'decoded_only', 'raw_only', '_fenc',
                 '_enc', '_dec')

    def __init__(self, pub, topic, msg_type):
        self.pub, self.topic, self.msg_type = pub, topic, msg_type
        self.local = []
        self.queue = None
        self.remote = True
        self.decoded_only = self.raw_only = False
        self._fenc = self._enc = self._dec = None     # codecs of msg_type (iac_runtime.cdr), made on first use

    def wired(self):
        """The Runner added local sinks: classify them and look for outside subscribers."""
        self.decoded_only = bool(self.local) and not any(s.raw for s in self.local)
        self.raw_only = bool(self.local) and all(s.raw for s in self.local)
        self.refresh()

    def refresh(self):
        if self.local:
            self.remote = self.pub.get_subscription_count() > 0

    def publish(self, msg, data=None):
        """Publish msg; ``data`` (optional) is its canonical CDR serialization, used for local raw sinks.

        Over DDS the object goes through rclpy (its C conversion; measured here: cheaper than this module's encoder
        for sequence-heavy messages such as a 24-point EnvSample, ~19 vs ~32 us; for field dicts use
        publish_fields)."""
        local = self.local
        if not local:
            self.pub.publish(msg)
            return
        q = self.queue
        for sink in local:
            if sink.raw:
                if data is None:
                    enc = self._enc or self._codec('_enc', encoder)
                    data = enc(msg)
                q.append((sink, data))
            else:
                q.append((sink, msg))
        if self.remote:
            self.pub.publish(msg)

    def _codec(self, slot, make):
        c = make(self.msg_type)
        setattr(self, slot, c)
        return c

    def publish_fields(self, fields):
        """Publish the message given as a field dict (``iac_runtime.wire``' ``*_fields``: nested dicts, numbers,
        strings, numpy arrays; missing fields keep their default) without building a rosidl message: it is
        encoded once to canonical CDR (``iac_runtime.cdr.fields_encoder``: the bytes of ``conversions.fill(
        msg_type(), fields)``) and published as these bytes (:meth:`publish_bytes`). Returns the bytes."""
        enc = self._fenc or self._codec('_fenc', fields_encoder)
        data = enc(fields)
        self.publish_bytes(data)
        return data

    def publish_bytes(self, data):
        """Publish a message given as its canonical CDR bytes: over DDS as they are (no rclpy conversion); local
        raw sinks get the bytes, local decoding sinks one message object decoded from them
        (``iac_runtime.cdr.decoder``: the object a subscriber in another process decodes)."""
        local = self.local
        if not local:
            self.pub.publish(data)
            return
        q = self.queue
        obj = None
        for sink in local:
            if sink.raw:
                q.append((sink, data))
            else:
                if obj is None:
                    dec = self._dec or self._codec('_dec', decoder)
                    obj = dec(data)
                q.append((sink, obj))
        if self.remote:
            self.pub.publish(data)

    def publish_light(self, light, make):
        """Control messages in a composed process: when every subscriber is a local decoding one, hand them
        ``light`` (an object with the fields they read, no rosidl message built); else publish make(): the
        message's canonical CDR bytes (:meth:`publish_bytes`) or a message object."""
        if self.decoded_only and not self.remote:
            q = self.queue
            for sink in self.local:
                q.append((sink, light))
        else:
            m = make()
            if isinstance(m, bytes):
                self.publish_bytes(m)
            else:
                self.publish(m)

    def get_subscription_count(self):
        return self.pub.get_subscription_count()


class LightAck:
    """In-process StepAck (see Output.publish_light): the fields parse_ack reads."""
    __slots__ = ('step', 'participant', 'error')

    def __init__(self, step, participant, error=''):
        self.step, self.participant, self.error = step, participant, error


class LightTick:
    """In-process StepTick (see Output.publish_light)."""
    __slots__ = ('step', 't_ns', 'dt_ns', 'last_step')

    def __init__(self, step, t_ns, dt_ns, last_step):
        self.step, self.t_ns, self.dt_ns, self.last_step = step, t_ns, dt_ns, last_step

    @property
    def stamp(self):
        return time_msg(self.t_ns)


_CDR_LE_HEAD = b'\x00\x01\x00\x00'


def clock_cdr(t_ns):
    """Canonical CDR bytes of rosgraph_msgs/Clock(t_ns) (what a DDS reader in another process receives)."""
    return CanonicalBytes(_CDR_LE_HEAD + _STAMP_LE.pack(t_ns // NS_PER_S, t_ns % NS_PER_S))


def tick_cdr(step, t_ns, dt_ns, last_step):
    """Canonical CDR bytes of StepTick(stamp = t_ns, step, t_ns, dt_ns, last_step) (the layout parse_tick reads)."""
    return CanonicalBytes(_CDR_LE_HEAD + _TICK_LE.pack(t_ns // NS_PER_S, t_ns % NS_PER_S, step, t_ns, dt_ns,
                                                       last_step))


class _AckEncoder:
    """Canonical CDR bytes of a participant's StepAck(stamp, step, participant, error=''): the stamp and step
    are at fixed offsets (4..20), the rest is the same every step (encoded once by ``iac_runtime.cdr``)."""
    __slots__ = ('tail',)

    def __init__(self, participant):
        self.tail = fields_encoder(StepAck)({'participant': participant})[4 + _ACK_STEP.size:]

    def __call__(self, step, t_ns):
        return CanonicalBytes(b''.join((_CDR_LE_HEAD, _ACK_STEP.pack(t_ns // NS_PER_S, t_ns % NS_PER_S, step),
                                        self.tail)))


def as_msg(item, msg_type):
    """The message object of a handler item (bytes are decoded with ``iac_runtime.cdr.decoder``: the same object
    rclpy's deserialize_message builds, 2-3x faster)."""
    if isinstance(item, (bytes, bytearray, memoryview)):
        return decoder(msg_type)(item)
    return item


def stamp_of(item):
    """Sim time [ns] of a handler item: its Header / Time stamp (first field)."""
    if isinstance(item, (bytes, bytearray, memoryview)):
        return stamp_ns(item)
    try:
        st = item.header.stamp
    except AttributeError:
        st = item.stamp if hasattr(item, 'stamp') else item.clock
    return st.sec * NS_PER_S + st.nanosec


class Agent:
    """Something the Runner drives: an rclpy node, its raw subscriptions with byte handlers, periodic work."""

    def __init__(self, name, *, context=None, parameter_overrides=None, use_global_arguments=True):
        if is_local(context):      # batch mode: no DDS, no rclpy context (iac_runtime.localnode)
            self.node = LocalNode(name, context, parameter_overrides)
        else:
            self.node = Node(name, context=context, parameter_overrides=parameter_overrides,
                             use_global_arguments=use_global_arguments, start_parameter_services=False,
                             enable_rosout=False)
        self.name = self.node.get_name()
        self.context = self.node.context
        self._subs = []            # DDS subscriptions
        self._local_subs = []      # subscriptions served in-process (wired by the Runner)
        self._all_outputs = []
        self._services = []
        self.done = False
        self.exit_code = 0
        self.final_message = ''
        self.stats = {}
        self.wake_at = None        # monotonic time the agent wants poll() at, set between polls (paced ticks)

    # -- endpoints ------------------------------------------------------------------------------------------
    def _raw_subscription(self, topic, msg_type, handler, qos, raw=True):
        """Subscribe with handler(item). raw=True: item is always the CDR bytes (always over DDS).
        raw=False: in a composed process the Runner may deliver in-process, item is then the message object:
        the handler must accept both (``as_msg(item, type)``, ``stamp_of(item)``)."""
        sub = self.node.create_subscription(msg_type, topic, _noop, qos, raw=True)
        self._subs.append(_Sub(sub, handler, topic, msg_type, raw, self))
        _SUBS_VERSION[0] += 1
        return sub

    def _publisher(self, msg_type, topic, qos):
        out = Output(self.node.create_publisher(msg_type, topic, qos), topic, msg_type)
        self._all_outputs.append(out)
        return out

    def add_service(self, srv_type, name, handler):
        """A service served by the runner's wait set: handler(request) -> response."""
        srv = self.node.create_service(srv_type, name, _noop)
        self._services.append((srv, handler))
        return srv

    def declare(self, name, default, description='', *, lo=None, hi=None, read_only=True):
        """Declare a parameter with a descriptor (ranges for numbers) and return its validated value."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
        d = ParameterDescriptor(description=description, read_only=read_only)
        if lo is not None or hi is not None:
            if isinstance(default, int) and not isinstance(default, bool):
                d.integer_range = [IntegerRange(from_value=int(lo if lo is not None else -2**63),
                                                to_value=int(hi if hi is not None else 2**63 - 1), step=0)]
            else:
                d.floating_point_range = [FloatingPointRange(from_value=float(lo if lo is not None else -1e308),
                                                             to_value=float(hi if hi is not None else 1e308),
                                                             step=0.0)]
        try:
            value = self.node.declare_parameter(name, default, d).value
        except Exception as exc:  # rclpy raises InvalidParameterValueException etc.: name the parameter
            given = getattr(self.node, '_parameter_overrides', {}).get(name)
            given = given.value if given is not None else None
            if lo is not None or hi is not None:
                raise ConfigError(f'{self.name}: parameter {name} = {given!r} outside the allowed range '
                                  f'[{lo}, {hi}]') from None
            raise ConfigError(f'{self.name}: parameter {name} = {given!r}: {str(exc).splitlines()[0]}') from None
        if lo is not None and value < lo or hi is not None and value > hi:
            raise ConfigError(f'{self.name}: parameter {name} = {value!r} outside [{lo}, {hi}]')
        return value

    def declare_list(self, name, ptype, description=''):
        """Declare an array parameter by type (rclpy.parameter.Parameter.Type.STRING_ARRAY, ...); unset -> []."""
        from rcl_interfaces.msg import ParameterDescriptor
        self.node.declare_parameter(name, ptype, ParameterDescriptor(description=description, read_only=True))
        try:
            return list(self.node.get_parameter(name).value or [])
        except Exception:  # noqa: BLE001 -- declared without a value
            return []

    # -- hooks for the runner ---------------------------------------------------------------------------
    def poll(self, now):
        """Periodic work (monotonic time now [s]); return the next time it wants to run (or None)."""
        return None

    def request_stop(self, reason):
        """A signal arrived: stop cleanly."""
        self.finish(0, reason)

    def finish(self, exit_code, message):
        if not self.done:
            self.done = True
            self.exit_code = exit_code
            self.final_message = message
            self.on_close()

    def on_close(self):
        """Release resources (called once, when the agent finishes for any reason)."""

    def destroy(self):
        try:
            self.node.destroy_node()
        except Exception:  # noqa: BLE001 -- best effort at shutdown
            pass


def _noop(*_):
    return None


class _Input:
    __slots__ = ('topic', 'msg_type', 'key', 'gated', 'raw', 'buffer', 'latest', 'latest_obj', 'sub')

    def __init__(self, topic, msg_type, key, gated, raw):
        self.topic, self.msg_type, self.key, self.gated, self.raw = topic, msg_type, key, gated, raw
        self.buffer = {}
        self.latest = None
        self.latest_obj = None
        self.sub = None

    def decode(self, item):
        return item if self.raw else as_msg(item, self.msg_type)


class Participant(Agent):
    """Base class of a lock-stepped node. Subclasses override on_start / on_tick / on_step / on_finish."""

    def __init__(self, name, *, context=None, parameter_overrides=None, use_global_arguments=True):
        super().__init__(name, context=context, parameter_overrides=parameter_overrides,
                         use_global_arguments=use_global_arguments)
        self.nonce = random.SystemRandom().getrandbits(63)
        self.dt_ns = None
        self.expected_dt_ns = None   # the macro step this participant was configured for (read_node_config)
        self.last_step = None
        self.started = False
        self.ack_enabled = True  # False: process steps but never acknowledge (tests of the master's timeout)
        self._failed = False     # a hook raised: ignore further ticks/inputs, wait for the final status
        self._ready = False
        self._inputs = []
        self._n_gated = 0        # number of gated inputs
        self._arrived = {}       # stamp -> number of gated inputs buffered for it (each at most once)
        self._outputs = {}       # topic -> publisher
        self._current = None     # (k, t_ns) of the pending step
        self._last_done = -1
        self._next_register = 0.0
        self._t_first_tick = None
        self._end_request = None   # (reason, sent) of request_end()
        self.tickless = False      # set by prepare()
        self._cpu_first_tick = None
        self._tick_sub = None    # created by prepare() if this participant needs the tick (see needs_tick)
        self._raw_subscription(T.REGISTER_ACK, RegisterAck, self._on_register_ack_bytes, Q.QOS_CONTROL, raw=False)
        self._raw_subscription(T.STATUS, RunStatus, self._on_status_bytes, Q.QOS_LATCHED, raw=False)
        self._ack_pub = self._publisher(StepAck, T.ACK, Q.QOS_CONTROL)
        self._ack_cdr = _AckEncoder(self.name)
        self._register_pub = self._publisher(Register, T.REGISTER, Q.QOS_CONTROL)
        self._control_outputs = {T.ACK: self._ack_pub, T.REGISTER: self._register_pub}

    #: Does this participant subscribe to /sim/tick? None (default): only if it overrides ``on_tick`` or has no
    #: gated input. A participant without on_tick whose gated inputs all carry step k (env, sensors, recorder)
    #: starts step k when the first of them arrives -- its inputs define the step, the tick would be one more
    #: DDS delivery per step for nothing (docs/architecture.md, "Lock-step protocol details").
    needs_tick = None

    def prepare(self):
        """Called once by the Runner before it builds its wait set (after __init__ declared every input)."""
        if self._tick_sub is not None:
            return
        need = self.needs_tick
        if need is None:
            need = type(self).on_tick is not Participant.on_tick or not any(i.gated for i in self._inputs)
        self.tickless = not need
        if need:
            self._tick_sub = self._raw_subscription(T.TICK, StepTick, self._on_tick_bytes, Q.QOS_CONTROL, raw=False)

    # -- declaration API --------------------------------------------------------------------------------
    def add_input(self, topic, msg_type, key=None, *, gated=True, raw=False, qos=None):
        """Subscribe to ``topic``. gated=True: step k waits for exactly one message stamped t_k on it
        (``inputs[key]`` in on_step). gated=False: the latest message received (or None) is passed as is
        (free-running sources such as an external guidance node). raw=True: pass the CDR bytes."""
        if self.started:
            raise StateError(f'{self.name}: add_input({topic!r}) after the run started')
        inp = _Input(topic, msg_type, key or topic, gated, raw)
        inp.sub = self._raw_subscription(topic, msg_type, lambda b, i=inp: self._on_input_bytes(i, b),
                                         qos or Q.QOS_STEP, raw=raw)
        self._inputs.append(inp)
        self._n_gated += bool(gated)
        return inp.key

    def add_ports(self, ports):
        """Subscribe and publish what ``ports`` (``iac_runtime.ports.Ports``, the participant kind's declaration)
        lists: each input under its ``InputKey``; returns {OutputPort: Output}."""
        for p in ports.inputs:
            self.add_input(p.topic, msg_class(p.type), p.key, gated=p.gated)
        return {p: self.add_output(p.topic, msg_class(p.type)) for p in ports.outputs}

    def add_output(self, topic, msg_type, qos=None):
        """Create the publisher of an output topic; returns an :class:`Output` (``.publish(msg)``)."""
        if topic in self._outputs:
            raise ConfigError(f'{self.name}: output {topic} declared twice')
        pub = self._publisher(msg_type, topic, qos or Q.QOS_STEP)
        self._outputs[topic] = pub
        return pub

    # -- hooks ------------------------------------------------------------------------------------------
    def on_start(self, dt_ns, last_step):
        """Called once before the first tick with the run's macro step and final step index."""

    def on_tick(self, k, t_ns):
        """Step k begins (t_k = t_ns): publish what is known at t_k (e.g. the state)."""

    def on_step(self, k, t_ns, inputs):
        """Every gated input stamped t_k has arrived (inputs: key -> message). Advance to t_k+1 unless
        ``self.is_last_step(k)`` and publish the step's results; the base class acks k afterwards."""

    def on_finish(self, state, message):
        """The run ended (RunStatus state DONE / FAILED / STOPPED, or a signal)."""

    def request_end(self, reason):
        """End the run normally after the next step (e.g. ground impact): the ack of the current step carries
        ``END_PREFIX + reason``; the clock master makes step k+1 the final one (its tick carries last_step = k+1,
        everybody publishes the t_k+1 outputs and nothing integrates further) and ends DONE with the reason."""
        if self._end_request is None:
            self._end_request = [str(reason).splitlines()[0][:400] if str(reason) else 'end requested', False]

    def is_last_step(self, k):
        return self.last_step is not None and k >= self.last_step

    # -- internals --------------------------------------------------------------------------------------
    def _endpoint_counts(self):
        ins = [s.topic for s in self._subs]
        in_counts = [s.sub.get_publisher_count() for s in self._subs]
        outs = list(self._control_outputs) + list(self._outputs)
        pubs = list(self._control_outputs.values()) + list(self._outputs.values())
        return ins, in_counts, outs, [p.get_subscription_count() for p in pubs]

    def poll(self, now):
        if self.done or self._ready:
            return None
        if now >= self._next_register:
            ins, in_counts, outs, out_counts = self._endpoint_counts()
            self._register_pub.publish(Register(participant=self.name, nonce=self.nonce, pid=os.getpid(),
                                                inputs=ins, input_publishers=in_counts, outputs=outs,
                                                output_subscribers=out_counts))
            self._next_register = now + REGISTER_PERIOD_S
        return self._next_register

    def _start(self, dt_ns, last_step):
        if not self.started:
            if self.expected_dt_ns is not None and int(dt_ns) != self.expected_dt_ns:
                reason = (f'macro step mismatch: {self.name} is configured for {self.expected_dt_ns} ns, the clock '
                          f'master runs {int(dt_ns)} ns')
                self._failed = True
                self._ack_pub.publish(StepAck(step=0, participant=self.name, error=reason))
                raise ParticipantFailed(f'{self.name}: {reason}')
            self.dt_ns, self.last_step = int(dt_ns), int(last_step)
            self.started = True
            for o in self._all_outputs:
                o.refresh()
            self.on_start(self.dt_ns, self.last_step)
            if self.tickless:
                self._next_tickless()

    def _next_tickless(self):
        """Tickless: begin step last_done + 1 if one of its inputs is here (and run it once all are)."""
        while self._current is None and not self._failed and not self.done:
            k = self._last_done + 1
            if self.last_step is not None and k > self.last_step:
                return
            t = k * self.dt_ns
            if not any(t in i.buffer for i in self._inputs if i.gated):
                return
            self._begin_step(k, t)
            self._try_step()

    def _begin_step(self, k, t_ns):
        self._ready = True
        if self._t_first_tick is None:
            self._t_first_tick = time.perf_counter()
            self._cpu_first_tick = time.process_time()
            self._thread_first_tick = time.thread_time()
        self._current = (k, t_ns)

    def _on_register_ack_bytes(self, buf):
        msg = as_msg(buf, RegisterAck)
        if msg.participant != self.name or msg.nonce != self.nonce:
            return
        if not msg.accepted:
            raise ParticipantFailed(f'{self.name}: registration refused by the clock master: {msg.message}')
        if msg.ready:
            self._ready = True
            self._start(msg.dt_ns, msg.last_step)

    def _on_status_bytes(self, buf):
        msg = as_msg(buf, RunStatus)
        if msg.state in (RunStatus.DONE, RunStatus.FAILED, RunStatus.STOPPED):
            self._finish_run(msg.state, msg.message)

    def _finish_run(self, state, message):
        if self.done:
            return
        if state == RunStatus.DONE and not self.stats:
            self._record_stats()      # the run was shortened (request_end) and this participant is tickless
        if self._current is None and self.tickless and self.started and state != RunStatus.DONE:
            k = self._last_done + 1
            if self.last_step is None or k <= self.last_step:
                print(f'{self.name}: run ended before step {k} began, no input of it arrived '
                      f'({", ".join(i.topic for i in self._inputs if i.gated)})', file=sys.stderr, flush=True)
        if self._current is not None and state != RunStatus.DONE:
            k, t = self._current
            missing = [i.topic for i in self._inputs if i.gated and t not in i.buffer]
            if missing:   # diagnostics for the node's log: what this participant was still waiting for
                print(f'{self.name}: run ended during step {k}, still waiting for: {", ".join(missing)}',
                      file=sys.stderr, flush=True)
        try:
            self.on_finish(state, message)
        finally:
            self.finish(0, message)
            try:
                self._ack_pub.publish(StepAck(step=GOODBYE_STEP, participant=self.name))
            except Exception:  # noqa: BLE001 -- context already shut down
                pass

    def request_stop(self, reason):
        self._finish_run(RunStatus.STOPPED, reason)

    def _on_tick_bytes(self, buf):
        if self.done or self._failed:
            return
        k, t_ns, dt_ns, last_step = parse_tick(buf)
        if k <= self._last_done or (self._current is not None and self._current[0] == k):
            return  # duplicate
        if self._current is not None:
            raise ParticipantFailed(f'{self.name}: tick {k} while step {self._current[0]} is still pending')
        self._ready = True
        self._start(dt_ns, last_step)
        if last_step != self.last_step:    # the master shortened the run (a participant's request_end)
            self.last_step = int(last_step)
        self._begin_step(k, t_ns)
        self._guard(self.on_tick, k, t_ns)
        self._try_step()

    def _on_input_bytes(self, inp, buf):
        if self._failed:
            return
        if not inp.gated:
            inp.latest = buf
            inp.latest_obj = None
            return
        t = stamp_of(buf)
        if t in inp.buffer:
            raise ParticipantFailed(f'{self.name}: two messages on {inp.topic} stamped {t} ns '
                                    '(a gated input carries exactly one message per step)')
        if self._current is None and self.dt_ns and t <= self._last_done * self.dt_ns:
            raise ParticipantFailed(f'{self.name}: message on {inp.topic} for the finished step at {t} ns')
        inp.buffer[t] = buf
        arrived = self._arrived
        arrived[t] = arrived.get(t, 0) + 1
        cur = self._current
        if cur is not None:
            if cur[1] == t:
                self._try_step()
        elif self.tickless and self.started:
            self._next_tickless()

    def _try_step(self):
        k, t = self._current
        if self._n_gated and self._arrived.get(t, 0) < self._n_gated:
            return                       # not every gated input stamped t is here yet
        self._arrived.pop(t, None)
        inputs = {}
        for inp in self._inputs:
            if inp.gated:
                inputs[inp.key] = inp.decode(inp.buffer.pop(t))
            else:
                if inp.latest is not None and inp.latest_obj is None:
                    inp.latest_obj = inp.decode(inp.latest)
                inputs[inp.key] = inp.latest_obj
        self._guard(self.on_step, k, t, inputs)
        self._current = None
        self._last_done = k
        if self.ack_enabled:
            er = self._end_request
            if er is not None and not er[1]:
                er[1] = True
                self._ack_pub.publish(StepAck(stamp=time_msg(t), step=k, participant=self.name,
                                              error=END_PREFIX + er[0]))
            else:
                self._ack_pub.publish_light(LightAck(k, self.name), lambda: self._ack_cdr(k, t))
        if self.is_last_step(k):
            self._record_stats()
        elif self.tickless:
            self._next_tickless()

    def _record_stats(self):
        if self._t_first_tick is not None:
            self.stats = {'steps': self._last_done + 1, 'wall_s': time.perf_counter() - self._t_first_tick,
                          'cpu_s': time.process_time() - self._cpu_first_tick,
                          'cpu_main_thread_s': time.thread_time() - self._thread_first_tick}

    def _guard(self, fn, k, *args):
        try:
            fn(k, *args)
        except Exception as exc:
            self._failed = True
            reason = f'{type(exc).__name__}: {exc}'.splitlines()[0]
            self._ack_pub.publish(StepAck(stamp=time_msg(k * (self.dt_ns or 0)), step=k, participant=self.name,
                                          error=reason[:500]))
            raise ParticipantFailed(f'{self.name} failed at step {k}: {reason}') from exc


class Runner:
    """Drives agents with one reused raw wait set (one process). ``run()`` returns when every agent is done.

    Agents composed in one process exchange messages in-process: every subscription whose topic is published
    by an agent of this runner is removed from DDS and served from a FIFO queue (decoding subscribers get the
    object, raw ones the bytes serialized once; no DDS round trip, no re-entrancy: a publish only queues).
    Topics without a local publisher (all of them in processes mode) go through DDS."""

    def __init__(self, agents, context=None, local_delivery=True):
        self.agents = list(agents)
        if not self.agents:
            raise ConfigError('Runner needs at least one agent')
        self.context = context or self.agents[0].context
        self.stop_reason = None
        self._stop_sent = False
        self.queue = deque()
        self._wired = []
        for a in self.agents:
            prep = getattr(a, 'prepare', None)
            if prep is not None:
                prep()
        # Started by run_sim: stop when it disappears (no orphans even if run_sim is SIGKILLed).
        self._parent_pid = int(os.environ.get('IAC_PARENT_PID', '0') or 0)
        if local_delivery and len(self.agents) > 1:
            self._wire_local()
        self._build()

    def _wire_local(self):
        outs = {}
        for a in self.agents:
            for o in a._all_outputs:
                outs.setdefault(o.topic, []).append(o)
        for a in self.agents:
            keep = []
            for s in a._subs:
                producers = outs.get(s.topic)
                if not producers:
                    keep.append(s)
                    continue
                for o in producers:
                    if o.msg_type is not s.msg_type:
                        raise ConfigError(f'topic {s.topic}: {a.name} subscribes {s.msg_type.__name__} but a '
                                          f'local publisher has {o.msg_type.__name__}')
                    o.local.append(s)
                    o.queue = self.queue
                a.node.destroy_subscription(s.sub)
                s.sub = None
                a._local_subs.append(s)
            a._subs = keep
        self._wired = [o for os_ in outs.values() for o in os_ if o.local]
        for o in self._wired:
            o.wired()

    def _build(self):
        self._subs = [s for a in self.agents for s in a._subs]
        self._srvs = [s for a in self.agents for s in a._services]
        if is_local(self.context):
            # batch mode: only in-process delivery; a subscription no local agent publishes never receives
            self._subs, self._srvs, self._by_ptr, self._srv_by_ptr, self._ws = [], [], {}, {}, None
            return
        self._by_ptr = {s.sub.handle.pointer: s for s in self._subs}
        self._srv_by_ptr = {srv.handle.pointer: (srv, h) for srv, h in self._srvs}
        self._ws = _rclpy.WaitSet(len(self._subs), 0, 0, 0, len(self._srvs), 0, self.context.handle)

    def request_stop(self, reason):
        """Thread/signal-safe: the loop stops its agents at the next wake-up (<= 50 ms)."""
        self.stop_reason = reason

    def run(self, deadline=None):
        """Loop until every agent is done (or until the monotonic time deadline)."""
        ws = self._ws
        queue = self.queue
        handles = [s.sub.handle for s in self._subs]
        srv_handles = [srv.handle for srv, _ in self._srvs]
        by_ptr, srv_by_ptr = self._by_ptr, self._srv_by_ptr
        next_poll = 0.0
        agents = self.agents
        monotonic = time.monotonic
        version = _SUBS_VERSION[0]
        popleft = queue.popleft
        wired = self._wired
        while True:
            # In-process deliveries; bounded, so that housekeeping (signals, timeouts, the parent check) also
            # runs during a long single-process run, whose queue never empties before the end.
            n = _QUEUE_BATCH
            while queue and n:
                sink, item = popleft()
                if not sink.agent.done:
                    sink.handler(item)
                n -= 1
            now = monotonic()
            if deadline is not None and now > deadline:
                return
            if self.stop_reason is not None and not self._stop_sent:
                self._stop_sent = True          # once: agents may linger (the master waits for goodbyes)
                for a in agents:
                    if not a.done:
                        a.request_stop(self.stop_reason)
                continue
            if now >= next_poll:
                live = [a for a in agents if not a.done]
                if not live:
                    return
                if self._parent_pid and os.getppid() != self._parent_pid:
                    self.request_stop(f'parent process {self._parent_pid} exited')
                nxt = now + _HOUSEKEEPING_S
                for o in wired:
                    o.refresh()
                for a in live:
                    d = a.poll(now)
                    if d is not None and d < nxt:
                        nxt = d
                next_poll = nxt
                if queue:
                    continue
            elif all(a.done for a in agents):
                return
            for a in agents:                    # a deadline set since the last poll (the master's paced tick)
                w = a.wake_at
                if w is not None and w < next_poll:
                    next_poll = w
            if _SUBS_VERSION[0] != version:     # an agent created or destroyed a subscription: rebuild
                self._build()
                return self.run(deadline)
            if not handles and not srv_handles:
                if not queue:
                    time.sleep(max(0.0, min(next_poll - monotonic(), _HOUSEKEEPING_S)))
                continue
            ws.clear_entities()
            for h in handles:
                ws.add_subscription(h)
            for h in srv_handles:
                ws.add_service(h)
            timeout = 0 if queue else next_poll - monotonic()
            ws.wait(int(timeout * 1e9) if timeout > 0 else 0)
            for ptr in ws.get_ready_entities('subscription'):
                s = by_ptr[ptr]
                take = s.sub.handle.take_message
                while True:
                    got = take(s.msg_type, True)
                    if got is None:
                        break
                    s.handler(got[0])
            if srv_handles:
                for ptr in ws.get_ready_entities('service'):
                    srv, handler = srv_by_ptr[ptr]
                    req = srv.handle.service_take_request(srv.srv_type.Request)
                    if req is not None and req[0] is not None:
                        srv.handle.service_send_response(handler(req[0]), req[1])


def run_agents(agents, *, install_signals=True):
    """Run agents in this process until all are done; SIGINT/SIGTERM stop them cleanly.

    Returns the first non-zero exit code of an agent (or 0). An exception in an agent (e.g.
    ParticipantFailed) stops every other agent of the process with that reason and is re-raised."""
    runner = Runner(agents)
    old = {}
    if install_signals:
        def handler(signum, _frame):
            runner.request_stop(f'stopped by {signal.Signals(signum).name}')
        for sig in (signal.SIGINT, signal.SIGTERM):
            old[sig] = signal.signal(sig, handler)
    try:
        try:
            runner.run()
        except ParticipantFailed:
            # The failing participant has sent its error ack; keep serving (<= FAIL_LINGER_S) until the master's
            # FAILED status arrives, so the failure is recorded and reaches everybody before this process exits.
            try:
                runner.run(deadline=time.monotonic() + FAIL_LINGER_S)
            except Exception:  # noqa: BLE001 -- the first failure is the one reported
                pass
            raise
    except BaseException as exc:
        for a in agents:
            if not a.done:
                try:
                    if isinstance(a, Participant):
                        a._finish_run(RunStatus.FAILED, str(exc))
                    else:
                        a.request_stop(str(exc))
                except Exception:  # noqa: BLE001 -- closing the others must not mask the cause
                    pass
        raise
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    _write_stats(agents)
    return next((a.exit_code for a in agents if a.exit_code), 0)


def _write_stats(agents):
    """If IAC_STATS_DIR is set, write each agent's run statistics (<dir>/<name>.json) for bench/run_sim."""
    d = os.environ.get('IAC_STATS_DIR')
    if not d:
        return
    import json
    os.makedirs(d, exist_ok=True)
    for a in agents:
        if a.stats:
            with open(os.path.join(d, f'{a.name}.json'), 'w') as f:
                json.dump(dict(a.stats, pid=os.getpid()), f)


def participant_main(factory, argv=None):
    """``main()`` of a node module: init rclpy from argv (``--ros-args ...``), build the agent with
    ``factory()``, run it, and return the process exit code (1 with a one-line reason on failure)."""
    argv = list(sys.argv if argv is None else argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    agent = None
    prof_dir = os.environ.get('IAC_PROFILE_DIR')   # developer aid: cProfile each process into this directory
    prof = None
    if prof_dir:
        import cProfile
        prof = cProfile.Profile(time.thread_time)   # the main thread's CPU, after imports and construction
    try:
        agent = factory()
        if prof is not None:
            prof.enable()
        return run_agents([agent])
    except Exception as exc:  # one line on stderr, non-zero exit: run_sim names the node
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if agent is not None and not msg.startswith(agent.name):
            msg = f'{agent.name}: {msg}'
        print(f'error: {msg}', file=sys.stderr, flush=True)
        return 1
    finally:
        if prof is not None:
            prof.disable()
            os.makedirs(prof_dir, exist_ok=True)
            prof.dump_stats(os.path.join(prof_dir, f'{agent.name if agent else os.getpid()}.prof'))
        if agent is not None:
            agent.destroy()
        try:
            rclpy.shutdown()
        except Exception:  # noqa: BLE001
            pass
