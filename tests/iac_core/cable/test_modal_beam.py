"""Modal (floating-frame Rayleigh-Ritz) beam cable against closed forms, limits and conservation laws.

Sources: shared/reference/README.md sec. 3 (cantilever roots, rod modes, tip-mass equation beta tan beta = m/M,
static stretch 0.02540 m, steel properties); Rayleigh-Ritz upper-bound property of the basis (e.g. Meirovitch,
*Fundamentals of Vibrations*, 2001, sec. 8.5); quarter-wave string with a dead tip tension (free end:
omega_1 = pi/(2L) sqrt(T/m)); conservation of energy and momentum.
"""
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from iac_core.atmosphere import ConstantAtmosphere
from iac_core.cable import shapes
from iac_core.cable.base import AircraftEnd, CableEnds, CableParams, DeviceEnd, cable_frame
from iac_core.cable.modal_beam import ModalBeamCable
from iac_core.cable.statics import towed_equilibrium
from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic
from iac_core.environment import Environment
from iac_core.errors import ConfigError, StateError

M_CD_KG = 135.0                 # seed paper: capturing device mass
BETA1_TIP_MASS = 1.246218       # README: root of beta tan beta = 500/135 (6 decimals printed)
STRETCH_README_M = 0.02540      # README: hanging cable + CD weight, EA = 4.459e7 N
# README prints beta_n L to 9 decimals: the frequency (beta L)^2 is known to ~1e-9; the model's Ritz matrices are
# exact for the analytic modes, so 0.1 % (issue 3) is a loose bound; we also require 1e-8 to catch quadrature bugs.
FREQ_RTOL = 1e-8
ALT_M = 12000.0


def _flat_env(density=0.0):
    return Environment.flat_earth(0.0, 0.0, ALT_M, ConstantAtmosphere(density))


def _aircraft(v_ned=(0.0, 0.0, 0.0), a_ned=(0.0, 0.0, 0.0), omega_body=(0.0, 0.0, 0.0)):
    r0 = ecef_from_geodetic(0.0, 0.0, ALT_M)
    c = dcm_ned_from_ecef(0.0, 0.0)             # body axes = NED (heading 0, level)
    return AircraftEnd(r0, c.T @ np.asarray(v_ned, float), c, np.asarray(omega_body, float),
                       c.T @ np.asarray(a_ned, float))


def _ends_at_tip(params, ac, offset_m=(0.0, 0.0, 0.0), v_cd=None):
    r_att, v_att, c = cable_frame(params, ac)
    r_cd = r_att + c.T @ (np.array([params.length_m, 0.0, 0.0]) + np.asarray(offset_m, float))
    return CableEnds(ac, DeviceEnd(r_cd, v_att if v_cd is None else v_cd))


def _eig_freqs(m, k):
    return np.sort(np.sqrt(np.abs(scipy.linalg.eigh(k, m, eigvals_only=True))))


# ---------------------------------------------------------------- eigenfrequencies (first order)
@pytest.mark.parametrize('n', [1, 4])
def test_bending_frequencies_match_cantilever_roots(n):
    p = CableParams()
    mb = ModalBeamCable(p, n_modes=n)
    m, k = mb.modal_matrices()
    sl = slice(n, 2 * n)
    w = _eig_freqs(m[sl, sl], k[sl, sl])
    b = np.array(shapes.CANTILEVER_BETA_L_REFERENCE[:n])
    w_ref = b**2 * math.sqrt(p.ei_Nm2 / (p.mass_per_length_kgpm * p.length_m**4))
    np.testing.assert_allclose(w, w_ref, rtol=FREQ_RTOL)
    # README: EI-only omega_1 of the 300 m steel cable is 8.3e-4 rad/s (2 digits)
    assert abs(w[0] - 8.3e-4) < 0.05e-4


