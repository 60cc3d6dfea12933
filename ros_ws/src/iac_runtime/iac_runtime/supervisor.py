"""Run plans and their supervision (used by scripts/run_sim.py, scripts/bench.py and the tests).

A *plan* is the list of NodeSpecs of one run: the clock master, the scenario's participants and the recorder.
``processes`` mode starts each spec as its own OS process
(``python -m <module> --ros-args -r __node:=<name> --params-file <out>/params/<name>.yaml``) in its own process
group; ``single`` mode starts one ``python -m iac_runtime.container --plan <out>/plan.json`` process holding all of
them. The supervisor

* stops the run when a child exits early and names it (its last ``error:`` line is the reason);
* relies on the clock master's start-up and step timeouts, which name the participant that never registered
  or went silent (the master writes ``<out>/status.json``; its progress drives the progress bar);
* on SIGINT/SIGTERM stops the run cleanly (master first: it publishes STOPPED, the recorder finalizes the bag),
  then SIGTERM, then SIGKILL to each remaining child's process group -- only the PIDs it started;
* gives every child ``IAC_PARENT_PID``: a child whose supervisor disappeared stops by itself (no orphans).

A spec with a ``config`` (every scenario participant and the recorder) gets it as ``<out>/config/<name>.json``
(lossless JSON, ``iac_runtime.participants.codec``) through the one parameter ``config_file``.
``Supervisor.run`` returns a :class:`RunResult`.
"""
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from iac_core.config import Storage
from iac_core.constants import NS_PER_S
from iac_core.errors import ConfigError

from . import software_version
from .graph import NodeRole, NodeSpec
from .params import CONFIG_PARAM, params_file_dict
from .participants.config import RecorderConfig, write_config

STOP_GRACE_S = 5.0      # time the children get to finish cleanly after the master ended / was told to stop
KILL_GRACE_S = 3.0      # after SIGTERM, before SIGKILL
MASTER_REACT_S = 1.0    # after a child failed, time the master gets to publish FAILED itself
MASTER_SLACK_S = 2.0    # while running, the master's status file must change within its step timeout + this
MASTER_STARTUP_SLACK_S = 30.0   # before: its start-up timeout (counted from its own start, after imports) + this


def make_plan(specs, *, out_dir, dt_ns, last_step, storage='mcap', scenario_file='', scenario_name='',
              mode='processes', step_timeout_s=10.0, startup_timeout_s=60.0, record=True, version=None,
              markers_every_n_steps=None, real_time_factor=0.0):
    """[clock master] + specs + [recorder] for a run writing into out_dir.

    ``markers_every_n_steps``: the recorder writes /viz/markers (MarkerArray of the vehicles and the cable)
    every n-th step; default: every 10th step for a scenario run, none without a scenario file (skeleton)."""
    if markers_every_n_steps is None:
        markers_every_n_steps = 10 if scenario_file else 0
    out_dir = Path(out_dir)
    participants = [s.name for s in specs if s.role not in (NodeRole.FREE, NodeRole.EXTERNAL)]
    rec = None
    if record:
        rec_cfg = RecorderConfig('recorder', str(out_dir / 'bag'), Storage(storage),
                                 tuple(t.recorded() for s in specs for t in s.outputs), str(scenario_file or ''),
                                 scenario_name, version or software_version(), mode, int(markers_every_n_steps))
        rec = NodeSpec('recorder', 'iac_runtime.recorder', {}, [], NodeRole.RECORDER, rec_cfg)
        participants.append('recorder')
    master_params = {
        'expected_participants': participants, 'dt_ns': int(dt_ns), 'last_step': int(last_step),
        'step_timeout_s': float(step_timeout_s), 'startup_timeout_s': float(startup_timeout_s),
        'status_file': str(out_dir / 'status.json')}
    if real_time_factor:
        master_params['real_time_factor'] = float(real_time_factor)
    ext = [s for s in specs if s.role == NodeRole.EXTERNAL]
    if ext:      # the start waits for the external controllers' endpoints too (graph.external_specs)
        master_params['external_publishers'] = [t for s in ext for t in s.params.get('publishes', [])]
        master_params['external_subscribers'] = [t for s in ext for t in s.params.get('subscribes', [])]
    master = NodeSpec('clock_master', 'iac_runtime.clock_master', master_params, [], NodeRole.CLOCK_MASTER)
    plan = [master] + list(specs) + ([rec] if rec is not None else [])   # EXTERNAL specs: recorded, not started
    names = [s.name for s in plan]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ConfigError(f'participant names must be unique, duplicated: {", ".join(dup)}')
    return plan


