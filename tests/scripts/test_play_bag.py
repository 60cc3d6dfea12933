"""scripts/play_bag.py: what it publishes (received with a plain rclpy subscriber and compared with the bag), a
clean Ctrl-C, and one line with exit code 2 for a missing bag."""
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from iac_analysis.synthetic import SyntheticTruth, write_synthetic_bag
from iac_runtime import markers as MK

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]

REPO = Path(__file__).resolve().parents[2]
PLAY = REPO / 'scripts' / 'play_bag.py'
READY_TIMEOUT_S = 120.0     # a generous bound on the interpreter start and the bag open under load (it only waits)


@pytest.fixture(scope='module')
def small_bag(tmp_path_factory):
    p = tmp_path_factory.mktemp('play') / 'bag'
    tr = write_synthetic_bag(p, SyntheticTruth(duration_s=2.0))
    return p, tr


_LEASES = []


def _domain(offset):
    """A domain no other test session uses (iac_runtime.domain_lease), preferably base + offset; held to the end."""
    from iac_runtime.domain_lease import acquire
    _LEASES.append(acquire(preferred=(int(os.environ.get('ROS_DOMAIN_ID', '1')) + offset) % 100 + 1))
    return str(_LEASES[-1].domain)


def _wait_for_line(p, prefix, timeout_s):
    """Read p's stdout until a line starting with prefix (True) or EOF / timeout (False); a reader thread keeps
    draining stdout afterwards so the child never blocks on a full pipe."""
    found = threading.Event()
    lines = []

    def read():
        for line in p.stdout:
            lines.append(line)
            if line.startswith(prefix):
                found.set()
        found.set()
    threading.Thread(target=read, daemon=True).start()
    found.wait(timeout_s)
    p._lines = lines           # what was read (the test looks for the interrupt line in it)
    return any(line.startswith(prefix) for line in lines)


def test_play_bag_republishes_states_clock_and_markers(small_bag):
    """Subscribe like an external tool; play_bag starts once our subscriber is matched."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from iac_interfaces.msg import RelativeDistance, VehicleState
    from rosgraph_msgs.msg import Clock
    from visualization_msgs.msg import MarkerArray
    path, tr = small_bag
    dom = _domain(37)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(dom))
    try:
        node = rclpy.create_node('play_bag_test', context=ctx)
        q = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        got = {'cd': [], 'clock': [], 'mk': [], 'dist': []}
        node.create_subscription(VehicleState, '/cd/state', got['cd'].append, q)
        node.create_subscription(Clock, '/clock', got['clock'].append, q)
        node.create_subscription(RelativeDistance, '/sensors/lv_cd_distance', got['dist'].append, q)
        node.create_subscription(MarkerArray, '/viz/markers', got['mk'].append, q)
        env = dict(os.environ, ROS_DOMAIN_ID=dom)
        p = subprocess.Popen([sys.executable, str(PLAY), str(path), '--rate', '0', '--domain-id', dom,
                              '--wait-for-subscriber', '/viz/markers', '--quiet'], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        n = tr.t_s.size
        t_end = time.monotonic() + 30.0
        try:
            while time.monotonic() < t_end and min(len(got['cd']), len(got['mk']), len(got['dist'])) < n:
                ex.spin_once(timeout_sec=0.05)
            rc = p.wait(timeout=20)
        finally:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
        assert rc == 0, p.stderr.read()
        assert len(got['cd']) == n and len(got['dist']) == n and len(got['mk']) == n
        assert len(got['clock']) >= n
        # payloads are the bag's: the CD positions and the distances of the synthetic truth, in order
        np.testing.assert_array_equal([m.position_ecef.x for m in got['cd']], tr.arrays['r_cd'][:, 0])
        np.testing.assert_array_equal([m.distance for m in got['dist']], tr.arrays['distance'])
        assert [m.header.stamp.sec * 10 ** 9 + m.header.stamp.nanosec for m in got['cd']] == \
            list(np.round(tr.t_s * 1e9).astype(int))
        mk = got['mk'][-1]
        assert mk.markers[0].header.frame_id == MK.FRAME_ID
        assert {m.ns for m in mk.markers} == {'vehicles', 'velocity', 'labels', 'cable'}
    finally:
        rclpy.shutdown(context=ctx)


def test_play_bag_ctrl_c_is_clean(small_bag):
    path, _ = small_bag
    dom = _domain(53)
    p = subprocess.Popen([sys.executable, str(PLAY), str(path), '--loop', '--rate', '1', '--domain-id', dom],
                         env=dict(os.environ, ROS_DOMAIN_ID=dom), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    try:
        # the readiness line instead of a fixed sleep: under load the interpreter start can take longer than any
        # sleep, and a Ctrl-C during the imports is not the clean stop under test
        ready = _wait_for_line(p, 'play_bag: playing ', READY_TIMEOUT_S)
        assert ready and p.poll() is None, p.stderr.read() if p.poll() is not None else 'no readiness line'
        p.send_signal(signal.SIGINT)
        p.wait(timeout=30)
        err = p.stderr.read()
        time.sleep(0.2)                               # the reader thread takes the last lines
        out = ''.join(p._lines)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert 'interrupted' in out
    assert 'Traceback' not in err


def test_play_bag_missing_bag_exit_2(tmp_path):
    r = subprocess.run([sys.executable, str(PLAY), str(tmp_path / 'none')], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2
    assert r.stderr.count('\n') == 1 and 'no such bag' in r.stderr