def test_axial_and_torsion_frequencies_match_rod_modes():
    p = CableParams()
    n = 3
    mb = ModalBeamCable(p, n_modes=n)
    m, k = mb.modal_matrices()
    kk = (2 * np.arange(1, n + 1) - 1) * math.pi / 2
    c_ax = math.sqrt(p.youngs_modulus_Pa / p.density_kgpm3)
    c_t = math.sqrt(p.shear_modulus_Pa / p.density_kgpm3)
    np.testing.assert_allclose(_eig_freqs(m[:n, :n], k[:n, :n]), kk * c_ax / p.length_m, rtol=FREQ_RTOL)
    np.testing.assert_allclose(_eig_freqs(m[3 * n:, 3 * n:], k[3 * n:, 3 * n:]), kk * c_t / p.length_m,
                               rtol=FREQ_RTOL)


def test_axial_frequency_with_tip_mass_is_a_converging_ritz_upper_bound():
    """beta tan beta = m/M (README): the sine basis gives an upper bound (Rayleigh-Ritz); one mode is +1.57 %
    (closed form below), the error falls ~1/n with more modes."""
    p = CableParams()
    c_ax = math.sqrt(p.youngs_modulus_Pa / p.density_kgpm3)
    w_exact = BETA1_TIP_MASS * c_ax / p.length_m
    errs = []
    for n in (1, 2, 4, 8):
        mb = ModalBeamCable(p, n_modes=n)
        m, k = mb.modal_matrices(tip_mass_kg=M_CD_KG)
        errs.append(_eig_freqs(m[:n, :n], k[:n, :n])[0] / w_exact - 1.0)
    # one mode, closed form: omega^2 = EA (pi/2L)^2 (L/2) / (m L / 2 + M)
    w1 = math.sqrt(p.ea_N * (math.pi / (2 * p.length_m))**2 * p.length_m / 2 / (p.mass_kg / 2 + M_CD_KG))
    assert abs((1 + errs[0]) * w_exact / w1 - 1) < 1e-9
    assert 0.0 < errs[0] < 0.02                       # +1.57 %
    assert all(e > 0 for e in errs)                   # upper bounds (6-digit beta: margin 1e-6 << errors)
    assert all(e2 < e1 for e1, e2 in zip(errs, errs[1:]))
    assert errs[-1] < 0.0025                          # 8 modes: +0.21 %


def test_joint_converges_to_rigid_tip_mass_as_stiffness_grows():
    """Beam + ball joint + free CD mass: the axial frequency approaches the rigid-tip-mass Ritz value and the
    differences shrink ~1/k (a spring in series: 1/k_eff = 1/k_beam + 1/k)."""
    p = CableParams()
    ref_m, ref_k = ModalBeamCable(p).modal_matrices(tip_mass_kg=M_CD_KG)
    w_rigid = _eig_freqs(ref_m[:1, :1], ref_k[:1, :1])[0]
    diffs = []
    for k in (1e5, 1e6, 1e7, 1e8):
        mb = ModalBeamCable(p, joint_stiffness_Npm=k, joint_damping_Nspm=0.0)
        m, kk, _ = mb.joint_system_matrices(M_CD_KG)
        w = _eig_freqs(m, kk)
        diffs.append(abs(w[np.argmin(np.abs(w - w_rigid))] - w_rigid))
    assert diffs[2] < 2e-3 * w_rigid        # default-like 1e7 N/m: within 0.2 %
    for d1, d2 in zip(diffs[1:], diffs[2:]):
        assert 5.0 < d1 / d2 < 20.0         # ~1/k (factor 10 per decade)


# ---------------------------------------------------------------- statics
def _hanging(n, ea=4.459e7, order='first', k_joint=None):
    p0 = CableParams()
    p = p0.with_updates(youngs_modulus_Pa=ea / p0.area_m2, phi_rad=math.pi / 2)   # x_c = down
    return p, ModalBeamCable(p, n_modes=n, order=order, joint_stiffness_Npm=k_joint)


