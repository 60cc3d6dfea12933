"""The clock master: owns sim time (integer ns), registers the participants, ticks the lock-step.

Protocol (docs/architecture.md, "Per-step sequence"):
1. Start-up: every participant resends ``Register`` (its inputs/outputs and how many endpoints each has
   matched) every 0.1 s. The master answers ``RegisterAck``; once every expected participant is registered
   and every endpoint of the run graph is matched (publisher and subscription counts reach the numbers the
   registered graph implies -- a graph match can precede endpoint matching), it answers ``ready`` and starts.
2. Step k: publish ``/clock`` (t_k) and ``/sim/tick`` (k, t_k, dt, last step); wait for a ``StepAck`` of k
   from every participant; then k+1. Steps 0..last_step, t_k = k * dt_ns exactly.
3. End: ``RunStatus`` DONE (all steps acknowledged), FAILED (a participant reported an error, or a
   participant stayed silent longer than ``step_timeout_s`` -- the message names it -- or start-up timed
   out naming the participants that never registered or whose endpoints never matched), or STOPPED (signal).
   The master then lingers until every participant said goodbye (or ``linger_s``) so the final status
   reaches them, writes ``status_file`` (JSON) and exits 0 (DONE), 1 (FAILED) or 2 (STOPPED).

Parameters: expected_participants (string[]), dt_ns (int > 0), last_step (int >= 0), step_timeout_s,
startup_timeout_s, linger_s, status_file (string, '' = none), progress_period_s.
"""
import json
import os
import time
from collections import Counter

from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from iac_core.errors import ConfigError
from iac_interfaces.msg import Register, RegisterAck, RunStatus, StepAck, StepTick

from . import qos as Q
from . import topics as T
from iac_core.constants import NS_PER_S

from .lockstep import (END_PREFIX, GOODBYE_STEP, Agent, LightTick, as_msg, clock_cdr, parse_ack,
                       participant_main, tick_cdr, time_msg)

EXIT_CODES = {RunStatus.DONE: 0, RunStatus.FAILED: 1, RunStatus.STOPPED: 2}
STATE_NAMES = {RunStatus.WAITING: 'waiting', RunStatus.RUNNING: 'running', RunStatus.DONE: 'done',
               RunStatus.FAILED: 'failed', RunStatus.STOPPED: 'stopped'}


