#!/usr/bin/env python3
"""Replay a recorded run: republish a bag's topics, with /clock, for RViz, Foxglove or a user's own nodes.

    .venv/bin/python scripts/play_bag.py <bag> [--rate R] [--loop] [--domain-id N] [--topics T ...]
                                         [--no-markers] [--no-clock] [--wait-for-subscriber TOPIC]

* Messages are published as the serialized CDR bytes stored in the bag (rclpy ``Publisher.publish(bytes)``:
  no decoding), in bag-time order, paced so that ``bag time / rate`` follows the wall clock (``--rate 0``: as
  fast as possible). Bag time is the run's sim time, so ``/clock`` follows it and tools with
  ``use_sim_time:=true`` replay the maneuver.
* ``/clock``: the bag's own ``/clock`` messages if it has them; otherwise one ``rosgraph_msgs/Clock`` is
  published before every new bag time (``--no-clock`` disables both).
* ``/viz/markers`` (visualization_msgs/MarkerArray in the ENU frame ``iac_ltp_enu``; see iac_runtime.markers):
  replayed if recorded; if the bag has none, built on the fly from ``/<v>/state`` and ``/cable/state``
  (``--no-markers`` disables that).
* Latched topics (``/sim/scenario``, ``/sim/version``, ``/sim/status``) are published transient-local so a tool
  started later still gets them.
* A topic whose message type is not importable here (its package not installed) is skipped with a warning.
* Ctrl-C stops cleanly (exit code 130). DDS traffic stays on the loopback interface
  (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST). A missing/corrupt bag: one line on stderr, exit code 2.
"""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'   # house rule: DDS discovery stays on loopback

import math  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))   # cli.py beside this script
from cli import EXIT_BAD_INPUT, OneLineParser  # noqa: E402

EXIT_INTERRUPTED = 130
LATCHED = ('/sim/scenario', '/sim/version', '/sim/status')
MARKER_TOPIC = '/viz/markers'
# Ctrl-C: the handler only records it; the replay stops at the next message boundary (a KeyboardInterrupt raised
# asynchronously, or rclpy's own handler shutting the context down, could land inside a publish or a
# deserialization and end in a traceback)
_STOP = []


def _on_sigint(signum, _frame):
    _STOP.append(signum)


def _check_stop():
    if _STOP:
        raise KeyboardInterrupt


def _fail(msg):
    sys.stderr.write(f'play_bag: error: {msg}\n')
    return EXIT_BAD_INPUT


def message_class(msgtype):
    """rclpy message class of 'pkg/msg/Name' (None if the package is not importable)."""
    from iac_core.errors import ConfigError
    from iac_runtime.lockstep import msg_class
    try:
        return msg_class(msgtype)
    except ConfigError:
        return None


def pace(t_bag_ns, t0_bag_ns, wall0, rate):
    """Sleep until the wall time of bag time t_bag_ns (rate 0: no pacing). Returns the wall lag [s]."""
    if rate <= 0:
        return 0.0
    target = wall0 + (t_bag_ns - t0_bag_ns) * 1e-9 / rate
    dt = target - time.monotonic()
    if dt > 0:
        while dt > 0:           # in slices, so that Ctrl-C stops a slow replay at once
            _check_stop()
            time.sleep(min(dt, 0.05))
            dt = target - time.monotonic()
        return 0.0
    return -dt


