"""An external controller (a plain rclpy node, examples/external_guidance.py) drives a vehicle of a run.

Truths: the lock-step contract (the vehicle flies, at step k, the command stamped t_k that the node computed from
the state stamped t_k) makes two runs bit-identical; the node's law is known (altitude hold by pitch), so the
recorded commands can be recomputed from the recorded states exactly; a command from a source the scenario
does not declare is reported on the vehicle's status and not flown."""
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from bag_messages import messages

ROOT = Path(__file__).resolve().parents[2]
RUN_SIM = ROOT / 'scripts' / 'run_sim.py'
EXAMPLE = ROOT / 'examples' / 'external_guidance.py'
pytestmark = [pytest.mark.ros, pytest.mark.subprocess]
DURATION = 0.5
# The undeclared publisher is not part of the start-up handshake (nobody waits for it), so its first command
# arrives once DDS discovery has matched it (~0.1-1 s here): the plain run lasts long enough to see it. Processes
# mode: single mode serves DDS only between batches of in-process deliveries (docs/architecture.md), so an
# outside publisher nobody waits for is seen late there.
UNDECLARED_DURATION = 5.0


def run(out, scenario, mode):
    r = subprocess.run([sys.executable, str(RUN_SIM), '--scenario', str(scenario), '--out', str(out), '--mode', mode,
                        '--no-progress'], capture_output=True, text=True, timeout=300, env=dict(os.environ))
    assert r.returncode == 0, r.stderr[-2000:]
    return out / 'bag'


@pytest.fixture
def node():
    """The example node, started by the test (and stopped by PID); one per test: a second controller on the same
    topic (e.g. the late-start test's own) would publish a second command per step."""
    p = subprocess.Popen([sys.executable, str(EXAMPLE), '--alt-m', '10010'], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, env=dict(os.environ))
    time.sleep(1.0)
    assert p.poll() is None, p.stderr.read().decode()[-2000:]
    yield p
    stop(p)


def stop(p):
    """End a process this test started: SIGINT (rclpy's clean exit), SIGKILL after 10 s."""
    p.send_signal(signal.SIGINT)
    try:
        p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait()


def scenario(tmp_path, guidance, duration=DURATION):
    raw = yaml.safe_load((ROOT / 'scenarios' / 'study2_formation.yaml').read_text())
    raw['cable']['model'] = 'rigid'
    raw['duration_s'] = duration
    if guidance:
        raw['guidance'] = {'ext': {'external': True, 'mode': 'lockstep', 'controls': ['ac']}}
    f = tmp_path / ('guided.yaml' if guidance else 'plain.yaml')
    f.write_text(yaml.safe_dump(raw))
    return f


def test_a_plain_rclpy_node_drives_the_aircraft_deterministically(node, tmp_path):
    f = scenario(tmp_path, True)
    a = run(tmp_path / 'a', f, 'processes')
    b = run(tmp_path / 'b', f, 'single')
    n = round(DURATION / 0.01) + 1
    for topic in ('/ac/command', '/ac/state', '/cd/state', '/cable/force'):
        ma, mb = messages(a, topic), messages(b, topic)
        assert len(ma) == len(mb) == n, topic
        assert [x[1] for x in ma] == [x[1] for x in mb], topic
    cmds, states = messages(a, '/ac/command'), messages(a, '/ac/state')
    for (c, _), (s, _) in zip(cmds, states):       # the command of step k is the law applied to the state of step k
        assert (c.step, c.source, c.header.stamp) == (s.step, 'ext', s.header.stamp)
        d = max(-5.0, min(5.0, 0.02 * (10010.0 - s.alt)))
        assert c.theta == math.radians(8.6024 + d)
    assert cmds[0][0].theta > math.radians(8.6024)   # 10 m below the held altitude: pitch up
    assert states[-1][0].theta > states[0][0].theta  # and the aircraft flew it


def test_batch_mode_refuses_an_external_controller(tmp_path):
    f = scenario(tmp_path, True)
    r = subprocess.run([sys.executable, str(RUN_SIM), '--scenario', str(f), '--out', str(tmp_path / 'o'), '--mode',
                        'batch', '--no-progress'], capture_output=True, text=True, timeout=120, env=dict(os.environ))
    assert r.returncode != 0 and 'an external controller is a node outside the run' in r.stderr
    assert 'Traceback' not in r.stderr


def test_a_command_nobody_declared_is_reported_not_flown(node, tmp_path):
    plain = run(tmp_path / 'p', scenario(tmp_path, False, UNDECLARED_DURATION), 'processes')
    st = [m for m, _ in messages(plain, '/ac/status')]
    texts = [s.message for m in st for s in m.status]
    assert any("ignored a command on /ac/command from 'ext'" in t for t in texts), texts
    assert not messages(plain, '/ac/command')          # nothing recorded as flown
    states = messages(plain, '/ac/state')
    assert states[-1][0].theta == pytest.approx(math.radians(8.6024), abs=1e-12)   # the scenario's command held


def test_the_run_waits_for_a_controller_started_after_it(tmp_path):
    """Lock-step: step 0 starts only once the controller's /ac/command publisher and /ac/state subscription are
    matched (the clock master's start-up handshake counts them), so starting the node after run_sim loses no
    step. On a domain of its own (leased here): an earlier test's controller, exiting, must not be the one the
    handshake matched."""
    from iac_runtime.domain_lease import acquire
    from reliability_tools import domain
    f = scenario(tmp_path, True)
    with acquire(preferred=domain(71)) as lease:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lease.domain))
        sim = subprocess.Popen([sys.executable, str(RUN_SIM), '--scenario', str(f), '--out', str(tmp_path / 'late'),
                                '--mode', 'processes', '--no-progress'], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, env=env)
        time.sleep(4.0)
        assert sim.poll() is None          # waiting for the controller, not failed
        ctl = subprocess.Popen([sys.executable, str(EXAMPLE), '--alt-m', '10010'], stdout=subprocess.DEVNULL,
                               stderr=subprocess.DEVNULL, env=env)
        try:
            _, err = sim.communicate(timeout=240)
            assert sim.returncode == 0, err[-2000:]
        finally:
            stop(ctl)
    cmds = messages(tmp_path / 'late' / 'bag', '/ac/command')
    assert [c.step for c, _ in cmds] == list(range(round(DURATION / 0.01) + 1))
