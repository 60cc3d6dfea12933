"""Helpers of the reliability tests (issue 6): small scenarios and guidance laws that send bad commands.

Not a test module. The guidance laws are loaded by ``python -m iac_guidance.law`` in its own process as the
scenario's plugin ``reliability_tools:<Class>`` (the tests put this directory on the children's PYTHONPATH).
"""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import yaml
from rosbags.highlevel import AnyReader

from iac_guidance.law import GuidanceLaw
from iac_runtime.domain_lease import acquire as acquire_domain

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
RUN_SIM = ROOT / 'scripts' / 'run_sim.py'
STUDY2 = ROOT / 'scenarios' / 'study2_formation.yaml'
SCENARIO = 'study2_formation'
DT_NS = 10_000_000                       # study 2's macro step (also of the lv_only scenarios below)
# Short supervision timeouts so that each case takes seconds (run_sim options; defaults are 5 s / 60 s / 5 s).
STEP_TIMEOUT_S = 2.0
STOP_GRACE_S = 2.0
# Topics that are not one message per step (status / events / metadata written at t = 0).
NOT_PER_STEP = {'iac_interfaces/msg/RunStatus', 'std_msgs/msg/String', 'diagnostic_msgs/msg/DiagnosticArray',
                # /viz/markers: every 10th step (checked against the states in test_markers_recorded.py)
                'visualization_msgs/msg/MarkerArray'}

# The bad-command plan of BadLvCommands, per lock-step k (LV rate limits: alpha 5 deg/s, mu 10 deg/s; alpha limit
# [0, 40] deg -- iac_core's lv data): a valid bank command reachable within one 10 ms step (0.05 deg < 0.1 deg),
# then a NaN and an inf command (each must be rejected, the 0.05 deg bank must hold), then an angle of attack of
# 60 deg, beyond the 40 deg limit: rate limited from 39.9 deg up to the limit and then saturated and flagged.
VALID_MU_DEG = 0.05
NAN_STEP, INF_STEP = 5, 6
SATURATE_FROM_STEP = 10
START_ALPHA_DEG = 39.9
OVER_LIMIT_ALPHA_DEG = 60.0


class BadLvCommands(GuidanceLaw):
    """Lock-step guidance of the vehicle 'lv' following the plan above."""

    PARAMETERS = {'dt_s': (0.01, 1e-6, 10.0, 'macro step of the scenario [s]')}

    def compute(self, t_s, states):
        k = round(t_s / self.params['dt_s'])
        if k == NAN_STEP:
            return {'lv': {'mu_rad': math.nan}}
        if k == INF_STEP:
            return {'lv': {'mu_rad': math.inf, 'alpha_rad': math.radians(START_ALPHA_DEG)}}
        if k >= SATURATE_FROM_STEP:
            return {'lv': {'alpha_rad': math.radians(OVER_LIMIT_ALPHA_DEG)}}
        return {'lv': {'mu_rad': math.radians(VALID_MU_DEG)}}