def main(argv=None):
    signal.signal(signal.SIGINT, _on_sigint)
    ap = OneLineParser(prog='play_bag', description=__doc__.split('\n\n')[0])
    ap.add_argument('bag', help='bag directory, run output directory or .mcap/.db3 file')
    ap.add_argument('--rate', type=float, default=1.0, help='playback rate (1: real time; 0: as fast as possible)')
    ap.add_argument('--loop', action='store_true', help='start over at the end (until Ctrl-C)')
    ap.add_argument('--domain-id', type=int, help='ROS_DOMAIN_ID to publish on (default: $ROS_DOMAIN_ID or 0)')
    ap.add_argument('--topics', nargs='+', help='only these topics (default: all but the lock-step control plane)')
    ap.add_argument('--no-clock', action='store_true', help='do not publish /clock')
    ap.add_argument('--no-markers', action='store_true', help='do not build /viz/markers when the bag has none')
    ap.add_argument('--marker-every', type=int, default=1, help='built markers: every n-th step (default 1)')
    ap.add_argument('--wait-for-subscriber', metavar='TOPIC',
                    help='start only once TOPIC has a subscriber (e.g. a viewer that was just started)')
    ap.add_argument('--wait-timeout', type=float, default=30.0, help='for --wait-for-subscriber [s]')
    ap.add_argument('--quiet', action='store_true')
    a = ap.parse_args(argv)
    if not (math.isfinite(a.rate) and a.rate >= 0):
        ap.error(f'--rate: must be a finite number >= 0, got {a.rate}')
    if a.domain_id is not None and not (0 <= a.domain_id <= 232):
        ap.error(f'--domain-id: must be in [0, 232], got {a.domain_id}')
    if a.marker_every < 1:
        ap.error(f'--marker-every: must be >= 1, got {a.marker_every}')
    if a.domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(a.domain_id)

    from iac_analysis.bagio import BagError, resolve_bag_path
    try:
        bag = resolve_bag_path(a.bag)
        from rosbags.highlevel import AnyReader
        reader = AnyReader([bag])
        reader.open()
    except BagError as e:
        return _fail(str(e).splitlines()[0])
    except Exception as e:  # noqa: BLE001  (corrupt bag: many exception types)
        return _fail(f'{a.bag}: cannot read bag ({type(e).__name__}: {str(e).splitlines()[0] if str(e) else ""})')

    skip = ('/sim/tick', '/sim/ack', '/sim/register', '/sim/register_ack')
    conns = [c for c in reader.connections
             if (a.topics is None and c.topic not in skip) or (a.topics is not None and c.topic in a.topics)]
    if a.no_clock:
        conns = [c for c in conns if c.topic != '/clock']
    has_clock = any(c.topic == '/clock' for c in conns)
    has_markers = any(c.topic == MARKER_TOPIC for c in reader.connections)
    build_markers = not a.no_markers and not has_markers and (a.topics is None or MARKER_TOPIC in a.topics)

    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    qos_data = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    qos_latched = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
    from iac_core.errors import ConfigError
    from iac_runtime.dds_profile import apply as apply_dds_profile
    try:
        apply_dds_profile()  # the runtime's loopback-only DDS profile (unless IAC_MULTI_HOST=1)
    except ConfigError as e:
        return _fail(str(e))
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=None, signal_handler_options=SignalHandlerOptions.NO)   # Ctrl-C stays ours (_on_sigint)
    node = rclpy.create_node('play_bag')
    code = 0
    try:
        pubs = {}
        for c in conns:
            cls = message_class(c.msgtype)
            if cls is None:
                sys.stderr.write(f'play_bag: warning: {c.topic}: type {c.msgtype} not importable here; skipped\n')
                continue
            if c.topic not in pubs:
                pubs[c.topic] = node.create_publisher(cls, c.topic, qos_latched if c.topic in LATCHED else qos_data)
        conns = [c for c in conns if c.topic in pubs]
        from rosgraph_msgs.msg import Clock
        clock_pub = None
        if not a.no_clock and not has_clock:
            clock_pub = node.create_publisher(Clock, '/clock', qos_data)
        marker_pub = None
        if build_markers:
            from visualization_msgs.msg import MarkerArray
            marker_pub = node.create_publisher(MarkerArray, MARKER_TOPIC, qos_data)
        if a.wait_for_subscriber:
            t_end = time.monotonic() + a.wait_timeout
            while node.count_subscribers(a.wait_for_subscriber) == 0:
                if time.monotonic() > t_end:
                    return _fail(f'--wait-for-subscriber {a.wait_for_subscriber}: no subscriber within '
                                 f'{a.wait_timeout:g} s')
                _check_stop()
                time.sleep(0.05)
            time.sleep(0.3)     # matching of every publisher of ours with that participant
        state_conns = [c for c in reader.connections if c.msgtype.endswith('/VehicleState')
                       or c.msgtype.endswith('/CableState')] if marker_pub else []
        if not a.quiet:      # the readiness line: publishers made, playing (a Ctrl-C from now on ends cleanly)
            print(f'play_bag: playing {bag}', flush=True)
        n_loops = 0
        while True:
            n, lag = _play_once(reader, conns, pubs, clock_pub, marker_pub, state_conns, a.rate, a.marker_every)
            n_loops += 1
            if not a.quiet:
                print(f'play_bag: published {n} messages from {bag} (pass {n_loops}, max lag {lag:.3f} s)',
                      flush=True)
            if not a.loop:
                break
        time.sleep(0.2)        # let reliable writers flush to late readers before the node goes
    except KeyboardInterrupt:
        if not a.quiet:
            print('play_bag: interrupted', flush=True)
        code = EXIT_INTERRUPTED
    finally:
        try:
            reader.close()
        except Exception:  # noqa: BLE001
            pass
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