def test_static_hanging_stretch_converges_to_reference():
    """Hanging cable + CD weight at the free end, uniform gravity: exact stretch mgL^2/2EA + W L/EA = 0.02540 m.
    One sine mode (Ritz): u(L) = 8L/(pi^2 EA) (2 m g L / pi + W) = 0.02424 m (-4.6 %); converges ~1/n."""
    env = _flat_env()
    g = env.sample(ecef_from_geodetic(0.0, 0.0, ALT_M)).gravity_ecef_mps2[0]
    g0 = float(np.linalg.norm(g))
    out = []
    for n in (1, 2, 4, 8):
        p, mb = _hanging(n)
        ac = _aircraft()
        q = mb.static_equilibrium(_ends_at_tip(p, ac), env, tip_force_ecef_N=M_CD_KG * g)
        out.append(float(mb._psi_l @ q[:n]))
    ea, L = 4.459e7, 300.0
    ritz1 = 8 * L / (math.pi**2 * ea) * (2 * (500 / L) * g0 * L / math.pi + M_CD_KG * g0)
    exact = (500 / L) * g0 * L**2 / (2 * ea) + M_CD_KG * g0 * L / ea
    assert abs(exact - STRETCH_README_M) < 5e-6           # README printed to 4 significant digits
    assert abs(out[0] / ritz1 - 1) < 1e-6                 # Simpson weights of 21 points: ~2e-7 on the sine load
    errs = [exact - u for u in out]
    assert all(e > 0 for e in errs) and all(e2 < e1 for e1, e2 in zip(errs, errs[1:]))
    assert errs[0] / exact < 0.05 and errs[-1] / exact < 0.01


def test_displacement_controlled_joint_converges_like_one_over_k():
    """CD held 0.05 m beyond the undeformed tip (no gravity): beam stretch = d k/(k + K_a) -> d as k grows."""
    p = CableParams(phi_rad=math.pi / 2)
    env = Environment.flat_earth(0.0, 0.0, ALT_M, ConstantAtmosphere(0.0), g_mps2=0.0)
    d = 0.05
    ka = p.ea_N / p.length_m * math.pi**2 / 8               # one sine mode's tip stiffness
    stretches = []
    for k in (1e6, 1e7, 1e8):           # >> K_a = 1.8e5 N/m, where d - stretch = d K_a / (k + K_a) ~ 1/k
        mb = ModalBeamCable(p, joint_stiffness_Npm=k)
        q = mb.static_equilibrium(_ends_at_tip(p, _aircraft(), offset_m=(d, 0, 0)), env)
        stretches.append(q[0])
        # static_equilibrium stops at a 1e-9 m change; ECEF coordinates ~6.4e6 m carry ~1e-9 m round-off
        assert abs(q[0] - d * k / (k + ka)) < 1e-8
    diffs = np.abs(np.diff(stretches))
    assert 5.0 < diffs[0] / diffs[1] < 20.0


