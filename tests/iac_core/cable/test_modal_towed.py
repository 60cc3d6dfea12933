"""The modal beam under towed and hanging loads: its own static equilibrium (``initialize('equilibrium')``), the
structural damping on the actual (M, K_el + K_geo) modes, the linearized towed modes and the refusal of a basis
that flutters, the energy balance and the validity outputs.

Truths: the towed statics (``cable.statics``, itself checked against the README's weightless closed form in
test_cable_statics.py), the hanging chain with a tip mass (Bessel functions J0, Y0, computed here), a
finite-difference solution of the towed cable's lateral string equation (computed here), the energy balance of
the continuous equations of motion (integrated here), and study 1 run in the distributed cores.
"""
import math

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson, solve_ivp
from scipy.optimize import brentq
from scipy.special import j0, j1, y0, y1

from cable_testing import aircraft, flat_env, ned, to_ned
from iac_core.cable import shapes
from iac_core.cable.base import AircraftEnd, CableEnds, CableParams, DeviceEnd, cable_frame
from iac_core.cable.modal_beam import (FIRST_ORDER_GEOMETRIC_RATIO_MAX, MAX_DEFLECTION_RATIO, N_MODES_OFFERED,
                                       ModalBeamCable, validate_options)
from iac_core.cable.statics import towed_equilibrium
from iac_core.errors import ConfigError

G0 = 9.80665
RHO, V = 0.311937, 260.0            # 12 km, the README towed case's air and speed
M_CD_KG = 135.0                     # seed paper: capturing device mass
D_README = 0.0164                   # README weightless case: d, Cd_n 1.2, device drag 5000 N, weight 1323.90 N
MU = 500.0 / 300.0
WEIGHTLESS = CableParams(density_kgpm3=4.0 * MU / (math.pi * D_README**2), cd_normal=1.2, cd_tangential=0.0)
# study 1's CD at alpha 0.5 deg (measured in the flat-Earth setup of test_cable_modal_coupling.py): drag 2904 N,
# weight - lift 540 N; the statics put it 289.2 m behind and 79.7 m below (chord 15.4 deg)
STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N = 2904.0, 540.0


def _towed(params, drag_n, weight_n, g, n, order='second', n_points=21):
    """(model, DeviceEnd, ends, env, statics equilibrium, device load) of the beam's own towed equilibrium: AC
    level at 260 m/s heading north, flat Earth, phi = the statics chord angle; the CD's dead load drag_n backwards
    (along the flow) and weight_n down."""
    eq = towed_equilibrium(V, RHO, drag_n, weight_n, params, gravity_mps2=g, extensible=True, n=301)
    p = params.with_updates(phi_rad=eq.phi_chord_rad)
    env = flat_env(density=RHO, g=g)
    ac = aircraft(0.0, v_ned=(V, 0.0, 0.0))
    r_att, v_att, c = cable_frame(p, ac)
    load = ned((-drag_n, 0.0, weight_n))
    mb = ModalBeamCable(p, n_modes=n, order=order, n_points=n_points)
    guess = CableEnds(ac, DeviceEnd(r_att + c.T @ np.array([p.length_m, 0.0, 0.0]), v_att))
    dev = mb.initialize(guess, env, mode='equilibrium', device_load=load)
    return mb, dev, CableEnds(ac, dev), env, eq, load


def _statics_points(mb, eq, ends):
    """The statics shape at the beam's interpolation points (unstretched arc length = x_k), ECEF."""
    r_att, _, _ = cable_frame(mb.params, ends.aircraft)
    s = mb.point_xi * mb.length_m
    x, z = np.interp(s, eq.s_m, eq.x_behind_m), np.interp(s, eq.s_m, eq.z_below_m)
    return r_att + np.outer(x, ned((-1.0, 0.0, 0.0))) + np.outer(z, ned((0.0, 0.0, 1.0)))


