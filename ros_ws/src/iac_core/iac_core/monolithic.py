"""Monolithic reference runner: every vehicle (and optionally a cable) in one ODE, integrated by scipy
``solve_ivp`` (DOP853) with error control. This is the reference the distributed simulation is compared with.

Tolerances: ``rtol`` (default ``REFERENCE_RTOL`` = 1e-8) and, per component, ``atol = rtol x scale`` with the
scales ``ATOL_SCALE_POSITION_M``, ``ATOL_SCALE_VELOCITY_MPS`` and ``ATOL_SCALE_CABLE`` (at rtol 1e-10 these are the
former fixed defaults 1e-6 m, 1e-9 m/s, 1e-9). An ``atol`` that does not shrink with ``rtol`` was what made the
reference slow: the cable's elastic coordinates sat at atol 1e-9 whatever rtol said (study 1, modal beam, 2 s:
10445 right-hand sides at rtol 1e-10, 6851 at "rtol 1e-7"; 653 with atol scaled as well). The reference's own
accuracy is checked against a run at 100x tighter tolerances through study 1's alpha step
(``tests/iac_core/test_reference_accuracy.py``; numbers in docs/verification.md).

Combined state: the vehicles' 6-states in the order of the ``vehicles`` dict, then the cable state.

Command schedules: a callable ``t -> command`` or a list of ``(t_switch, command)`` steps (the command with the
largest ``t_switch <= t`` is active; the first entry must start at or before t = 0). The integration is split at
every switch time so step commands are resolved exactly (no error control across a discontinuity).

Cable hook (``cable``: a ``CableModel``; ``cable_link = (aircraft name, device name)``): at each derivative
evaluation the ends are built from the aircraft and device states -- ``AircraftEnd`` with the aircraft's
``dcm_body_from_ecef`` from its commanded attitude and ``omega_body_radps`` = the transport rate of the NED frame
in body axes (the commanded Euler angles are held relative to NED; rates of a callable schedule are not included),
end accelerations from the non-cable forces -- and ``cable.derivative(t, y, ends, env)`` returns the cable state
rate and the ``EndForces``, which are applied to the aircraft and the device (each integrated with its mass plus the
model's ``end_masses_kg``, see ``_totals``).

End accelerations (the same physics as the distributed runtime, whose vehicle states carry the total
acceleration): the ends carry each vehicle's *total* acceleration, its own forces plus the cable's. A model whose
``derivative`` reads them (the modal beam: the frame inertia of the cable on the aircraft's acceleration) makes
that an algebraic loop, a = a_own + F(a)/m; it is solved by one fixed-point pass (a second cable evaluation with
a = a_own + F(a_own)/m), which leaves m_cable/m_vehicle of the frame-inertia force the first evaluation missed
(500 kg on the 200 t aircraft: 2.5e-3 of ~12 N in study 1, 0.03 N). Whether a model reads them is probed once at
construction (``derivative`` with and without end accelerations); the models that do not (rigid, lumped mass) cost
one evaluation. The recorded outputs (``_collect``) use the same ends.
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .cable.base import AircraftEnd, CableEnds, DeviceEnd
from .dynamics import aero_thrust_force, sample_point_values, dcm_body_from_ned, transport_rate_ned, vehicle_outputs
from .errors import ConfigError, StateError

REFERENCE_RTOL = 1e-7             # through study 1's alpha step: CD within 2e-7 m, tensions within 0.03 N of rtol 1e-9
ATOL_SCALE_POSITION_M = 1e4       # atol = rtol x scale [m]: 1e-4 m at the default rtol (rtol |r_ecef| is ~6e-2 m)
ATOL_SCALE_VELOCITY_MPS = 10.0    # [m/s]: 1e-7 m/s at the default rtol
ATOL_SCALE_CABLE = 10.0           # cable states (modal coordinates [m, rad] and rates, node positions/velocities)
# max step = STABLE_STEP_NUMBER / (spectral radius of the right-hand side's Jacobian at t = 0): DOP853's stability
# interval on the negative real axis is ~[-6, 0]; half of it keeps every trial stage of a rejected step bounded (the
# lumped-mass chain's highest mode, 2 sqrt(EA/l0 / (mu l0)) = 690 rad/s at N = 20: without it a trial stage at
# rtol 1e-7 left the atmosphere's range). For the modal beam (72 rad/s) and the rigid cable it does not bind.
STABLE_STEP_NUMBER = 3.0


class _LastSampleEnvironment:
    """The environment with its last ``sample`` remembered: the fixed-point pass evaluates the cable twice at the
    same interpolation points (they depend on the state, not on the end accelerations), and the second
    evaluation reuses the sample of the first (the same numbers: it is the same call). Everything else is the
    wrapped environment's."""

    def __init__(self, env):
        self._env = env
        self._key = None
        self._sample = None

    def sample(self, r_ecef_m):
        r = np.asarray(r_ecef_m, dtype=float)
        key = (r.shape, r.tobytes())
        if key != self._key:
            self._sample = self._env.sample(r)
            self._key = key
        return self._sample

    def __getattr__(self, name):
        return getattr(self._env, name)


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

    def __init__(self, environment, vehicles, cable=None, cable_link=('ac', 'cd'), rtol=REFERENCE_RTOL, atol=None,
                 method='DOP853', max_step=None):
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
        if not (np.isfinite(self.rtol) and 0.0 < self.rtol < 1.0):
            raise ConfigError(f'MonolithicRunner rtol must be in (0, 1), got {rtol!r}')
        # default atol: rtol x the per-component scales (module docstring)
        if atol is None:
            atol = self.rtol * np.concatenate(
                [np.r_[np.full(3, ATOL_SCALE_POSITION_M), np.full(3, ATOL_SCALE_VELOCITY_MPS)]] * self.n_veh
                + ([np.full(cable.state_size, ATOL_SCALE_CABLE)] if cable is not None else []))
        self.atol = atol
        self.method = method
        self.nfev = 0
        self._outputs_take_env = None
        self.reads_end_accelerations = cable is not None and self._probe_end_accelerations()
        self.spectral_radius_per_s = self._spectral_radius() if max_step is None and cable is not None else None
        if max_step is None:
            max_step = np.inf if not self.spectral_radius_per_s else STABLE_STEP_NUMBER / self.spectral_radius_per_s
        self.max_step = max_step

    def _spectral_radius(self):
        """Largest |eigenvalue| [1/s] of the right-hand side's Jacobian at the initial state (forward differences:
        vehicle positions by 1 mm, velocities by 1 mm/s, cable states by 1e-5 (m, m/s, rad: a node's ECEF position
        or a modal amplitude alike; ~30 N in a lumped-mass segment, far above the rounding of ECEF positions)."""
        cmds = self.commands(0.0)
        state = np.array(self.cable.get_state(), dtype=float, copy=True)
        try:
            f0 = self._rhs(0.0, self.y0, cmds)
            n = self.y0.size
            jac = np.empty((n, n))
            for j in range(n):
                h = 1e-3 if j < 6 * self.n_veh else 1e-5
                y = self.y0.copy()
                y[j] += h
                jac[:, j] = (self._rhs(0.0, y, cmds) - f0) / h
        finally:
            self.cable.set_state(state)
            self.nfev = 0
        return float(np.max(np.abs(np.linalg.eigvals(jac))))

    def _probe_end_accelerations(self):
        """Does ``cable.derivative`` depend on the ends' accelerations? (Evaluated at the initial state with zero and
        with 1 m/s^2 end accelerations; an exact comparison: a model that does not read them returns identical
        numbers.)"""
        nv = self.n_veh
        cmds = self.commands(0.0)
        rs = self.y0[:6 * nv].reshape(nv, 6)
        xs = {n: rs[i] for i, n in enumerate(self.names)}
        es = self.env.sample(rs[:, :3])
        yc = self.y0[6 * nv:]
        state = np.array(self.cable.get_state(), dtype=float, copy=True)
        try:
            base = self.cable.derivative(0.0, yc, self._ends(xs, cmds, {n: np.zeros(3) for n in self.names}, es),
                                         self.env)
            one = self.cable.derivative(0.0, yc, self._ends(xs, cmds, {n: np.ones(3) for n in self.names}, es),
                                        self.env)
        finally:
            self.cable.set_state(state)

        def flat(res):
            dy, f = res
            return np.concatenate((np.asarray(dy, float).ravel(), np.asarray(f.force_on_aircraft_ecef_N, float),
                                   np.asarray(f.force_on_device_ecef_N, float)))
        return not np.array_equal(flat(base), flat(one))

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

    def _non_cable_accelerations(self, rs, cmds, es):
        """({name: state}, {name: dv/dt without the cable force}) of the vehicles (es: their EnvSample)."""
        w = self.env.omega_ecef_radps[2]
        xs, acc_nc = {}, {}
        for i, name in enumerate(self.names):
            veh = self.models[name]
            rho, a_s, wind, c_ne, g = sample_point_values(es, i)
            vl = rs[i, 3:].tolist()
            f = aero_thrust_force(vl, veh, cmds[name], rho, a_s, wind, c_ne)
            m = veh.mass_kg
            acc_nc[name] = np.array((f[0] / m + g[0] + 2.0 * w * vl[1], f[1] / m + g[1] - 2.0 * w * vl[0],
                                     f[2] / m + g[2]))
            xs[name] = rs[i]
        return xs, acc_nc

    def _rhs(self, t, y, cmds):
        self.nfev += 1
        nv = self.n_veh
        rs = y[:6 * nv].reshape(nv, 6)
        es = self.env.sample(rs[:, :3])
        dy = np.empty_like(y)
        xs, acc_nc = self._non_cable_accelerations(rs, cmds, es)
        if self.cable is not None:
            dyc, _, _, acc = self._cable_coupling(t, y[6 * nv:], xs, cmds, acc_nc, es)
            dy[6 * nv:] = dyc
            acc_nc.update(acc)
        for i, name in enumerate(self.names):
            dy[6 * i:6 * i + 3] = rs[i, 3:]
            dy[6 * i + 3:6 * i + 6] = acc_nc[name]
        return dy

    def _totals(self, forces, acc_nc):
        """{aircraft, device: total acceleration} for the end forces. A model's ``end_masses_kg`` (m_a, m_d), if
        it has them, ride on the end vehicles: the end forces include their weight and drag but not their inertia,
        so each end vehicle moves with its mass plus m_e: a = a_nc + (F - m_e a_nc) / (m + m_e)."""
        a_name, d_name = self.cable_link
        m_ea, m_ed = self._end_masses()
        ma, md = self.models[a_name].mass_kg, self.models[d_name].mass_kg
        f_a = np.asarray(forces.force_on_aircraft_ecef_N, dtype=float)
        f_d = np.asarray(forces.force_on_device_ecef_N, dtype=float)
        acc_a = acc_nc[a_name] + ((f_a - m_ea * acc_nc[a_name]) if m_ea else f_a) / (ma + m_ea)
        acc_d = acc_nc[d_name] + ((f_d - m_ed * acc_nc[d_name]) if m_ed else f_d) / (md + m_ed)
        return {a_name: acc_a, d_name: acc_d}

    def _cable_coupling(self, t, yc, xs, cmds, acc_nc, es):
        """(cable state rate, CableEnds, EndForces, {aircraft, device: total acceleration}) at (t, y).

        The ends carry the vehicles' total accelerations (module docstring): for a model that reads them, one
        fixed-point pass (the second evaluation with the accelerations the first one's forces give; the same
        interpolation points, so the environment sample is reused)."""
        if not self.reads_end_accelerations:
            ends = self._ends(xs, cmds, acc_nc, es)
            dyc, forces = self.cable.derivative(t, yc, ends, self.env)
            return dyc, ends, forces, self._totals(forces, acc_nc)
        env = _LastSampleEnvironment(self.env)
        dyc, forces = self.cable.derivative(t, yc, self._ends(xs, cmds, acc_nc, es), env)
        a_tot = dict(acc_nc)
        a_tot.update(self._totals(forces, acc_nc))
        ends = self._ends(xs, cmds, a_tot, es)
        dyc, forces = self.cable.derivative(t, yc, ends, env)
        return dyc, ends, forces, self._totals(forces, acc_nc)

    def _end_masses(self):
        return tuple(float(m) for m in getattr(self.cable, 'end_masses_kg', (0.0, 0.0)))

    def _cable_forces(self, t, y, cmds):
        """(CableEnds with the total end accelerations, EndForces) at (t, y), as in the right-hand side (for the
        outputs)."""
        nv = self.n_veh
        rs = y[:6 * nv].reshape(nv, 6)
        es = self.env.sample(rs[:, :3])
        xs, acc_nc = self._non_cable_accelerations(rs, cmds, es)
        _, ends, forces, _ = self._cable_coupling(t, y[6 * nv:], xs, cmds, acc_nc, es)
        return ends, forces

    def _cable_outputs(self, ends):
        """``cable.outputs`` with the environment where the model takes it (``iac_core.assembly.cable_outputs``)."""
        if self._outputs_take_env is None:
            import inspect
            self._outputs_take_env = 'env' in inspect.signature(self.cable.outputs).parameters
        return self.cable.outputs(ends, self.env) if self._outputs_take_env else self.cable.outputs(ends)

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
            added = {n: 0.0 for n in self.names}
            if self.cable is not None:
                added[self.cable_link[0]], added[self.cable_link[1]] = self._end_masses()
                ends, forces = self._cable_forces(t, ys[k], cmds)
                fext[self.cable_link[0]] = forces.force_on_aircraft_ecef_N
                fext[self.cable_link[1]] = forces.force_on_device_ecef_N
                self.cable.set_state(ys[k, 6 * nv:])
                co = self._cable_outputs(ends)
                for key, val in vars(co).items():
                    cable_out.setdefault(key, []).append(np.asarray(val, dtype=float))
                cable_out.setdefault('force_on_aircraft_ecef_N', []).append(np.asarray(forces.force_on_aircraft_ecef_N))
                cable_out.setdefault('force_on_device_ecef_N', []).append(np.asarray(forces.force_on_device_ecef_N))
            for n in self.names:
                o = vehicle_outputs(t, states[n][k], self.models[n], cmds[n], self.env, fext[n], added[n])
                for key, val in o.to_dict().items():
                    outputs[n].setdefault(key, []).append(val)
        outputs = {n: {k: np.asarray(v) for k, v in d.items()} for n, d in outputs.items()}
        cable_out = {k: np.asarray(v) for k, v in cable_out.items()}
        if self.cable is not None:
            self.cable.set_state(ys[-1, 6 * nv:])
        return MonolithicResult(t_out, states, outputs, ys[:, 6 * nv:] if self.cable is not None else None,
                                cable_out, self.nfev)