def node_params(spec, out_dir):
    """The ROS parameters a node is started with: its ``params`` and, for a spec with a configuration, the
    ``config_file`` it is written to (``<out_dir>/config/<name>.json``, written here)."""
    params = dict(spec.params)
    if spec.config is not None:
        params[CONFIG_PARAM] = str(write_config(spec.config, Path(out_dir) / 'config' / f'{spec.name}.json'))
    return params


@dataclass(frozen=True)
class RunResult:
    """How a supervised run ended."""
    state: str                        # 'done' | 'failed' | 'stopped'
    message: str                      # one line: the reason (names the participant and the step on failure)
    exit_code: int                    # 0 done, 1 failed, 130 / 143 stopped by SIGINT / SIGTERM
    status: dict = field(default_factory=dict)       # the clock master's last status.json
    supervisor_wall_s: float = 0.0
    cpu_total_s: dict = field(default_factory=dict)  # child name -> CPU seconds (user + system) or None
    exit_codes: dict = field(default_factory=dict)   # child name -> exit code
    stats: dict = field(default_factory=dict)        # pid -> per-process stepping statistics (read_stats)


class Child:
    def __init__(self, name, popen, log_path):
        self.name, self.popen, self.log_path = name, popen, log_path
        self.pid = popen.pid
        self.returncode = None
        self.rusage = None

    def reap(self, block=False):
        if self.returncode is not None:
            return True
        try:
            pid, status, ru = os.wait4(self.pid, 0 if block else os.WNOHANG)
        except ChildProcessError:
            self.returncode = -1
            return True
        if pid == 0:
            return False
        self.returncode = os.waitstatus_to_exitcode(status)
        self.rusage = ru
        return True

    def signal(self, sig):
        if self.returncode is None:
            try:
                os.killpg(self.pid, sig)     # its own process group (start_new_session): only what we started
                if sig == signal.SIGTERM:
                    os.killpg(self.pid, signal.SIGCONT)   # a stopped (SIGSTOP) process handles SIGTERM only then
            except ProcessLookupError:
                pass

    def describe_exit(self):
        """'exited with code N' or 'was killed by SIGKILL'."""
        rc = self.returncode
        if rc is not None and rc < 0:
            try:
                return f'was killed by {signal.Signals(-rc).name}'
            except ValueError:
                return f'was killed by signal {-rc}'
        return f'exited with code {rc}'

    def reason(self):
        """The child's one-line failure reason: its last 'error:' line, else its last line."""
        try:
            lines = [l.strip() for l in Path(self.log_path).read_text(errors='replace').splitlines() if l.strip()]
        except OSError:
            lines = []
        err = [l for l in lines if l.startswith('error:')]
        if err:
            return err[-1][len('error:'):].strip()
        return lines[-1] if lines else 'no output'


