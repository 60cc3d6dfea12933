"""Rigid cable (paper's rigid option, penalty ball joint) against closed forms: exact impedance, the
constraint error F / (M w_c^2), the centripetal force of a CD carried on a rotating rigid arm, and the
resultant / moment of the uniform weight and drag of a straight cylinder (cross-flow principle,
shared/reference/README.md sec. 3)."""
import math

import numpy as np
import pytest

from cable_testing import PointMassDevice, aircraft, flat_env, ned, run_coupled
from iac_core.cable import RigidCable, make_cable
from iac_core.cable.base import CableEnds, CableParams, DeviceEnd, cable_frame
from iac_core.errors import ConfigError

G0 = 9.80665


def test_impedance_is_exact_penalty():
    """K, C equal central finite differences of the CD force (linear: exact to rounding)."""
    params = CableParams(phi_rad=0.2)
    env = flat_env(0.311937, g=G0, wind_ned=(-260.0, 0.0, 0.0))
    ac = aircraft(omega_body=(0.01, 0.02, -0.03))
    r_att, _, c_ce = cable_frame(params, ac)
    r_cd, v_cd = r_att + 300.05 * c_ce[0] + ned((0, 0.02, 0)), ned((1.0, 0.0, 0.5))
    cab = RigidCable(params)
    ends = CableEnds(ac, DeviceEnd(r_cd, v_cd))
    cab.initialize(ends)
    res = cab.step(0.0, 0.02, ends, env)
    k_fd, c_fd = np.zeros((3, 3)), np.zeros((3, 3))
    for j in range(3):
        d = np.zeros(3)
        d[j] = 1e-2
        fp = cab.end_forces(CableEnds(ac, DeviceEnd(r_cd + d, v_cd)), env).force_on_device_ecef_N
        fm = cab.end_forces(CableEnds(ac, DeviceEnd(r_cd - d, v_cd)), env).force_on_device_ecef_N
        k_fd[:, j] = (fp - fm) / 2e-2
        fp = cab.end_forces(CableEnds(ac, DeviceEnd(r_cd, v_cd + d)), env).force_on_device_ecef_N
        fm = cab.end_forces(CableEnds(ac, DeviceEnd(r_cd, v_cd - d)), env).force_on_device_ecef_N
        c_fd[:, j] = (fp - fm) / 2e-2
    # linear force: only rounding of the 6.4e6 m ECEF coordinates (1e-9 m * k_p / 2e-2 ~ 2e-2 N/m)
    assert np.allclose(res.stiffness_device_Npm, k_fd, rtol=0, atol=1e-6 * cab.k_p_Npm)
    assert np.allclose(res.damping_device_Nspm, c_fd, rtol=0, atol=1e-9 * cab.c_p_Nspm)
    assert cab.k_p_Npm == pytest.approx(135.0 * 50.0**2)


def _rotating_arm(omega_c, t_end=20.0, dt=0.02, yaw_rate=0.05):
    """AC fixed in place, yawing at a constant rate; horizontal rigid cable (phi = 0), zero gravity, vacuum:
    the CD must be carried on a circle of radius L, with centripetal force M w^2 L towards the AC."""
    params = CableParams(phi_rad=0.0, cd_normal=0.0, cd_tangential=0.0)
    env = flat_env(0.0, g=0.0)
    w_b = np.array([0.0, 0.0, yaw_rate])
    c0 = np.eye(3)

    def ac_fn(t):
        # body yawed by yaw_rate * t about NED down: C_body_from_ned = R_z(psi)
        psi = yaw_rate * t
        cz, sz = math.cos(psi), math.sin(psi)
        c_bn = np.array([[cz, sz, 0.0], [-sz, cz, 0.0], [0.0, 0.0, 1.0]]) @ c0
        return aircraft(c_body_from_ned=c_bn, omega_body=w_b)

    ac = ac_fn(0.0)
    r_att, v_att, c_ce = cable_frame(params, ac)
    tip = r_att + params.length_m * c_ce[0]
    v_tip = np.cross(ac.dcm_body_from_ecef.T @ w_b, tip - r_att)
    dev = PointMassDevice(135.0, tip, v_tip, np.zeros(3))
    cab = RigidCable(params, device_mass_kg=135.0, constraint_frequency_radps=omega_c)
    cab.initialize(CableEnds(ac, dev.end()))
    res = run_coupled(cab, dev, env, dt, int(round(t_end / dt)), ac_fn)
    ac1 = ac_fn(t_end)
    r_att1, _, c_ce1 = cable_frame(params, ac1)
    err = np.linalg.norm(dev.r - (r_att1 + params.length_m * c_ce1[0]))
    return res, err, params, dev, r_att1


