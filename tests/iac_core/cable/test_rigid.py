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
