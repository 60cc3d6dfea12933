"""Multi-host is an explicit opt-in, and the simulation spans hosts (issue 12): a lock-step run whose participants
are split across two network namespaces joined by a veth pair completes, and its bag equals a run on one host.

Host A (namespace a): ``run_sim.py --remote lv,ac,cable`` -- clock master, recorder, env, cd, the distance sensor.
Host B (namespace b, with its own /dev/shm, so that shared memory cannot bypass the network as it could not between
two machines): ``run_remote.py --participants lv,ac,cable``. Both with ``IAC_MULTI_HOST=1``, the interface address
of their end of the veth pair and the other end as peer. Truths: determinism (the same scenario records the same
payloads in every process layout, docs/architecture.md "Determinism"; ``/sim/status`` carries wall-clock time and
is excluded), the kernel's interface counters (the run's traffic crossed the veth pair) and socket table (no socket
of host A's processes outside 127.0.0.1 and its veth address). The namespaces are removed even when the test fails.
"""
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from reliability_tools import ROOT, Run, bag_steps, descendants, domain
from iac_runtime.domain_lease import acquire as acquire_domain
from iac_runtime.identity import new_run_id

pytestmark = [pytest.mark.ros, pytest.mark.subprocess, pytest.mark.netns]
RUN_SIM, RUN_REMOTE = ROOT / 'scripts' / 'run_sim.py', ROOT / 'scripts' / 'run_remote.py'
REMOTE = 'lv,ac,cable'
DURATION_S = 0.5
STEPS = 51
# The participants on B exchange at least their states, the cable force/state and the env requests/samples with A
# every step: a few kB per step in each direction (measured ~25 kB/step each way); 1 kB/step is a floor no
# discovery-only traffic reaches over a 51-step run.
MIN_VETH_BYTES = 1000 * STEPS


def _ip(*args, check=True):
    return subprocess.run(['ip', *args], capture_output=True, text=True, timeout=30, check=check)


@pytest.fixture
def two_hosts():
    """Namespaces iac<d>a / iac<d>b, veth iac<d>va (10.251.d.1/30) -- iac<d>vb (10.251.d.2/30); d is a leased
    domain id (unique on this machine), also the run's ROS domain."""
    if shutil.which('ip') is None or shutil.which('unshare') is None:
        pytest.skip('needs ip (iproute2) and unshare (util-linux)')
    lease = acquire_domain(preferred=domain(66))
    d = lease.domain
    a, b, va, vb = f'iac{d}a', f'iac{d}b', f'iac{d}va', f'iac{d}vb'
    for ns in (a, b):
        _ip('netns', 'del', ns, check=False)         # leftover of an interrupted earlier run of this test
    r = _ip('netns', 'add', a, check=False)
    if r.returncode != 0:
        lease.release()
        if 'Operation not permitted' in r.stderr or 'Permission denied' in r.stderr:
            pytest.skip(f'ip netns is not permitted here ({r.stderr.strip()}): needs root / CAP_SYS_ADMIN')
        raise AssertionError(f'ip netns add {a}: {r.stderr}')
    try:
        _ip('netns', 'add', b)
        _ip('link', 'add', va, 'type', 'veth', 'peer', 'name', vb)
        _ip('link', 'set', va, 'netns', a)
        _ip('link', 'set', vb, 'netns', b)
        addr = {a: f'10.251.{d}.1', b: f'10.251.{d}.2'}
        for ns, dev in ((a, va), (b, vb)):
            _ip('-n', ns, 'addr', 'add', f'{addr[ns]}/30', 'dev', dev)
            _ip('-n', ns, 'link', 'set', dev, 'up')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
        yield {'domain': d, 'a': a, 'b': b, 'va': va, 'addr': addr}
    finally:
        for ns in (a, b):
            _ip('netns', 'del', ns, check=False)     # removes the veth pair too
        _ip('link', 'del', va, check=False)
        lease.release()


def _env(me, peer):
    return dict(os.environ, IAC_MULTI_HOST='1', IAC_MULTI_HOST_INTERFACES=me, IAC_MULTI_HOST_PEERS=peer,
                PYTHONUNBUFFERED='1')