def test_cd_carried_on_rotating_arm_centripetal_force():
    """Closed form: |F_cd| = M w^2 L, pointing at the attachment, at 20 ms macro steps (implicit penalty)."""
    res, err, params, dev, r_att = _rotating_arm(50.0)
    f = res.force_on_device_ecef_N
    f_ref = 135.0 * 0.05**2 * params.length_m
    assert np.linalg.norm(f) == pytest.approx(f_ref, rel=1e-2)   # 1 %: penalty lag + 20 ms extrapolation
    to_att = (r_att - dev.r) / np.linalg.norm(r_att - dev.r)
    assert f @ to_att / np.linalg.norm(f) > 0.999


def test_constraint_error_shrinks_as_one_over_omega_squared():
    """The tip error |F| / (M w_c^2) falls by 4 when w_c doubles (within 10 %: the damping term adds a small
    velocity-lag part)."""
    _, e1, _, _, _ = _rotating_arm(25.0)
    _, e2, _, _, _ = _rotating_arm(50.0)
    assert e1 / e2 == pytest.approx(4.0, rel=0.1)
    assert e2 < 2e-3                      # m: 101 N / (135 * 50^2 N/m) = 0.3 mm (+ lag)


def test_distributed_weight_and_drag_resultants():
    """Uniform weight and uniform cross-flow drag of the straight cable at angle phi to the flow: resultant on
    the AC = -F_cd + mu L g + 1/2 rho V^2 d L (Cdn sin^2 phi n + Cdt pi cos^2 phi t) and moment about the
    attachment = (L/2) x_c x (that resultant) + L x_c x (-F_cd) (uniform loads: exact with trapezoidal weights)."""
    phi = 0.3
    params = CableParams(phi_rad=phi, cd_tangential=0.01)
    rho, v = 0.311937, 260.0
    env = flat_env(rho, g=G0, wind_ned=(-v, 0.0, 0.0))
    ac = aircraft()
    r_att, _, c_ce = cable_frame(params, ac)
    x_c = c_ce[0]
    ends = CableEnds(ac, DeviceEnd(r_att + 300.0 * x_c + ned((0.0, 0.0, 0.01)), np.zeros(3)))
    cab = RigidCable(params)
    ef = cab.end_forces(ends, env)
    v_rel = -ned((-v, 0.0, 0.0))            # cable velocity relative to the air
    vt = (v_rel @ x_c) * x_c
    vn = v_rel - vt
    q = 0.5 * rho * params.diameter_m * params.length_m
    drag = -q * (params.cd_normal * np.linalg.norm(vn) * vn + params.cd_tangential * math.pi * np.linalg.norm(vt) * vt)
    weight = params.mass_kg * ned((0.0, 0.0, G0))
    dist = drag + weight
    assert np.allclose(ef.force_on_aircraft_ecef_N + ef.force_on_device_ecef_N, dist, rtol=1e-10, atol=1e-8)
    m_ref = np.cross(0.5 * params.length_m * x_c, dist) + np.cross(params.length_m * x_c, -ef.force_on_device_ecef_N)
    assert np.allclose(ef.moment_on_aircraft_ecef_Nm, m_ref, rtol=1e-9, atol=1e-6)
    # the CD sees only the joint force: 1 cm low -> k_p * 0.01 m upward
    assert np.allclose(ef.force_on_device_ecef_N, -cab.k_p_Npm * ned((0.0, 0.0, 0.01)), rtol=1e-6)
    assert np.linalg.norm(drag) > 100.0     # N: the drag is really there