# ---------------------------------------------------------------- structural damping on the actual modes
@pytest.mark.parametrize('n', [1, 2, 4])
def test_structural_damping_ratio_holds_on_the_actual_modes(n):
    """Second order under a tip tension of 3 kN: every bending mode of (M, D, K_el + K_geo) has the configured
    damping ratio (companion-form eigenvalues, independent of the construction). The former definition on
    (M, K_el) alone gave these tension-stiffened modes zeta x omega_EI / omega < 1e-3."""
    p = CableParams()
    mb = ModalBeamCable(p, n_modes=n, order='second')
    mm, kk = mb.modal_matrices(tip_tension_N=3000.0)
    sl = slice(n, 2 * n)
    g = kk[sl, sl] - mb.stiffness_matrix[sl, sl]
    d = mb.damping_matrix_for(g)[sl, sl]

    def zetas(dmat):
        a = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(mm[sl, sl], kk[sl, sl]), -np.linalg.solve(mm[sl, sl], dmat)]])
        lam = np.linalg.eigvals(a)
        return -lam.real / np.abs(lam)
    # eigenvalues of a 2n companion matrix: ~1e-14 relative, far below 1e-9
    np.testing.assert_allclose(zetas(d), p.damping_ratio, atol=1e-9)
    assert np.max(zetas(mb.damping_matrix[sl, sl])) < 1e-3


# ---------------------------------------------------------------- towed: the beam's own equilibrium
# Weightless towed cable (README sec. 3; the statics with stretch): the CD's vertical position error falls from
# 8.1 m (n = 1) to 0.50 m (2) and 0.42 m (4), the largest point distance to the statics shape from 10.9 m to
# 1.50 m and 0.80 m (measured): the cantilever shapes have zero slope at the clamp, where the cable leaves 3.2 deg
# off the chord, so the convergence is slow (~1/n). Bounds ~1.5x the measured values.
WEIGHTLESS_CD_TOL_M = {1: 12.0, 2: 0.75, 4: 0.65}
WEIGHTLESS_SHAPE_TOL_M = {1: 16.0, 2: 2.25, 4: 1.2}


@pytest.mark.parametrize('n', [1, 2, 4])
def test_weightless_towed_equilibrium_converges_to_the_statics(n):
    mb, dev, ends, env, eq, load = _towed(WEIGHTLESS, 5000.0, 1323.90, 0.0, n)
    r_att, _, _ = cable_frame(mb.params, ends.aircraft)
    rel = to_ned(dev.r_ecef_m - r_att)
    err = math.hypot(-rel[0] - eq.device_behind_m, rel[2] - eq.device_below_m)
    assert err < WEIGHTLESS_CD_TOL_M[n]
    shape = np.max(np.linalg.norm(mb.interpolation_points_ecef(ends) - _statics_points(mb, eq, ends), axis=1))
    assert shape < WEIGHTLESS_SHAPE_TOL_M[n]
    # the CD sits where the joint holds the load: k (r_CD - r_tip) = load, at rest in the frame
    fr = mb.derivative(0.0, mb.get_state(), ends, env)[1]
    np.testing.assert_allclose(-fr.force_on_device_ecef_N, load, atol=1e-6 * np.linalg.norm(load))
    # stable towed modes with the 135 kg CD (kappa L ~ 2 here)
    assert np.max(mb.towed_modes(ends, dev, env, load, M_CD_KG).real) < 0.0


def test_weightless_towed_convergence_is_monotone_from_one_to_four_modes():
    errs = []
    for n in (1, 2, 4):
        mb, dev, ends, env, eq, _ = _towed(WEIGHTLESS, 5000.0, 1323.90, 0.0, n)
        errs.append(np.max(np.linalg.norm(mb.interpolation_points_ecef(ends) - _statics_points(mb, eq, ends),
                                          axis=1)))
    assert errs[0] > errs[1] > errs[2]


# Heavy cable at study 1's condition: CD position vs the statics, measured 1.9 m (n = 1) and 0.06 m (n = 4).
HEAVY_CD_TOL_M = {1: 2.8, 4: 0.1}


