"""3-DOF dynamics and fixed-step integration (iac_core.dynamics).

Independent truths: conservation of inertial energy and angular momentum of a Kepler orbit (checked in ECI via
earth.eci_from_ecef, integrated in the rotating ECEF frame); static equilibrium on the rotating Earth;
the closed-form free fall 0.5 g t^2; the steady-glide equilibrium gamma = -atan(CD/CL) (e.g. Anderson,
Aircraft Performance and Design, sec. 5.13); RK4's 4th-order global error; the exact damped-oscillator solution
for the stiff impedance step.
"""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from iac_core.aero import ConstantAero
from iac_core.atmosphere import ConstantAtmosphere
from iac_core.constants import EGM96_GM_M3PS2, G0_MPS2, OMEGA_EARTH_RADPS
from iac_core.coupling import ConstantForce, ImpedanceForce
from iac_core.dynamics import (dcm_body_from_ned, impedance_splitting_step, is_stiff, rk4_step, state_derivative,
                               step, vehicle_outputs)
from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic, eci_from_ecef, flight_path_angles
from iac_core.environment import Environment
from iac_core.errors import CommandError, StateError
from iac_core.gravity import CentralGravity, J2Gravity, UniformGravity
from iac_core.vehicles import AircraftCommand, GliderCommand, VehicleModel, load_vehicle

VACUUM = ConstantAtmosphere(density_kgpm3=0.0, temperature_K=216.65, pressure_Pa=0.0)
AIR12 = ConstantAtmosphere(density_kgpm3=0.311938, temperature_K=216.65, pressure_Pa=19399.4)  # USSA76 12 km
GLIDER_LIMITS = {'alpha_rad': (-1, 1), 'mu_rad': (-1.5, 1.5), 'beta_rad': (-0.5, 0.5)}
ZERO = GliderCommand()

# DOP853 at rtol 1e-12 keeps the invariants to ~1e-11 relative over a few orbits; 1e-9 leaves margin for the
# 1e7 m / 1e4 m/s magnitudes (a sign error of the Coriolis or centrifugal term gives O(1) relative errors)
ORBIT_REL_TOL = 1e-9
# a resting body: only round-off of g - g (1e-16 m/s^2) integrates, 0.5 * 1e-16 * 1000^2 ~ 1e-10 m
REST_TOL_M = 1e-6
# RK4 integrates a quadratic in t exactly: only round-off of 1e6 m coordinates remains
FREEFALL_TOL_M = 1e-6
# the glide's phugoid (damping ratio ~ CD/(sqrt(2) CL) = 0.09) decays by e^-12 over 400 s: residual < 1e-4 rad
GLIDE_TOL_RAD = 1e-4
GLIDE_SPEED_REL_TOL = 1e-4
GLIDE_LOAD_REL_TOL = 3e-4      # n ~ V^2: twice the speed residual plus margin
# 4th-order convergence: the ratio of errors at dt and dt/2 is 16 asymptotically; +-20% for higher-order terms
RK4_RATIO_RANGE = (13.0, 19.5)
IMEX_RATIO_RANGE = (3.5, 4.5)      # 2nd order: ratio 4


def point_mass(mass=1000.0, area=10.0, cl=0.0, cd=0.0, name='pm'):
    return VehicleModel(name, 'glider', mass, area, ConstantAero(cl, cd), GLIDER_LIMITS)