class Progress:
    """Sim time and real-time factor on stderr: a bar on a TTY, a line every period_s otherwise."""

    def __init__(self, total_s, stream=None, period_s=5.0, enabled=True):
        self.total_s, self.stream, self.period_s, self.enabled = total_s, stream or sys.stderr, period_s, enabled
        self.tty = enabled and hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.last = 0.0
        self.drawn = False

    def update(self, status):
        if not self.enabled or not status:
            return
        sim, wall = status.get('sim_time_s', 0.0), status.get('wall_s', 0.0)
        rtf = sim / wall if wall > 0 else 0.0
        now = time.monotonic()
        if self.tty:
            frac = min(1.0, sim / self.total_s) if self.total_s > 0 else 1.0
            bar = '#' * int(30 * frac) + '-' * (30 - int(30 * frac))
            self.stream.write(f'\r[{bar}] {sim:8.2f}/{self.total_s:.2f} s sim  RTF {rtf:6.2f}  '
                              f'{status.get("state", "")}   ')
            self.stream.flush()
            self.drawn = True
        elif now - self.last >= self.period_s:
            self.last = now
            self.stream.write(f'progress: {sim:.2f}/{self.total_s:.2f} s sim, real-time factor {rtf:.2f}, '
                              f'{status.get("state", "")}\n')
            self.stream.flush()

    def close(self):
        if self.tty and self.drawn:
            self.stream.write('\n')
            self.stream.flush()


