"""ROS-free step logic of a vehicle participant (the node in ``vehicle_node.py`` only moves messages).

Per lock-step k (docs/architecture.md, "Per-step sequence"):

``tick(k, t_ns)`` -> the VehicleState fields at t_k (published on ``/<name>/state``). The flight quantities
(air data, aerodynamic coefficients, acceleration) are evaluated with the command of step k if it is known at
the tick (schedule-driven vehicles) or the command of step k-1 (guidance-driven: the guidance computes step k's
command from these very states), with the environment of step k-1 linearized about x_{k-1} (x_k is one macro step
away: error O(|x_k - x_{k-1}|^2), ~1e-7 relative for the density at 10 ms) -- at k = 0 the scenario's full
environment -- and with the interface force the cable gave for step k-1 evaluated at t_k (k = 0: the cable's
initial end force from the assembly).

``step(k, t_ns, env_msg, force_msg=None, command=None)`` -> integrates [t_k, t_k+1] with ``iac_core.dynamics.step``
in the environment sample of step k (``LinearizedEnvironment`` about x_k, from the environment node), the CD with
the cable's ``ImpedanceForce``, the AC with the cable force ramp f0 + fdot tau. At the final step K nothing is
integrated (the state at t_K was published at the tick).

Everything is a function of step-k inputs and the participant's own state: bit-identical in every process layout.
The core is built from the participant's :class:`~iac_runtime.participants.config.VehicleConfig` (the assembled
initial state and interface force; the model, environment and command processor rebuilt with
``iac_core.assembly``'s functions), never from the scenario file.
"""
from __future__ import annotations

import numpy as np

from iac_core.assembly import CommandProcessor, PrescribedMotion, build_environment, build_vehicle_model
from iac_core.config import GuidanceMode, VehicleType
from iac_core.constants import NS_PER_S
from iac_core.dynamics import step as dyn_step
from iac_core.dynamics import vehicle_outputs
from iac_core.earth import geodetic_from_ecef
from iac_core.errors import IacError, StateError
from iac_core.monitors import vehicle_monitor

from .. import topics as T
from .. import wire as C
from ..ports import (DIAGNOSTIC_ARRAY, ENV_SAMPLE, INTERFACE_FORCE, VEHICLE_COMMAND, VEHICLE_STATE, InputKey,
                     InputPort, InputRole, OutputPort, OutputRole, Ports)
from .config import CableEndRole, VehicleConfig

ENV_KEY = InputKey(InputRole.ENV)
FORCE_KEY = InputKey(InputRole.FORCE)
COMMAND_KEY = InputKey(InputRole.COMMAND)
# /<vehicle>/command of a vehicle the scenario declares no controller for: listened to (latest held) only to report
# a publisher nobody declared -- its commands are never flown
UNDECLARED_KEY = InputKey(InputRole.COMMAND, 'undeclared')


def ports(cfg: VehicleConfig) -> Ports:
    """Subscribes /env/sample (gated), /<cable>/force (gated; the cable's ends), /<vehicle>/command (gated for a
    lock-step guidance, latest-held for a free-running one). Publishes /<vehicle>/state (one per step) and
    /<vehicle>/status (on events)."""
    ins = [InputPort(T.ENV_SAMPLE, ENV_SAMPLE, ENV_KEY)]
    if cfg.cable_role is not None:
        ins.append(InputPort(T.cable_force_topic(cfg.cable), INTERFACE_FORCE, FORCE_KEY))
    if cfg.guidance is not None:
        ins.append(InputPort(T.command_topic(cfg.name), VEHICLE_COMMAND, COMMAND_KEY,
                             gated=cfg.guidance == GuidanceMode.LOCKSTEP))
    elif cfg.vehicle.type != VehicleType.PRESCRIBED:
        ins.append(InputPort(T.command_topic(cfg.name), VEHICLE_COMMAND, UNDECLARED_KEY, gated=False))
    outs = (OutputPort(T.state_topic(cfg.name), VEHICLE_STATE, OutputRole.STATE),
            OutputPort(T.status_topic(cfg.name), DIAGNOSTIC_ARRAY, OutputRole.STATUS, per_step=False))
    return Ports(tuple(ins), outs)


