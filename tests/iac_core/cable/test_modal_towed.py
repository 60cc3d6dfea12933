"""The modal beam under towed and hanging loads: its own static equilibrium (``initialize('equilibrium')``), the
structural damping on the actual (M, K_el + K_geo) modes, the linearized towed modes and the refusal of a basis
that flutters, the energy balance and the validity outputs.

Truths: the towed statics (``cable.statics``, itself checked against the README's weightless closed form in
test_cable_statics.py), the hanging chain with a tip mass (Bessel functions J0, Y0, computed here), a
finite-difference solution of the towed cable's lateral string equation (computed here), the energy balance of
the continuous equations of motion (integrated here), and study 1 run in the distributed cores.
"""
import functools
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


# Heavy cable at study 1's condition: CD position vs the statics, measured 1.89 m (n = 1, Galerkin), 0.66 / 0.39 /
# 0.17 m (n = 2 / 3 / 4, the towed weighted residual; 0.044 m at n = 6, 0.008 m at 8). Bounds 1.5x measured. (The
# plain Galerkin projection gave 0.06 m at n = 4 but flutters there: test_study1s_towed_condition_is_stable_...)
HEAVY_CD_TOL_M = {1: 2.8, 2: 1.0, 3: 0.6, 4: 0.26}


def _heavy_cd_error(n):
    mb, dev, ends, env, eq, load = _towed(CableParams(), STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N, G0, n)
    rel = to_ned(dev.r_ecef_m - cable_frame(mb.params, ends.aircraft)[0])
    return math.hypot(-rel[0] - eq.device_behind_m, rel[2] - eq.device_below_m), mb, ends, env


def test_heavy_towed_equilibrium_converges_monotonically_from_one_to_four_modes():
    errs = [_heavy_cd_error(n)[0] for n in (1, 2, 3, 4)]
    assert errs[0] > errs[1] > errs[2] > errs[3]


@pytest.mark.parametrize('n', [1, 2, 3, 4])
def test_heavy_towed_equilibrium_matches_the_statics(n):
    err, mb, ends, env = _heavy_cd_error(n)
    assert err < HEAVY_CD_TOL_M[n]
    out = mb.outputs(ends, env)
    # the equilibrium is at rest: no dissipation but the drag's, which is the towing power of the frame's motion
    assert out.damping_dissipation_W < 1e-6
    assert out.drag_dissipation_W > 0.0


# ---------------------------------------------------------------- towed modes: the truncated basis
# Slowest decay of the linearized towed modes at study 1's condition (flat Earth, the 135 kg CD as a point mass
# under its load), measured: -0.033 1/s (n = 1), -0.050 / -0.046 / -0.045 1/s (n = 2 / 3 / 4, weighted residual);
# the plain Galerkin projection of n = 2-4 grows at +0.09..+0.14 1/s. Bound: under half the slowest measured decay.
STUDY1_DECAY_MIN_PER_S = 0.015
GALERKIN_FLUTTER_MIN_PER_S = 0.05


@pytest.mark.parametrize('n', [1, 2, 3, 4])
def test_study1s_towed_condition_is_stable_with_one_to_four_modes(n):
    """Study 1's towed condition: every n_modes 1-4 is stable (structural + aerodynamic damping), and initialize
    with the CD's mass (the scenario builder's call) accepts it. For n >= 2 that is the towed weighted residual:
    the same state in the plain Galerkin projection (test = trial functions) flutters."""
    mb, dev, ends, env, _, load = _towed(CableParams(), STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N, G0, n)
    assert (mb.test_weight is None) == (n == 1)
    assert np.max(mb.towed_modes(ends, dev, env, load, M_CD_KG).real) < -STUDY1_DECAY_MIN_PER_S
    fresh = ModalBeamCable(mb.params, n_modes=n, order='second')
    assert fresh.initialize(ends, env, mode='equilibrium', device_load=load, device_mass_kg=M_CD_KG) is not None
    if n >= 2:
        galerkin = ModalBeamCable(mb.params, n_modes=n, order='second')
        galerkin.set_state(mb.get_state())
        assert np.max(galerkin.towed_modes(ends, dev, env, load, M_CD_KG).real) > GALERKIN_FLUTTER_MIN_PER_S
        # the weight travels with the model: rebuilt from its options it evaluates the same state identically
        rebuilt = ModalBeamCable(mb.params, n_modes=n, order='second', **mb.restore_options())
        rebuilt.set_state(mb.get_state())
        np.testing.assert_array_equal(rebuilt.derivative(0.0, mb.get_state(), ends, env)[0],
                                      mb.derivative(0.0, mb.get_state(), ends, env)[0])