def _read_status(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


class Supervisor:
    """Start a plan's processes, watch them, stop them. ``run()`` returns a result dict."""

    def __init__(self, plan, out_dir, *, mode='processes', domain_id=None, python=None, progress=None,
                 total_time_s=0.0, extra_env=None, start_delays=None, omit=(), stop_grace_s=STOP_GRACE_S):
        """start_delays {name: s} and omit (names never started) exist for the tests of the handshake.
        stop_grace_s: time the children get to finish by themselves once the run ended (then SIGTERM, SIGKILL)."""
        self.stop_grace_s = float(stop_grace_s)
        self.unresponsive = []    # children that had to be signalled after the grace (hung)
        self.plan, self.out_dir, self.mode = plan, Path(out_dir), mode
        self.start_delays = dict(start_delays or {})
        self.omit = set(omit)
        self.python = python or sys.executable
        self.domain_id = domain_id
        self.progress = progress or Progress(total_time_s, enabled=False)
        self.children = []
        self.stop_signal = None
        self.extra_env = extra_env or {}

    def env(self):
        env = dict(os.environ)
        if env.get('IAC_MULTI_HOST') != '1':
            env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        if self.domain_id is not None:
            env['ROS_DOMAIN_ID'] = str(self.domain_id)
        env['IAC_PARENT_PID'] = str(os.getpid())
        env['IAC_STATS_DIR'] = str(self.out_dir / 'stats')
        env['PYTHONUNBUFFERED'] = '1'
        env.update(self.extra_env)
        return env

    def _spawn(self, name, argv, env):
        log = self.out_dir / 'logs' / f'{name}.log'
        with open(log, 'wb') as f:
            p = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=f, stderr=subprocess.STDOUT, env=env,
                                 start_new_session=True)
        c = Child(name, p, log)
        self.children.append(c)
        return c

    def start(self):
        for sub in ('logs', 'params', 'stats', 'config'):
            d = self.out_dir / sub
            if sub in ('stats', 'config') and d.exists():
                shutil.rmtree(d)
            d.mkdir(parents=True, exist_ok=True)
        st = self.out_dir / 'status.json'
        if st.exists():
            st.unlink()
        env = self.env()
        if self.mode in ('single', 'batch'):
            plan_path = self.out_dir / 'plan.json'
            specs = [{'name': s.name, 'module': s.module, 'params': node_params(s, self.out_dir), 'role': str(s.role)}
                     for s in self.plan if s.role != NodeRole.EXTERNAL]
            plan_path.write_text(json.dumps({'specs': specs}, indent=1))
            argv = [self.python, '-m', 'iac_runtime.container', '--plan', str(plan_path)]
            self._spawn('container', argv + (['--batch'] if self.mode == 'batch' else []), env)
            return
        t0 = time.monotonic()
        order = sorted((s for s in self.plan if s.name not in self.omit and s.role != NodeRole.EXTERNAL),
                       key=lambda s: self.start_delays.get(s.name, 0.0))
        for s in order:
            pf = self.out_dir / 'params' / f'{s.name}.yaml'
            pf.write_text(yaml.safe_dump(params_file_dict(node_params(s, self.out_dir)), sort_keys=False))
            delay = self.start_delays.get(s.name, 0.0) - (time.monotonic() - t0)
            if delay > 0:
                time.sleep(delay)
            self._spawn(s.name, [self.python, '-m', s.module, '--ros-args', '-r', f'__node:={s.name}',
                                 '--params-file', str(pf)], env)

    def _master(self):
        return next(c for c in self.children if c.name in ('clock_master', 'container'))

    def _on_signal(self, signum, _frame):
        self.stop_signal = signum

    def run(self, install_signals=True):
        """Start, supervise until the end (:meth:`_watch`), stop what is left, return the :class:`RunResult`."""
        old = {}
        if install_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                old[sig] = signal.signal(sig, self._on_signal)
        t0 = time.monotonic()
        failure = None
        try:
            try:
                self.start()
            except BaseException:
                self._shutdown(first_master=True, grace_s=0.5)   # never leave a half-started run behind
                raise
            failure, master_hung = self._watch()
            self._stop(failure, master_hung)
        finally:
            for sig, h in old.items():
                signal.signal(sig, h)
            self.progress.close()
        status = _read_status(self.out_dir / 'status.json') or {}
        self.progress.update(status)
        state, msg, code = self._verdict(status, failure)
        cpu = {c.name: (c.rusage.ru_utime + c.rusage.ru_stime) if c.rusage else None for c in self.children}
        return RunResult(state, msg, code, status, time.monotonic() - t0, cpu,
                         {c.name: c.returncode for c in self.children}, self.read_stats())

    def _watch(self):
        """Watch the run until it ends -> (failure or None, master hung). It ends when a signal arrives, the master
        exits, the master stops updating its status file (hung), or another child exits early."""
        master = self._master()
        status_path = self.out_dir / 'status.json'
        step_to, start_to = self._master_timeouts()
        t_watch, last_mtime = time.monotonic(), None
        while True:
            time.sleep(0.05)
            status = _read_status(status_path)
            self.progress.update(status)
            for c in self.children:
                c.reap()
            if self.stop_signal is not None or master.returncode is not None:
                return None, False
            # watchdog on the master itself: while running it rewrites status.json every progress period
            try:
                mtime = status_path.stat().st_mtime_ns
            except OSError:
                mtime = None
            now = time.monotonic()
            if mtime != last_mtime:
                t_watch, last_mtime = now, mtime
            running = bool(status) and status.get('state') == 'running'
            limit = step_to + MASTER_SLACK_S if running else start_to + MASTER_STARTUP_SLACK_S
            if (running or mtime is None) and now - t_watch > limit:
                return f'{master.name} stopped responding: no status update for {now - t_watch:.1f} s (hung)', True
            early = [c for c in self.children if c.returncode is not None and c is not master]
            if early and (early[0].returncode != 0 or not self._status_final(status_path)):
                return self._early_exit(early[0], status_path), False

    def _early_exit(self, c, status_path):
        """The failure of a child that exited before the run ended, or None if the master ended the run itself
        (its message then names the node and the step)."""
        if c.returncode < 0:    # killed by a signal: its log holds no reason
            failure = f'{c.name} {c.describe_exit()} before the run ended'
        else:
            failure = f'{c.name} exited with code {c.returncode} before the run ended: {c.reason()}'
        # the master usually learned it too (error ack): let it end the run by itself first
        end = time.monotonic() + MASTER_REACT_S
        while time.monotonic() < end and not self._status_final(status_path):
            time.sleep(0.05)
        if c.returncode > 0 and (_read_status(status_path) or {}).get('state') == 'failed':
            return None
        return failure

    def _stop(self, failure, master_hung):
        """Stop the children that are left, in the way the run ended."""
        master = self._master()
        abnormal = self.stop_signal is not None or failure is not None
        # the master ended without a final status (it crashed): nobody will tell the others, stop them now
        crashed = master.returncode is not None and not self._status_final(self.out_dir / 'status.json')
        if master_hung:          # nobody ticks any more: stop everybody at once (SIGTERM + SIGCONT)
            self._shutdown(first_master=False, grace_s=0.0)
        else:
            self._shutdown(first_master=abnormal, grace_s=0.5 if crashed else self.stop_grace_s)

    def _verdict(self, status, failure):
        """(state, message, exit code) of the ended run from the master's final status, the children's exit
        codes, the supervisor's own failure finding and a stop signal."""
        master = self._master()
        if self.stop_signal is not None:
            return ('stopped', f'stopped by {signal.Signals(self.stop_signal).name}',
                    130 if self.stop_signal == signal.SIGINT else 143)
        if failure:
            return 'failed', failure, 1
        if status.get('state') == 'done' and master.returncode == 0:
            bad = [c for c in self.children if c.returncode not in (0, None)]
            if bad:
                return 'failed', f'{bad[0].name} exited with code {bad[0].returncode}: {bad[0].reason()}', 1
            return 'done', status.get('message', 'done'), 0
        if (master.returncode or 0) < 0 and status.get('state') not in ('done', 'failed', 'stopped'):
            return 'failed', f'{master.name} {master.describe_exit()} before the run ended', 1
        state = status.get('state', 'failed')
        msg = status.get('message') or f'clock_master exited with code {master.returncode}: {master.reason()}'
        # hung = did not answer the master's final status (no goodbye) and did not exit within the grace
        no_bye = status.get('no_goodbye')
        hung = [n for n in self.unresponsive if n != master.name and (no_bye is None or n in no_bye)]
        if hung and status.get('state') == 'failed':
            msg += f'; not responding (hung): {", ".join(hung)}'
        return state, msg, 1

    def _master_timeouts(self):
        """(step_timeout_s, startup_timeout_s) of the plan's clock master."""
        for spec in self.plan:
            if spec.role == NodeRole.CLOCK_MASTER:
                return (float(spec.params.get('step_timeout_s', 10.0)),
                        float(spec.params.get('startup_timeout_s', 60.0)))
        return 10.0, 60.0

    def _status_final(self, path):
        st = _read_status(path)
        return bool(st) and st.get('state') in ('done', 'failed', 'stopped')

    def _wait_all(self, timeout):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(c.reap() for c in self.children):
                return True
            time.sleep(0.05)
        return all(c.reap() for c in self.children)

    def _shutdown(self, first_master=False, grace_s=STOP_GRACE_S):
        master = next((c for c in self.children if c.name in ('clock_master', 'container')), None)
        if first_master and master is not None and master.returncode is None:
            master.signal(signal.SIGTERM)       # master publishes STOPPED: everybody finishes, the bag closes
        if self._wait_all(grace_s):
            return
        if grace_s > 0:
            self.unresponsive = [c.name for c in self.children if c.returncode is None]
        for c in self.children:
            c.signal(signal.SIGTERM)
        if self._wait_all(KILL_GRACE_S):
            return
        for c in self.children:
            c.signal(signal.SIGKILL)
        for c in self.children:
            c.reap(block=True)

    def read_stats(self):
        """Per-process CPU/wall of the stepping phase from <out>/stats/*.json (one entry per pid)."""
        by_pid = {}
        for f in sorted((self.out_dir / 'stats').glob('*.json')):
            try:
                d = json.loads(f.read_text())
            except (OSError, ValueError):
                continue
            by_pid.setdefault(d.get('pid'), []).append(dict(d, name=f.stem))
        return by_pid


def steps_and_times(plan):
    """(dt_ns, last_step) of a plan (from the clock master's params)."""
    m = plan[0].params
    return int(m['dt_ns']), int(m['last_step'])


def run_cpu_per_step_us(stats, steps):
    """CPU per step [us] summed over the processes, stepping phase only (one entry per pid)."""
    if not stats or not steps:
        return None
    total = sum(max(e.get('cpu_s', 0.0) for e in entries) for entries in stats.values())
    return total / steps * 1e6


def duration_s(plan):
    dt, last = steps_and_times(plan)
    return last * dt / NS_PER_S