# ---------------------------------------------------------------- second order
def test_second_order_lateral_frequency_rises_with_tension_toward_string_limit():
    """Dead tip tension T: K_geo = T int phi'^2 dx (README: 4.647778/L for mode 1). The first lateral frequency
    follows the one-mode Ritz closed form, rises with T, and approaches the quarter-wave string limit
    pi/(2L) sqrt(T/m) from above as modes are added (the cantilever basis has zero slope at the clamp: one mode
    is +37 % at high tension, 8 modes +1.8 %)."""
    p = CableParams()
    L, m = p.length_m, p.mass_per_length_kgpm
    mb1 = ModalBeamCable(p, order='second')
    prev = 0.0
    for t_n in (0.0, 10.0, 1e3, 5e3, 2e4):
        mm, kk = mb1.modal_matrices(tip_tension_N=t_n)
        w = _eig_freqs(mm[1:2, 1:2], kk[1:2, 1:2])[0]
        w_ritz = math.sqrt((p.ei_Nm2 * shapes.CANTILEVER_BETA_L_REFERENCE[0]**4 / L**3 + t_n * 4.647778 / L) / (m * L))
        assert abs(w / w_ritz - 1) < 1e-6                  # README integral printed to 7 digits
        assert w > prev
        prev = w
    t_n = 5e3
    w_string = math.pi / (2 * L) * math.sqrt(t_n / m)
    errs = []
    for n in (1, 2, 4, 8):
        mm, kk = ModalBeamCable(p, n_modes=n, order='second').modal_matrices(tip_tension_N=t_n)
        errs.append(_eig_freqs(mm[n:2 * n, n:2 * n], kk[n:2 * n, n:2 * n])[0] / w_string - 1)
    assert abs(errs[0] - (math.sqrt(4.647778) / (math.pi / 2) - 1)) < 1e-3   # EI adds < 1e-4 at 5 kN
    assert all(e > 0 for e in errs) and all(e2 < e1 for e1, e2 in zip(errs, errs[1:]))
    assert errs[-1] < 0.02
    # first order ignores the tension
    mm, kk = ModalBeamCable(p).modal_matrices(tip_tension_N=t_n)
    assert _eig_freqs(mm[1:2, 1:2], kk[1:2, 1:2])[0] < 1e-3


def test_second_order_static_lateral_deflection_under_tip_load():
    """Dead tip load (T along x_c, P along y_c), weightless: (K_b + T S_L / L) b = phi_L P, i.e. the geometric
    stiffness the full nonlinear evaluation builds from a real force equals the analytic one; first order gives
    the EI-only cantilever (P L^3 / 3 EI with the one-mode Ritz factor)."""
    p = CableParams()
    env = Environment.flat_earth(0.0, 0.0, ALT_M, ConstantAtmosphere(0.0), g_mps2=0.0)
    ac = _aircraft()
    t_n, p_n = 5000.0, 10.0
    _, _, c = cable_frame(p, ac)
    f_tip = c.T @ np.array([t_n, p_n, 0.0])
    mb2 = ModalBeamCable(p, order='second')
    q2 = mb2.static_equilibrium(_ends_at_tip(p, ac), env, tip_force_ecef_N=f_tip, tol_m=1e-12)
    L = p.length_m
    k_b = p.ei_Nm2 * shapes.CANTILEVER_BETA_L_REFERENCE[0]**4 / L**3 + t_n * 4.647778 / L
    # the geometric stiffness is linear in T only while the foreshortening is small: exact fixed point below
    # tip deflection phi_L b = 4 P / k_b (phi_L = 2); 1e-5: README integral to 7 digits + foreshortening
    # of the axial coordinate (b^2 S_L / 2L ~ 1e-3 m) changing the fixed point by O(1e-7)
    assert abs(2.0 * q2[1] / (4.0 * p_n / k_b) - 1) < 1e-5
    mb1 = ModalBeamCable(p)
    q1 = mb1.static_equilibrium(_ends_at_tip(p, ac), env, tip_force_ecef_N=f_tip)
    assert abs(2 * q1[1] / (4 * p_n / (p.ei_Nm2 * shapes.CANTILEVER_BETA_L_REFERENCE[0]**4 / L**3)) - 1) < 1e-9
    assert abs(2 * q1[1]) > 1e3 * abs(2 * q2[1])


# ---------------------------------------------------------------- conservation laws
def _coupled_rhs(mb, ends_fn, env, m_cd, r_ref, g):
    """Beam + free point-mass CD; the CD position is integrated relative to r_ref (ECEF coordinates of 6.4e6 m
    would let the relative error control allow ~1e-3 m, i.e. a joint force error of ~100 N)."""
    nq = mb.state_size

    def rhs(t, z):
        ends = ends_fn(t, r_ref + z[nq:nq + 3], z[nq + 3:])
        dy, ef = mb.derivative(t, z[:nq], ends, env)
        return np.concatenate((dy, z[nq + 3:], ef.force_on_device_ecef_N / m_cd + g))
    return rhs


