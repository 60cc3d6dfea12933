"""Loopback-only sockets (issue 12): no socket of a run binds to a wildcard or non-loopback address.

Truth: the kernel's socket table (``ss -H -uatnp``: every UDP and TCP socket with its owner's pid), read while a
study-2 run is stepping, for every process of the run (run_sim's descendants); the same for ``play_bag.py``
replaying the bag. Without the runtime's DDS profile (main before this change) the 8 processes of a study-2 run
held 40 UDP sockets, 32 on 0.0.0.0 and 8 on the machine's external address.
"""
import json
import os
import re
import select
import shutil
import signal
import subprocess
import sys
import time

import pytest

from reliability_tools import RUN_SIM, ROOT, descendants, domain
from iac_runtime.domain_lease import acquire as acquire_domain
from iac_runtime import dds_profile

pytestmark = [pytest.mark.ros, pytest.mark.subprocess,
              pytest.mark.skipif(shutil.which('ss') is None, reason='needs ss (iproute2) to list sockets')]

# Fast DDS opens per participant at least a metatraffic and a user-data unicast input socket and one send socket:
# a check that saw fewer than this many sockets per process did not see the run's sockets at all.
MIN_SOCKETS_PER_PROCESS = 3
LOOPBACK = re.compile(r'^(udp|tcp) 127\.0\.0\.1:\d+$')


def sockets_of(pids):
    """{pid: ['udp|tcp <local address>:<port>' of every UDP/TCP socket]} from ``ss -H -uatnp``."""
    out = subprocess.run(['ss', '-H', '-uatnp'], capture_output=True, text=True, timeout=30, check=True).stdout
    by_pid = {}
    for line in out.splitlines():
        owners = {int(p) for p in re.findall(r'pid=(\d+)', line)}
        for pid in owners & set(pids):
            f = line.split()             # Netid State Recv-Q Send-Q Local:Port Peer:Port Process
            by_pid.setdefault(pid, []).append(f'{f[0]} {f[4]}')
    return by_pid