def test_two_body_orbit_conserves_inertial_energy_and_momentum():
    """Kepler orbit (a = 7000 km, e = 0.1, i = 51.6 deg), 3 orbits, integrated in ECEF."""
    env = Environment(CentralGravity(), VACUUM)
    veh = point_mass()
    a, e, inc = 7.0e6, 0.1, math.radians(51.6)
    rp = a * (1 - e)
    vp = math.sqrt(EGM96_GM_M3PS2 * (1 + e) / rp)
    r_eci = np.array([rp, 0.0, 0.0])
    v_eci = vp * np.array([0.0, math.cos(inc), math.sin(inc)])
    # at t = 0 ECI = ECEF; ground velocity = inertial - w x r
    v0 = v_eci - np.cross([0, 0, OMEGA_EARTH_RADPS], r_eci)
    x0 = np.concatenate((r_eci, v0))
    period = 2 * math.pi * math.sqrt(a ** 3 / EGM96_GM_M3PS2)
    sol = solve_ivp(lambda t, x: state_derivative(t, x, veh, ZERO, env), (0, 3 * period), x0,
                    method='DOP853', rtol=1e-12, atol=1e-6, dense_output=False, t_eval=np.linspace(0, 3 * period, 7))
    assert sol.success
    e0 = 0.5 * vp ** 2 - EGM96_GM_M3PS2 / rp
    h0 = np.cross(r_eci, v_eci)
    for t, x in zip(sol.t, sol.y.T):
        r_i, v_i = eci_from_ecef(t, x[:3], x[3:])
        energy = 0.5 * v_i @ v_i - EGM96_GM_M3PS2 / np.linalg.norm(r_i)
        assert energy == pytest.approx(e0, rel=ORBIT_REL_TOL)
        np.testing.assert_allclose(np.cross(r_i, v_i), h0, rtol=0, atol=ORBIT_REL_TOL * np.linalg.norm(h0))
    # after 3 periods the inertial position is back at perigee
    r_end = eci_from_ecef(sol.t[-1], sol.y[:3, -1])
    np.testing.assert_allclose(r_end, r_eci, atol=ORBIT_REL_TOL * 1e3 * rp)


def test_body_held_at_rest_on_rotating_earth_does_not_drift():
    """External force = -m (gravitation - w x (w x r)), centrifugal computed here independently."""
    env = Environment(J2Gravity(), VACUUM)
    veh = point_mass()
    r0 = ecef_from_geodetic(math.radians(45.0), math.radians(10.0), 12000.0)
    w = np.array([0.0, 0.0, OMEGA_EARTH_RADPS])
    g_eff = env.gravity.gravitation_ecef(r0) - np.cross(w, np.cross(w, r0))
    hold = ConstantForce(-veh.mass_kg * g_eff)
    x = np.concatenate((r0, np.zeros(3)))
    for k in range(100):
        x = step(10.0 * k, 10.0, x, veh, ZERO, env, hold)
    assert np.linalg.norm(x[:3] - r0) < REST_TOL_M
    assert np.linalg.norm(x[3:]) < REST_TOL_M / 1000.0


def test_free_fall_flat_earth_matches_closed_form():
    """Flat Earth, uniform g0, vacuum: altitude drop 0.5 g t^2, no horizontal motion."""
    lat0, lon0 = math.radians(45.0), math.radians(10.0)
    env = Environment.flat_earth(lat0, lon0, 12000.0, VACUUM)
    veh = point_mass()
    x = np.concatenate((ecef_from_geodetic(lat0, lon0, 12000.0), np.zeros(3)))
    t, dt = 0.0, 0.1
    for _ in range(300):
        x = step(t, dt, x, veh, ZERO, env)
        t += dt
    out = vehicle_outputs(t, x, veh, ZERO, env)
    assert out.alt_geodetic_m == pytest.approx(12000.0 - 0.5 * G0_MPS2 * t * t, abs=FREEFALL_TOL_M)
    np.testing.assert_allclose(out.v_ned_mps, [0.0, 0.0, G0_MPS2 * t], atol=FREEFALL_TOL_M)


def test_steady_glide_settles_at_minus_atan_cd_over_cl():
    """Constant CL, CD glider, flat Earth, constant air: gamma -> -atan(CD/CL),
    V -> sqrt(2 m g / (rho S sqrt(CL^2 + CD^2))) (force balance along and normal to the path)."""
    lat0, lon0 = math.radians(45.0), math.radians(10.0)
    env = Environment.flat_earth(lat0, lon0, 12000.0, AIR12)
    cl, cd, m, s = 0.8, 0.1, 1000.0, 10.0
    veh = point_mass(m, s, cl, cd)
    c = dcm_ned_from_ecef(lat0, lon0)
    x = np.concatenate((ecef_from_geodetic(lat0, lon0, 12000.0), c.T @ np.array([60.0, 0.0, 0.0])))
    t, dt = 0.0, 0.05
    for _ in range(8000):
        x = step(t, dt, x, veh, ZERO, env)
        t += dt
    out = vehicle_outputs(t, x, veh, ZERO, env)
    assert out.gamma_rad == pytest.approx(-math.atan(cd / cl), abs=GLIDE_TOL_RAD)
    v_eq = math.sqrt(2 * m * G0_MPS2 / (AIR12.density_kgpm3 * s * math.hypot(cl, cd)))
    assert out.airspeed_mps == pytest.approx(v_eq, rel=GLIDE_SPEED_REL_TOL)
    assert out.load_factor_total == pytest.approx(1.0, rel=GLIDE_LOAD_REL_TOL)