@pytest.mark.parametrize('n', [1, 4])
def test_heavy_towed_equilibrium_matches_the_statics(n):
    mb, dev, ends, env, eq, load = _towed(CableParams(), STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N, G0, n)
    rel = to_ned(dev.r_ecef_m - cable_frame(mb.params, ends.aircraft)[0])
    assert math.hypot(-rel[0] - eq.device_behind_m, rel[2] - eq.device_below_m) < HEAVY_CD_TOL_M[n]
    out = mb.outputs(ends, env)
    # the equilibrium is at rest: no dissipation but the drag's, which is the towing power of the frame's motion
    assert out.damping_dissipation_W < 1e-6
    assert out.drag_dissipation_W > 0.0


# ---------------------------------------------------------------- towed modes: the truncated basis
def test_one_mode_is_stable_and_two_modes_are_refused_at_study1s_condition():
    """Study 1's towed condition (flat Earth): one mode per type is stable; two modes give the highest in-plane
    mode a spurious flutter (measured: 0.64 rad/s growing at 0.08 1/s), which initialize refuses with the CD mass."""
    mb, dev, ends, env, _, load = _towed(CableParams(), STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N, G0, 1)
    lam = mb.towed_modes(ends, dev, env, load, M_CD_KG)
    assert np.max(lam.real) < 0.0
    p = mb.params
    mb2 = ModalBeamCable(p, n_modes=2, order='second')
    with pytest.raises(ConfigError, match='spurious flutter'):
        mb2.initialize(ends, env, mode='equilibrium', device_load=load, device_mass_kg=M_CD_KG)
    assert mb2.initialize(ends, env, mode='equilibrium', device_load=load) is not None   # without the CD mass


def _string_modes(c_npm, d_nspm2, n_basis=None, nodes=300):
    """Lateral modes of the towed string m w_tt + d w_t = (N w')' - c w' (0 < x < L), w(0) = 0, the CD mass at
    x = L: M w_tt = -N w'(L); N(x) from 2955 N at the CD to 5700 N at the AC (study 1). c: the drag's change of
    the lateral load with the slope (dF_n/dtheta), d: its velocity damping. ``n_basis`` None: finite differences
    on ``nodes`` segments (central, the reference); else a Galerkin basis of n cantilever shapes (the beam's
    basis, w'(0) = 0 with EI = 753 N m^2)."""
    L, m, ei, mcd = 300.0, MU, 753.0, M_CD_KG

    def tension(x):
        return 2955.0 + (5700.0 - 2955.0) * (1.0 - x / L)
    if n_basis is None:
        h = L / nodes
        x = np.arange(nodes + 1) * h
        k = np.zeros((nodes, nodes))
        mass, damp = np.full(nodes, m * h), np.full(nodes, d_nspm2 * h)
        for i in range(1, nodes + 1):
            j = i - 1
            tm = tension(x[i] - h / 2)
            k[j, j] += tm / h
            if j > 0:
                k[j, j - 1] -= tm / h + c_npm / 2
            if i < nodes:
                tp = tension(x[i] + h / 2)
                k[j, j] += tp / h
                k[j, j + 1] -= tp / h - c_npm / 2
            else:
                k[j, j] += c_npm / 2
                mass[j], damp[j] = m * h / 2 + mcd, d_nspm2 * h / 2
        mi = 1.0 / mass
        a = np.block([[np.zeros((nodes, nodes)), np.eye(nodes)], [-k * mi[:, None], -np.diag(damp * mi)]])
    else:
        n = n_basis
        xg, wg = shapes.gauss_unit(200)
        x, w = xg * L, wg * L
        p0, p1 = shapes.bending_shapes(xg, n), shapes.bending_shapes(xg, n, 1) / L
        p2 = shapes.bending_shapes(xg, n, 2) / L**2
        tip = shapes.bending_shapes([1.0], n)[0]
        mm = m * np.einsum('g,gi,gj', w, p0, p0) + mcd * np.outer(tip, tip)
        kk = (np.einsum('g,gi,gj', w * tension(x), p1, p1) + ei * np.einsum('g,gi,gj', w, p2, p2)
              + c_npm * np.einsum('g,gi,gj', w, p0, p1))
        dd = d_nspm2 * np.einsum('g,gi,gj', w, p0, p0)
        a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(mm, kk), -np.linalg.solve(mm, dd)]])
    return np.linalg.eigvals(a)