def _kill_tree(p):
    groups = {pgid for pgid, _ in descendants(p.pid).values()} | {p.pid}
    for g in groups:
        try:
            os.killpg(g, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def _veth_bytes(ns, dev):
    out = _ip('-n', ns, '-s', 'link', 'show', dev).stdout.splitlines()
    rx = int(out[out.index(next(l for l in out if l.strip().startswith('RX:'))) + 1].split()[0])
    tx = int(out[out.index(next(l for l in out if l.strip().startswith('TX:'))) + 1].split()[0])
    return rx, tx


def payloads(bag):
    out = {}
    with AnyReader([Path(bag)]) as r:
        for c, t, raw in r.messages():
            if c.topic != '/sim/status':
                out.setdefault(c.topic, []).append((t, bytes(raw)))
    return out


def test_a_run_split_across_two_network_namespaces_equals_the_run_on_one_host(tmp_path, two_hosts):
    h = two_hosts
    d, a, b = h['domain'], h['a'], h['b']
    ia, ib = h['addr'][a], h['addr'][b]
    common = ['--scenario', 'study2_formation', '--duration', str(DURATION_S), '--domain-id', str(d),
              '--run-id', str(new_run_id())]      # both sides: the same run identity
    pa = subprocess.Popen(['ip', 'netns', 'exec', a, sys.executable, str(RUN_SIM), *common, '--out',
                           str(tmp_path / 'a'), '--no-progress', '--remote', REMOTE, '--startup-timeout', '60'],
                          env=_env(ia, ib), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                          start_new_session=True)
    remote_cmd = (f'mount -t tmpfs iac_shm /dev/shm && exec {sys.executable} {RUN_REMOTE} {" ".join(common)} '
                  f'--out {tmp_path / "b"} --participants {REMOTE}')
    pb = subprocess.Popen(['ip', 'netns', 'exec', b, 'unshare', '--mount', '--propagation', 'private', 'sh', '-c',
                           remote_cmd], env=_env(ib, ia), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, start_new_session=True)
    socks_a = {}             # pid -> local addresses of every socket seen in namespace a while the run was on
    try:
        end = time.monotonic() + 120
        while pa.poll() is None and time.monotonic() < end:
            for line in _ip('netns', 'exec', a, 'ss', '-H', '-uatnp', check=False).stdout.splitlines():
                for pid in re.findall(r'pid=(\d+)', line):
                    socks_a.setdefault(int(pid), set()).add(line.split()[4])
            time.sleep(0.1)
        _, err_a = pa.communicate(timeout=120)
        out_b, err_b = pb.communicate(timeout=120)
    finally:
        for p in (pa, pb):
            if p.poll() is None:
                _kill_tree(p)
    assert pa.returncode == 0, err_a
    assert pb.returncode == 0, err_b
    assert err_b.strip().splitlines()[-1] == f'run_remote: done: {REMOTE.replace(",", ", ")} finished', err_b
    rx, tx = _veth_bytes(a, h['va'])
    assert rx > MIN_VETH_BYTES and tx > MIN_VETH_BYTES, (rx, tx)  # the run's data crossed the "network"
    allowed = re.compile(rf'^(127\.0\.0\.1|{re.escape(ia)}):\d+$')
    seen = {pid: addrs for pid, addrs in socks_a.items() if len(addrs) >= 3}
    assert len(seen) >= 5, socks_a                              # >= 3 sockets seen for each of A's 5 processes
    assert {pid: sorted(x for x in addrs if not allowed.match(x)) for pid, addrs in socks_a.items()} == {
        pid: [] for pid in socks_a}                             # only on loopback and the opted-in interface
    assert bag_steps(tmp_path / 'a' / 'bag') == STEPS
    ref = Run(tmp_path / 'ref', duration=DURATION_S, dom=domain(67))   # the same run on one host
    code, last, err = ref.finish()
    assert code == 0, err
    assert payloads(tmp_path / 'a' / 'bag') == payloads(tmp_path / 'ref' / 'bag')


def test_remote_participants_need_the_opt_in_and_known_names(tmp_path, two_hosts):
    env = {k: v for k, v in os.environ.items() if not k.startswith('IAC_MULTI_HOST')}
    r = subprocess.run([sys.executable, str(RUN_SIM), '--scenario', 'study2_formation', '--out', str(tmp_path / 'x'),
                        '--remote', 'lv', '--run-id', '7', '--no-progress'], env=env, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith(
        'run_sim: error: ConfigError: --remote: participants on another host need the multi-host opt-in: '
        'IAC_MULTI_HOST=1'), r.stderr
    a, b = two_hosts['a'], two_hosts['b']
    opt_in = _env(two_hosts['addr'][a], two_hosts['addr'][b])
    for names, message in (('lv,pilot', "--participants: no participant 'pilot' in this run; its participants are: "
                                        'env, lv, ac, cd'),
                           ('recorder', '--participants: recorder runs on the host of run_sim (it is the recorder)'),
                           ('lv,lv', '--participants: listed twice: lv')):
        r = subprocess.run(['ip', 'netns', 'exec', a, sys.executable, str(RUN_REMOTE), '--scenario', 'study2_formation',
                            '--out', str(tmp_path / 'y'), '--participants', names, '--domain-id', '5',
                            '--run-id', '7'],
                           env=opt_in, capture_output=True, text=True, timeout=120)
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and message in r.stderr, r.stderr
    r = subprocess.run([sys.executable, str(RUN_SIM), '--scenario', 'study2_formation', '--out', str(tmp_path / 'z'),
                        '--remote', 'lv', '--no-progress'], env=opt_in, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and '--remote needs --run-id N' in r.stderr, r.stderr
    assert not (tmp_path / 'z').exists()