def _banked_glider_problem():
    env = Environment(CentralGravity(), AIR12)
    veh = point_mass(1000.0, 10.0, 0.6, 0.08)
    lat, lon = math.radians(30.0), math.radians(-20.0)
    c = dcm_ned_from_ecef(lat, lon)
    x0 = np.concatenate((ecef_from_geodetic(lat, lon, 12000.0), c.T @ np.array([150.0, 40.0, 10.0])))
    return env, veh, x0, GliderCommand(0.1, 0.5, 0.0)


def test_rk4_fourth_order_convergence():
    """Global error ratio ~16 when dt halves (smooth problem: constant aero, banked turn, rotating Earth)."""
    env, veh, x0, cmd = _banked_glider_problem()
    t_end = 20.0
    ref = solve_ivp(lambda t, x: state_derivative(t, x, veh, cmd, env), (0, t_end), x0, method='DOP853',
                    rtol=1e-13, atol=1e-9).y[:, -1]
    errs = []
    for n in (25, 50, 100):
        dt = t_end / n
        x = x0.copy()
        for k in range(n):
            x = rk4_step(k * dt, dt, x, veh, cmd, env)
        errs.append(np.linalg.norm(x[:3] - ref[:3]))
    for e1, e2 in zip(errs, errs[1:]):
        assert RK4_RATIO_RANGE[0] < e1 / e2 < RK4_RATIO_RANGE[1], errs


def _oscillator(m=135.0, k=3e6, c=2e3):
    env = Environment(UniformGravity([0.0, 0.0, 0.0]), VACUUM, earth_rotation=False)
    veh = point_mass(m, 1.0)
    r_eq = np.array([6.4e6, 0.0, 0.0])
    imp = ImpedanceForce(np.zeros(3), -k * np.eye(3), -c * np.eye(3), r_eq, np.zeros(3))
    x0 = np.concatenate((r_eq + np.array([0.1, -0.05, 0.02]), np.array([0.0, 3.0, 0.0])))
    return env, veh, imp, r_eq, x0


def _oscillator_exact(t, m, k, c, d0, v0):
    """Underdamped m x'' + c x' + k x = 0 (closed form)."""
    wn = math.sqrt(k / m)
    z = c / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - z * z)
    a = d0
    b = (v0 + z * wn * d0) / wd
    return np.exp(-z * wn * t) * (a * math.cos(wd * t) + b * math.sin(wd * t))


def test_stiff_impedance_step_stable_and_second_order():
    """135 kg on K = -3e6 N/m, C = -2e3 N s/m: stable at dt = 20 ms (explicit RK4 is not: omega dt = 2.98 > 2.83),
    and converges to the exact damped oscillation at 2nd order."""
    m, k, c = 135.0, 3e6, 2e3
    env, veh, imp, r_eq, x0 = _oscillator(m, k, c)
    x_imp, x_rk4 = x0.copy(), x0.copy()
    assert is_stiff(imp, m, 0.02)            # step() takes the implicit branch at 20 ms
    for n in range(100):
        x_imp = step(n * 0.02, 0.02, x_imp, veh, ZERO, env, imp)
    assert np.linalg.norm(x_imp[:3] - r_eq) < np.linalg.norm(x0[:3] - r_eq) + 3.0 / math.sqrt(k / m)
    with pytest.raises(StateError, match='pm'):
        for n in range(2000):
            x_rk4 = rk4_step(n * 0.02, 0.02, x_rk4, veh, ZERO, env, imp)
    t_end = 0.2
    exact = _oscillator_exact(t_end, m, k, c, x0[:3] - r_eq, x0[3:])
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        x = x0.copy()
        for n in range(int(round(t_end / dt))):
            x = impedance_splitting_step(n * dt, dt, x, veh, ZERO, env, imp)
        errs.append(np.linalg.norm(x[:3] - r_eq - exact))
    for e1, e2 in zip(errs, errs[1:]):
        assert IMEX_RATIO_RANGE[0] < e1 / e2 < IMEX_RATIO_RANGE[1], errs