class ClockMaster(Agent):
    def __init__(self, name='clock_master', *, context=None, parameter_overrides=None, use_global_arguments=True):
        super().__init__(name, context=context, parameter_overrides=parameter_overrides,
                         use_global_arguments=use_global_arguments)
        n = self.node
        n.declare_parameter('expected_participants', Parameter.Type.STRING_ARRAY)
        try:
            expected = list(n.get_parameter('expected_participants').value or [])
        except Exception:  # noqa: BLE001 -- unset parameter
            expected = []
        if not expected or len(set(expected)) != len(expected) or not all(expected):
            raise ConfigError(f'{self.name}: parameter expected_participants must be a non-empty list of unique '
                              f'names, got {expected!r}')
        self.expected = expected
        self.dt_ns = self.declare('dt_ns', 10_000_000, 'macro step [ns]', lo=1, hi=3600 * NS_PER_S)
        self.last_step = self.declare('last_step', 100, 'index of the final step (steps 0..last_step)',
                                      lo=0, hi=10**12)
        self.step_timeout_s = self.declare('step_timeout_s', 10.0, 'silence that fails the run [s]', lo=0.01)
        self.startup_timeout_s = self.declare('startup_timeout_s', 60.0, 'registration timeout [s]', lo=0.1)
        self.linger_s = self.declare('linger_s', 2.0, 'max wait for goodbyes after the end [s]', lo=0.0)
        self.status_file = self.declare('status_file', '', 'JSON file with the final/progress status')
        self.progress_period_s = self.declare('progress_period_s', 0.5, 'status_file update period [s]', lo=0.05)
        # real-time pacing: tick k is issued no earlier than t_first_tick + t_k / real_time_factor (0: as fast as
        # possible). For runs with free-running external nodes or hardware in the loop.
        self.real_time_factor = self.declare('real_time_factor', 0.0, 'sim time / wall time to hold (0: as fast as '
                                             'possible)', lo=0.0, hi=1e6)
        self._due = None              # (k, monotonic time) of a paced tick not issued yet
        self.pacing_late_steps = 0    # ticks issued later than due by more than one macro step of wall time
        # topics an external controller (a node run_sim does not start) publishes / subscribes: the start waits
        # until the participants' endpoints of these topics are matched with it too
        self.external_publishers = self.declare_list('external_publishers', Parameter.Type.STRING_ARRAY,
                                                     'topics published by external controllers')
        self.external_subscribers = self.declare_list('external_subscribers', Parameter.Type.STRING_ARRAY,
                                                      'topics subscribed by external controllers')

        self.registry = {}            # participant -> last Register
        self.pids = {}
        self.state = RunStatus.WAITING
        self.message = ''
        self.k = -1
        self.acked = set()
        self.goodbyes = set()
        self.end_reason = None        # a participant's request_end reason
        self.no_goodbye = None        # participants that never said goodbye after the end (set on exit)
        self.t_created = time.monotonic()
        self.t_first_tick = None
        self.first_tick_unix_s = None  # wall-clock time of tick 0 (status file: run_sim's start-up time)
        self.cpu_first_tick = None
        self.t_last_progress = 0.0
        self.t_end = None
        self.wall_s = 0.0

        self._raw_subscription(T.REGISTER, Register, self._on_register, Q.QOS_CONTROL, raw=False)
        self._raw_subscription(T.ACK, StepAck, self._on_ack, Q.QOS_CONTROL, raw=False)
        self._clock_pub = self._publisher(Clock, T.CLOCK, Q.QOS_CLOCK)
        self._tick_pub = self._publisher(StepTick, T.TICK, Q.QOS_CONTROL)
        self._reg_ack_pub = self._publisher(RegisterAck, T.REGISTER_ACK, Q.QOS_CONTROL)
        self._status_pub = self._publisher(RunStatus, T.STATUS, Q.QOS_LATCHED)
        self._publish_status()

    # -- registration -----------------------------------------------------------------------------------
    def _own_entry(self):
        return (
            [s.topic for s in self._subs],
            [s.sub.get_publisher_count() for s in self._subs],
            [T.CLOCK, T.TICK, T.REGISTER_ACK, T.STATUS],
            [p.get_subscription_count() for p in (self._clock_pub, self._tick_pub, self._reg_ack_pub,
                                                  self._status_pub)],
        )

    def unmatched(self):
        """Problems that prevent the start: missing participants, endpoints not matched yet (list of str)."""
        missing = [p for p in self.expected if p not in self.registry]
        if missing:
            return [f'not registered: {", ".join(missing)}']
        entries = {p: (list(r.inputs), list(r.input_publishers), list(r.outputs), list(r.output_subscribers))
                   for p, r in self.registry.items()}
        entries[self.name] = self._own_entry()
        n_pub, n_sub = Counter(), Counter()
        for ins, _, outs, _ in entries.values():
            n_sub.update(set(ins))
            n_pub.update(set(outs))
        n_pub.update(self.external_publishers)
        n_sub.update(self.external_subscribers)
        ext = set(self.external_publishers) | set(self.external_subscribers)
        problems = []
        for p, (ins, in_c, outs, out_c) in entries.items():
            for topic, c in zip(ins, in_c):
                if c < n_pub[topic]:
                    problems.append(f'{p}: subscription {topic} matched {c} of {n_pub[topic]} publishers'
                                    + (' (an external controller: is it running on this domain?)' if topic in ext
                                       else ''))
            for topic, c in zip(outs, out_c):
                if c < n_sub[topic]:
                    problems.append(f'{p}: publisher {topic} matched {c} of {n_sub[topic]} subscriptions'
                                    + (' (an external controller: is it running on this domain?)' if topic in ext
                                       else ''))
        return problems

    def _on_register(self, buf):
        reg = as_msg(buf, Register)
        p = reg.participant
        ack = RegisterAck(participant=p, nonce=reg.nonce, dt_ns=self.dt_ns, last_step=self.last_step)
        if p not in self.expected:
            ack.accepted, ack.message = False, (f'unexpected participant "{p}"; this run expects: '
                                                f'{", ".join(self.expected)}')
        elif (p in self.registry and self.registry[p].nonce != reg.nonce and self.state != RunStatus.WAITING):
            ack.accepted, ack.message = False, (f'participant "{p}" is already registered by pid '
                                                f'{self.registry[p].pid}')
        else:
            ack.accepted = True
            self.registry[p] = reg      # before the start a restarted participant replaces its old entry
            self.pids[p] = reg.pid
            if self.state == RunStatus.WAITING and not self.unmatched():
                self._begin()
            ack.ready = self.state != RunStatus.WAITING
        self._reg_ack_pub.publish(ack)

    def _begin(self):
        self.state = RunStatus.RUNNING
        self.message = f'running {self.last_step + 1} steps of {self.dt_ns} ns'
        for p, reg in self.registry.items():
            self._reg_ack_pub.publish(RegisterAck(participant=p, nonce=reg.nonce, accepted=True, ready=True,
                                                  dt_ns=self.dt_ns, last_step=self.last_step))
        self._publish_status()
        for o in self._all_outputs:     # outside subscribers (single mode): looked up now, not 50 ms later
            o.refresh()
        self.t_first_tick = time.monotonic()
        self.first_tick_unix_s = time.time()
        self.cpu_first_tick = time.process_time()
        self.thread_first_tick = time.thread_time()
        self._tick(0)

    # -- stepping ---------------------------------------------------------------------------------------
    def _tick(self, k):
        self.k = k
        self.acked = set()
        t_ns = k * self.dt_ns
        self._t_tick = time.monotonic()
        dt, last = self.dt_ns, self.last_step
        # /clock and the tick: their canonical CDR built with struct, published as these bytes (no rosidl message;
        # the recorder writes the /clock bytes); in a composed process the participants get a LightTick.
        self._clock_pub.publish_bytes(clock_cdr(t_ns))
        self._tick_pub.publish_light(LightTick(k, t_ns, dt, last), lambda: tick_cdr(k, t_ns, dt, last))

    def _on_ack(self, buf):
        step, participant, error = parse_ack(buf)
        if step == GOODBYE_STEP:
            self.goodbyes.add(participant)
            return
        if self.state != RunStatus.RUNNING:
            return
        if error and not error.startswith(END_PREFIX):
            self._end(RunStatus.FAILED, f'participant "{participant}" failed at step {step}: {error}')
            return
        if step != self.k or participant not in self.registry:
            return
        if error and self.end_reason is None:   # normal early end (Participant.request_end): k+1 is the last step
            self.end_reason = error[len(END_PREFIX):]
            self.last_step = min(self.last_step, self.k + 1)
        self.acked.add(participant)
        if len(self.acked) == len(self.expected):
            if self.k >= self.last_step:
                self.wall_s = time.monotonic() - self.t_first_tick
                self.stats = {'steps': self.k + 1, 'wall_s': self.wall_s,
                              'cpu_s': time.process_time() - self.cpu_first_tick,
                              'cpu_main_thread_s': time.thread_time() - self.thread_first_tick}
                self._end(RunStatus.DONE, f'completed {self.k + 1} steps' + (
                    f'; ended early: {self.end_reason}' if self.end_reason else ''))
            else:
                self._next_tick(self.k + 1)

    def _next_tick(self, k):
        """Tick k now, or at its due time when paced (poll issues it)."""
        if self.real_time_factor > 0.0:
            due = self.t_first_tick + k * self.dt_ns / NS_PER_S / self.real_time_factor
            now = time.monotonic()
            if now < due:
                self._due = (k, due)
                self.wake_at = due
                return
            if now - due > self.dt_ns / NS_PER_S / self.real_time_factor:
                self.pacing_late_steps += 1
        self._tick(k)

    def _end(self, state, message):
        if self.state in (RunStatus.DONE, RunStatus.FAILED, RunStatus.STOPPED):
            return
        if self.t_first_tick is not None and not self.wall_s:
            self.wall_s = time.monotonic() - self.t_first_tick
        self.state, self.message = state, message
        self.t_end = time.monotonic()
        self._publish_status()
        self._write_status_file()
        if state != RunStatus.DONE:
            self.node.get_logger().error(message)

    def request_stop(self, reason):
        self._end(RunStatus.STOPPED, reason)

    def poll(self, now):
        if self.done:
            return None
        if self.state == RunStatus.WAITING:
            if now - self.t_created > self.startup_timeout_s:
                problems = self.unmatched()
                self._end(RunStatus.FAILED, f'start-up timeout after {self.startup_timeout_s:g} s: '
                                            + '; '.join(problems[:6]))
        elif self.state == RunStatus.RUNNING:
            if self._due is not None:
                k, due = self._due
                if now < due:
                    return due if due < now + 0.05 else now + 0.05
                self._due = self.wake_at = None
                self._tick(k)
                return now + 0.05
            if now - self._t_tick > self.step_timeout_s:
                silent = [p for p in self.expected if p not in self.acked]
                self._end(RunStatus.FAILED, f'step {self.k}: no acknowledgement within {self.step_timeout_s:g} s '
                                            f'from: {", ".join(silent)}')
            elif now - self.t_last_progress > self.progress_period_s:
                self.t_last_progress = now
                self._write_status_file()
        else:
            waiting = [p for p in self.registry if p not in self.goodbyes]
            # done when every participant said goodbye, or left the graph (no status subscriber matched any
            # more: a goodbye published just before exiting can be lost), or after linger_s
            if not waiting or not self._status_pub.get_subscription_count() or now - self.t_end > self.linger_s:
                self.no_goodbye = sorted(waiting)   # status.json: who never answered the final status (hung?)
                self._write_status_file()
                self.finish(EXIT_CODES[self.state], self.message)
                return None
        return now + 0.05

    def _status_dict(self):
        k_done = self.k if self.state == RunStatus.DONE else max(self.k - 1, -1)
        return {'state': STATE_NAMES[self.state], 'message': self.message, 'step': self.k,
                'steps_completed': k_done + 1, 'last_step': self.last_step, 'dt_ns': self.dt_ns,
                'sim_time_s': max(k_done, 0) * self.dt_ns / NS_PER_S,
                'wall_s': (self.wall_s or (time.monotonic() - self.t_first_tick if self.t_first_tick else 0.0)),
                'participants': sorted(self.registry), 'pids': self.pids,
                'first_tick_unix_s': self.first_tick_unix_s,
                **({'real_time_factor_target': self.real_time_factor, 'pacing_late_steps': self.pacing_late_steps}
                   if self.real_time_factor > 0.0 else {}),
                **({'no_goodbye': self.no_goodbye} if self.no_goodbye is not None else {})}

    def _publish_status(self):
        d = self._status_dict()
        k_done = d['steps_completed'] - 1
        self._status_pub.publish(RunStatus(
            stamp=time_msg(max(k_done, 0) * self.dt_ns), state=self.state, message=self.message[:1000],
            step=max(k_done, 0), last_step=self.last_step, sim_time=d['sim_time_s'], wall_time=d['wall_s'],
            participants=d['participants']))

    def _write_status_file(self):
        if not self.status_file:
            return
        tmp = self.status_file + '.tmp'
        with open(tmp, 'w') as f:
            json.dump(self._status_dict(), f)
        os.replace(tmp, self.status_file)


def make_participant(name='clock_master', parameter_overrides=None, context=None, use_global_arguments=True):
    return ClockMaster(name, context=context, parameter_overrides=parameter_overrides,
                       use_global_arguments=use_global_arguments)


def main(argv=None):
    return participant_main(make_participant, argv)


if __name__ == '__main__':
    raise SystemExit(main())
