"""A run is its own (issue 12): foreign control and data messages on the run's domain are ignored and counted.

The foreign-message cases of the issue, each injected by a node of this test process on the run's domain while a
study-2 run with guidance (``study2_guided``: lv, ac, cd, cable, env, sensor, pilot, recorder -- processes mode)
steps: on every tick it sees, the injector publishes

* ``ack_end``: a ``StepAck`` of step k for ``lv`` with an end request (before: the run ended with exit 0 after the
  step);
* ``ack_end_no_id``: the same without the run id (another run's / an old tool's message);
* ``tick_last``: a ``StepTick`` of step k with ``last_step = k + 1`` (before: a wrong step in the bag);
* ``status_done``: a DONE ``RunStatus`` (before: the nodes quit);
* ``command``: a ``/ac/command`` stamped t_k (before: "two messages on /ac/command stamped ..." failed the run).

The injector copies the run id from the ticks it observes (an eavesdropper on the domain), so only the publisher
check can tell its messages from the run's own. Truths: determinism (docs/architecture.md: a run that is not
interfered with records byte-identical payloads, ``/sim/status`` excepted: wall-clock time) -- every case's bag
equals the solo run's -- and the injector's own count of what it sent (each one is counted as foreign where it
arrived: ``summary.json`` ``foreign_messages``).
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from rosbags.highlevel import AnyReader

from reliability_tools import RUN_SIM, STEP_TIMEOUT_S, Run

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]

SCENARIO = 'study2_guided'
DURATION_S = 2.0
CASES = ('ack_end', 'ack_end_no_id', 'tick_last', 'status_done', 'command')
N_PARALLEL = 3
# the injector's publisher counts a subscriber as matched before that subscriber has matched it (a message sent in
# between is dropped by DDS, not ignored by the run): it sends only this long after the count was complete
MATCH_GRACE_S = 0.5
# (topic, kind) each case must be counted under (iac_runtime.identity)
EXPECTED = {'ack_end': ('/sim/ack', 'unknown_publisher'), 'ack_end_no_id': ('/sim/ack', 'other_run'),
            'tick_last': ('/sim/tick', 'unknown_publisher'), 'status_done': ('/sim/status', 'unknown_publisher'),
            'command': ('/ac/command', 'unknown_publisher')}


def payloads(bag):
    """Every message of the bag but /sim/status (wall-clock time) and the vehicles' events of the final step (an
    event published at the last step can reach the recorder after it closed the bag on DONE: a race of the
    recorder's, seen in solo runs too -- 2 or 3 /ac/status events)."""
    final_ns = int(round(DURATION_S * 1e9))
    out = {}
    with AnyReader([bag]) as r:
        for c, t, raw in r.messages():
            if c.topic == '/sim/status' or (c.topic.endswith('/status') and t >= final_ns):
                continue
            out.setdefault(c.topic, []).append((t, bytes(raw)))
    return out


class Injector:
    """A foreign node on the run's domain: on every tick of the run it publishes the case's message."""

    def __init__(self, domain, case):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        from iac_interfaces.msg import RunStatus, StepAck, StepTick, VehicleCommand
        from iac_runtime import qos as Q
        from iac_runtime.lockstep import END_PREFIX, header, parse_tick, time_msg
        self.case, self.sent, self.t_matched = case, 0, None
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node('intruder', context=self.ctx)
        topic, typ, qos = {'ack_end': ('/sim/ack', StepAck, Q.QOS_CONTROL),
                           'ack_end_no_id': ('/sim/ack', StepAck, Q.QOS_CONTROL),
                           'tick_last': ('/sim/tick', StepTick, Q.QOS_CONTROL),
                           'status_done': ('/sim/status', RunStatus, Q.QOS_LATCHED),
                           'command': ('/ac/command', VehicleCommand, Q.QOS_STEP)}[case]
        self.pub = self.node.create_publisher(typ, topic, qos)

        def on_tick(raw):
            k, t_ns, dt_ns, last, run_id = parse_tick(raw)
            if k < 2 or k >= last:
                return
            # send (and count) only once matched with every subscriber the graph shows (volatile topics: a
            # message published before the match is lost, not ignored)
            graph = len(self.node.get_subscriptions_info_by_topic(topic)) - (topic == '/sim/tick')
            if graph < 1 or self.pub.get_subscription_count() < graph:
                return
            now = time.monotonic()
            self.t_matched = self.t_matched or now
            if now - self.t_matched < MATCH_GRACE_S:
                return
            if case == 'ack_end':
                m = StepAck(stamp=time_msg(t_ns), step=k, participant='lv', error=END_PREFIX + 'foreign',
                            run_id=run_id)
            elif case == 'ack_end_no_id':
                m = StepAck(stamp=time_msg(t_ns), step=k, participant='lv', error=END_PREFIX + 'foreign')
            elif case == 'tick_last':
                m = StepTick(stamp=time_msg(t_ns), step=k, t_ns=t_ns, dt_ns=dt_ns, last_step=k + 1, run_id=run_id)
            elif case == 'status_done':
                m = RunStatus(stamp=time_msg(t_ns), state=RunStatus.DONE, message='foreign done', step=k,
                              last_step=last, run_id=run_id)
            else:
                m = VehicleCommand(header=header(t_ns), vehicle='ac')
            self.pub.publish(m)
            self.sent += 1
        self.node.create_subscription(StepTick, '/sim/tick', on_tick, Q.QOS_CONTROL, raw=True)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while not self.stop:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self):
        import rclpy
        self.stop = True
        self.thread.join(timeout=10)
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)


