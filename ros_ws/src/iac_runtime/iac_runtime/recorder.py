"""The recorder participant: writes every topic of the run to a rosbag2 bag with rosbags.

* Raw subscriptions: the CDR bytes are written as received -- no decode/re-encode; only the alignment padding
  is made canonical (``iac_runtime.cdr.canonical``: padding bytes zero, length padded to 4 as on the wire), because
  its content depends on who serialized the message (rclpy leaves heap garbage there; Fast DDS delivers
  in-process payloads unpadded). The bag time of a message is its header stamp (the sim time t_k).
* Lock-stepped: every per-step topic is a gated input; step k is acknowledged only after all of step k's
  messages are written -- the clock master cannot advance past an unrecorded step, nothing is lost.
  Ungated topics (``/sim/status`` and topics declared ``per_step=0``) are written as they arrive.
* Self-describing: every connection stores the full message definition (custom ``iac_interfaces`` types
  registered in the typestore from their ``.msg`` text), so ``rosbags`` alone decodes the bag
  (``rosbags.highlevel.AnyReader`` builds its types from the bag). The scenario YAML and the software version
  go in as ``/sim/scenario`` and ``/sim/version`` (std_msgs/String at t = 0) and in the bag metadata
  (``custom_data``: iac.scenario_name, iac.software_version, iac.mode).
* Always finalized: on the run's final status (DONE / FAILED / STOPPED), on SIGINT/SIGTERM and when the
  process fails, the writer is closed (MCAP summary / SQLite metadata written).
* Crash tolerant (``iac_runtime.bag_writer``): step k is flushed to the file before it is acknowledged, so after a
  SIGKILL of the recorder the file holds every acknowledged step; run_sim then completes the bag
  (``iac_runtime.bag_repair.recover``). Bag metadata as rosbag2 Jazzy writes it (offered QoS, type hashes, ros_distro).

Parameter: ``config_file``, its :class:`~iac_runtime.participants.config.RecorderConfig` (bag_path: must not exist;
storage; topics: ``RecordedTopic``s; scenario_file; scenario_name; software_version; mode; markers_every_n_steps;
record_clock: /clock as a per-step topic), written by the supervisor from the run plan.
"""
import os
from pathlib import Path

from rosgraph_msgs.msg import Clock

from iac_core.config import Storage
from iac_core.errors import ConfigError
from iac_interfaces.msg import RunStatus

from iac_analysis.typestore import make_typestore

from . import qos as Q
from . import topics as T
from .bag_writer import BagWriter, graph_lookup
from .cdr import canonical, decoder, encoder
from .markers import MARKER_TOPIC, LocalTangentPlane, marker_array_cdr, markers_from_messages
from .lockstep import Participant, msg_class, participant_main, read_node_config, stamp_of
from .participants.config import RecordedTopic, RecorderConfig