def test_the_flutter_is_the_truncation_not_the_cable():
    """The mechanism behind the refusal, in the scalar lateral string equation of study 1's towed cable
    (c = dF_n/dtheta = 2 q d Cd_n sin(theta) cos(theta) = 103 N/m at theta = 15 deg, d = c / (V cos theta)):
    the converged finite-difference solution is stable (first in-plane mode 0.689 rad/s, zeta 0.110), the
    Galerkin projection on 2-4 cantilever shapes makes its highest mode flutter (measured growth 0.11-0.17 1/s),
    one shape is stable, and without the circulatory term (c = 0) every basis is stable."""
    c, d = 103.0, 103.0 / (V * math.cos(math.radians(15.0)))
    fd = _string_modes(c, d)
    assert np.max(fd.real) < 0.0
    first = fd[(fd.imag > 0)][np.argmin(np.abs(fd[fd.imag > 0]))]
    assert abs(abs(first) - 0.689) < 0.01                       # printed digits of the measured value
    assert np.max(_string_modes(c, d, 1).real) < 0.0
    for n in (2, 3, 4):
        assert np.max(_string_modes(c, d, n).real) > 0.05
        assert np.max(_string_modes(0.0, d, n).real) < 0.0


# ---------------------------------------------------------------- hanging: stretch and the pendulum frequencies
def _hanging_chain_frequencies(n_roots):
    """Lateral frequencies [rad/s] of the hanging chain (300 m, 500 kg) with the 135 kg CD at its end: with s the
    length below a point plus s0 = M/mu, T = mu g s and w = A J0(z) + B Y0(z), z = 2 omega sqrt(s/g); w = 0 at the
    top, -omega^2 w = g dw/ds at the CD (its inertia against the tension's lateral part)."""
    L, s0 = 300.0, M_CD_KG / MU

    def det(om):
        z1, z0 = 2 * om * math.sqrt((s0 + L) / G0), 2 * om * math.sqrt(s0 / G0)
        dz = om / math.sqrt(s0 * G0)
        r0 = (-om**2 * j0(z0) + G0 * j1(z0) * dz, -om**2 * y0(z0) + G0 * y1(z0) * dz)
        return j0(z1) * r0[1] - y0(z1) * r0[0]
    grid = np.linspace(0.05, 3.0, 3000)
    vals = [det(w) for w in grid]
    roots = [brentq(det, a, b, xtol=1e-12) for a, b, fa, fb in zip(grid, grid[1:], vals, vals[1:]) if fa * fb < 0]
    return np.array(roots[:n_roots])


# Ritz-type upper bounds (measured): mode 1 +4.4 % (n = 1), +3.2 % (2), +1.6 % (4); mode 2 +4.6 % (2), +2.0 % (4)
HANGING_FREQ_TOL = {1: 0.06, 2: 0.05, 4: 0.025}


@pytest.mark.parametrize('n', [1, 2, 4])
def test_hanging_pendulum_frequencies_converge_to_the_bessel_solution(n):
    exact = _hanging_chain_frequencies(2)
    assert abs(exact[0] - 0.2018) < 1e-4          # the determinant's first root (a check of the helper: 4 digits)
    p = CableParams(phi_rad=math.pi / 2)          # x_c down
    env = flat_env(density=0.0)
    ac = aircraft(0.0)
    g = env.sample(ac.r_ecef_m).gravity_ecef_mps2[0]
    r_att, v_att, c = cable_frame(p, ac)
    mb = ModalBeamCable(p, n_modes=n, order='second')
    dev = mb.initialize(CableEnds(ac, DeviceEnd(r_att + c.T @ np.array([p.length_m, 0.0, 0.0]), v_att)), env,
                        mode='equilibrium', device_load=M_CD_KG * g, device_mass_kg=M_CD_KG)
    lam = mb.towed_modes(CableEnds(ac, dev), dev, env, M_CD_KG * g, M_CD_KG)
    w = np.sort(np.abs(lam[(lam.imag > 1e-6) & (np.abs(lam) < 3.0)]))[::2]   # both planes: pairs
    for k in range(min(n, 2)):
        assert 0.0 < w[k] / exact[k] - 1.0 < HANGING_FREQ_TOL[n]
    assert np.max(lam.real) < 0.0                  # structurally damped
    # static stretch at the tip: the one-mode closed form 8L/(pi^2 EA) (2 m g L/pi + W) for n = 1 (README case)
    if n == 1:
        ea, L = p.ea_N, p.length_m
        ritz1 = 8 * L / (math.pi**2 * ea) * (2 * MU * G0 * L / math.pi + M_CD_KG * G0)
        assert abs(mb.outputs(CableEnds(ac, dev), env).tip_lengthening_m / ritz1 - 1.0) < 1e-5