def test_rigid_bad_input():
    params = CableParams()
    for kw in ({'device_mass_kg': 0.0}, {'constraint_frequency_radps': -1.0}, {'n_points': 1},
               {'constraint_damping_ratio': float('nan')}):
        with pytest.raises(ConfigError):
            make_cable('rigid', params, **kw)
    cab = RigidCable(params)
    with pytest.raises(ConfigError):
        cab.step(0.0, 0.0, CableEnds(aircraft(), DeviceEnd(np.zeros(3), np.zeros(3))), flat_env())


# ---------------------------------------------------------------------------------------------- towed CD
# The force at the macro-step boundaries against the continuous solution. A towed CD (the real 'cd' vehicle, its
# aerodynamics) on the rigid cable behind an AC in straight flight at 260 m/s over the rotating Earth, the cable at
# phi_chord and the CD at its static solution; distributed: cable.step, then the CD integrated by dynamics.step
# with the returned impedance (K = -k_p I is stiff: the exponential integrator); reference: the CD with the rigid
# cable's force solved by DOP853 (rtol 1e-11). (Before the exponential integrator, the Strang splitting left the
# CD moving relative to the tip at every boundary: the force on the AC was 10 % off at 20 ms, 2.5 % at 10 ms,
# measured in this setup.)
# Steady tow, the CD started at its static solution: measured 2.7e-7 (20 ms) and 2.8e-7 (10 ms) of |F_ac|, the
# rounding of the ECEF positions (1e-9 m) times k_p = 3.4e5 N/m against ~5.7 kN, plus the CD aerodynamics' own
# O(dt^2) (5e-5 at 20 ms from a start 1.3 N out of balance); bound 1e-5
RIGID_STEADY_TOL = 1e-5
# Through the CD's 0.5 -> 1 deg alpha step: the impedance carries the force along the CD's extrapolated path as a
# linear ramp, the penalty force there is quadratic in tau (the CD and tip accelerate differently after the step):
# measured 1.1 % (20 ms) / 0.20 % (10 ms) of |F_ac|, second order (ratio 5.6); bounds: 0.5 % at 10 ms (the issue's
# target is 1 % of the maximum at 10 ms) and a ratio of 3 .. 8 between 20 and 10 ms
RIGID_EXCITATION_TOL_10MS = 5e-3
RIGID_ORDER_RATIO = (3.0, 8.0)


