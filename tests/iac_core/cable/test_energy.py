"""Energy balance of the lumped-mass and rigid cables (the ``CableOutputs`` energy fields) as a conservation law.

Along any motion of the ends,

    d(T + V + U)/dt = P_ends - drag_dissipation - damping_dissipation,

T the reported kinetic energy, V the strain energy, U the gravitational + centrifugal potential of all of the
cable's mass (computed here: U = sum m_i (-GM/|r_i| - Omega^2 (x_i^2 + y_i^2) / 2) over the points with their
masses, the form of the analysis' ``cable_potential_J``), and P_ends = -(F_ac . v_att + M_ac . w_ac + F_cd . v_cd)
the power of the end forces on the cable (Coriolis forces do no work). The masses riding on the end bodies
(``end_masses_kg``) have their inertia integrated with those bodies, so the end forces leave it out and T leaves
out 1/2 m_end v_end^2. Integrated tightly (lumped: the cable state and the work together by RK4 at a small fixed
step; rigid: the work by DOP853) on a rotating round Earth, with drag, wind and structural damping on, the ends
driven through accelerating, rotating motions.
"""
import math

import numpy as np
from scipy.integrate import solve_ivp

from iac_core.atmosphere import ConstantAtmosphere
from iac_core.cable import LumpedMassCable, RigidCable
from iac_core.cable.base import AircraftEnd, CableEnds, CableParams, DeviceEnd, _rotation_about, cable_frame
from iac_core.constants import EGM96_GM_M3PS2, OMEGA_EARTH_RADPS
from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic
from iac_core.environment import Environment
from iac_core.gravity import CentralGravity

# The residual |E(t) - E(0) - W(t)| relative to the largest of |W|, |E - E(0)| and the dissipated work: the
# integration tolerance (rtol 1e-10 on states of 1e6-1e7 m and energies of 1e9-1e10 J in the rotating frame) and
# the energy's cancellation (U ~ -GM m / r ~ -3e10 J, changes ~1e5 J): measured 2e-7 (lumped) and 3e-9 (rigid);
# bound 1e-5. A missing term (e.g. the end half segments' kinetic energy, or drag not counted) is O(1e-2 ... 1).
ENERGY_BALANCE_TOL = 1e-5

LAT, LON, ALT = math.radians(45.0), math.radians(10.0), 12000.0
C_NE = dcm_ned_from_ecef(LAT, LON)
R0 = ecef_from_geodetic(LAT, LON, ALT)
ENV = Environment(CentralGravity(), ConstantAtmosphere(0.311938, 216.65, 19399.4), earth_rotation=True,
                  wind_ned_mps=(5.0, -3.0, 0.0))
W_EARTH = np.array([0.0, 0.0, OMEGA_EARTH_RADPS])
V_AC = C_NE.T @ np.array([200.0, 10.0, -2.0])
A_AC = C_NE.T @ np.array([1.5, -0.4, 0.3])
W_BODY = np.array([0.0, 0.02, 0.01])              # a slowly pitching and yawing AC


def _aircraft(t):
    """AC at constant acceleration and body rate: C(t) = R(-w t) C0 (``CableEnds.extrapolate``'s attitude)."""
    c0 = C_NE
    wn = np.linalg.norm(W_BODY)
    c = _rotation_about(W_BODY / wn, -wn * t) @ c0
    return AircraftEnd(R0 + V_AC * t + 0.5 * A_AC * t * t, V_AC + A_AC * t, c, W_BODY, A_AC)


def _potential(points, masses):
    r = np.linalg.norm(points, axis=1)
    return float(masses @ (-EGM96_GM_M3PS2 / r - 0.5 * OMEGA_EARTH_RADPS**2 * (points[:, 0]**2 + points[:, 1]**2)))