# ---------------------------------------------------------------- energy balance
def _energy_run(order, n, t_end=2.0):
    """Integrate ``derivative`` (DOP853, rtol 1e-8) with an AC accelerating at 60 m/s (no rotation) and the CD
    end oscillating on a prescribed path, in air with structural and joint damping; returns (times, E - E0,
    int (P_ends - drag - damping) dt, the scale of the energies exchanged)."""
    p = CableParams(phi_rad=0.3)
    env = flat_env(density=0.3)
    mb = ModalBeamCable(p, n_modes=n, order=order, joint_stiffness_Npm=2e5)
    v0, a0 = np.array([60.0, 0.0, 0.0]), np.array([0.5, 0.0, -0.2])
    ac0 = aircraft(0.0, v_ned=v0)

    def ends_at(t):
        ac = AircraftEnd(ac0.r_ecef_m + ned(v0 * t + 0.5 * a0 * t * t), ned(v0 + a0 * t), ac0.dcm_body_from_ecef,
                         np.zeros(3), ned(a0))
        _, _, c = cable_frame(p, ac)
        d = c.T @ np.array([p.length_m + 0.02 + 0.05 * math.sin(3 * t), 2.0 * math.sin(0.9 * t),
                            1.5 * math.sin(1.3 * t)])
        dd = c.T @ np.array([0.15 * math.cos(3 * t), 1.8 * math.cos(0.9 * t), 1.95 * math.cos(1.3 * t)])
        return CableEnds(ac, DeviceEnd(ac.r_ecef_m + d, ac.v_ecef_mps + dd))
    g = env.sample(ac0.r_ecef_m).gravity_ecef_mps2[0]
    mw = mb.mpl_kgpm * mb.point_weights_m

    def balance(t, y):
        ends = ends_at(t)
        ef = mb.derivative(t, y, ends, env)[1]
        mb.set_state(y)
        o = mb.outputs(ends, env)
        v_att = cable_frame(p, ends.aircraft)[1]
        p_ends = -ef.force_on_aircraft_ecef_N @ v_att - ef.force_on_device_ecef_N @ ends.device.v_ecef_mps
        # U: the potential of the uniform gravity with the Simpson weights of the model's own weight load
        u = -float(np.sum(mw * ((o.points_ecef_m - ac0.r_ecef_m) @ g)))
        return o.kinetic_energy_J + o.strain_energy_J + u, p_ends - o.drag_dissipation_W - o.damping_dissipation_W
    sol = solve_ivp(lambda t, y: mb.derivative(t, y, ends_at(t), env)[0], (0.0, t_end), np.zeros(mb.state_size),
                    method='DOP853', rtol=1e-8, atol=1e-9, dense_output=True)
    assert sol.success
    ts = np.linspace(0.0, t_end, 1001)
    e, pw = np.array([balance(t, sol.sol(t)) for t in ts]).T
    work = cumulative_simpson(pw, x=ts, initial=0.0)   # h = 2 ms on signals below ~40 rad/s: ~1e-8 relative
    return ts, e - e[0], work, max(np.ptp(e), np.max(np.abs(work)))


# Measured: |E - E0 - W| <= 3e-8 of the energies exchanged (~6e4 J: drag ~1e4 W, joint damping up to 2e4 W, the
# ends' work), the integration and quadrature error; a missing term of the balance is >= 1e-2 of it.
ENERGY_BALANCE_RTOL = 1e-6