def test_impedance_with_zero_stiffness_equals_rk4():
    env = Environment(CentralGravity(), AIR12)
    veh = load_vehicle('cd')
    lat, lon = math.radians(45.0), math.radians(10.0)
    x0 = np.concatenate((ecef_from_geodetic(lat, lon, 12000.0), dcm_ned_from_ecef(lat, lon).T @ [260.0, 0, 0]))
    imp = ImpedanceForce(np.array([-3000.0, 100.0, 500.0]), np.zeros((3, 3)), np.zeros((3, 3)), x0[:3], x0[3:],
                         fdot_ecef_Nps=np.array([10.0, 0.0, -5.0]))
    cmd = GliderCommand(0.05, 0.1)
    a = step(0.0, 0.02, x0, veh, cmd, env, imp)
    b = rk4_step(0.0, 0.02, x0, veh, cmd, env, imp)
    np.testing.assert_array_equal(a, b)


def test_aircraft_outputs_level_flight_geometry():
    """Wings level, level flight along heading 30 deg: alpha = theta, beta = psi - chi (small angles exactly for
    level flight: v_air_body = C_bn v_ned), T = c_s T_max, Mach = V / a, q = rho V^2 / 2."""
    env = Environment(CentralGravity(), AIR12)
    ac = load_vehicle('ac')
    lat, lon = math.radians(45.0), math.radians(10.0)
    chi = math.radians(30.0)
    v_ned = 250.0 * np.array([math.cos(chi), math.sin(chi), 0.0])
    x = np.concatenate((ecef_from_geodetic(lat, lon, 12000.0), dcm_ned_from_ecef(lat, lon).T @ v_ned))
    cmd = AircraftCommand(throttle=0.6, c_a=1.3, psi_rad=chi + 0.02, theta_rad=0.04)
    o = vehicle_outputs(0.0, x, ac, cmd, env)
    vb = dcm_body_from_ned(cmd.psi_rad, cmd.theta_rad) @ v_ned
    assert o.alpha_rad == pytest.approx(math.atan2(vb[2], vb[0]), abs=1e-12)
    assert o.beta_rad == pytest.approx(math.asin(vb[1] / 250.0), abs=1e-12)
    assert o.alpha_rad == pytest.approx(0.04, abs=1e-3) and o.beta_rad == pytest.approx(-0.02, abs=1e-3)
    assert (o.psi_rad, o.theta_rad, o.phi_rad) == pytest.approx((cmd.psi_rad, cmd.theta_rad, 0.0), abs=1e-12)
    a_sound = math.sqrt(1.4 * 8.31432e3 / 28.9644 * 216.65)   # USSA76 R = R*/M0
    assert o.mach == pytest.approx(250.0 / a_sound, rel=1e-9)
    assert o.dynamic_pressure_Pa == pytest.approx(0.5 * 0.311938 * 250.0 ** 2, rel=1e-12)
    assert o.thrust_N == pytest.approx(0.6 * 270e3 * (0.311938 / 0.41351) ** 0.7, rel=1e-12)
    c0 = ac.aero.coefficients(o.alpha_rad, o.mach, o.beta_rad)
    assert o.CD == pytest.approx(1.3 * c0.CD, rel=1e-12)         # spoilers scale CD only
    assert o.CL == pytest.approx(c0.CL, rel=1e-12)
    # total force = body-x thrust + wind-axis aero: its magnitude squared
    f_aero = o.f_aero_thrust_ecef_N - o.thrust_N * o.dcm_body_from_ecef[0]
    assert np.linalg.norm(f_aero) == pytest.approx(math.sqrt(o.lift_N ** 2 + o.drag_N ** 2 + o.side_force_N ** 2),
                                                   rel=1e-12)
    # drag is along -airspeed
    x_w = x[3:] / np.linalg.norm(x[3:])
    assert f_aero @ x_w == pytest.approx(-o.drag_N, rel=1e-10)
    # near-zero bank of the lift vector
    assert abs(o.mu_rad) < 1e-3
    # body z in ECEF points down along local vertical rotated by theta
    assert o.load_factor == pytest.approx(o.lift_N / (ac.mass_kg * G0_MPS2) + o.thrust_N * math.sin(o.alpha_rad)
                                          / (ac.mass_kg * G0_MPS2), rel=1e-3)