class _TowedRigid:
    """The towed setup above; ``force_on_cd`` needs no environment (the penalty force), ``f_ac`` does."""

    def __init__(self, t_switch=None):
        from iac_core.atmosphere import ConstantAtmosphere
        from iac_core.cable.base import AircraftEnd
        from iac_core.cable.statics import device_loads_in_plane, equilibrium_plane, towed_equilibrium
        from iac_core.dynamics import vehicle_outputs
        from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic
        from iac_core.environment import Environment
        from iac_core.gravity import CentralGravity
        from iac_core.vehicles import GliderCommand, load_vehicle
        self.env = Environment(CentralGravity(), ConstantAtmosphere(0.311938, 216.65, 19399.4), earth_rotation=True)
        self.cd = load_vehicle('cd')
        self.cmds = (GliderCommand(math.radians(0.5), 0.0), GliderCommand(math.radians(1.0), 0.0))
        self.t_switch = t_switch
        lat, lon = math.radians(45.0), math.radians(10.0)
        c_ne = dcm_ned_from_ecef(lat, lon)
        r0 = ecef_from_geodetic(lat, lon, 12000.0)
        v_ac = c_ne.T @ np.array([260.0, 0.0, 0.0])
        self.ac_at = lambda t: AircraftEnd(r0 + v_ac * t, v_ac, c_ne)
        # the CD's drag and net weight near its equilibrium (the assembly iterates this; once is enough here)
        x_guess = np.concatenate((r0 + c_ne.T @ np.array([-290.0, 0.0, 80.0]), v_ac))
        f = vehicle_outputs(0.0, x_guess, self.cd, self.cmds[0], self.env).f_aero_thrust_ecef_N
        g = self.env.sample(x_guess[:3]).gravity_ecef_mps2[0]
        # the statics' plane (central gravity is ~1e-3 rad off the geodetic vertical of the NED velocity)
        plane = equilibrium_plane(r0, v_ac, self.env)
        drag, weight = device_loads_in_plane(f + self.cd.mass_kg * g, plane)
        self.eq = towed_equilibrium(plane.airspeed_mps, plane.density_kgpm3, drag, weight, CableParams(),
                                    gravity_mps2=plane.gravity_mps2, flight_path_angle_rad=plane.flight_path_angle_rad)
        self.cab = RigidCable(CableParams(phi_rad=self.eq.phi_chord_rad), device_mass_kg=self.cd.mass_kg)
        dev = self.cab.initialize(CableEnds(self.ac_at(0.0), DeviceEnd(x_guess[:3], v_ac)), self.env,
                                  mode='equilibrium', equilibrium=self.eq)
        self.x0 = np.concatenate((dev.r_ecef_m, dev.v_ecef_mps))
        self._no_env = self.env.sample(self.cab.interpolation_points_ecef(CableEnds(self.ac_at(0.0), dev)))

    def cmd_at(self, t):
        return self.cmds[0] if self.t_switch is None or t < self.t_switch - 1e-9 else self.cmds[1]

    def force_on_cd(self, t, x):
        ends = CableEnds(self.ac_at(t), DeviceEnd(x[:3], x[3:]))
        return self.cab.end_forces(ends, self._no_env).force_on_device_ecef_N

    def f_ac(self, t, x):
        return self.cab.end_forces(CableEnds(self.ac_at(t), DeviceEnd(x[:3], x[3:])), self.env).force_on_aircraft_ecef_N

    def accel(self, t, x, f=None):
        from iac_core.dynamics import state_derivative
        return state_derivative(t, x, self.cd, self.cmd_at(t), self.env,
                                self.force_on_cd(t, x) if f is None else f)[3:]

    def reference(self, t_end):
        """Dense continuous solution of the CD (split at the command switch)."""
        from scipy.integrate import solve_ivp
        bounds = [0.0] + ([self.t_switch] if self.t_switch is not None else []) + [t_end]
        sols, y = [], self.x0
        for ta, tb in zip(bounds[:-1], bounds[1:]):
            mid = 0.5 * (ta + tb)
            sol = solve_ivp(lambda t, x: np.concatenate((x[3:], self.accel(mid, x, self.force_on_cd(t, x)))),
                            (ta, tb), y, method='DOP853', rtol=1e-11, atol=1e-9, dense_output=True)
            sols.append((ta, tb, sol))
            y = sol.y[:, -1]
        return lambda t: next(s.sol(t) for ta, tb, s in sols if ta - 1e-12 <= t <= tb + 1e-12)

    def run(self, dt, t_end, callback):
        """The distributed loop; callback(t, step result, CD state at t)."""
        from iac_core.coupling import ImpedanceForce
        from iac_core.dynamics import step
        x = self.x0.copy()
        a = self.accel(0.0, x)
        for k in range(int(round(t_end / dt))):
            t = k * dt
            res = self.cab.step(t, dt, CableEnds(self.ac_at(t), DeviceEnd(x[:3], x[3:], a)), self.env)
            callback(t, res, x)
            imp = ImpedanceForce(res.force_on_device_ecef_N, res.stiffness_device_Npm, res.damping_device_Nspm,
                                 x[:3].copy(), x[3:].copy(), a.copy(), res.force_rate_device_ecef_Nps)
            x = step(t, dt, x, self.cd, self.cmd_at(t), self.env, imp, self.cab.end_masses_kg[1])
            a = self.accel(t + dt, x, imp(dt, x))