def test_a_growing_towed_mode_is_refused_with_the_reason(monkeypatch):
    """What the stability check still refuses (a basis whose towed modes grow), shown with the weight switched off
    (the Galerkin projection, which flutters at study 1's condition with 2 modes)."""
    from iac_core.cable import modal_beam
    mb, dev, ends, env, _, load = _towed(CableParams(), STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N, G0, 1)
    monkeypatch.setattr(modal_beam, 'WEIGHT_EXPONENT', 0.0)
    mb2 = ModalBeamCable(mb.params, n_modes=2, order='second')
    with pytest.raises(ConfigError, match='grows at .* 1/s.*n_modes 1 or the lumped_mass cable'):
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


def _string_modes_weighted(c_npm, d_nspm2, n_basis, alpha):
    """The towed string of ``_string_modes`` projected with test functions e^alpha phi_i, e = exp(-int c/N)
    (N linear: e = (N(x)/N(0))^(c/b), b = -dN/dx): e (N w')' - e c w' = (e N w')' for alpha = 1, so the weighted
    stiffness int e^alpha (N phi_i' phi_j' + (1 - alpha) c phi_i phi_j') is symmetric there (the CD mass and the
    boundary term carry e(L)^alpha)."""
    L, m, ei, mcd, n = 300.0, MU, 753.0, M_CD_KG, n_basis
    n0, n1 = 5700.0, 2955.0
    b = (n0 - n1) / L
    xg, wg = shapes.gauss_unit(400)
    x, w = xg * L, wg * L
    nx = n0 - b * x
    e = (nx / n0) ** (alpha * c_npm / b)
    de = -alpha * c_npm / nx * e
    p0, p1 = shapes.bending_shapes(xg, n), shapes.bending_shapes(xg, n, 1) / L
    p2 = shapes.bending_shapes(xg, n, 2) / L**2
    tip = shapes.bending_shapes([1.0], n)[0]
    mm = m * np.einsum('g,gi,gj', w * e, p0, p0) + mcd * (n1 / n0) ** (alpha * c_npm / b) * np.outer(tip, tip)
    kk = (np.einsum('g,gi,gj', w * e * nx, p1, p1) + np.einsum('g,gi,gj', w * de * nx, p0, p1)
          + ei * np.einsum('g,gi,gj', w * e, p2, p2) + c_npm * np.einsum('g,gi,gj', w * e, p0, p1))
    dd = d_nspm2 * np.einsum('g,gi,gj', w * e, p0, p0)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(mm, kk), -np.linalg.solve(mm, dd)]])
    return np.linalg.eigvals(a)


def _lowest(lam):
    up = lam[lam.imag > 1e-9]
    return abs(up[np.argmin(np.abs(up))])


# The scalar string with the weighted residual (measured, lowest frequency vs the finite differences' 0.689 rad/s):
# alpha = 1: 0.767 / 0.743 / 0.713 / 0.708 / 0.693 rad/s for n = 1 / 2 / 3 / 4 / 8 (Ritz-like, from above),
# every n stable; alpha = 1/2 (the model's WEIGHT_EXPONENT): stable, first mode within 4 %.
SCALAR_WEIGHTED_FREQ_TOL = 0.12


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
    # the fix: the weighted residual is stable for every basis size, and it converges (from above for alpha = 1)
    f_fd = abs(first)
    errs = []
    for n in (1, 2, 3, 4, 8):
        for alpha in (0.5, 1.0):
            lam = _string_modes_weighted(c, d, n, alpha)
            assert np.max(lam.real) < 0.0
            assert abs(_lowest(lam) / f_fd - 1.0) < SCALAR_WEIGHTED_FREQ_TOL
        errs.append(_lowest(_string_modes_weighted(c, d, n, 1.0)) / f_fd - 1.0)
    assert all(e1 > e2 > 0.0 for e1, e2 in zip(errs, errs[1:]))