def run_case(out, case):
    run = Run(out, scenario=SCENARIO, duration=DURATION_S)
    inj = Injector(run.domain, case) if case != 'solo' else None
    try:
        code, last, err = run.finish(timeout=300)
    finally:
        if inj is not None:
            inj.close()
    summary = json.loads((out / 'summary.json').read_text())
    return {'code': code, 'last': last, 'err': err, 'summary': summary, 'sent': inj.sent if inj else 0,
            'payloads': payloads(out / 'bag') if (out / 'bag' / 'metadata.yaml').exists() else None}


@pytest.fixture(scope='module')
def results(tmp_path_factory):
    with ThreadPoolExecutor(N_PARALLEL) as pool:
        futs = {c: pool.submit(run_case, tmp_path_factory.mktemp(c), c) for c in ('solo',) + CASES}
        return {c: f.result() for c, f in futs.items()}


@pytest.mark.parametrize('case', CASES)
def test_foreign_message_is_ignored_counted_and_the_bag_equals_the_solo_run(results, case):
    solo, r = results['solo'], results[case]
    assert solo['code'] == 0, solo['err']
    assert solo['summary']['foreign_messages']['total'] == 0, solo['summary']['foreign_messages']
    assert r['code'] == 0, r['err']
    assert r['sent'] > 10, r['sent']                   # the injector did see the run's ticks
    s = r['summary']
    assert s['steps'] == solo['summary']['steps'] == int(round(DURATION_S / 0.01)) + 1
    topic, kind = EXPECTED[case]
    got = s['foreign_messages']['by_topic'].get(topic, {}).get(kind, 0)
    print(f'{case}: sent {r["sent"]}, counted {json.dumps(s["foreign_messages"]["by_topic"])}')
    assert got >= r['sent'] - 2, (got, r['sent'], s['foreign_messages'])   # (the last ones may miss the end)
    assert r['payloads'] == solo['payloads']


# ----------------------------------------------------------------------------------------- two runs, one domain
def _free_domain():
    """A domain no run holds right now (leased and released at once: the runs below take it themselves)."""
    from iac_runtime.domain_lease import acquire
    with acquire(preferred=int(os.environ['ROS_DOMAIN_ID']) % 100 + 1) as lease:
        return lease.domain


def _run_sim(out, domain, *extra):
    return subprocess.Popen([sys.executable, str(RUN_SIM), '--scenario', SCENARIO, '--duration', str(DURATION_S),
                             '--out', str(out), '--no-progress', '--domain-id', str(domain),
                             '--step-timeout', str(STEP_TIMEOUT_S), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _finish(p, timeout=300):
    try:
        _, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        raise
    return p.returncode, err


def test_a_second_run_on_a_held_domain_is_refused_before_it_starts(tmp_path, results):
    d = _free_domain()
    pa, pb = _run_sim(tmp_path / 'a', d), _run_sim(tmp_path / 'b', d)       # at the same time
    (ca, ea), (cb, eb) = _finish(pa), _finish(pb)
    refused = [(c, e, o) for c, e, o in ((ca, ea, 'a'), (cb, eb, 'b')) if c == 2]
    ran = [(c, e, o) for c, e, o in ((ca, ea, 'a'), (cb, eb, 'b')) if c != 2]
    assert len(refused) == 1 and len(ran) == 1, (ea, eb)
    code, err, name = refused[0]
    last = err.strip().splitlines()[-1]
    assert last.startswith(f'run_sim: error: ROS domain {d} is in use by another run on this machine'), err
    assert '--domain-id' in last and '--share-domain' in last, last
    assert not (tmp_path / name).exists()            # refused before anything was created
    code, err, name = ran[0]
    assert code == 0, err
    assert payloads(tmp_path / name / 'bag') == results['solo']['payloads']


def test_two_runs_sharing_a_domain_both_complete_with_their_solo_bags(tmp_path, results):
    d = _free_domain()
    pa = _run_sim(tmp_path / 'a', d, '--share-domain')
    pb = _run_sim(tmp_path / 'b', d, '--share-domain')
    (ca, ea), (cb, eb) = _finish(pa), _finish(pb)
    assert (ca, cb) == (0, 0), (ea, eb)
    counts = []
    for name in ('a', 'b'):
        s = json.loads((tmp_path / name / 'summary.json').read_text())
        assert s['domain_id'] == d
        counts.append(s['foreign_messages'])
        assert payloads(tmp_path / name / 'bag') == results['solo']['payloads'], name
    print(f'shared domain {d}: foreign messages a {json.dumps(counts[0]["by_topic"])}, '
          f'b {json.dumps(counts[1]["by_topic"])}')
    assert counts[0]['total'] > 0 and counts[1]['total'] > 0     # they did see each other, and ignored it