def _power(ef, ends, cab):
    r_att, v_att, _ = cable_frame(cab.params, ends.aircraft)
    w_ecef = ends.aircraft.dcm_body_from_ecef.T @ ends.aircraft.omega_body_radps
    return -(ef.force_on_aircraft_ecef_N @ v_att + ef.moment_on_aircraft_ecef_Nm @ w_ecef
             + ef.force_on_device_ecef_N @ ends.device.v_ecef_mps)


def _relative_residual(e, w, diss):
    de = e - e[0]
    scale = max(np.abs(w).max(), np.abs(de).max(), np.abs(diss).max())
    return np.abs(de - w).max() / scale


def _rk4_fixed(rhs, z0, t_end, h):
    """Classical RK4 at a fixed step (the lumped chain's axial modes make an adaptive tight solve slow); returns
    the states at every step."""
    n = int(round(t_end / h))
    z, zs = np.array(z0, dtype=float), [np.array(z0, dtype=float)]
    for k in range(n):
        t = k * h
        k1 = rhs(t, z)
        k2 = rhs(t + 0.5 * h, z + 0.5 * h * k1)
        k3 = rhs(t + 0.5 * h, z + 0.5 * h * k2)
        k4 = rhs(t + h, z + h * k3)
        z = z + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
        zs.append(z)
    return h * np.arange(n + 1), np.array(zs)


def test_lumped_energy_balance_closes():
    """N = 8, drag (Cd_n, Cd_t) and wind, default damping; the CD end driven along the attachment plus a
    stretching and swinging offset, the chain uniformly stretched at t = 0. RK4 at 0.5 ms (omega_max h = 0.14,
    the cable state and the work integrated together)."""
    params = CableParams(phi_rad=0.3)
    cab = LumpedMassCable(params, 8)
    x_c = cable_frame(params, _aircraft(0.0))[2][0]
    swing = np.array([2.0, -1.0, 0.5])

    def device(t):
        ac = _aircraft(t)
        r_att, v_att, _ = cable_frame(params, ac)
        off = (300.02 + 0.01 * math.sin(6.0 * t)) * x_c + swing * math.sin(3.0 * t)
        doff = 0.06 * math.cos(6.0 * t) * x_c + 3.0 * swing * math.cos(3.0 * t)
        return CableEnds(ac, DeviceEnd(r_att + off, v_att + doff))
    ends0 = device(0.0)
    cab.initialize(ends0, ENV)
    r_att0, v_att0, _ = cable_frame(params, ends0.aircraft)
    frac = np.arange(1, 8)[:, None] / 8.0
    cab.set_state(np.concatenate(((r_att0 + frac * (ends0.device.r_ecef_m - r_att0)).ravel(),
                                  (v_att0 + frac * (ends0.device.v_ecef_mps - v_att0)).ravel())))
    n = cab.state_size

    def rhs(t, z):
        ends = device(t)
        dy, ef = cab.derivative(t, z[:n], ends, ENV)
        cab.set_state(z[:n])
        out = cab.outputs(ends)
        diss = out.drag_dissipation_W + out.damping_dissipation_W
        return np.concatenate((dy, [_power(ef, ends, cab) - diss, diss]))
    t, zs = _rk4_fixed(rhs, np.concatenate((cab.get_state(), [0.0, 0.0])), 0.5, 5e-4)
    e = []
    for k in range(0, t.size, 50):
        ends = device(t[k])
        cab.derivative(t[k], zs[k, :n], ends, ENV)           # the environment held for the outputs
        cab.set_state(zs[k, :n])
        out = cab.outputs(ends)
        e.append(out.kinetic_energy_J + out.strain_energy_J + _potential(out.points_ecef_m, cab.node_mass_kg))
    w, diss = zs[::50, -2], zs[::50, -1]
    assert diss[-1] > 1e3                     # J: drag and damping really dissipate
    assert np.all(np.diff(diss) >= 0.0)
    assert _relative_residual(np.array(e), w, diss) < ENERGY_BALANCE_TOL