def _string_on_the_statics(eq, params, plane, nodes=100):
    """Lateral modes (eigenvalues, ascending |lambda|, upper half plane) of the towed string on the statics' shape
    (``towed_equilibrium``: its tension T(s) and inclination theta(s)), finite differences on ``nodes`` segments:
    m w_tt + d w_t = (T w')' - c w', the 135 kg CD at s = L (M w_tt = -T w'). The drag's slope and velocity
    derivatives of F_n = k_n |v_n| v_n (k_n = rho d Cd_n / 2, v_n = V sin theta): in the plane of the flow
    c = 2 k_n V^2 sin cos, d = 2 k_n V sin theta; across it (the normal velocity turns, its magnitude does not
    change) half of both."""
    h = params.length_m / nodes
    x = np.arange(nodes + 1) * h
    ang = np.arctan2(np.gradient(eq.z_below_m), np.gradient(eq.x_behind_m))
    k_n = 0.5 * RHO * params.diameter_m * params.cd_normal
    f = 2.0 if plane == 'xz' else 1.0

    def theta(s):
        return np.interp(s, eq.s_m, ang)

    def tension(s):
        return np.interp(s, eq.s_m, eq.tension_N)
    c = f * k_n * V**2 * np.sin(theta(x)) * np.cos(theta(x))
    d = f * k_n * V * np.sin(theta(x))
    k = np.zeros((nodes, nodes))
    mass, damp = np.full(nodes, MU * h), d[1:] * h
    for i in range(1, nodes + 1):
        j = i - 1
        tm = tension(x[i] - h / 2)
        k[j, j] += tm / h
        if j > 0:
            k[j, j - 1] -= tm / h + c[i] / 2
        if i < nodes:
            tp = tension(x[i] + h / 2)
            k[j, j] += tp / h
            k[j, j + 1] -= tp / h - c[i] / 2
        else:
            k[j, j] += c[i] / 2
            mass[j], damp[j] = MU * h / 2 + M_CD_KG, d[i] * h / 2
    mi = 1.0 / mass
    a = np.block([[np.zeros((nodes, nodes)), np.eye(nodes)], [-k * mi[:, None], -np.diag(damp * mi)]])
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 1e-9]
    return lam[np.argsort(np.abs(lam))]


def _model_planes(mb, lam, vec):
    """The model's towed modes below 3 rad/s split by plane (the larger share of the bending coordinates b: xy,
    c: xz), |lambda| ascending."""
    n, out = mb.n_modes, {'xy': [], 'xz': []}
    for k in np.flatnonzero((lam.imag > 1e-6) & (np.abs(lam) < 3.0)):
        v = vec[:, k]
        out['xy' if np.linalg.norm(v[n:2 * n]) > np.linalg.norm(v[2 * n:3 * n]) else 'xz'].append(abs(lam[k]))
    return {p: np.sort(f) for p, f in out.items()}


@functools.lru_cache(maxsize=None)
def _study1_string_frequencies(plane):
    """The two lowest |lambda| of ``_string_on_the_statics`` at study 1's condition (computed once per plane)."""
    eq = towed_equilibrium(V, RHO, STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N, CableParams(), gravity_mps2=G0,
                           extensible=True, n=301)
    return np.abs(_string_on_the_statics(eq, CableParams(), plane)[:2])