def _play_once(reader, conns, pubs, clock_pub, marker_pub, state_conns, rate, marker_every):
    """One pass over the bag. Returns (messages published, max wall lag [s])."""
    from rosgraph_msgs.msg import Clock
    ltp = None
    latest = {}
    steps = 0
    n = 0
    max_lag = 0.0
    all_conns = list({c.id: c for c in (list(conns) + list(state_conns))}.values())
    want = {c.id for c in conns}
    wall0 = time.monotonic()
    t0 = None
    last_t = None
    for conn, t_ns, raw in reader.messages(connections=all_conns):
        _check_stop()
        if t0 is None:
            t0 = t_ns
        if t_ns != last_t:
            # a new bag time: first the markers of the completed previous time, then its clock
            if marker_pub is not None and latest and last_t is not None:
                ltp = _publish_markers(marker_pub, latest, last_t, ltp, steps, marker_every)
                steps += 1
            max_lag = max(max_lag, pace(t_ns, t0, wall0, rate))
            if clock_pub is not None:
                c = Clock()
                c.clock.sec, c.clock.nanosec = t_ns // 1_000_000_000, t_ns % 1_000_000_000
                clock_pub.publish(c)
                n += 1
            last_t = t_ns
        if conn.id in want:
            pubs[conn.topic].publish(bytes(raw))
            n += 1
        if marker_pub is not None and conn in state_conns:
            latest[conn.topic] = (conn.msgtype, raw)
    if marker_pub is not None and latest and last_t is not None:
        _publish_markers(marker_pub, latest, last_t, ltp, steps, marker_every)
    return n, max_lag


def _publish_markers(pub, latest, t_ns, ltp, step, every):
    from rclpy.serialization import deserialize_message

    from iac_runtime.markers import LocalTangentPlane, markers_from_messages, to_marker_array
    if step % every:
        return ltp
    states, cable = [], None
    for topic, (msgtype, raw) in sorted(latest.items()):
        cls = message_class(msgtype)
        if cls is None:
            continue
        m = deserialize_message(bytes(raw), cls)
        if msgtype.endswith('/CableState'):
            cable = m
        else:
            states.append(m)
    if not states:
        return ltp
    if ltp is None:
        p = states[0].position_ecef
        ltp = LocalTangentPlane.at((p.x, p.y, p.z))
    pub.publish(to_marker_array(markers_from_messages(ltp, states, cable), t_ns))
    return ltp


if __name__ == '__main__':
    raise SystemExit(main())