def _wait_running(out, p, n_steps, timeout=120.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert p.poll() is None, p.communicate()[1][-2000:]
        try:
            st = json.loads((out / 'status.json').read_text())
        except (OSError, ValueError):
            st = {}
        if st.get('state') == 'running' and st.get('steps_completed', 0) >= n_steps:
            return
        time.sleep(0.1)
    raise AssertionError(f'run did not reach {n_steps} steps within {timeout} s')


def _stop(p):
    if p.poll() is None:
        os.killpg(p.pid, signal.SIGINT)
    try:
        return p.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        raise


@pytest.mark.parametrize('mode, n_processes', [('processes', 8), ('single', 1)])
def test_every_socket_of_a_run_is_bound_to_loopback(tmp_path, mode, n_processes):
    with acquire_domain(preferred=domain(60)) as lease:
        out = tmp_path / 'out'
        p = subprocess.Popen([sys.executable, str(RUN_SIM), '--scenario', 'study2_formation', '--out', str(out),
                              '--mode', mode, '--duration', '60', '--no-progress', '--domain-id', str(lease.domain)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            _wait_running(out, p, 20)
            pids = list(descendants(p.pid))
            socks = sockets_of(pids)
        finally:
            _, err = _stop(p)
    assert p.returncode == 130, err
    assert len(socks) == n_processes, (socks, pids)            # every node process has sockets and was seen
    for pid, addrs in socks.items():
        assert len(addrs) >= MIN_SOCKETS_PER_PROCESS, (pid, addrs)
        bad = [a for a in addrs if not LOOPBACK.match(a)]
        assert bad == [], f'pid {pid}: sockets not on loopback: {bad} (all: {addrs})'


def test_play_bag_sockets_are_bound_to_loopback(tmp_path):
    from iac_analysis.synthetic import SyntheticTruth, write_synthetic_bag
    bag = tmp_path / 'bag'
    write_synthetic_bag(bag, SyntheticTruth(duration_s=2.0))
    with acquire_domain(preferred=domain(61)) as lease:
        p = subprocess.Popen([sys.executable, str(ROOT / 'scripts' / 'play_bag.py'), str(bag), '--loop', '--rate', '1',
                              '--domain-id', str(lease.domain)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        try:
            # it is replaying (every publisher created) once it reports its first pass over the 2 s bag
            end = time.monotonic() + 120
            line = ''
            while time.monotonic() < end and not line.startswith('play_bag: published'):
                assert p.poll() is None, p.communicate()[1]
                if select.select([p.stdout], [], [], 1.0)[0]:
                    line = p.stdout.readline()
            assert line.startswith('play_bag: published'), line
            socks = sockets_of([p.pid])
        finally:
            _, err = _stop(p)
    assert p.returncode == 130, err
    addrs = socks.get(p.pid, [])
    assert len(addrs) >= MIN_SOCKETS_PER_PROCESS, addrs
    assert [a for a in addrs if not LOOPBACK.match(a)] == [], addrs


def test_shipped_loopback_profile_is_the_generated_one():
    """dds_loopback.xml (usable by a user's own tools) is exactly what dds_profile generates for loopback."""
    assert dds_profile.LOOPBACK_PROFILE_FILE.read_text() == dds_profile.profile_xml()


def test_apply_sets_the_profile_and_removes_what_would_bypass_it():
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': '192.0.2.7',
           'ROS_DISCOVERY_SERVER': '192.0.2.7:11811', 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'ROS_LOCALHOST_ONLY': '1'}
    s = dds_profile.apply(env)
    assert not s.multi_host
    assert env == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
                   'FASTRTPS_DEFAULT_PROFILES_FILE': str(dds_profile.LOOPBACK_PROFILE_FILE)}


@pytest.mark.parametrize('env, message', [
    ({'IAC_MULTI_HOST': 'yes'}, "IAC_MULTI_HOST='yes': expected 1"),
    ({'IAC_MULTI_HOST': '1', 'IAC_MULTI_HOST_PEERS': '10.0.0.2'}, 'needs IAC_MULTI_HOST_INTERFACES'),
    ({'IAC_MULTI_HOST': '1', 'IAC_MULTI_HOST_INTERFACES': '10.255.254.253'}, 'needs IAC_MULTI_HOST_PEERS'),
    ({'IAC_MULTI_HOST': '1', 'IAC_MULTI_HOST_INTERFACES': '10.255.254.253', 'IAC_MULTI_HOST_PEERS': '10.0.0.2'},
     'IAC_MULTI_HOST_INTERFACES: 10.255.254.253 is not an address of this host'),
    ({'IAC_MULTI_HOST': '1', 'IAC_MULTI_HOST_INTERFACES': 'eth0', 'IAC_MULTI_HOST_PEERS': '10.0.0.2'},
     "IAC_MULTI_HOST_INTERFACES: 'eth0' is not an IPv4 address"),
    ({'IAC_MULTI_HOST': '1', 'IAC_MULTI_HOST_INTERFACES': '127.0.0.1', 'IAC_MULTI_HOST_PEERS': '10.0.0.2'},
     '127.0.0.1 is always allowed'),
])
def test_bad_multi_host_settings_are_named(env, message):
    from iac_core.errors import ConfigError
    with pytest.raises(ConfigError) as e:
        dds_profile.settings_from_env(env)
    assert message in str(e.value)


def test_run_sim_rejects_bad_multi_host_settings_before_creating_anything(tmp_path):
    out = tmp_path / 'out'
    r = subprocess.run([sys.executable, str(RUN_SIM), '--scenario', 'skeleton', '--out', str(out), '--no-progress'],
                       env=dict(os.environ, IAC_MULTI_HOST='1', IAC_MULTI_HOST_PEERS='10.0.0.2'),
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        'run_sim: error: ConfigError: IAC_MULTI_HOST=1 needs IAC_MULTI_HOST_INTERFACES: the IPv4 address(es) of this '
        'host the run may use (e.g. the address of the interface facing the other hosts)']
    assert not out.exists()
