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

__all__ = ['DomainLease', 'acquire', 'try_acquire', 'ports_in_use', 'LEASE_DIR', 'DOMAIN_IDS', 'holder_pid',
           'free_domains', 'DomainBusy', 'lease_for_run']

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


class DomainBusy(ConfigError):
    """The run's explicit domain is leased by another run on this machine."""


def holder_pid(domain: int) -> Optional[int]:
    """The pid the holder of ``domain``'s lease wrote into its lock file (None if unreadable)."""
    try:
        return int((_lease_dir() / f'{int(domain)}.lock').read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _ancestors() -> set:
    """This process and its ancestors (pids, from /proc)."""
    out, pid = set(), os.getpid()
    while pid > 1 and pid not in out:
        out.add(pid)
        try:
            stat = Path(f'/proc/{pid}/stat').read_text()
            pid = int(stat[stat.rindex(')') + 2:].split()[1])
        except (OSError, ValueError, IndexError):
            break
    return out


def free_domains(n: int = 5, candidates: Iterable[int] = DOMAIN_IDS) -> list:
    """Up to ``n`` domain ids nobody holds a lease of (and whose ports are unused) right now."""
    out = []
    for d in candidates:
        lease = try_acquire(d)
        if lease is not None:
            lease.release()
            out.append(d)
            if len(out) >= n:
                break
    return out


def lease_for_run(domain: Optional[int], *, share: bool = False, preferred: Optional[int] = None):
    """The domain a run uses and its lease, held for the run's lifetime: (domain, DomainLease or None, note).

    ``domain`` None (nothing explicit): the lease of ``preferred`` if free, else of the lowest free id. An explicit
    ``domain``: its lease; if another run holds it, :class:`DomainBusy` naming the domain, its holder and free
    ids -- unless ``share`` (then the run goes on without the lease: run identity keeps the runs apart), or the
    holder is an ancestor of this process (a caller that leased the domain for its runs: the test sessions)."""
    if domain is None:
        lease = acquire(preferred=preferred, timeout_s=0.0)
        return lease.domain, lease, 'picked'
    lease = try_acquire(domain, check_ports=False)
    if lease is not None:
        return int(domain), lease, 'leased'
    holder = holder_pid(domain)
    if holder is not None and holder in _ancestors():
        return int(domain), None, 'leased by the caller'
    if share:
        return int(domain), None, 'shared'
    free = free_domains()
    raise DomainBusy(f'ROS domain {domain} is in use by another run on this machine (lease held by pid '
                     f'{holder if holder is not None else "?"}; {LEASE_DIR / f"{int(domain)}.lock"}): pick a free one '
                     f'with --domain-id ({", ".join(map(str, free)) or "none free"}), leave --domain-id and '
                     f'ROS_DOMAIN_ID unset to get one, or add --share-domain to run beside it')
