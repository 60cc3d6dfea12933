"""The lumped-mass cable hanging with the 135 kg CD at its end (the paper's 300 m / 500 kg cable, gravity only)
against the exact lateral frequencies of the continuous heavy chain with a tip mass.

Exact truth (computed here, independently of the model): small lateral vibrations y(s, t) of an inextensible
chain of mass mu per length hanging from a fixed point with a tip mass M; with x = s + M / mu the distance from
the point below the tip where the tension would vanish, T = mu g x and

    y_tt = g (x y_x)_x   ->   Y(x) = A J0(z) + B Y0(z),   z = 2 omega sqrt(x / g)

(Bessel functions of order 0; e.g. Irvine, *Cable Structures* 1981, ch. 4, or the classical hanging-chain
problem of Bernoulli/Euler with a tip mass). Boundary conditions: Y = 0 at the suspension x_t = L + M / mu, and
the tip mass M y_tt = T y_x at x_b = M / mu, i.e. Y'(x_b) = -(omega^2 / g) Y(x_b). The roots of the resulting
characteristic equation are the exact lateral frequencies.

The model's frequencies come from the eigenvalues of its continuous formulation (``derivative``) with the CD as a
point mass carrying the CD-end half segment (``end_masses_kg``), linearized about the hanging equilibrium by
central differences; and, for the distributed step, from the CD's swing in the 20 ms macro-step loop.
"""
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.special import j0, j1, y0, y1

from cable_testing import PointMassDevice, aircraft, flat_env, ned, run_coupled, to_ned
from iac_core.cable import LumpedMassCable
from iac_core.cable.base import CableEnds, CableParams, DeviceEnd, cable_frame

G0 = 9.80665
M_CD, L_M, M_CABLE = 135.0, 300.0, 500.0
# The acceptance: the fundamental within 2 % at 20 segments (measured -0.039 %; the model before the end
# half segments were carried: +2.26 %)
FUNDAMENTAL_TOL = 0.02
# Second-order convergence of the lumped chain: each doubling of N cuts the error of modes 1-3 by ~4 (measured
# 2.9-3.9, the fundamental approaching the extensible cable's -4e-5 offset); bound 2.5
CONVERGENCE_RATIO_MIN = 2.5
# The 20 ms 'jacobian' loop against the model's own continuous eigenvalue: the macro-step exchange of the swing
# (period 31 s, 1,550 steps a period) adds a phase error of a few 1e-4 (measured 1.4e-4), and the two periods timed
# from zero crossings of the sampled CD position ~1e-4; bound 2e-3
STEP_VS_CONTINUOUS_TOL = 2e-3


def exact_hanging_chain_frequencies(length_m, mass_kg, tip_mass_kg, g, n_modes, omega_max=5.0):
    """The first ``n_modes`` lateral circular frequencies [rad/s] of the heavy chain with a tip mass (module
    docstring): roots of Y'(x_b) + omega^2 / g Y(x_b) = 0 with Y = Y0(z_t) J0(z) - J0(z_t) Y0(z) (zero at the
    suspension, no pole in omega)."""
    mu = mass_kg / length_m
    xb, xt = tip_mass_kg / mu, length_m + tip_mass_kg / mu

    def char(w):
        zb, zt = 2.0 * w * math.sqrt(xb / g), 2.0 * w * math.sqrt(xt / g)
        y = y0(zt) * j0(zb) - j0(zt) * y0(zb)
        dy = -(y0(zt) * j1(zb) - j0(zt) * y1(zb)) * w / math.sqrt(g * xb)
        return dy + w * w / g * y
    ws = np.linspace(1e-4, omega_max, 20000)
    vals = np.array([char(w) for w in ws])
    roots = [brentq(char, ws[i], ws[i + 1], xtol=1e-14) for i in np.nonzero(vals[:-1] * vals[1:] < 0.0)[0]]
    assert len(roots) >= n_modes
    return np.array(roots[:n_modes])


def test_exact_solution_limits():
    """The Bessel solution itself: a tip mass much heavier than the chain is the simple pendulum sqrt(g/L); the
    fundamental of the paper's case lies between that pendulum and the compound-pendulum estimate
    g (M + m/2) / (L (M + m/3)) (rigid chain)."""
    w_heavy = exact_hanging_chain_frequencies(L_M, 1.0, 1e6, G0, 1)[0]
    assert w_heavy == pytest.approx(math.sqrt(G0 / L_M), rel=1e-5)
    w1 = exact_hanging_chain_frequencies(L_M, M_CABLE, M_CD, G0, 1)[0]
    w_rigid = math.sqrt(G0 * (M_CD + M_CABLE / 2) / (L_M * (M_CD + M_CABLE / 3)))
    assert math.sqrt(G0 / L_M) < w1 < w_rigid * 1.01


def _hanging(n_seg):
    """(cable, env, AircraftEnd, CD position, CD velocity) at the hanging equilibrium: segment j carries
    g (M + m_e + (N-1-j) m_node) and stretches by that over EA/l0."""
    # default structural damping (stiffness-proportional: it acts on stretching, not on the pendulum modes; the
    # undamped chain's high modes are not stable in the 20 ms exchange, docs/cable.md)
    params = CableParams(phi_rad=math.pi / 2, cd_normal=0.0, cd_tangential=0.0)
    env = flat_env(0.0, g=G0)
    ac = aircraft()
    r_att, _, _ = cable_frame(params, ac)
    cab = LumpedMassCable(params, n_seg)
    m_e = cab.end_masses_kg[1]
    ten = G0 * (M_CD + m_e + (n_seg - 1 - np.arange(n_seg)) * cab.m_node_kg)
    pos = r_att + np.cumsum(cab.l0_m + ten / cab.k_seg_Npm)[:, None] * ned((0.0, 0.0, 1.0))
    cab.set_state(np.concatenate((pos[:-1].ravel(), np.zeros(3 * (n_seg - 1)))))
    return cab, env, ac, pos[-1], np.zeros(3)


