"""Advisory ROS domain leases (iac_runtime.domain_lease): two holders never get the same id, a dead holder's lease is
free again, and a full machine is reported. Truth: flock semantics (an exclusive lock has one holder; the kernel
drops it when the holder's descriptor closes, also when the process is SIGKILLed)."""
import signal
import subprocess
import sys
import time

import pytest

from iac_core.errors import ConfigError
from iac_runtime import domain_lease as D

PREFERRED = 97      # any id; the tests only require that the leases they take are distinct and released


def test_two_leases_preferring_one_id_get_different_ids():
    with D.acquire(preferred=PREFERRED) as a, D.acquire(preferred=a.domain) as b:
        assert a.held and b.held and a.domain != b.domain
        assert D.try_acquire(a.domain) is None and D.try_acquire(b.domain) is None
    again = D.try_acquire(a.domain)          # released by the with block
    assert again is not None
    again.release()


@pytest.mark.subprocess
def test_a_lease_held_by_another_process_is_skipped_and_freed_when_it_dies():
    with D.acquire(preferred=PREFERRED) as probe:
        d = probe.domain
    child = subprocess.Popen([sys.executable, '-c',
                              'import sys, time\nfrom iac_runtime.domain_lease import try_acquire\n'
                              f'l = try_acquire({d})\nprint("held" if l else "busy", flush=True)\ntime.sleep(600)'],
                             stdout=subprocess.PIPE, text=True)
    try:
        assert child.stdout.readline().strip() == 'held'
        with D.acquire(preferred=d) as mine:
            assert mine.domain != d                      # held elsewhere: another id
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        lease = None
        end = time.monotonic() + 10
        while lease is None and time.monotonic() < end:
            lease = D.try_acquire(d)                     # the kernel dropped the dead holder's lock
            time.sleep(0.05)
        assert lease is not None and lease.domain == d
        lease.release()
    finally:
        if child.poll() is None:
            child.kill()


def test_no_free_id_is_reported_with_the_lock_directory():
    with D.acquire(preferred=PREFERRED) as a:
        with pytest.raises(ConfigError, match=f'no free ROS domain id: all of {a.domain}..{a.domain} are leased'):
            D.acquire(preferred=a.domain, candidates=[a.domain], timeout_s=0.3)


def test_out_of_range_id_is_refused():
    with pytest.raises(ConfigError, match='must be in 0..232'):
        D.try_acquire(500)


def test_a_domain_whose_ports_are_bound_is_skipped():
    """A participant that holds no lease (e.g. a plain ROS tool) is seen by its sockets: a UDP socket on a port of
    the domain's RTPS block (7400 + 250 d + 10: participant 0's discovery port) makes the domain busy."""
    import socket
    s, d, preferred = None, None, PREFERRED
    for _ in range(20):            # a free domain whose discovery port this test can bind (another's: try the next)
        with D.acquire(preferred=preferred) as probe:
            d = probe.domain
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.bind(('127.0.0.1', D.PORT_BASE + D.DOMAIN_GAIN * d + 10))
            break
        except OSError:
            s.close()
            s, preferred = None, 1 + d % 100
    assert s is not None, 'no domain with a bindable discovery port among 20 free ones'
    try:
        assert D.ports_in_use(d)
        assert D.try_acquire(d) is None
        with D.acquire(preferred=d) as other:
            assert other.domain != d
    finally:
        s.close()
    deadline = time.monotonic() + 5.0     # the closed socket's port is free again at once; allow a late reader
    while D.ports_in_use(d) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not D.ports_in_use(d)
    lease = D.try_acquire(d)
    assert lease is not None
    lease.release()
