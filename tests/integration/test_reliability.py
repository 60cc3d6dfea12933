"""Reliability of a run (issue 6): node failures, hangs, signals, nodes that never come up, bad scenario input.

Every case starts ``scripts/run_sim.py`` as a user does (processes mode, the real study-2 graph: clock master, env,
lv, ac, cd, cable, lv_cd_distance sensor, recorder -- each its own OS process) and checks, from outside:
the exit code and the one-line reason on stderr (contract: docs/runtime-contract.md sec. 6), the bag (decoded with
rosbags alone: every per-step topic holds exactly the steps 0..n-1, n >= the steps completed before the fault --
nothing completed is lost), and the process tree (read from /proc: no process of the run -- no member of the
process groups run_sim created -- is left). Truths: the lock-step protocol's definition (docs/architecture.md:
t_k = k dt exactly, one message per data topic and step) and POSIX signal semantics (SIGKILL cannot be caught,
SIGSTOP freezes a process without it noticing: the model of a hang).
Each run uses its own ROS_DOMAIN_ID (derived from the one tests/conftest.py chose).
"""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

ROOT = Path(__file__).resolve().parents[2]
RUN_SIM = ROOT / 'scripts' / 'run_sim.py'
SCENARIO = 'study2_formation'
DT_NS = 10_000_000                       # study 2's macro step
# Short supervision timeouts so that each case takes seconds (run_sim options; defaults are 5 s / 60 s / 5 s).
STEP_TIMEOUT_S = 2.0
STOP_GRACE_S = 2.0
# The fault is injected once this many steps are complete (mid-run: the run is 500 steps long).
FAULT_AFTER_STEPS = 15
# Upper bound for "fault -> run_sim exited": step timeout + the master's linger for goodbyes (2 s) + stop grace
# + SIGTERM handling (<= 3 s before SIGKILL) + margin for a machine loaded by other test runs (load average 6-8).
END_WITHIN_S = STEP_TIMEOUT_S + 2.0 + STOP_GRACE_S + 3.0 + 6.0
NODES = ['env', 'lv', 'ac', 'cd', 'cable', 'lv_cd_distance', 'recorder', 'clock_master']
# Topics that are not one message per step (status / events / metadata written at t = 0).
NOT_PER_STEP = {'iac_interfaces/msg/RunStatus', 'std_msgs/msg/String', 'diagnostic_msgs/msg/DiagnosticArray'}

_DOMAIN_BASE = int(os.environ['ROS_DOMAIN_ID'])


def domain(offset=0):
    """A ROS domain id in 1..100 distinct per offset (conftest's id for offset 0)."""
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
        argv = [sys.executable, str(RUN_SIM), '--scenario', scenario, '--out', str(out), '--no-progress',
                '--domain-id', str(domain() if dom is None else dom), '--step-timeout', str(STEP_TIMEOUT_S),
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
        lines = [l for l in err.strip().splitlines() if l.strip()]
        return self.p.returncode, (lines[-1] if lines else ''), err

    def assert_nothing_left(self):
        deadline = time.monotonic() + 2.0          # reaping of the last exits is asynchronous
        while left_over(self.tree, self.pgids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert left_over(self.tree, self.pgids) == []
        assert len(self.pgids) >= 4, self.pgids    # the check saw the node process groups at all


def bag_steps(bag):
    """Decode the whole bag with rosbags; check per-step continuity; return n (steps 0..n-1 on every topic)."""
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
    assert len(counts) >= 9, sorted(counts)             # /clock + 8 data topics of study 2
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


# ----------------------------------------------------------------------------------------- node faults
# The 16 fault cases run N_PARALLEL at a time (each its own domain and --out): most of a case is waiting (start-up,
# the step timeout, the master's linger, the stop grace), so overlapping them keeps the file at a few minutes.
N_PARALLEL = 3
FAULTS = ('kill', 'hang')


def fault_case(out, node, fault, dom):
    """Inject the fault into node once FAULT_AFTER_STEPS steps are complete; return what happened."""
    run = Run(out, dom=dom)
    res = {'out': out}
    try:
        res['done_before'] = run.wait_steps(FAULT_AFTER_STEPS)
        pid = run.node_pid(node)
        t_fault = time.monotonic()
        os.kill(pid, signal.SIGKILL if fault == 'kill' else signal.SIGSTOP)
        try:
            res['code'], res['last'], res['err'] = run.finish()
        finally:
            try:
                os.kill(pid, signal.SIGKILL)              # a still stopped process must not outlive the test
            except ProcessLookupError:
                pass
        res['elapsed'] = time.monotonic() - t_fault
        deadline = time.monotonic() + 2.0
        while left_over(run.tree, run.pgids) and time.monotonic() < deadline:
            time.sleep(0.1)
        res['left'] = left_over(run.tree, run.pgids)
        res['pgids'] = set(run.pgids)
    except BaseException as exc:  # noqa: BLE001 -- reported by the test of this case
        res['error'] = exc
        if run.p.poll() is None:
            run.finish(timeout=60)
    return res


@pytest.fixture(scope='module')
def fault_results(request, tmp_path_factory):
    """Run every selected (node, fault) case of this module, N_PARALLEL at a time."""
    from concurrent.futures import ThreadPoolExecutor
    wanted = []
    for item in request.session.items:
        cs = getattr(item, 'callspec', None)
        if item.module is request.module and cs is not None and 'fault' in cs.params and 'node' in cs.params:
            wanted.append((cs.params['node'], cs.params['fault']))
    with ThreadPoolExecutor(N_PARALLEL) as pool:
        futs = {case: pool.submit(fault_case, tmp_path_factory.mktemp(f'{case[0]}_{case[1]}'), *case,
                                  domain(10 + i))
                for i, case in enumerate(wanted)}
        return {case: f.result() for case, f in futs.items()}


@pytest.mark.parametrize('fault', FAULTS)
@pytest.mark.parametrize('node', NODES)
def test_node_killed_or_hung_mid_run_is_named_and_nothing_is_lost(fault_results, node, fault):
    r = fault_results[(node, fault)]
    if 'error' in r:
        raise r['error']
    code, last, err, out = r['code'], r['last'], r['err'], r['out']
    assert code == 1, err
    assert r['elapsed'] < END_WITHIN_S, r['elapsed']
    assert last.startswith('run_sim: failed: ') and last == err.strip().splitlines()[-1]
    if fault == 'kill':
        assert last == f'run_sim: failed: {node} was killed by SIGKILL before the run ended', err
    elif node == 'clock_master':
        assert last.startswith('run_sim: failed: clock_master stopped responding: no status update for '), err
        assert last.endswith(' s (hung)'), err
    else:
        assert f'no acknowledgement within {STEP_TIMEOUT_S:g} s from: ' in last, err
        assert last.endswith(f'; not responding (hung): {node}'), err
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['exit_status'] == 1 and summary['state'] == 'failed'
    assert r['left'] == [] and len(r['pgids']) >= 8, (r['left'], r['pgids'])   # all 8 node groups seen, none left
    if fault == 'kill' and node == 'recorder':
        # the one documented exception: a SIGKILLed recorder cannot finalize its own bag
        assert not (out / 'bag' / 'metadata.yaml').exists()
        return
    assert (out / 'bag' / 'metadata.yaml').exists()
    n = bag_steps(out / 'bag')
    assert n >= r['done_before'], (n, r['done_before'])   # every step completed before the fault is in the bag
    assert n <= summary['steps'] + 1                      # at most the step in flight beyond the completed ones