@pytest.mark.parametrize('order, n', [('first', 1), ('second', 1), ('second', 2)])
def test_energy_balance_closes_with_drag_and_damping(order, n):
    ts, de, work, scale = _energy_run(order, n)
    assert scale > 1e4
    assert np.max(np.abs(de - work)) < ENERGY_BALANCE_RTOL * scale


# ---------------------------------------------------------------- validity outputs
def test_axial_force_and_deflection_outputs():
    """Hanging cable with the CD's weight at rest: N(x) = W + m g (L - x), so min N = W at the tip (the load-based
    axial force of the geometric stiffness); pushing the CD up by 0.1 m compresses the cable (min N < 0). The
    largest deflection from the frame's x axis is the tip's for a first bending mode."""
    p = CableParams(phi_rad=math.pi / 2)
    env = flat_env(density=0.0)
    ac = aircraft(0.0)
    g = env.sample(ac.r_ecef_m).gravity_ecef_mps2[0]
    r_att, v_att, c = cable_frame(p, ac)
    mb = ModalBeamCable(p, n_modes=2, order='second')
    guess = CableEnds(ac, DeviceEnd(r_att + c.T @ np.array([p.length_m, 0.0, 0.0]), v_att))
    dev = mb.initialize(guess, env, mode='equilibrium', device_load=M_CD_KG * g)
    out = mb.outputs(CableEnds(ac, dev), env)
    w = M_CD_KG * float(np.linalg.norm(g))
    # the joint force equals the load up to the CD's ECEF position (ulp ~1e-9 m at 6.4e6 m) times the joint's
    # stiffness (default 1.5e7 N/m); the distributed weight adds along the cable
    assert abs(out.min_axial_force_N - w) < 2e-9 * mb.joint_stiffness_Npm
    n_x = mb.axial_force_at_points(mb._evaluate(mb.get_state(), mb._frame(CableEnds(ac, dev)),
                                                mb._env(env, mb.interpolation_points_ecef(CableEnds(ac, dev)))),
                                   mb._frame(CableEnds(ac, dev)))
    np.testing.assert_allclose(n_x, w + MU * float(np.linalg.norm(g)) * (p.length_m - mb.point_xi * p.length_m),
                               atol=2e-9 * mb.joint_stiffness_Npm + 1e-9 * w)
    assert out.max_deflection_m < 1e-9
    pushed = CableEnds(ac, DeviceEnd(dev.r_ecef_m - 0.1 * c[0], dev.v_ecef_mps))
    assert mb.outputs(pushed, env).min_axial_force_N < -0.1 * mb.joint_stiffness_Npm * 0.5
    y = np.zeros(mb.state_size)
    y[2] = 0.5                                     # first bending mode in the xy plane, tip deflection 1 m
    mb.set_state(y)
    o = mb.outputs(CableEnds(ac, dev), env)
    assert abs(o.max_deflection_m - 1.0) < 1e-12 and abs(o.tip_deflection_xy_m - 1.0) < 1e-12


# ---------------------------------------------------------------- refusals and the option ranges
def test_first_order_under_towed_loads_is_refused_with_the_reason():
    params = CableParams()
    eq = towed_equilibrium(V, RHO, STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N, params, gravity_mps2=G0)
    p = params.with_updates(phi_rad=eq.phi_chord_rad)
    ac = aircraft(0.0, v_ned=(V, 0.0, 0.0))
    r_att, v_att, c = cable_frame(p, ac)
    guess = CableEnds(ac, DeviceEnd(r_att + c.T @ np.array([p.length_m, 0.0, 0.0]), v_att))
    mb = ModalBeamCable(p, order='first')
    with pytest.raises(ConfigError, match="first order.*use order 'second'"):
        mb.initialize(guess, flat_env(density=RHO), mode='equilibrium',
                      device_load=ned((-STUDY1_DRAG_N, 0.0, STUDY1_NET_WEIGHT_N)))
    assert FIRST_ORDER_GEOMETRIC_RATIO_MAX < 1.0 and 0.0 < MAX_DEFLECTION_RATIO < 1.0
    # the frame far from the cable (phi 0 instead of the chord's 15 deg): beyond the small-deflection limit
    mb0 = ModalBeamCable(params, order='second')
    r_att, v_att, c = cable_frame(params, ac)
    with pytest.raises(ConfigError, match='small-deflection limit'):
        mb0.initialize(CableEnds(ac, DeviceEnd(r_att + c.T @ np.array([300.0, 0.0, 0.0]), v_att)),
                       flat_env(density=RHO), mode='equilibrium',
                       device_load=ned((-STUDY1_DRAG_N, 0.0, STUDY1_NET_WEIGHT_N)))