def _boundary_force_errors(t_switch, t_end, dts):
    """Largest |F_ac(distributed) - F_ac(continuous)| / |F_ac| at the step starts, per macro step."""
    setup = _TowedRigid(t_switch)
    x_ref = setup.reference(t_end)
    errs = []
    for dt in dts:
        worst = [0.0]

        def cb(t, res, x):
            f_ref = setup.f_ac(t, x_ref(t))
            worst[0] = max(worst[0], np.linalg.norm(res.force_on_aircraft_ecef_N - f_ref) / np.linalg.norm(f_ref))
        setup.run(dt, t_end, cb)
        errs.append(worst[0])
    return errs


def test_force_at_step_boundaries_is_exact_on_a_steady_tow():
    """Steady tow at 20 and 10 ms macro steps: the force on the AC at every step start equals the continuous
    solution's (before the fix: -10 % / -2.5 %)."""
    e20, e10 = _boundary_force_errors(None, 0.6, (0.02, 0.01))
    assert e20 < RIGID_STEADY_TOL and e10 < RIGID_STEADY_TOL


def test_force_at_step_boundaries_through_an_excitation_is_second_order():
    """The CD's alpha step at 0.2 s: the boundary force follows the continuous solution to second order in the
    macro step (within 0.5 % at 10 ms)."""
    e20, e10 = _boundary_force_errors(0.2, 0.6, (0.02, 0.01))
    assert e10 < RIGID_EXCITATION_TOL_10MS
    assert RIGID_ORDER_RATIO[0] < e20 / e10 < RIGID_ORDER_RATIO[1]


# The static start: the penalty spring carries the statics' device pull and the CD's Coriolis force at t = 0
# (rounding of the ECEF tip position, 1e-9 m x k_p = 3e-4 N), and a steady tow keeps it (the straight ECEF path
# of the AC is not quite the level flight the statics assumes: measured drift 0.02 N in 3 s); bound 0.5 N, against
# the 2,700 N start transient of the CD placed at exactly L
RIGID_START_TOL_N = 1e-2
RIGID_HOLD_TOL_N = 0.5


def test_equilibrium_start_holds_the_statics_pull():
    """initialize(mode='equilibrium') returns the DeviceEnd at the penalty's static offset: the force on the CD
    at t = 0 is the statics' device pull (+ the CD's Coriolis force; placing the CD at exactly L, as before, gave
    229 N instead of ~2,950 N in study 1), and it stays there while the tow is steady."""
    from iac_core.cable.statics import device_pull_ecef_N, equilibrium_plane
    setup = _TowedRigid()
    ac0 = setup.ac_at(0.0)
    pull = device_pull_ecef_N(setup.eq, equilibrium_plane(ac0.r_ecef_m, ac0.v_ecef_mps, setup.env))
    coriolis = 2.0 * setup.cd.mass_kg * np.cross(setup.env.omega_ecef_radps, setup.x0[3:])
    assert np.linalg.norm(setup.force_on_cd(0.0, setup.x0) - (pull + coriolis)) < RIGID_START_TOL_N
    assert np.linalg.norm(pull) == pytest.approx(setup.eq.tension_device_N, rel=1e-12)
    dev = []
    setup.run(0.01, 3.0, lambda t, res, x: dev.append(np.linalg.norm(res.force_on_device_ecef_N - pull - coriolis)))
    assert max(dev) < RIGID_HOLD_TOL_N