class VehicleCore:
    """One vehicle participant's state and step logic (see the module docstring)."""

    def __init__(self, cfg: VehicleConfig):
        self.config = cfg
        self.name = cfg.name
        self.type = cfg.vehicle.type
        self.model = build_vehicle_model(cfg.vehicle)
        self.dt_ns = cfg.dt_ns
        self.dt_s = cfg.dt_ns / NS_PER_S
        self.env_full = build_environment(cfg.environment)
        self.omega = np.array(self.env_full.omega_ecef_radps, dtype=float)
        self.x = np.array(cfg.x0, dtype=float)
        self.prescribed = PrescribedMotion(self.x.copy()) if self.type == VehicleType.PRESCRIBED else None
        self.cp = CommandProcessor(self.model, cfg.vehicle, cfg.dt_ns)
        self.guided = cfg.guidance is not None
        self.ground_alt_m = float(cfg.ground_alt_m)
        self.role = cfg.cable_role
        self.initial_force = None if cfg.initial_force_ecef_N is None else np.array(cfg.initial_force_ecef_N)
        self.prev_env = None
        self.prev_force = None          # force model of step k-1 (callable f(tau, x)) or None
        self.cmd = None                 # CommandResult of the current step
        self.events = []                # (k, text) of rejected / saturated / limited commands (status topic)
        self.ground_impact = None       # (k, t_s) of the first step that ended below the ground
        self.undeclared = {}            # source -> commands received from it without a declared controller
        self._undeclared_last = None
        self._last_flags = ()
        # validity monitors (iac_core.monitors): checked on the outputs of every tick; new warnings are published
        # on /<vehicle>/status at their first step, the run's summary at the final tick
        self.monitor = vehicle_monitor(self.name, self.model)
        self.new_warnings = []          # MonitorWarning first seen since the last take_warnings()
        self.final_warnings = None      # set at the final tick: every warning of the run (count, worst)

    @property
    def needs_force(self):
        return self.role is not None

    # ------------------------------------------------------------------ helpers
    def _force_at_tick(self, k):
        if k == 0:
            return self.initial_force
        if self.prev_force is None:
            return None
        return np.asarray(self.prev_force(self.dt_s, self.x), dtype=float)

    def _note(self, k, res):
        flags = (res.rejected, tuple(res.saturated), tuple(res.rate_limited))
        if res.rejected:
            self.events.append((k, 'error', res.rejected))
        if (res.saturated or res.rate_limited) and flags[1:] != self._last_flags[1:3]:
            parts = []
            if res.saturated:
                parts.append(f'saturated to the limits: {list(res.saturated)}')
            if res.rate_limited:
                parts.append(f'rate limited: {list(res.rate_limited)}')
            self.events.append((k, 'warn', f'{self.name} command at step {k}: ' + '; '.join(parts)))
        self._last_flags = flags

    def note_undeclared(self, k: int, stamp: tuple, source: str) -> None:
        """A command arrived on /<name>/command although the scenario declares no controller for this vehicle: it
        is not flown; the first one of each source is reported (status event), every one counted."""
        if stamp == self._undeclared_last:
            return
        self._undeclared_last = stamp
        src = source or '<no source>'
        first = src not in self.undeclared
        self.undeclared[src] = self.undeclared.get(src, 0) + 1
        if first:
            self.events.append((k, 'warn', f'{self.name}: ignored a command on /{self.name}/command from '
                                           f'{src!r}: the scenario declares no controller for {self.name} (declare '
                                           f'one: guidance.<name>: {{external: true, controls: [{self.name}]}})'))

    def take_events(self):
        ev, self.events = self.events, []
        return ev

    def take_warnings(self):
        w, self.new_warnings = self.new_warnings, []
        return w

    # ------------------------------------------------------------------ per step
    def tick(self, k, t_ns):
        """VehicleState fields at t_k (see the module docstring)."""
        t_s = t_ns / NS_PER_S
        env = self.env_full if (k == 0 or self.prev_env is None) else self.prev_env
        if self.type == VehicleType.PRESCRIBED:
            self.x = self.prescribed.state_at(t_s)
            return C.prescribed_state_fields(self.name, k, t_ns, self.x, env)
        if not self.guided:
            self.cmd = self.cp.next(k, t_ns)
            self._note(k, self.cmd)
            cmd = self.cmd.command
        else:
            cmd = self.cp.prev
        f_ext = self._force_at_tick(k)
        o = vehicle_outputs(t_s, self.x, self.model, cmd, env, f_ext)
        if self.monitor is not None:
            self.new_warnings.extend(self.monitor.check(k, t_s, o))
        # the flag of the command in effect at t_k: guided vehicles fly cp.prev = the result of step k-1
        sat = bool(self.cmd is not None and self.cmd.saturated)
        return C.vehicle_state_fields(self.name, str(self.type), k, t_ns, self.x, o, self.model.mass_kg,
                                      command_saturated=sat)

    def step(self, k, t_ns, env_msg, force_msg=None, command=None, command_source='', last=False):
        """Integrate [t_k, t_k+1] (nothing at the final step). ``command``: dict of iac_core command fields from a
        guidance node (None: the schedule / the last valid command)."""
        t_s = t_ns / NS_PER_S
        if self.type == VehicleType.PRESCRIBED:
            if env_msg is not None:
                self.prev_env = C.linearized_env_from_msg(env_msg, self.name, self.omega, self.x[:3])
            if not last:
                self._check_ground(k, t_ns, self.prescribed.state_at((t_ns + self.dt_ns) / NS_PER_S))
            return
        if self.guided:
            self.cmd = self.cp.next(k, t_ns, command, command_source)
            self._note(k, self.cmd)
        env = C.linearized_env_from_msg(env_msg, self.name, self.omega, self.x[:3])
        f_ext = None
        if self.role == CableEndRole.DEVICE and force_msg is not None:
            f_ext = C.impedance_from_msg(force_msg)
        elif self.role == CableEndRole.AIRCRAFT and force_msg is not None:
            f_ext = C.aircraft_force_from_msg(force_msg)
        self.prev_env = env
        self.prev_force = f_ext
        if last:
            return
        try:
            x_new = dyn_step(t_s, self.dt_s, self.x, self.model, self.cmd.command, env, f_ext)
        except StateError:
            raise                              # already names the vehicle and the time
        except IacError as e:                  # e.g. an RK stage left the linearized environment (inf position)
            raise StateError(f'vehicle {self.name}: state became invalid while integrating from t = {t_s:.6g} s '
                             f'(step {k}): {type(e).__name__}: {e}') from None
        if not np.all(np.isfinite(x_new)):     # dynamics.step raises first; belt and braces
            raise StateError(f'vehicle {self.name}: state became non-finite at t = {t_s + self.dt_s:.6g} s')
        self.x = x_new
        self._check_ground(k, t_ns, x_new)

    def _altitude(self, r):
        """Height above the ellipsoid (flat Earth: above the origin's plane) of a position: geometry only. Round
        Earth: ``geodetic_from_ecef`` on one point (its float path: the numbers of ``Environment.local_frame``
        without the NED matrix it also builds)."""
        if self.env_full.flat_earth_origin is None:
            return float(geodetic_from_ecef(r)[2])
        return float(self.env_full.local_frame(r)[2][0])

    def _check_ground(self, k, t_ns, x_next):
        alt = self._altitude(x_next[:3])
        if alt < self.ground_alt_m and self.ground_impact is None:
            self.ground_impact = (k + 1, (t_ns + self.dt_ns) / NS_PER_S)