def test_option_ranges_and_initialize_inputs():
    assert validate_options(2, 'second', 31)['n_modes'] == 2
    lo, hi = N_MODES_OFFERED
    for bad, match in (((hi + 1,), 'n_modes'), ((lo - 1,), 'n_modes'), ((1, 'third'), 'order'),
                       ((1, 'first', 20), 'n_points'), ((1, 'first', 21, -1.0), 'joint_stiffness_Npm'),
                       ((1, 'first', 21, None, float('nan')), 'joint_damping_Nspm')):
        with pytest.raises(ConfigError, match=match):
            validate_options(*bad)
    ModalBeamCable(CableParams(), n_modes=hi + 4)           # the model itself takes more for convergence studies
    mb = ModalBeamCable(CableParams(), order='second')
    ends = CableEnds(aircraft(0.0), DeviceEnd(np.ones(3), np.zeros(3)))
    with pytest.raises(ConfigError, match='needs env'):
        mb.initialize(ends, None, mode='equilibrium')
    with pytest.raises(ConfigError, match='device_load'):
        mb.initialize(ends, flat_env(), mode='equilibrium', device_load=[1.0, 2.0])
    with pytest.raises(ConfigError, match='device_mass_kg'):
        mb.initialize(ends, flat_env(), mode='equilibrium', device_load=np.zeros(3), device_mass_kg=-1.0)
    with pytest.raises(ConfigError, match="'straight' or 'equilibrium'"):
        mb.initialize(ends, flat_env(), mode='bent')


# ---------------------------------------------------------------- study 1 starts at rest
# Over the 5 s before the first excitation (distributed cores, 10 ms): measured |T - T0| <= 14 N at the AC and
# 10 N at the CD (0.25 % / 0.34 %), the xz tip deflection moves 0.069 m and xy 0.003 m -- the AC's own flight path
# drifts by 0.0135 deg in these 5 s (its trim holds at t = 0 only), which turns the towed equilibrium by L x that
# angle (0.07 m) -- and no step changes a tension by more than 3.1 N. Before (the CD on the statics chord, the
# beam in a displacement-controlled equilibrium): 1346 N / 894 N, 2.70 m, steps of 190-229 N.
HOLD_TENSION_RTOL = 5e-3
HOLD_XZ_M, HOLD_XY_M, HOLD_UX_M = 0.1, 0.01, 1e-3
HOLD_STEP_N = 6.0


def test_study1_holds_still_from_the_equilibrium():
    from lockstep_emulation import emulate
    from iac_analysis.typestore import make_typestore
    ts = make_typestore()
    out = emulate('study1_ac_cd', 500, ['duration_s=5.0'])
    cs = [ts.deserialize_cdr(r, 'iac_interfaces/msg/CableState') for r in out['/cable/state']]
    for name in ('tension_aircraft', 'tension_device'):
        a = np.array([getattr(m, name) for m in cs])
        assert np.max(np.abs(a - a[0])) < HOLD_TENSION_RTOL * a[0]
        assert np.max(np.abs(np.diff(a))) < HOLD_STEP_N
    for name, tol in (('tip_deflection_xz', HOLD_XZ_M), ('tip_deflection_xy', HOLD_XY_M),
                      ('tip_lengthening', HOLD_UX_M)):
        a = np.array([getattr(m, name) for m in cs])
        assert np.ptp(a) < tol
