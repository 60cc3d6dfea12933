"""Multi-host runs: some participants of a run's plan on another host (docs/architecture.md, "Isolation and
multi-host").

On the main host ``scripts/run_sim.py --remote lv,cd ...`` starts the clock master, the recorder and every other
participant, and waits for the named ones to register from elsewhere. On each other host
``scripts/run_remote.py --participants lv,cd ...`` (the same scenario arguments) builds the same plan and starts only
the named participants; they register with the main host's clock master, step with it, and stop on its final
status. Both sides need the multi-host opt-in (``IAC_MULTI_HOST=1``, ``IAC_MULTI_HOST_INTERFACES``,
``IAC_MULTI_HOST_PEERS``: ``iac_runtime.dds_profile``) and the same ``--domain-id``.

:func:`check_remote_names` validates a ``--remote`` / ``--participants`` list against a plan (once, before anything
starts); :func:`run_participants` supervises the named participants on the remote host.
"""
import signal
import sys
import time
from typing import List, Sequence, Tuple

from iac_core.errors import ConfigError

from .dds_profile import ENV_MULTI_HOST, settings_from_env

__all__ = ['check_remote_names', 'run_participants', 'LOCAL_ONLY_ROLES']

LOCAL_ONLY_ROLES = ('clock_master', 'recorder')   # run_sim watches the master's status file and owns the bag
STOP_GRACE_S = 10.0     # after a signal: time the participants get to stop cleanly before SIGKILL


def check_remote_names(plan, names: Sequence[str], option: str, mode: str = 'processes') -> List[str]:
    """The validated list of participant names that run on another host. ConfigError (naming ``option``) for an
    empty or unknown name, the clock master or the recorder, a mode other than processes, or a missing opt-in."""
    names = [n.strip() for n in names if n.strip()]
    if not names:
        return []
    if mode != 'processes':
        raise ConfigError(f'{option}: participants on another host need --mode processes (got {mode})')
    if not settings_from_env().multi_host:
        raise ConfigError(f'{option}: participants on another host need the multi-host opt-in: {ENV_MULTI_HOST}=1 '
                          'with IAC_MULTI_HOST_INTERFACES and IAC_MULTI_HOST_PEERS (docs/architecture.md)')
    by_name = {s.name: s for s in plan}
    for n in names:
        if n not in by_name:
            raise ConfigError(f'{option}: no participant {n!r} in this run; its participants are: '
                              f'{", ".join(s.name for s in plan if s.role not in LOCAL_ONLY_ROLES)}')
        if by_name[n].role in LOCAL_ONLY_ROLES:
            raise ConfigError(f'{option}: {n} runs on the host of run_sim (it is the {by_name[n].role})')
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f'{option}: listed twice: {", ".join(dup)}')
    return names


def run_participants(plan, names: Sequence[str], out_dir, *, domain_id=None, stream=None) -> Tuple[int, str]:
    """Start the named participants of ``plan`` as processes (their logs and params in ``out_dir``), wait until
    every one has exited, and return (exit code, one-line message). SIGINT/SIGTERM stop them (SIGTERM, then
    SIGKILL after STOP_GRACE_S). A participant stops by itself on the run's final status; if this process dies,
    they stop too (``IAC_PARENT_PID``)."""
    from .supervisor import Supervisor
    stream = stream or sys.stderr
    specs = [s for s in plan if s.name in set(names)]
    sup = Supervisor(specs, out_dir, mode='processes', domain_id=domain_id)
    got = {}

    def on_signal(signum, _frame):
        got.setdefault('signal', signum)
    old = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            sup.start()
        except BaseException:
            for c in sup.children:
                c.signal(signal.SIGKILL)
            raise
        print(f'run_remote: started {", ".join(c.name for c in sup.children)}; waiting for the run', file=stream,
              flush=True)
        t_signal = None
        while not all(c.reap() for c in sup.children):
            if 'signal' in got and t_signal is None:
                t_signal = time.monotonic()
                for c in sup.children:
                    c.signal(signal.SIGTERM)
            if t_signal is not None and time.monotonic() - t_signal > STOP_GRACE_S:
                for c in sup.children:
                    c.signal(signal.SIGKILL)
            time.sleep(0.05)
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
    if 'signal' in got:
        name = signal.Signals(got['signal']).name
        return (130 if got['signal'] == signal.SIGINT else 143), f'stopped by {name}'
    bad = [c for c in sup.children if c.returncode != 0]
    if bad:
        c = bad[0]
        why = c.describe_exit() if c.returncode < 0 else f'exited with code {c.returncode}: {c.reason()}'
        return 1, f'{c.name} {why}'
    return 0, f'{", ".join(c.name for c in sup.children)} finished'
