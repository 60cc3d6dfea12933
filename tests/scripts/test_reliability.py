"""Reliability of a run (issue 6): node failures, hangs, signals, nodes that never come up, bad scenario input.

Every case starts ``scripts/run_sim.py`` as a user does (processes mode, the real study-2 graph: clock master, env,
lv, ac, cd, cable, lv_cd_distance sensor, recorder -- each its own OS process) and checks, from outside:
the exit code and the one-line reason on stderr (contract: docs/runtime-contract.md sec. 6), the bag (decoded with
rosbags alone: every per-step topic holds exactly the steps 0..n-1, n >= the steps completed before the fault --
nothing completed is lost; a killed recorder's bag is completed by run_sim), and the process tree (read from
/proc: no process of the run -- no member of the process groups run_sim created -- is left). Truths: the lock-step
protocol's definition (docs/architecture.md: t_k = k dt exactly, one message per data topic and step) and POSIX
signal semantics (SIGKILL cannot be caught, SIGSTOP freezes a process without it noticing: the model of a hang).
Each run uses its own ROS_DOMAIN_ID (leased: no other test session on the machine uses it; reliability_tools.Run).
"""
import json
import os
import signal
import time

import pytest

from reliability_tools import STEP_TIMEOUT_S, STOP_GRACE_S, Run, bag_steps, domain, left_over

pytestmark = [pytest.mark.ros, pytest.mark.subprocess]

# The fault is injected once this many steps are complete (mid-run: the run is 500 steps long).
FAULT_AFTER_STEPS = 15
# Upper bound for "fault -> run_sim exited": step timeout + the master's linger for goodbyes (2 s) + stop grace
# + SIGTERM handling (<= 3 s before SIGKILL) + margin for a machine loaded by other test runs (load average 6-8).
END_WITHIN_S = STEP_TIMEOUT_S + 2.0 + STOP_GRACE_S + 3.0 + 6.0
NODES = ['env', 'lv', 'ac', 'cd', 'cable', 'lv_cd_distance', 'recorder', 'clock_master']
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
        head, _, hung = last.partition('; not responding (hung): ')
        silent = head.split(f'no acknowledgement within {STEP_TIMEOUT_S:g} s from: ', 1)[1].split(', ')
        hung = hung.split(', ')
        # the hung node is named; on a heavily loaded machine a participant that answered the final status too late
        # (after the master's 2 s linger) and exited slowly may be listed with it -- never one that acknowledged
        assert node in hung and set(hung) <= set(silent), err
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['exit_status'] == 1 and summary['state'] == 'failed'
    assert r['left'] == [] and len(r['pgids']) >= 8, (r['left'], r['pgids'])   # all 8 node groups seen, none left
    if fault == 'kill' and node == 'recorder':
        # the recorder could not finalize its bag: run_sim completed it (iac_runtime.bag_repair; before: no
        # metadata.yaml, nothing readable)
        rec = summary['bag_recovery']
        assert rec['repaired'] and rec['metadata_rebuilt'], rec
        assert 'the recorder did not finalize the bag; recovered' in err
    else:
        assert 'bag_recovery' not in summary, summary
    assert (out / 'bag' / 'metadata.yaml').exists()
    n = bag_steps(out / 'bag')
    assert n >= r['done_before'], (n, r['done_before'])   # every step completed before the fault is in the bag
    # the run's count is the bag's, in every ending (before: a killed master's stale status.json, 310 vs 334)
    assert summary['steps'] == n, (n, summary['steps'], summary.get('steps_acknowledged'))
    if node != 'clock_master':     # (a dead/hung master's last status.json is up to 0.5 s old: no upper bound)
        assert n <= summary['steps_acknowledged'] + 1     # at most the step in flight beyond the acknowledged ones