def _energy(mb, ends, env, z, m_cd, r_ref, g):
    nq = mb.state_size
    mb.set_state(z[:nq])
    o = mb.outputs(ends, env)
    pot = -mb.mpl_kgpm * np.sum(mb.point_weights_m[:, None] * (o.points_ecef_m - r_ref) * g) - m_cd * g @ z[nq:nq + 3]
    return o.strain_energy_J + o.kinetic_energy_J + 0.5 * m_cd * z[nq + 3:] @ z[nq + 3:] + pot


# DOP853 at rtol 1e-10 conserves the energy of this smooth system to ~1e-8 of the exchanged energy; the bound
# below (1e-6 of the largest kinetic energy reached) leaves two orders for the integration error.
ENERGY_RTOL = 1e-6


@pytest.mark.parametrize('order', ['first', 'second'])
def test_energy_conserved_without_drag_and_damping(order):
    """Vacuum, uniform gravity, AC fixed, no structural or joint damping: beam + joint + CD is conservative
    (second order: the geometric stiffness comes from the load potentials through the foreshortening)."""
    p0 = CableParams(damping_ratio=0.0, phi_rad=math.pi / 2)
    mb = ModalBeamCable(p0, order=order, joint_stiffness_Npm=2e5, joint_damping_Nspm=0.0)
    ac = _aircraft()
    env = _flat_env().sample(ac.r_ecef_m)           # uniform field: one sample serves every point
    g = env.gravity_ecef_mps2[0]
    r_ref = ac.r_ecef_m
    nq = mb.state_size
    e0 = _ends_at_tip(p0, ac)
    y0 = np.zeros(nq)
    y0[0], y0[1], y0[2] = 0.01, 0.5, -0.3        # axial and both bending planes excited
    z0 = np.concatenate((y0, e0.device.r_ecef_m - r_ref, e0.device.v_ecef_mps))
    ends_fn = lambda t, r, v: CableEnds(ac, DeviceEnd(r, v))  # noqa: E731
    sol = solve_ivp(_coupled_rhs(mb, ends_fn, env, M_CD_KG, r_ref, g), (0.0, 0.5), z0, method='DOP853',
                    rtol=1e-10, atol=1e-10, t_eval=np.linspace(0, 0.5, 6))
    assert sol.success
    energies, kin = [], []
    for z in sol.y.T:
        ends = ends_fn(0, r_ref + z[nq:nq + 3], z[nq + 3:])
        energies.append(_energy(mb, ends, env, z, M_CD_KG, r_ref, g))
        mb.set_state(z[:nq])
        kin.append(mb.outputs(ends, env).kinetic_energy_J + 0.5 * M_CD_KG * z[nq + 3:] @ z[nq + 3:])
    assert max(kin) > 10.0                        # energy is really exchanged
    assert np.ptp(energies) < ENERGY_RTOL * max(kin)