class Recorder(Participant):
    _open = False

    def __init__(self, name='recorder', **kw):
        super().__init__(name, **kw)
        self._early_events = []   # (connection, bytes, publisher) of events before the members were known
        cfg = self.config = read_node_config(self, RecorderConfig)
        self.bag_path = cfg.bag_path
        self.markers_every = cfg.markers_every_n_steps
        if not self.bag_path:
            raise ConfigError(f'{self.name}: bag_path must be a directory path, got ""')
        if os.path.exists(self.bag_path):
            raise ConfigError(f'{self.name}: bag_path {self.bag_path} exists already; choose a new directory')
        specs = list(cfg.topics)
        if cfg.record_clock and T.CLOCK not in [s.topic for s in specs]:
            specs.insert(0, RecordedTopic(T.CLOCK, 'rosgraph_msgs/msg/Clock', True))
        if len({s.topic for s in specs}) != len(specs):
            raise ConfigError(f'{self.name}: a topic is listed twice in topics: {[s.topic for s in cfg.topics]}')

        self.typestore = make_typestore()
        # crash-tolerant writer, rosbag2 Jazzy metadata (offered QoS and type hashes from the graph): bag_writer
        self.writer = BagWriter(self.bag_path, storage=Storage(cfg.storage).value, offered=graph_lookup(self.node))
        self.writer.open()
        self._open = True
        self.n_written = 0
        self._conns = {}
        self._classes = {T.STATUS: RunStatus}
        for topic, type_name, per_step, checked in ((t.topic, t.type, t.per_step, t.checked) for t in specs):
            cls = Clock if type_name == 'rosgraph_msgs/msg/Clock' else msg_class(type_name)
            self._classes[topic] = cls
            self._conns[topic] = self.writer.add_connection(topic, type_name, typestore=self.typestore)
            if per_step:     # (an external controller's commands: not from a member, not checked)
                self.add_input(topic, cls, topic, raw=True, checked=checked)
            else:
                # events: only a member's (run identity), unless a free-running source (not registered) sends them
                write = self._write_member if checked else self._write_now
                self._raw_subscription(topic, cls, lambda b, c=self._conns[topic], w=write: w(c, b),
                                       Q.QOS_STEP_IN, raw=True)
        self._status_conn = self.writer.add_connection(T.STATUS, 'iac_interfaces/msg/RunStatus',
                                                       typestore=self.typestore)
        self._state_topics = [t.topic for t in specs if t.per_step and t.type == 'iac_interfaces/msg/VehicleState']
        self._cable_topics = [t.topic for t in specs if t.per_step and t.type == 'iac_interfaces/msg/CableState']
        self._ltp = None
        self._marker_conn = None
        if self.markers_every and self._state_topics:
            self._marker_conn = self.writer.add_connection(MARKER_TOPIC, 'visualization_msgs/msg/MarkerArray',
                                                           typestore=self.typestore)
        version = cfg.software_version
        for key, value in (('iac.scenario_name', cfg.scenario_name), ('iac.software_version', version),
                           ('iac.mode', cfg.mode)):
            if value:
                self.writer.set_custom_data(key, value)
        string_t = self.typestore.types['std_msgs/msg/String']
        text = Path(cfg.scenario_file).read_text() if cfg.scenario_file else ''
        for topic, value in ((T.SCENARIO, text), (T.VERSION, version)):
            conn = self.writer.add_connection(topic, 'std_msgs/msg/String', typestore=self.typestore)
            self.writer.write(conn, 0, self.typestore.serialize_cdr(string_t(data=value), 'std_msgs/msg/String'))
        self.writer.flush()

    def on_start(self, dt_ns, last_step):
        self.writer.look_up_offered()     # every publisher is matched now (bag metadata: their QoS and type hash)

    def _write_now(self, conn, item):
        if self._open:
            cls = self._classes[conn.topic]
            data = item if isinstance(item, (bytes, bytearray, memoryview)) else encoder(cls)(item)
            self.writer.write(conn, stamp_of(item), canonical(data, cls))
            self.n_written += 1
            self.writer.flush()      # a status is on disk as soon as it arrived

    def on_step(self, k, t_ns, inputs):
        write, conns = self.writer.write, self._conns
        classes = self._classes
        for topic, buf in inputs.items():
            write(conns[topic], t_ns, canonical(buf, classes[topic]))
        self.n_written += len(inputs)
        if self._marker_conn is not None and k % self.markers_every == 0:
            self._write_markers(t_ns, inputs)
        self.writer.flush()          # step k is on disk (survives a kill of this process) before it is acknowledged

    def _write_markers(self, t_ns, inputs):
        """/viz/markers of step k from the step's states (a deterministic function of the recorded bytes); the
        local ENU frame (``iac_runtime.markers.FRAME_ID``) is fixed at the first vehicle's position of step 0."""
        states = [decoder(self._classes[t])(inputs[t]) for t in self._state_topics]
        cable = (decoder(self._classes[self._cable_topics[0]])(inputs[self._cable_topics[0]])
                 if self._cable_topics else None)
        if self._ltp is None:
            p = states[0].position_ecef
            self._ltp = LocalTangentPlane.at((p.x, p.y, p.z))
        self.writer.write(self._marker_conn, t_ns, marker_array_cdr(markers_from_messages(self._ltp, states, cable),
                                                                    t_ns))
        self.n_written += 1

    def _write_member(self, conn, item):
        if self._sender is not None and self._members is None and not self.started:
            # an event before the run's members are known: held (on a shared domain another run may already be
            # stepping, and its events must not land in this bag), written or dropped once they are
            self._early_events.append((conn, item, self._sender))
            return
        if self._sender is None or self._from_member(conn.topic):
            self._write_now(conn, item)

    def _replay_early(self):
        super()._replay_early()
        early, self._early_events = self._early_events, []
        for conn, item, sender in early:
            self._sender = sender
            self._write_member(conn, item)
        self._sender = None

    def _on_status_bytes(self, buf):
        msg = self._status_of_run(buf)        # only this run's master's status is recorded (run identity)
        if msg is None:
            return
        self._write_now(self._status_conn, buf)
        if msg.state in (RunStatus.DONE, RunStatus.FAILED, RunStatus.STOPPED):
            self._finish_run(msg.state, msg.message)

    def on_close(self):
        if self._open:
            self._open = False
            self.writer.close()


def make_participant(name=None, parameter_overrides=None, context=None, use_global_arguments=True):
    return Recorder(name or 'recorder', context=context, parameter_overrides=parameter_overrides,
                    use_global_arguments=use_global_arguments)


def main(argv=None):
    return participant_main(make_participant, argv)


if __name__ == '__main__':
    raise SystemExit(main())