def test_rigid_energy_balance_closes():
    """The rigid cable (no state) moving with the accelerating, rotating AC; the CD driven around the tip so that
    the penalty spring stretches and its damper works; drag and wind on."""
    params = CableParams(phi_rad=0.3)
    cab = RigidCable(params)

    def ends_at(t):
        ac = _aircraft(t)
        r_att, v_att, c_ce = cable_frame(params, ac)
        w = ac.dcm_body_from_ecef.T @ W_BODY
        tip, v_tip = r_att + params.length_m * c_ce[0], v_att + np.cross(w, params.length_m * c_ce[0])
        d = np.array([0.01, -0.02, 0.015]) * math.sin(4.0 * t)
        dd = np.array([0.01, -0.02, 0.015]) * 4.0 * math.cos(4.0 * t)
        return CableEnds(ac, DeviceEnd(tip + d, v_tip + dd))
    cab.initialize(ends_at(0.0))

    def energy(t):
        ends = ends_at(t)
        cab.derivative(t, np.zeros(0), ends, ENV)
        out = cab.outputs(ends)
        return out.kinetic_energy_J + out.strain_energy_J + _potential(out.points_ecef_m, cab._m_points_kg)

    def rates(t, z):
        ends = ends_at(t)
        _, ef = cab.derivative(t, np.zeros(0), ends, ENV)
        out = cab.outputs(ends)
        diss = out.drag_dissipation_W + out.damping_dissipation_W
        return [_power(ef, ends, cab) - diss, diss]
    t_eval = np.linspace(0.0, 2.0, 21)
    sol = solve_ivp(rates, (0.0, 2.0), [0.0, 0.0], method='DOP853', rtol=1e-12, atol=1e-6, t_eval=t_eval)
    e = np.array([energy(t) for t in t_eval])
    assert sol.y[1, -1] > 1e4
    assert _relative_residual(e, sol.y[0], sol.y[1]) < ENERGY_BALANCE_TOL


def test_validity_outputs():
    """min_axial_force_N: the lumped chain reports a slack segment as a negative axial force (the model applies
    0); the rigid line's is the axial force along it (> 0: tension); max_deflection_m is NaN for both (no
    small-deflection limit)."""
    env = ENV
    params = CableParams(phi_rad=0.3)
    ac = _aircraft(0.0)
    r_att, v_att, c_ce = cable_frame(params, ac)
    cab = LumpedMassCable(params, 10)
    taut = CableEnds(ac, DeviceEnd(r_att + 300.5 * c_ce[0], v_att))
    cab.initialize(taut, env)
    cab.derivative(0.0, cab.get_state(), taut, env)
    out = cab.outputs(taut)
    assert abs(out.min_axial_force_N) < 1.0 and math.isnan(out.max_deflection_m)   # straight: interior at l0
    y = cab.get_state()
    frac = np.arange(1, 10)[:, None] / 10.0
    y[:y.size // 2] = (r_att + frac * (taut.device.r_ecef_m - r_att)).ravel()          # uniformly stretched
    cab.set_state(y)
    assert cab.outputs(taut).min_axial_force_N > 1e4
    slack = CableEnds(ac, DeviceEnd(r_att + 299.0 * c_ce[0], v_att))    # the last segment 1 m short
    out = cab.outputs(slack)
    assert out.min_axial_force_N < -1e5                                   # N: k (l - l0) < 0
    assert out.tension_device_N < 1e3                                     # the model's tension-only force
    rig = RigidCable(params)
    rig.initialize(taut)
    rig.derivative(0.0, np.zeros(0), taut, env)
    out = rig.outputs(taut)
    assert out.min_axial_force_N > 0.0 and math.isnan(out.max_deflection_m)
    push = CableEnds(ac, DeviceEnd(r_att + 299.9 * c_ce[0], v_att))       # the CD pushed 0.1 m into the tip
    assert rig.outputs(push).min_axial_force_N < -1e4