def test_force_on_aircraft_is_momentum_consistent():
    """F_AC = sum(distributed) + F_joint - m L a_cm: the cable centre-of-mass acceleration is taken by finite
    differences of the model's own point positions (201 points, Simpson), independently of the modal formula.
    AC accelerating and pitching, gravity, vacuum (sum of distributed = m L g)."""
    p = CableParams(phi_rad=0.2)
    mb = ModalBeamCable(p, n_modes=2, joint_stiffness_Npm=1e5, n_points=201)
    a_ned, v_ned, w_b = np.array([0.5, 0.0, -0.3]), np.array([100.0, 0.0, 0.0]), np.array([0.0, 0.02, 0.0])
    ac0 = _aircraft(v_ned, a_ned, w_b)
    env = _flat_env().sample(ac0.r_ecef_m)
    g = env.gravity_ecef_mps2[0]
    r_ref = ac0.r_ecef_m
    ends0 = _ends_at_tip(p, ac0)
    nq = mb.state_size
    ends_fn = lambda t, r, v: CableEnds(ends0.extrapolate(t).aircraft, DeviceEnd(r, v))  # noqa: E731
    z0 = np.concatenate((np.zeros(nq), ends0.device.r_ecef_m - r_ref, ends0.device.v_ecef_mps))
    z0[1] = 0.2
    sol = solve_ivp(_coupled_rhs(mb, ends_fn, env, M_CD_KG, r_ref, g), (0.0, 0.3), z0, method='DOP853',
                    rtol=1e-10, atol=1e-10, dense_output=True)
    h, tc = 2e-3, 0.15

    def r_cm(t):
        z = sol.sol(t)
        mb.set_state(z[:nq])
        pts = mb.interpolation_points_ecef(ends_fn(t, r_ref + z[nq:nq + 3], z[nq + 3:])) - r_ref
        return (mb.point_weights_m @ pts) / p.length_m
    a_cm = (-r_cm(tc + 2 * h) + 16 * r_cm(tc + h) - 30 * r_cm(tc) + 16 * r_cm(tc - h) - r_cm(tc - 2 * h)) / (12 * h * h)
    z = sol.sol(tc)
    _, ef = mb.derivative(tc, z[:nq], ends_fn(tc, r_ref + z[nq:nq + 3], z[nq + 3:]), env)
    expected = p.mass_kg * g - ef.force_on_device_ecef_N - p.mass_kg * a_cm
    # 4th-order FD with h = 2 ms: truncation ~h^4 x (fifth derivative) and round-off 1e-16 |r|/h^2 ~ 2e-4 m/s^2
    # on 6.4e6 m coordinates -> ~0.1 N on 500 kg; the force scale is ~1e3 N.
    assert np.linalg.norm(ef.force_on_aircraft_ecef_N - expected) < 0.5


# ---------------------------------------------------------------- impedance and step
def test_impedance_matches_finite_differences_and_step_contract():
    p = CableParams(phi_rad=0.1)
    env = _flat_env(0.3)
    mb = ModalBeamCable(p, order='second')
    ac = _aircraft((250.0, 0.0, 0.0))
    ends = _ends_at_tip(p, ac, offset_m=(0.001, 0.002, -0.001))
    mb.initialize(ends)
    y = mb.get_state()
    f0 = mb.derivative(0.0, y, ends, env)[1].force_on_device_ecef_N
    k_fd, c_fd = np.zeros((3, 3)), np.zeros((3, 3))
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1e-4
        cd = ends.device
        fr = mb.derivative(0.0, y, CableEnds(ac, DeviceEnd(cd.r_ecef_m + e, cd.v_ecef_mps)), env)[1]
        fv = mb.derivative(0.0, y, CableEnds(ac, DeviceEnd(cd.r_ecef_m, cd.v_ecef_mps + e)), env)[1]
        k_fd[:, j] = (fr.force_on_device_ecef_N - f0) / 1e-4
        c_fd[:, j] = (fv.force_on_device_ecef_N - f0) / 1e-4
    res = mb.step(0.0, 0.02, ends, env)
    # linear spring-damper: FD exact up to round-off; a 1e-4 m step on 6.4e6 m ECEF coordinates is resolved to
    # ~1e-9 m (1e-5 relative) -> 1e-4 of k; velocities (~250 m/s) are resolved far better.
    np.testing.assert_allclose(res.stiffness_device_Npm, k_fd, atol=1e-4 * mb.joint_stiffness_Npm)
    np.testing.assert_allclose(res.damping_device_Nspm, c_fd, atol=1e-6 * mb.joint_damping_Nspm)
    np.testing.assert_allclose(res.force_on_device_ecef_N, f0, rtol=1e-12, atol=1e-9)
    assert res.substeps >= 1


