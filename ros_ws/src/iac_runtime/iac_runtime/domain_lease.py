"""Advisory leases of ROS domain ids on this machine, so that runs started by different sessions do not share one.

Two runs on the same ``ROS_DOMAIN_ID`` cross-talk (docs/reliability.md, "Isolation"): e.g. run B's ``env`` registers
with run A's clock master, which refuses it ("participant "env" is already registered by pid ...") and B fails --
the cause of the reliability tests' rare failure while other sessions ran their tests on the same machine (their
domain ids are derived from each session's base id plus fixed offsets, so two sessions' ranges overlap).

A lease is an exclusive ``flock`` on ``<tmp>/iac_ros_domains/<id>.lock``: held while the lock file stays open,
released by :meth:`DomainLease.release`, by garbage collection, or by the kernel when the holder dies (no stale
leases). A domain is also skipped while any UDP socket of this network namespace is bound to one of its RTPS ports
(``7400 + 250 d`` to ``+ 249``: every DDS participant on the domain binds some), so a process that uses the id
without a lease (a ROS tool, a test session of an older checkout) is avoided when it is already running; one that
starts later on the same id is not seen.

    with acquire(preferred=42) as lease:   # 42 if nobody holds it, else the lowest free id
        run_on(lease.domain)
"""
import fcntl
import os
import tempfile
import time
from pathlib import Path
from typing import Iterable, Optional

from iac_core.errors import ConfigError

__all__ = ['DomainLease', 'acquire', 'try_acquire', 'ports_in_use', 'LEASE_DIR', 'DOMAIN_IDS']

# Fast DDS' default port mapping covers domain ids 0..232 per host; run_sim accepts 0..101. 0 is everyone's default.
DOMAIN_IDS = range(1, 102)
PORT_BASE, DOMAIN_GAIN = 7400, 250         # RTPS port mapping (the DDSI-RTPS defaults Fast DDS uses)
LEASE_DIR = Path(tempfile.gettempdir()) / 'iac_ros_domains'
_RETRY_S = 0.2          # poll period while every candidate is leased


class DomainLease:
    """An exclusive lease of one domain id (see the module docstring)."""

    def __init__(self, domain: int, fileobj):
        self.domain = int(domain)
        self._file = fileobj

    @property
    def held(self) -> bool:
        return self._file is not None

    def release(self) -> None:
        f, self._file = self._file, None
        if f is not None:
            f.close()          # closing the descriptor drops the flock

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()
        return False

    def __repr__(self):
        return f'DomainLease({self.domain}, held={self.held})'


def _lease_dir() -> Path:
    if not LEASE_DIR.is_dir():
        LEASE_DIR.mkdir(parents=True, exist_ok=True)
        try:
            os.chmod(LEASE_DIR, 0o1777)     # shared by every user of the machine (sticky, like /tmp)
        except OSError:
            pass
    return LEASE_DIR


def ports_in_use(domain: int) -> bool:
    """True if a UDP socket of this network namespace is bound to a port of ``domain``'s RTPS block."""
    lo = PORT_BASE + DOMAIN_GAIN * int(domain)
    for table in ('/proc/net/udp', '/proc/net/udp6'):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            f = line.split()
            if len(f) > 1 and ':' in f[1] and lo <= int(f[1].rsplit(':', 1)[1], 16) < lo + DOMAIN_GAIN:
                return True
    return False


def try_acquire(domain: int, *, check_ports: bool = True) -> Optional[DomainLease]:
    """The lease of ``domain`` if nobody holds it (and, with ``check_ports``, no socket uses its ports), else None."""
    if not 0 <= int(domain) <= 232:
        raise ConfigError(f'ROS domain id must be in 0..232 (Fast DDS default ports), got {domain}')
    path = _lease_dir() / f'{int(domain)}.lock'
    fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
    f = os.fdopen(fd, 'r+')
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        return None
    if check_ports and ports_in_use(domain):
        f.close()
        return None
    f.seek(0)
    f.truncate()
    f.write(f'{os.getpid()}\n')          # for a human looking at who holds it
    f.flush()
    return DomainLease(domain, f)


def acquire(preferred: Optional[int] = None, *, candidates: Iterable[int] = DOMAIN_IDS,
            timeout_s: float = 120.0) -> DomainLease:
    """A lease of ``preferred`` if it is free, else of the first free id of ``candidates``; waits (polling) while
    all are leased, up to ``timeout_s`` (then ConfigError naming the lease directory)."""
    cands = list(candidates)
    order = ([int(preferred)] if preferred is not None else []) + [d for d in cands if d != preferred]
    deadline = time.monotonic() + timeout_s
    while True:
        for d in order:
            lease = try_acquire(d)
            if lease is not None:
                return lease
        if time.monotonic() > deadline:
            raise ConfigError(f'no free ROS domain id: all of {cands[0]}..{cands[-1]} are leased by other runs '
                              f'(lock files in {LEASE_DIR}) for {timeout_s:g} s')
        time.sleep(_RETRY_S)