def _linearized_system(n_seg):
    """(Jacobian of [cable state, CD r, v]' at the hanging equilibrium, equilibrium state, cable)."""
    cab, env, ac, r_cd, v_cd = _hanging(n_seg)
    m_e = cab.end_masses_kg[1]
    g = ned((0.0, 0.0, G0))
    k = 6 * (n_seg - 1)

    def rhs(z):
        dy, ef = cab.derivative(0.0, z[:k], CableEnds(ac, DeviceEnd(z[k:k + 3], z[k + 3:])), env)
        return np.concatenate((dy, z[k + 3:], (M_CD * g + ef.force_on_device_ecef_N) / (M_CD + m_e)))
    z0 = np.concatenate((cab.get_state(), r_cd, v_cd))
    assert np.abs(rhs(z0)).max() < 1e-3      # m/s^2: at rest (rounding of the ECEF positions x EA/l0)
    h = 1e-4
    jac = np.empty((z0.size, z0.size))
    for i in range(z0.size):
        zp, zm = z0.copy(), z0.copy()
        zp[i] += h
        zm[i] -= h
        jac[:, i] = (rhs(zp) - rhs(zm)) / (2.0 * h)
    return jac, z0, cab


def _lateral_frequencies(jac, n):
    """The n lowest distinct oscillation frequencies (each lateral mode appears twice: two planes)."""
    lam = np.linalg.eigvals(jac)
    w = np.sort(np.abs(lam.imag[lam.imag > 1e-6]))
    distinct = [w[0]]
    for x in w[1:]:
        if x > distinct[-1] * (1.0 + 1e-5):
            distinct.append(x)
    return np.array(distinct[:n])


@pytest.fixture(scope='module')
def model_modes():
    return {n: _lateral_frequencies(_linearized_system(n)[0], 3) for n in (10, 20, 40)}


def test_fundamental_within_two_percent_at_20_segments(model_modes):
    exact = exact_hanging_chain_frequencies(L_M, M_CABLE, M_CD, G0, 3)
    assert abs(model_modes[20][0] / exact[0] - 1.0) < FUNDAMENTAL_TOL


def test_first_modes_converge_with_the_number_of_segments(model_modes):
    """Modes 1-3 of N = 10, 20, 40 approach the exact ones, the error falling by >= 2.5 per doubling."""
    exact = exact_hanging_chain_frequencies(L_M, M_CABLE, M_CD, G0, 3)
    errs = {n: np.abs(w / exact - 1.0) for n, w in model_modes.items()}
    for mode in range(3):
        assert errs[10][mode] / errs[20][mode] > CONVERGENCE_RATIO_MIN
        assert errs[20][mode] / errs[40][mode] > CONVERGENCE_RATIO_MIN
    assert errs[40][2] < 2e-3


def test_macro_step_loop_swings_at_the_model_frequency():
    """The distributed path: N = 20 at 20 ms macro steps ('jacobian' coupling), the CD a point mass carrying
    its half segment (``end_masses_kg``), started on the model's fundamental mode (1 m at the CD): the swing
    period agrees with the continuous model's eigenvalue and so with the exact chain within 2 %."""
    jac, z0, cab = _linearized_system(20)
    lam, vec = np.linalg.eig(jac)
    i = int(np.argmin(np.where(lam.imag > 1e-6, np.abs(lam.imag), np.inf)))
    w_model = float(abs(lam[i].imag))
    k = 6 * 19
    mode = np.real(vec[:, i] / vec[k, i]) if abs(vec[k, i]) > abs(vec[k + 1, i]) else np.real(vec[:, i] / vec[k + 1, i])
    z = z0 + mode                                  # 1 m at the CD along the mode's plane
    env = flat_env(0.0, g=G0)
    ac = aircraft()
    cab.set_state(z[:k])
    dev = PointMassDevice(M_CD, z[k:k + 3], z[k + 3:], ned((0.0, 0.0, G0)), added_mass_kg=cab.end_masses_kg[1])
    r_att = cable_frame(cab.params, ac)[0]
    lateral = np.argmax(np.abs(to_ned(mode[k:k + 3])[:2]))
    t_hist, x_hist = [], []
    dt = 0.02
    run_coupled(cab, dev, env, dt, int(round(2.2 * 2 * math.pi / w_model / dt)), lambda t: ac,
                lambda t, res, d: (t_hist.append(t), x_hist.append(to_ned(d.r - r_att)[lateral])))
    t, x = np.array(t_hist), np.array(x_hist)
    i = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]          # upward zero crossings
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    assert len(tc) >= 2
    w_step = 2.0 * math.pi / np.mean(np.diff(tc))
    assert abs(w_step / w_model - 1.0) < STEP_VS_CONTINUOUS_TOL
    exact = exact_hanging_chain_frequencies(L_M, M_CABLE, M_CD, G0, 1)[0]
    assert abs(w_step / exact - 1.0) < FUNDAMENTAL_TOL