# The towed cable's lowest lateral frequencies at study 1's condition vs the string on the statics (finite
# differences, 100 segments: xz 0.6798 / 0.8877 rad/s, xy 0.4385 / 0.7276 rad/s; 200 and 400 segments: the same
# to 1e-4, i.e. 0.02 % of the 6 % bound).
# Measured relative errors of the model, mode 1 (xz, xy): n = 1 -27 %, -12.5 % (one Galerkin shape); n = 2 +3.4 %,
# -2.0 %; n = 3 -3.1 %, -3.9 %; n = 4 -1.2 %, -4.3 % (n = 6: -2.4 %, -4.8 %: the model converges to within ~5 % of the
# string, which has no axial coupling, no joint and a dead CD); mode 2: n = 2 -6.0 %, +7.0 %; n = 3 +5.4 %, +4.3 %;
# n = 4 -2.6 %, +0.5 %. Bounds: mode 1 6 % (n >= 2), mode 2 per n ~1.3x measured (shrinking with n).
TOWED_FREQ1_TOL = 0.06
TOWED_FREQ2_TOL = {2: 0.09, 3: 0.075, 4: 0.04}


@pytest.mark.parametrize('n', [1, 2, 3, 4])
def test_towed_lateral_frequencies_converge_to_the_string_solution(n):
    mb, dev, ends, env, eq, load = _towed(CableParams(), STUDY1_DRAG_N, STUDY1_NET_WEIGHT_N, G0, n)
    planes = _model_planes(mb, *mb.towed_modes(ends, dev, env, load, M_CD_KG, vectors=True))
    for plane in ('xz', 'xy'):
        fd = _study1_string_frequencies(plane)
        err = planes[plane][:2] / fd[:planes[plane][:2].size] - 1.0
        if n == 1:
            assert abs(err[0]) > 2.0 * TOWED_FREQ1_TOL         # the one-shape Galerkin error the weighting removes
            continue
        assert abs(err[0]) < TOWED_FREQ1_TOL
        assert abs(err[1]) < TOWED_FREQ2_TOL[n]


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
# With 2 / 3 / 4 modes (the towed weighted residual; before: refused, the Galerkin projection flutters):
# |T - T0| <= 13.4 / 13.6 / 13.9 N (AC), 11.1 / 10.9 / 10.7 N (CD), xz 0.066 / 0.073 / 0.072 m, xy <= 0.004 m, steps
# <= 0.19 / 0.46 / 0.80 N (the same AC drift; the same bounds).
HOLD_TENSION_RTOL = 5e-3
HOLD_XZ_M, HOLD_XY_M, HOLD_UX_M = 0.1, 0.01, 1e-3
HOLD_STEP_N = 6.0


@pytest.mark.parametrize('n', [1, 2, 3, 4])
def test_study1_holds_still_from_the_equilibrium(n):
    from lockstep_emulation import emulate
    from iac_analysis.typestore import make_typestore
    ts = make_typestore()
    out = emulate('study1_ac_cd', 500, ['duration_s=5.0', f'cable.options.modal_beam.n_modes={n}'])
    cs = [ts.deserialize_cdr(r, 'iac_interfaces/msg/CableState') for r in out['/cable/state']]
    for name in ('tension_aircraft', 'tension_device'):
        a = np.array([getattr(m, name) for m in cs])
        assert np.max(np.abs(a - a[0])) < HOLD_TENSION_RTOL * a[0]
        assert np.max(np.abs(np.diff(a))) < HOLD_STEP_N
    for name, tol in (('tip_deflection_xz', HOLD_XZ_M), ('tip_deflection_xy', HOLD_XY_M),
                      ('tip_lengthening', HOLD_UX_M)):
        a = np.array([getattr(m, name) for m in cs])
        assert np.ptp(a) < tol


def test_test_weight_option_is_checked():
    """The assembly-set ``test_weight`` option: polynomial coefficients of h = d ln e / d xi, finite, a bounded
    weight range; anything else is a ConfigError naming the option."""
    p = CableParams()
    assert ModalBeamCable(p, n_modes=2, order='second', test_weight=[-5.3, 1.0, -3.0]).test_weight is not None
    for bad in ([float('nan')], [], [1.0] * 6, 'abc', [200.0]):
        with pytest.raises(ConfigError, match='modal_beam.test_weight'):
            ModalBeamCable(p, n_modes=2, order='second', test_weight=bad)