def test_step_agrees_with_continuous_formulation():
    """Macro steps of 20 ms (linearized loads, RK4 sub-steps) against the continuous derivative integrated with
    tight tolerances over 0.2 s, towed in air with the CD path prescribed (moving with the AC 0.2 m off the tip)."""
    p = CableParams(phi_rad=0.1)
    env = _flat_env(0.3)
    mb = ModalBeamCable(p, order='second', joint_stiffness_Npm=3e5)
    ac0 = _aircraft((250.0, 0.0, 0.0), (0.3, 0.0, 0.1))
    base_ends = _ends_at_tip(p, ac0, offset_m=(0.2, 0.0, 0.0))

    def ends_at(t):
        return base_ends.extrapolate(t)
    sample = env.sample(mb.interpolation_points_ecef(base_ends))
    nq = mb.state_size
    t_end, dt = 0.2, 0.02
    sol = solve_ivp(lambda t, y: mb.derivative(t, y, ends_at(t), sample)[0], (0, t_end), np.zeros(nq),
                    method='DOP853', rtol=1e-8, atol=1e-10)
    mb.set_state(np.zeros(nq))
    for i in range(int(round(t_end / dt))):
        res = mb.step(i * dt, dt, ends_at(i * dt), sample)
    y_step = mb.get_state()
    q_mono = sol.y[:nq // 2, -1]
    # STEP_RTOL: the sub-steps only satisfy h |lambda|max <= 2, so the joint-coupled axial oscillation excited by
    # the 0.2 m pull (joint 3e5 N/m on the axial tip mass, ~40 rad/s) is integrated with an RK4 phase error
    # O((omega h)^4) per step; measured 0.71 % at t = 0.2 s (1.25 % with a 1e6 N/m joint), bound 3 %.
    STEP_RTOL = 0.03
    assert abs(y_step[0] / q_mono[0] - 1) < STEP_RTOL
    np.testing.assert_allclose(y_step[:nq // 2], q_mono, atol=STEP_RTOL * abs(q_mono[0]))
    assert res.outputs.tension_device_N > 0


# Stepped vs continuous through an excitation (second order, study 1's joint 3.375e5 N/m with its default damper
# 3.7e3 N s/m, 10 ms steps vs DOP853 at rtol 1e-8): the CD is moved 4 m by a smooth step while towed, so the
# bending velocity is large and the joint damper sees the tip's foreshortening rate. Measured max |dF_CD|:
# 8.5 N (n = 1) and 15.9 N (n = 2) of a 8.1 / 13.8 kN range (0.10 % / 0.12 %: the RK4 sub-steps and the frozen
# loads); before the tip velocity with foreshortening in ``derivative``: 226 N / 497 N (2.8 % / 3.6 %).
STEP_VS_CONTINUOUS_RTOL = 5e-3


@pytest.mark.parametrize('n', [1, 2])
def test_step_and_derivative_agree_through_an_excitation(n):
    rho, v = 0.311937, 260.0
    env = _flat_env(rho)
    eq = towed_equilibrium(v, rho, 2900.0, 540.0, CableParams())
    p = CableParams(phi_rad=eq.phi_chord_rad)
    mb = ModalBeamCable(p, n_modes=n, order='second', joint_stiffness_Npm=337500.0)
    ac0 = _aircraft((v, 0.0, 0.0))
    r_att, v_att, c = cable_frame(p, ac0)
    sample = env.sample(r_att)
    f_tip = c.T @ np.array([2950.0, 0.0, 0.0])
    q0 = mb.static_equilibrium(CableEnds(ac0, DeviceEnd(r_att + c.T @ np.array([p.length_m, 0, 0]), v_att)), sample,
                               tip_force_ecef_N=f_tip)
    y0 = np.concatenate((q0, np.zeros(mb.nq)))
    r_cd0 = r_att + c.T @ mb._point_kinematics(y0).tip[0] + f_tip / mb.joint_stiffness_Npm
    e_move = c.T @ np.array([0.0, 0.5, -1.0]) * 4.0
    t_exc, dur = 0.5, 1.5

    def ends_at(t):    # the CD moved by a C2 quintic step, the AC at constant velocity
        s = min(max((t - t_exc) / dur, 0.0), 1.0)
        inside = 0.0 < s < 1.0
        f = 10 * s**3 - 15 * s**4 + 6 * s**5
        fd = (30 * s**2 - 60 * s**3 + 30 * s**4) / dur if inside else 0.0
        fdd = (60 * s - 180 * s**2 + 120 * s**3) / dur**2 if inside else 0.0
        ac = AircraftEnd(ac0.r_ecef_m + ac0.v_ecef_mps * t, ac0.v_ecef_mps, ac0.dcm_body_from_ecef)
        return CableEnds(ac, DeviceEnd(r_cd0 + ac0.v_ecef_mps * t + e_move * f, ac0.v_ecef_mps + e_move * fd,
                                       e_move * fdd))
    dt, t_end = 0.01, 3.0
    ts = dt * np.arange(1, int(round(t_end / dt)) + 1)
    sol = solve_ivp(lambda t, y: mb.derivative(t, y, ends_at(t), sample)[0], (0.0, t_end), y0, method='DOP853',
                    rtol=1e-8, atol=1e-8, t_eval=ts)
    assert sol.success
    f_cont = np.array([mb.derivative(t, y, ends_at(t), sample)[1].force_on_device_ecef_N for t, y in zip(ts, sol.y.T)])
    mb.set_state(y0)
    f_step = []
    for k, t in enumerate(ts):
        mb.step(k * dt, dt, ends_at(k * dt), sample)
        f_step.append(mb.derivative(t, mb.get_state(), ends_at(t), sample)[1].force_on_device_ecef_N)
    span = np.ptp(np.linalg.norm(f_cont, axis=1))
    assert span > 5e3                                    # the excitation really loads the joint
    assert np.max(np.linalg.norm(np.array(f_step) - f_cont, axis=1)) < STEP_VS_CONTINUOUS_RTOL * span


# ---------------------------------------------------------------- bad input
def test_bad_inputs_raise_typed_errors():
    p = CableParams()
    with pytest.raises(ConfigError, match='length_m'):
        CableParams(length_m=0.0)
    with pytest.raises(ConfigError, match='mass_kg'):
        CableParams(mass_kg=-1.0)
    with pytest.raises(ConfigError, match='n_modes'):
        ModalBeamCable(p, n_modes=0)
    with pytest.raises(ConfigError, match='order'):
        ModalBeamCable(p, order='third')
    with pytest.raises(ConfigError, match='n_points'):
        ModalBeamCable(p, n_points=20)
    with pytest.raises(ConfigError, match='joint_stiffness_Npm'):
        ModalBeamCable(p, joint_stiffness_Npm=0.0)
    with pytest.raises(ConfigError, match='joint_damping_Nspm'):
        ModalBeamCable(p, joint_damping_Nspm=float('nan'))
    mb = ModalBeamCable(p)
    ends = _ends_at_tip(p, _aircraft())
    with pytest.raises(StateError, match='not finite'):
        mb.set_state(np.full(mb.state_size, np.nan))
    with pytest.raises(StateError, match='not finite'):
        mb.derivative(0.0, np.full(mb.state_size, np.nan), ends, _flat_env())
    with pytest.raises(StateError, match='not finite'):
        DeviceEnd([np.nan, 0, 0], [0, 0, 0])
    with pytest.raises(ConfigError, match='dt'):
        mb.step(0.0, -0.02, ends, _flat_env())
    with pytest.raises(ConfigError, match='env'):
        mb.step(0.0, 0.02, ends, None)
