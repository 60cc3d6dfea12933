"""Monolithic reference runner: every vehicle (and optionally a cable) in one ODE, integrated by scipy
``solve_ivp`` at tight tolerances. This is the reference the distributed simulation is compared with.

Combined state: the vehicles' 6-states in the order of the ``vehicles`` dict, then the cable state.

Command schedules: a callable ``t -> command`` or a list of ``(t_switch, command)`` steps (the command with the
largest ``t_switch <= t`` is active; the first entry must start at or before t = 0). The integration is split at
every switch time so step commands are resolved exactly (no error control across a discontinuity).

Cable hook (``cable``: a ``CableModel``; ``cable_link = (aircraft name, device name)``): at each derivative
evaluation the ends are built from the aircraft and device states -- ``AircraftEnd`` with the aircraft's
``dcm_body_from_ecef`` from its commanded attitude and ``omega_body_radps`` = the transport rate of the NED frame
in body axes (the commanded Euler angles are held relative to NED; rates of a callable schedule are not included),
end accelerations from the non-cable forces -- and ``cable.derivative(t, y, ends, env)`` returns the cable state
rate and the ``EndForces``, which are applied to the aircraft and the device.
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .cable.base import AircraftEnd, CableEnds, DeviceEnd
from .dynamics import aero_thrust_force, sample_point_values, dcm_body_from_ned, transport_rate_ned, vehicle_outputs
from .errors import ConfigError, StateError


class CommandSchedule:
    """A callable or a list of (t_switch, command) steps, normalized and validated for one vehicle."""

    def __init__(self, vehicle, schedule):
        self.vehicle = vehicle
        if callable(schedule):
            self.fn = schedule
            self.steps = None
        else:
            try:
                pairs = [(float(t), c) for t, c in schedule]
            except (TypeError, ValueError):
                raise ConfigError(f'{vehicle.name} command schedule must be a callable or a list of '
                                  f'(t_switch, command), got {schedule!r}') from None
            steps = sorted(((t, vehicle.saturate_command(c)[0]) for t, c in pairs), key=lambda s: s[0])
            if not steps or steps[0][0] > 0.0:
                raise ConfigError(f'{vehicle.name} command schedule must start at t <= 0, got {steps[:1]!r}')
            self.fn = None
            self.steps = steps
            self.times = [s[0] for s in steps]

    def switch_times(self):
        return [] if self.steps is None else self.times[1:]

    def __call__(self, t):
        if self.fn is not None:
            return self.vehicle.saturate_command(self.fn(t))[0]
        i = np.searchsorted(self.times, t, side='right') - 1
        return self.steps[max(i, 0)][1]


@dataclass
class MonolithicResult:
    times_s: np.ndarray
    states: dict                   # name -> (N, 6)
    outputs: dict                  # name -> {field: array (N, ...)}
    cable_states: np.ndarray | None = None        # (N, n_cable)
    cable_outputs: dict = field(default_factory=dict)   # field -> array (N, ...)
    nfev: int = 0


class MonolithicRunner:
    """Integrate several vehicles (+ cable) together with solve_ivp."""

    def __init__(self, environment, vehicles, cable=None, cable_link=('ac', 'cd'), rtol=1e-10, atol=None,
                 method='DOP853', max_step=np.inf):
        if not vehicles:
            raise ConfigError('MonolithicRunner needs at least one vehicle')
        self.env = environment
        self.names = list(vehicles)
        self.models, self.schedules, x0 = {}, {}, []
        for name, spec in vehicles.items():
            try:
                model, x_init, sched = spec
            except (TypeError, ValueError):
                raise ConfigError(f'vehicles[{name!r}] must be (VehicleModel, x0, command_schedule)') from None
            x_init = np.asarray(x_init, dtype=float).reshape(-1)
            if x_init.shape != (6,) or not np.all(np.isfinite(x_init)):
                raise ConfigError(f'vehicles[{name!r}] x0 must be 6 finite numbers [r_ecef_m, v_ecef_mps], '
                                  f'got {x_init!r}')
            self.models[name] = model
            self.schedules[name] = CommandSchedule(model, sched)
            x0.append(x_init)
        self.cable = cable
        self.cable_link = tuple(cable_link)
        if cable is not None:
            for nm in self.cable_link:
                if nm not in self.models:
                    raise ConfigError(f'cable_link names {nm!r}, which is not a vehicle ({self.names})')
            if self.models[self.cable_link[0]].kind != 'aircraft':
                raise ConfigError(f'cable_link[0] = {self.cable_link[0]!r} must be an aircraft-type vehicle')
            x0.append(np.asarray(cable.get_state(), dtype=float).reshape(-1))
        self.y0 = np.concatenate(x0)
        self.n_veh = len(self.names)
        self.rtol = float(rtol)
        # default atol: 1e-6 m on positions, 1e-9 m/s on velocities (with rtol 1e-10 the relative part, 6e-4 m on
        # ECEF positions of 6.4e6 m, dominates; atol matters only for components passing through zero)
        if atol is None:
            atol = np.concatenate([np.r_[np.full(3, 1e-6), np.full(3, 1e-9)]] * self.n_veh
                                  + ([np.full(cable.state_size, 1e-9)] if cable is not None else []))
        self.atol = atol
        self.method = method
        self.max_step = max_step
        self.nfev = 0

    # -- the combined right-hand side -----------------------------------------------------------------
    def _ends(self, xs, cmds, acc_nc, es):
        """CableEnds from the aircraft and device states (es: EnvSample of all vehicles, in self.names order)."""
        ac_name, cd_name = self.cable_link
        xa, xd = xs[ac_name], xs[cd_name]
        i = self.names.index(ac_name)
        cmd = cmds[ac_name]
        c_ne = es.dcm_ned_from_ecef[i]
        c_bn = dcm_body_from_ned(cmd.psi_rad, cmd.theta_rad, 0.0)
        if getattr(self.env, 'flat_earth_origin', None) is None:
            omega_b = c_bn @ transport_rate_ned(float(es.lat_rad[i]), float(es.alt_m[i]), c_ne @ xa[3:])
        else:
            omega_b = np.zeros(3)
        ac = AircraftEnd(xa[:3], xa[3:], c_bn @ c_ne, omega_b, acc_nc[ac_name])
        cd = DeviceEnd(xd[:3], xd[3:], acc_nc[cd_name])
        return CableEnds(ac, cd)

    def commands(self, t):
        return {n: self.schedules[n](t) for n in self.names}

    def _rhs(self, t, y, cmds):
        self.nfev += 1
        nv = self.n_veh
        rs = y[:6 * nv].reshape(nv, 6)
        es = self.env.sample(rs[:, :3])
        w = self.env.omega_ecef_radps[2]
        dy = np.empty_like(y)
        xs, acc_nc = {}, {}
        for i, name in enumerate(self.names):
            veh = self.models[name]
            rho, a_s, wind, c_ne, g = sample_point_values(es, i)
            v = rs[i, 3:]
            vl = v.tolist()
            f = aero_thrust_force(vl, veh, cmds[name], rho, a_s, wind, c_ne)
            m = veh.mass_kg
            acc = np.array((f[0] / m + g[0] + 2.0 * w * vl[1], f[1] / m + g[1] - 2.0 * w * vl[0], f[2] / m + g[2]))
            xs[name] = rs[i]
            acc_nc[name] = acc
        if self.cable is not None:
            yc = y[6 * nv:]
            ends = self._ends(xs, cmds, acc_nc, es)
            dyc, forces = self.cable.derivative(t, yc, ends, self.env)
            dy[6 * nv:] = dyc
            a_name, d_name = self.cable_link
            acc_nc[a_name] = acc_nc[a_name] + np.asarray(forces.force_on_aircraft_ecef_N) / self.models[a_name].mass_kg
            acc_nc[d_name] = acc_nc[d_name] + np.asarray(forces.force_on_device_ecef_N) / self.models[d_name].mass_kg
        for i, name in enumerate(self.names):
            dy[6 * i:6 * i + 3] = rs[i, 3:]
            dy[6 * i + 3:6 * i + 6] = acc_nc[name]
        return dy

    def _cable_forces(self, t, y, cmds):
        """EndForces at (t, y) (for the outputs)."""
        nv = self.n_veh
        rs = y[:6 * nv].reshape(nv, 6)
        xs = {n: rs[i] for i, n in enumerate(self.names)}
        zero = {n: np.zeros(3) for n in self.names}
        ends = self._ends(xs, cmds, zero, self.env.sample(rs[:, :3]))
        _, forces = self.cable.derivative(t, y[6 * nv:], ends, self.env)
        return ends, forces

    # -- run --------------------------------------------------------------------------------------------
    def run(self, t_end, output_dt, t0=0.0):
        """Integrate from t0 to t_end; outputs every output_dt (and at t_end)."""
        if not (np.isfinite(t_end) and t_end > t0):
            raise ConfigError(f'run t_end must be > t0 = {t0}, got {t_end!r}')
        if not (np.isfinite(output_dt) and output_dt > 0):
            raise ConfigError(f'run output_dt must be > 0, got {output_dt!r}')
        n_out = int(np.floor((t_end - t0) / output_dt + 1e-9)) + 1
        t_out = t0 + output_dt * np.arange(n_out)
        if t_end - t_out[-1] > 1e-9 * output_dt:
            t_out = np.append(t_out, t_end)
        switches = sorted({s for sch in self.schedules.values() for s in sch.switch_times() if t0 < s < t_end})
        bounds = [t0] + switches + [t_end]
        y = self.y0.copy()
        ys = np.empty((t_out.size, y.size))
        filled = np.zeros(t_out.size, dtype=bool)
        for ta, tb in zip(bounds[:-1], bounds[1:]):
            cmds = self.commands(0.5 * (ta + tb))     # step schedules: constant on the segment
            live = [n for n, sch in self.schedules.items() if sch.fn is not None]
            def fun(t, yy, _c=cmds, _live=live):
                if not _live:
                    return self._rhs(t, yy, _c)
                c = dict(_c)
                for n in _live:
                    c[n] = self.schedules[n](t)
                return self._rhs(t, yy, c)
            sel = np.where((t_out >= ta - 1e-12) & (t_out <= tb + 1e-12) & ~filled)[0]
            sol = solve_ivp(fun, (ta, tb), y, method=self.method, rtol=self.rtol, atol=self.atol,
                            dense_output=True, max_step=self.max_step)
            if not sol.success:
                raise StateError(f'monolithic integration failed on [{ta}, {tb}] s: {sol.message}')
            if sel.size:
                # the solver's dense output (DOP853: 7th-order interpolant, error of the order of the step tolerance)
                ys[sel] = sol.sol(np.clip(t_out[sel], ta, tb)).T
                filled[sel] = True
            y = sol.y[:, -1]
            if not np.all(np.isfinite(y)):
                raise StateError(f'monolithic state became non-finite at t = {tb} s')
        return self._collect(t_out, ys)

    def _collect(self, t_out, ys):
        nv = self.n_veh
        states = {n: ys[:, 6 * i:6 * i + 6].copy() for i, n in enumerate(self.names)}
        outputs = {n: {} for n in self.names}
        cable_out = {}
        for k, t in enumerate(t_out):
            cmds = self.commands(t)
            fext = {n: None for n in self.names}
            if self.cable is not None:
                ends, forces = self._cable_forces(t, ys[k], cmds)
                fext[self.cable_link[0]] = forces.force_on_aircraft_ecef_N
                fext[self.cable_link[1]] = forces.force_on_device_ecef_N
                self.cable.set_state(ys[k, 6 * nv:])
                co = self.cable.outputs(ends)
                for key, val in vars(co).items():
                    cable_out.setdefault(key, []).append(np.asarray(val, dtype=float))
                cable_out.setdefault('force_on_aircraft_ecef_N', []).append(np.asarray(forces.force_on_aircraft_ecef_N))
                cable_out.setdefault('force_on_device_ecef_N', []).append(np.asarray(forces.force_on_device_ecef_N))
            for n in self.names:
                o = vehicle_outputs(t, states[n][k], self.models[n], cmds[n], self.env, fext[n])
                for key, val in o.to_dict().items():
                    outputs[n].setdefault(key, []).append(val)
        outputs = {n: {k: np.asarray(v) for k, v in d.items()} for n, d in outputs.items()}
        cable_out = {k: np.asarray(v) for k, v in cable_out.items()}
        if self.cable is not None:
            self.cable.set_state(ys[-1, 6 * nv:])
        return MonolithicResult(t_out, states, outputs, ys[:, 6 * nv:] if self.cable is not None else None,
                                cable_out, self.nfev)
