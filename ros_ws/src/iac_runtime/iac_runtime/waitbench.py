"""Round-trip micro benchmark of the wait strategies (docs/architecture.md, "Wait strategy").

Two processes ping-pong a raw ``std_msgs/Header`` N times with one of three strategies: a reused raw rcl wait
set with ``take_message`` (what ``lockstep.Runner`` does), ``rclpy.experimental.EventsExecutor``, and a
``SingleThreadedExecutor.spin_once`` loop. Prints one JSON line per process: wall and CPU per round trip [us].

    python -m iac_runtime.waitbench <a|b> <waitset|events|spin_once> <N>      (b first, then a)
``scripts/bench.py`` runs all three and stores the result under ``wait_strategies``.
"""
import json
import sys
import time

STRATEGIES = ('waitset', 'events', 'spin_once')


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    role, strategy, n = argv[0], argv[1], int(argv[2])
    if role not in ('a', 'b') or strategy not in STRATEGIES or n < 1:
        raise SystemExit(f'usage: python -m iac_runtime.waitbench a|b {"|".join(STRATEGIES)} N')
    from iac_runtime.dds_profile import apply as apply_dds_profile
    apply_dds_profile()      # the run's loopback-only profile (so the numbers are those of a run)
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Header

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init(args=[])
    node = rclpy.create_node(f'waitbench_{role}', start_parameter_services=False, enable_rosout=False)
    ping, pong = '/waitbench/ping', '/waitbench/pong'
    in_topic, out_topic = (pong, ping) if role == 'a' else (ping, pong)
    pub = node.create_publisher(Header, out_topic, qos)
    state = {'count': 0, 'done': False}

    def on_msg(m):
        state['count'] += 1
        if role == 'a' and state['count'] >= n:
            state['done'] = True
            return
        if role == 'b' and state['count'] >= n:
            state['done'] = True
        pub.publish(m)

    sub = node.create_subscription(Header, in_topic, (lambda m: None) if strategy == 'waitset' else on_msg, qos,
                                   raw=True)
    deadline = time.monotonic() + 30
    while (pub.get_subscription_count() < 1 or sub.get_publisher_count() < 1) and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.5)
    if role == 'a':
        pub.publish(Header(frame_id='x'))
    c0, w0 = time.process_time(), time.perf_counter()
    if strategy == 'waitset':
        ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
        h = sub.handle
        while not state['done'] and time.monotonic() < deadline + 60:
            ws.clear_entities()
            ws.add_subscription(h)
            ws.wait(int(0.5e9))
            while not state['done']:
                got = h.take_message(Header, True)
                if got is None:
                    break
                on_msg(got[0])
    else:
        if strategy == 'events':
            from rclpy.experimental import EventsExecutor
            ex = EventsExecutor()
        else:
            from rclpy.executors import SingleThreadedExecutor
            ex = SingleThreadedExecutor()
        ex.add_node(node)
        while not state['done'] and time.monotonic() < deadline + 60:
            ex.spin_once(timeout_sec=0.5)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    k = max(state['count'], 1)
    print(json.dumps({'role': role, 'strategy': strategy, 'round_trips': state['count'],
                      'wall_per_rt_us': wall / k * 1e6, 'cpu_per_rt_us': cpu / k * 1e6}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