def test_glider_bank_wind_and_outputs():
    """Bank mu rotates the lift about the airspeed; airspeed = |v - wind|; the lift's horizontal component points
    right (towards +y_w0) for mu > 0 (docs/core-api.md)."""
    wind = np.array([10.0, -5.0, 0.0])
    env = Environment(CentralGravity(), AIR12, wind_ned_mps=wind)
    veh = point_mass(1000.0, 10.0, 0.6, 0.08)
    lat, lon = math.radians(30.0), math.radians(-20.0)
    c = dcm_ned_from_ecef(lat, lon)
    v_ned = np.array([150.0, 0.0, 0.0])
    x = np.concatenate((ecef_from_geodetic(lat, lon, 12000.0), c.T @ v_ned))
    o = vehicle_outputs(0.0, x, veh, GliderCommand(0.1, 0.4, 0.0), env)
    v_air = v_ned - wind
    assert o.airspeed_mps == pytest.approx(np.linalg.norm(v_air), rel=1e-12)
    assert o.mu_rad == 0.4
    f_ned = c @ o.f_aero_thrust_ecef_N
    q_s = 0.5 * 0.311938 * (v_air @ v_air) * 10.0
    y0 = np.cross([0, 0, 1.0], v_air)
    y0 /= np.linalg.norm(y0)
    assert f_ned @ y0 == pytest.approx(q_s * 0.6 * math.sin(0.4), rel=1e-10)
    assert f_ned @ (v_air / np.linalg.norm(v_air)) == pytest.approx(-q_s * 0.08, rel=1e-10)
    gamma, chi = flight_path_angles(v_ned)
    assert (o.gamma_rad, o.chi_rad) == pytest.approx((gamma, chi), abs=1e-12)


def test_bad_command_and_state_raise_typed_errors():
    env = Environment(CentralGravity(), AIR12)
    cd = load_vehicle('cd')
    x = np.concatenate((ecef_from_geodetic(0.5, 0.2, 12000.0), np.array([200.0, 0.0, 0.0])))
    with pytest.raises(CommandError, match='alpha_rad'):
        step(0.0, 0.02, x, cd, GliderCommand(alpha_rad=float('nan')), env)
    bad = x.copy()
    bad[4] = float('nan')
    with pytest.raises(StateError, match=r'cd.*t = 1\.5'):
        step(1.5, 0.02, bad, cd, GliderCommand(), env)
    # out-of-limit commands are saturated and flagged in the outputs
    o = vehicle_outputs(0.0, x, cd, GliderCommand(alpha_rad=1.0), env)
    assert o.command_saturated and o.alpha_rad == pytest.approx(math.radians(20.0))


def test_splitting_with_aero_and_gravity_converges_second_order():
    """The full splitting (stiff impedance + real CD aero + rotating central gravity) against fine RK4 on the same
    continuous force f = f0 + K (r - R0 - V0 t) + C (v - V0) (the per-step ImpedanceForce re-anchored at each t_k)."""
    env = Environment(CentralGravity(), AIR12)
    veh = load_vehicle('cd')
    lat, lon = math.radians(45.0), math.radians(10.0)
    r0 = ecef_from_geodetic(lat, lon, 12000.0)
    v0 = dcm_ned_from_ecef(lat, lon).T @ np.array([260.0, 0.0, 0.0])
    kmat, cmat = -3e6 * np.eye(3), -2e3 * np.eye(3)
    f0 = np.array([-3000.0, 500.0, 1000.0])
    x0 = np.concatenate((r0 + np.array([0.05, 0.0, -0.03]), v0))
    cmd = GliderCommand(0.05, 0.2)
    t_end = 0.1
    # reference: classical RK4 at dt = 1e-4 s (omega dt = 0.015: RK4 error ~ (omega dt)^4 ~ 5e-8 relative, far below
    # the splitting errors ~1e-5 m compared here); solve_ivp needs ~10x longer for the same accuracy here
    ref = x0.copy()
    dt_ref = 1e-4
    for n in range(int(round(t_end / dt_ref))):
        ref = rk4_step(n * dt_ref, dt_ref, ref, veh, cmd, env, ImpedanceForce(f0, kmat, cmat, r0 + v0 * n * dt_ref, v0))
    errs = []
    for dt in (2e-3, 1e-3, 5e-4):
        x = x0.copy()
        for n in range(int(round(t_end / dt))):
            imp = ImpedanceForce(f0, kmat, cmat, r0 + v0 * n * dt, v0)
            x = impedance_splitting_step(n * dt, dt, x, veh, cmd, env, imp)
        errs.append(np.linalg.norm(x[:3] - ref[:3]))
    for e1, e2 in zip(errs, errs[1:]):
        assert IMEX_RATIO_RANGE[0] < e1 / e2 < IMEX_RATIO_RANGE[1], errs