class NeverUp(GuidanceLaw):
    """A guidance whose construction never finishes: its node never registers with the clock master."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        while True:
            time.sleep(1.0)

    def compute(self, t_s, states):  # pragma: no cover - never reached
        return {}


def lv_only(alt_m=3000.0, duration_s=0.3, guidance=None, overrides=None, command=None):
    """Study 2 reduced to the launch vehicle alone (same environment; no aircraft, device, cable or sensor)."""
    raw = yaml.safe_load(STUDY2.read_text())
    lv = raw['vehicles']['lv']
    lv['initial']['alt_m'] = alt_m
    if command is not None:
        lv['command'] = dict(command)
    if overrides:
        lv['overrides'] = dict(overrides)
    raw['vehicles'] = {'lv': lv}
    for k in ('cable', 'sensors'):
        raw.pop(k, None)
    raw['name'] = 'lv_only'
    raw['duration_s'] = duration_s
    if guidance:
        raw['guidance'] = guidance
    return raw


def write_scenario(path, raw):
    Path(path).write_text(yaml.safe_dump(raw, sort_keys=False))
    return Path(path)


_DOMAIN_BASE = int(os.environ['ROS_DOMAIN_ID'])


def domain(offset=0):
    """A ROS domain id in 1..100 distinct per offset (conftest's id for offset 0): the id a Run prefers; it runs on
    it if no other session holds its lease (iac_runtime.domain_lease), else on a free one."""
    return 1 + (_DOMAIN_BASE - 1 + offset) % 100


# ----------------------------------------------------------------------------------------- /proc helpers
def proc_stat(pid):
    """(state, ppid, pgid, starttime) of a process from /proc/<pid>/stat, or None if it does not exist."""
    try:
        data = Path(f'/proc/{pid}/stat').read_text()
    except OSError:
        return None
    f = data[data.rindex(')') + 2:].split()
    return f[0], int(f[1]), int(f[2]), int(f[19])


def all_pids():
    return [int(d) for d in os.listdir('/proc') if d.isdigit()]


def descendants(root):
    """{pid: (pgid, starttime)} of every live descendant of root."""
    table = {}
    for pid in all_pids():
        st = proc_stat(pid)
        if st:
            table[pid] = st
    out, frontier = {}, [root]
    while frontier:
        parent = frontier.pop()
        for pid, (_, ppid, pgid, start) in table.items():
            if ppid == parent and pid not in out:
                out[pid] = (pgid, start)
                frontier.append(pid)
    return out


def cmdline(pid):
    try:
        return Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')
    except OSError:
        return []


def left_over(tree, pgids):
    """Processes of the run still alive: a recorded descendant (same start time) or a member of its groups."""
    alive = []
    for pid in all_pids():
        st = proc_stat(pid)
        if st is None or st[0] == 'Z':
            continue
        if (pid in tree and tree[pid][1] == st[3]) or st[2] in pgids:
            alive.append((pid, b' '.join(cmdline(pid)).decode(errors='replace')))
    return alive


# ----------------------------------------------------------------------------------------- a run
class Run:
    """run_sim.py as a child process (its own session, so the test can signal it like a terminal would)."""

    def __init__(self, out, *args, scenario=SCENARIO, duration=5.0, dom=None, env=None):
        self.out = Path(out)
        # a domain no other run of a test session on this machine uses (two runs on one domain cross-talk: the
        # cause of the rare "already registered" failure while other sessions ran the tests); released by finish()
        self.lease = acquire_domain(preferred=domain() if dom is None else dom)
        self.domain = self.lease.domain
        env = dict(env or {}, PYTHONPATH=os.pathsep.join([str(HERE)] + ([os.environ['PYTHONPATH']]
                                                                       if os.environ.get('PYTHONPATH') else [])))
        argv = [sys.executable, str(RUN_SIM), '--scenario', scenario, '--out', str(out), '--no-progress',
                '--domain-id', str(self.domain), '--step-timeout', str(STEP_TIMEOUT_S),
                '--stop-grace', str(STOP_GRACE_S), *map(str, args)]
        if duration is not None:
            argv += ['--duration', str(duration)]
        self.p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  start_new_session=True, env=dict(os.environ, **(env or {})))
        self.tree, self.pgids = {}, set()

    def status(self):
        try:
            return json.loads((self.out / 'status.json').read_text())
        except (OSError, ValueError):
            return {}

    def snapshot(self):
        """Remember the process tree (and the process groups of run_sim's children) for the orphan check."""
        self.tree.update(descendants(self.p.pid))
        self.pgids |= {pgid for pgid, _ in self.tree.values() if pgid != os.getpgid(0)}

    def wait_steps(self, n, timeout=90.0):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            assert self.p.poll() is None, f'run_sim ended early: {self.p.communicate()[1][-2000:]}'
            st = self.status()
            if st.get('state') == 'running' and st.get('steps_completed', 0) >= n:
                self.snapshot()
                return st['steps_completed']
            time.sleep(0.1)
        raise AssertionError(f'the run did not reach {n} steps within {timeout} s: {self.status()}')

    def node_pid(self, name):
        """PID of the node process started as '-r __node:=<name>' (a direct child of run_sim)."""
        for pid in descendants(self.p.pid):
            if f'__node:={name}'.encode() in cmdline(pid):
                return pid
        raise AssertionError(f'no process of node {name} under run_sim {self.p.pid}')

    def finish(self, timeout=120.0):
        """(exit code, last stderr line, stderr)."""
        self.snapshot()
        try:
            _, err = self.p.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.p.pid, signal.SIGKILL)
            for pgid in self.pgids:
                try:
                    os.killpg(pgid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            raise
        finally:
            if self.p.poll() is not None:
                self.lease.release()
        lines = [l for l in err.strip().splitlines() if l.strip()]
        return self.p.returncode, (lines[-1] if lines else ''), err

    def assert_nothing_left(self):
        deadline = time.monotonic() + 2.0          # reaping of the last exits is asynchronous
        while left_over(self.tree, self.pgids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert left_over(self.tree, self.pgids) == []
        assert len(self.pgids) >= 4, self.pgids    # the check saw the node process groups at all (>= 4 nodes)


def bag_steps(bag, min_topics=9):
    """Decode the whole bag with rosbags; check per-step continuity; return n (steps 0..n-1 on every topic).
    min_topics: 9 = /clock + the 8 data topics of study 2."""
    counts = {}
    with AnyReader([Path(bag)]) as r:
        for c, t, raw in r.messages():
            msg = r.deserialize(raw, c.msgtype)          # every message decodes
            if c.msgtype in NOT_PER_STEP:
                continue
            ts = counts.setdefault(c.topic, [])
            if hasattr(msg, 'step'):
                assert int(msg.step) == len(ts), f'{c.topic}: step {msg.step} at position {len(ts)}'
            ts.append(t)
    assert len(counts) >= min_topics, sorted(counts)
    n = {len(ts) for ts in counts.values()}
    assert len(n) == 1, {k: len(v) for k, v in counts.items()}   # every topic holds the same steps
    n = n.pop()
    for topic, ts in counts.items():
        assert ts == [k * DT_NS for k in range(n)], topic           # contiguous 0..n-1 at t_k = k dt
    return n


def run_status_messages(bag):
    with AnyReader([Path(bag)]) as r:
        conns = [c for c in r.connections if c.topic == '/sim/status']
        return [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns)]


