"""Lumped-mass cable (MoorDyn-style, Hall & Goupee 2015) against closed forms and conservation laws
(shared/reference/README.md sec. 3). The CD is always a separate point mass integrated with the returned
force / impedance (tests/support/cable_testing.py)."""
import math

import numpy as np
import pytest

from cable_testing import PointMassDevice, aircraft, flat_env, ned, run_coupled, to_ned
from iac_core.cable import LumpedMassCable, towed_equilibrium
from iac_core.cable.base import CableEnds, CableParams, DeviceEnd, cable_frame
from iac_core.errors import ConfigError

G0 = 9.80665

# Reference README sec. 3, weightless towed cable: rho 0.311937, V 260, d 0.0164, Cd 1.2, Cdt 0, L 300 m,
# device drag 5000 N, weight 1323.90 N -> CD 297.543 m behind, 35.292 m below, T = 5172.30 N.
RHO_12KM, V_TOW, D_CABLE = 0.311937, 260.0, 0.0164
DEVICE_DRAG_N, DEVICE_WEIGHT_N = 5000.0, 1323.90
REF_BEHIND_M, REF_BELOW_M, REF_TENSION_N = 297.543, 35.292, 5172.30
TOWED_TOL = 5e-3          # the acceptance: within 0.5 % for N >= 20
# Dynamic settle vs the static solver (same extensible physics): N = 20 lumps the drag at the nodes, which
# moves the small sag (35 m from angles of 4-15 deg) by ~1e-3; the slowly decaying trail-angle mode leaves
# ~1e-3 after 30 s, removed to first order by averaging over the last 10 s.
SETTLE_VS_STATIC_TOL = 2e-3
MU = 500.0 / 300.0
WEIGHTLESS_PARAMS = CableParams(density_kgpm3=4.0 * MU / (math.pi * D_CABLE**2), cd_normal=1.2, cd_tangential=0.0,
                                phi_rad=math.radians(6.76))


def _towed_run(params, cable_g, device_weight_n, n_seg=20, t_end=30.0, dt=0.02, c_extra=150.0, t_avg=10.0):
    """AC at rest in a uniform 260 m/s wind (= towing at 260 m/s), CD with a quadratic drag that is 5000 N at
    260 m/s plus a weak test-only damper on its ground velocity (zero at equilibrium; ~critical for the slow
    trail-angle mode) to shorten settling. Returns the CD offset (NED) and tensions averaged over the last
    t_avg seconds, the last step result and the cable."""
    wind = ned((-V_TOW, 0.0, 0.0))
    env = flat_env(RHO_12KM, g=cable_g, wind_ned=(-V_TOW, 0.0, 0.0))
    ac = aircraft()
    r_att, _, c_ce = cable_frame(params, ac)
    kd = DEVICE_DRAG_N / V_TOW**2

    def f_ext(r, v):
        vr = v - wind
        return -kd * np.linalg.norm(vr) * vr + ned((0.0, 0.0, device_weight_n)) - c_extra * v

    dev = PointMassDevice(135.0, r_att + params.length_m * c_ce[0], np.zeros(3), np.zeros(3), f_ext)
    cab = LumpedMassCable(params, n_seg)
    cab.initialize(CableEnds(ac, dev.end()), env)
    hist = []
    n_steps = int(round(t_end / dt))

    def cb(t, res, d):
        if t > t_end - t_avg:
            hist.append(np.concatenate((to_ned(d.r - r_att), [res.outputs.tension_aircraft_N,
                                                              res.outputs.tension_device_N])))

    run_coupled(cab, dev, env, dt, n_steps, lambda t: ac, cb)
    mean = np.mean(hist, axis=0)
    return mean[:3], mean[3], mean[4]


@pytest.fixture(scope='module')
def weightless_settle():
    return _towed_run(WEIGHTLESS_PARAMS, 0.0, DEVICE_WEIGHT_N)


def test_weightless_towed_cable_settles_to_analytic(weightless_settle):
    """Closed-form weightless towed cable (README sec. 3): N = 20 lumped-mass cable, CD integrated with the
    returned (macro-step, 'jacobian') impedance at 20 ms macro steps, settles within 0.5 % of the analytic
    offsets and tension."""
    off, t_ac, t_cd = weightless_settle
    behind, below = -off[0], off[2]
    assert abs(behind / REF_BEHIND_M - 1.0) < TOWED_TOL
    assert abs(below / REF_BELOW_M - 1.0) < TOWED_TOL
    assert abs(off[1]) < 1e-6 * REF_BEHIND_M
    assert abs(t_cd / REF_TENSION_N - 1.0) < TOWED_TOL
    assert abs(t_ac / REF_TENSION_N - 1.0) < TOWED_TOL


def test_static_solver_matches_weightless_analytic():
    """The static solver (inextensible, weightless) reproduces the closed form to its printed digits."""
    eq = towed_equilibrium(V_TOW, RHO_12KM, DEVICE_DRAG_N, DEVICE_WEIGHT_N, WEIGHTLESS_PARAMS, gravity_mps2=0.0,
                           extensible=False)
    assert eq.device_behind_m == pytest.approx(REF_BEHIND_M, abs=1e-3)
    assert eq.device_below_m == pytest.approx(REF_BELOW_M, abs=1e-3)
    assert eq.tension_aircraft_N == pytest.approx(REF_TENSION_N, abs=0.01)


def test_dynamic_settle_agrees_with_static_solver_weightless(weightless_settle):
    """Dynamic settle vs the (extensible) static solver: the same equilibrium."""
    off, t_ac, _ = weightless_settle
    eq = towed_equilibrium(V_TOW, RHO_12KM, DEVICE_DRAG_N, DEVICE_WEIGHT_N, WEIGHTLESS_PARAMS, gravity_mps2=0.0)
    assert -off[0] == pytest.approx(eq.device_behind_m, rel=SETTLE_VS_STATIC_TOL)
    assert off[2] == pytest.approx(eq.device_below_m, rel=SETTLE_VS_STATIC_TOL)
    assert t_ac == pytest.approx(eq.tension_aircraft_N, rel=SETTLE_VS_STATIC_TOL)


def test_dynamic_settle_agrees_with_static_solver_heavy_cable():
    """The default 500 kg steel cable with weight (no closed form): static solver = dynamic settle."""
    params = CableParams(phi_rad=math.radians(15.0))
    off, t_ac, t_cd = _towed_run(params, G0, DEVICE_WEIGHT_N)
    eq = towed_equilibrium(V_TOW, RHO_12KM, DEVICE_DRAG_N, DEVICE_WEIGHT_N, params, gravity_mps2=G0)
    assert -off[0] == pytest.approx(eq.device_behind_m, rel=SETTLE_VS_STATIC_TOL)
    assert off[2] == pytest.approx(eq.device_below_m, rel=SETTLE_VS_STATIC_TOL)
    assert t_ac == pytest.approx(eq.tension_aircraft_N, rel=SETTLE_VS_STATIC_TOL)
    assert t_cd == pytest.approx(eq.tension_device_N, rel=SETTLE_VS_STATIC_TOL)


def test_equilibrium_initialization_is_static():
    """initialize(mode='equilibrium') puts the nodes on the static shape: with the CD held at the static
    device offset, the interior nodes barely move over 1 s (residual accelerations from the discretization)."""
    params = CableParams(phi_rad=0.2)
    env = flat_env(RHO_12KM, g=G0, wind_ned=(-V_TOW, 0.0, 0.0))
    ac = aircraft()
    eq = towed_equilibrium(V_TOW, RHO_12KM, DEVICE_DRAG_N, DEVICE_WEIGHT_N, params, gravity_mps2=G0)
    r_att = cable_frame(params, ac)[0]
    r_cd = r_att + ned((-eq.device_behind_m, 0.0, eq.device_below_m))
    ends = CableEnds(ac, DeviceEnd(r_cd, np.zeros(3)))
    cab = LumpedMassCable(params, 20)
    cab.initialize(ends, env, mode='equilibrium', device_drag_N=DEVICE_DRAG_N, device_weight_N=DEVICE_WEIGHT_N)
    y0 = cab.get_state()
    for k in range(50):
        res = cab.step(0.02 * k, 0.02, ends, env)
    drift = np.abs(cab.get_state()[:y0.size // 2] - y0[:y0.size // 2]).max()
    assert drift < 0.05           # m, vs 300 m of cable (a straight start would sag by tens of metres)
    assert res.outputs.tension_aircraft_N == pytest.approx(eq.tension_aircraft_N, rel=1e-2)


def test_pendulum_period():
    """Short cable with a heavy end mass swings with 2 pi sqrt(l/g) within 2 % (README sec. 3). The CD
    (100 kg point mass) is integrated with the returned impedance at 20 ms macro steps. Cable: 10 m, 2 kg,
    EA = 2e5 N (stretch 0.5 %, +0.25 % period), N = 4 (omega_node = 400 rad/s); the cable's own inertia
    shortens the period by ~0.3 % (physical pendulum): both well inside 2 %."""
    length, m_cd = 10.0, 100.0
    area = 2.0 / length / 7850.0
    params = CableParams(length_m=length, mass_kg=2.0, youngs_modulus_Pa=2.0e5 / area, density_kgpm3=7850.0,
                         cd_normal=0.0, cd_tangential=0.0, phi_rad=math.radians(85.0), damping_ratio=0.05)
    env = flat_env(0.0, g=G0)
    ac = aircraft()
    r_att, _, c_ce = cable_frame(params, ac)
    dev = PointMassDevice(m_cd, r_att + length * c_ce[0], np.zeros(3), ned((0.0, 0.0, G0)))
    cab = LumpedMassCable(params, 4)
    cab.initialize(CableEnds(ac, dev.end()), env)
    t_hist, x_hist = [], []
    run_coupled(cab, dev, env, 0.02, 700, lambda t: ac,
                lambda t, res, d: (t_hist.append(t), x_hist.append(to_ned(d.r - r_att)[0])))
    t, x = np.array(t_hist), np.array(x_hist)
    i = np.nonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))[0]          # upward zero crossings
    tc = t[i] - x[i] * (t[i + 1] - t[i]) / (x[i + 1] - x[i])
    period = np.mean(np.diff(tc))
    assert len(tc) >= 2
    assert abs(period / (2.0 * math.pi * math.sqrt(length / G0)) - 1.0) < 0.02


@pytest.mark.parametrize('n_seg, dt, t_end', [(5, 0.02, 8.0), (20, 0.02, 6.0), (80, 0.02, 4.0)])
def test_hanging_cable_static_stretch(n_seg, dt, t_end):
    """Hanging 300 m, 500 kg cable with the 135 kg CD at the end, EA = 4.459e7 N, uniform g0: the CD end
    stretches 0.02540 m (README sec. 3). The lumped model's stretch is exact for every N (tension varies
    linearly along the cable, and the sum over segments is the midpoint rule, exact for a linear integrand);
    the tolerance is the reference's printed digits (+-0.5e-5 m) plus the settling residual. 20 ms macro
    steps with the 'jacobian' coupling for every N."""
    params = CableParams(phi_rad=math.pi / 2, cd_normal=0.0, cd_tangential=0.0, damping_ratio=1.0)
    assert params.ea_N == pytest.approx(4.459e7, rel=1e-3)
    env = flat_env(0.0, g=G0)
    ac = aircraft()
    r_att, _, c_ce = cable_frame(params, ac)
    dev = PointMassDevice(135.0, r_att + params.length_m * c_ce[0], np.zeros(3), ned((0.0, 0.0, G0)),
                          f_ext=lambda r, v: -8000.0 * v, n_inner=4)   # test-only damper (zero at rest)
    cab = LumpedMassCable(params, n_seg)
    cab.initialize(CableEnds(ac, dev.end()), env)
    run_coupled(cab, dev, env, dt, int(round(t_end / dt)), lambda t: ac)
    stretch = np.linalg.norm(dev.r - r_att) - params.length_m
    assert stretch == pytest.approx(0.02540, abs=1e-5)


def _energy(cab, dev, r_att, g_ecef):
    """Cable kinetic + strain + potential of the interior nodes + CD kinetic + potential (the CD carries the
    weight of the end half segment)."""
    y = cab.get_state()
    k = y.size // 2
    r, v = y[:k].reshape(-1, 3), y[k:].reshape(-1, 3)
    pts = np.vstack((r_att, r, dev.r))
    l = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    strain = 0.5 * cab.k_seg_Npm * np.sum(np.maximum(l - cab.l0_m, 0.0) ** 2)
    kin = 0.5 * cab.m_node_kg * np.sum(v * v) + 0.5 * dev.m * dev.v @ dev.v
    pot = -cab.m_node_kg * np.sum(r @ g_ecef) - (dev.m + cab.node_mass_kg[-1]) * (dev.r @ g_ecef)
    return kin + strain + pot, kin


# Energy: symplectic Euler in the cable keeps the energy error bounded (no drift), the CD's trapezoidal step
# with the impedance is second order. With 2 ms macro steps (the brief's small-step integrator) the exchange
# error measured is 2.4e-4 of the peak kinetic energy over 6 s (1.2e-4 at 1 ms); bound 1e-3.
ENERGY_TOL = 1e-3
# At 20 ms macro steps with the default damping (zeta = 0.02 at omega_max) the coupled run must stay bounded
# and near-conservative: measured 4.3e-4 of the peak kinetic energy over 10 s (N = 20); bound 2e-3.
ENERGY_TOL_20MS = 2e-3


def _swing(dt, t_end, n_seg, damping_ratio, coupling='jacobian'):
    params = CableParams(cd_normal=0.0, cd_tangential=0.0, damping_ratio=damping_ratio,
                         phi_rad=math.radians(60.0))
    env = flat_env(0.0, g=G0)
    g_ecef = ned((0.0, 0.0, G0))
    ac = aircraft()
    r_att, _, c_ce = cable_frame(params, ac)
    dev = PointMassDevice(135.0, r_att + params.length_m * c_ce[0], np.zeros(3), g_ecef)
    cab = LumpedMassCable(params, n_seg, coupling=coupling)
    cab.initialize(CableEnds(ac, dev.end()), env)
    e0, _ = _energy(cab, dev, r_att, g_ecef)
    es, ks = [], []

    def cb(t, res, d):
        e, kin = _energy(cab, d, r_att, g_ecef)
        es.append(e)
        ks.append(kin)

    run_coupled(cab, dev, env, dt, int(round(t_end / dt)), lambda t: ac, cb)
    return np.max(np.abs(np.array(es) - e0)) / max(ks), max(ks)


def test_energy_conserved_vacuum_no_damping():
    """No drag, no damping, vacuum, uniform gravity: 300 m steel cable (N = 10) with the 135 kg CD swinging
    from 30 deg (AC fixed), CD integrated with the step/impedance contract at 2 ms macro steps ('instantaneous'
    coupling, omega_node dt = 0.34): total energy constant to ENERGY_TOL of the peak kinetic energy."""
    drift, kmax = _swing(0.002, 6.0, 10, 0.0, coupling='instantaneous')
    assert kmax > 1e5                      # it really swings (J)
    assert drift < ENERGY_TOL


def test_energy_bounded_at_20ms_with_default_damping():
    """The same swing at 20 ms macro steps, N = 20, default damping ('jacobian' coupling): near-conservative."""
    drift, kmax = _swing(0.02, 10.0, 20, 0.02)
    assert kmax > 1e5
    assert drift < ENERGY_TOL_20MS


def test_instantaneous_coupling_refuses_unstable_macro_steps():
    """The 'instantaneous' coupling is stable only for omega_node dt <= 2: larger steps raise ConfigError."""
    cab = LumpedMassCable(CableParams(), 10, coupling='instantaneous')
    dt = cab.max_macro_step_s
    assert dt == pytest.approx(2.0 / math.sqrt(cab.k_seg_Npm / cab.m_node_kg))
    assert LumpedMassCable(CableParams(), 10).max_macro_step_s == math.inf
    ac = aircraft()
    r_att, _, c_ce = cable_frame(cab.params, ac)
    ends = CableEnds(ac, DeviceEnd(r_att + 300.0 * c_ce[0], np.zeros(3)))
    cab.initialize(ends, flat_env())
    cab.step(0.0, 0.99 * dt, ends, flat_env())
    with pytest.raises(ConfigError, match='coupling limit'):
        cab.step(0.0, 1.01 * dt, ends, flat_env())


def test_jacobian_coupling_at_20ms_matches_small_step_reference():
    """Towed at 260 m/s (AC moving, CD a 135 kg body with quadratic drag, no test damper), N = 20: the run at
    20 ms macro steps ('jacobian' coupling) follows the 2 ms reference ('instantaneous' coupling, omega_node
    dt = 0.7): CD position within 0.05 m and the mean AC-end tension within 0.5 % over 4 s. The effective axial
    stiffness lies between the whole cable's EA/L and the end segment's EA/l0."""
    params = CableParams(phi_rad=0.25)
    env = flat_env(RHO_12KM, g=G0)
    v_ac = ned((V_TOW, 0.0, 0.0))
    eq = towed_equilibrium(V_TOW, RHO_12KM, DEVICE_DRAG_N, DEVICE_WEIGHT_N, params, gravity_mps2=G0)
    kd = DEVICE_DRAG_N / V_TOW**2

    def f_ext(r, v):
        return -kd * np.linalg.norm(v) * v

    def run(dt, coupling):
        ac0 = aircraft(v_ned=(V_TOW, 0.0, 0.0))
        r_att = cable_frame(params, ac0)[0]
        dev = PointMassDevice(135.0, r_att + ned((-eq.device_behind_m, 0.0, eq.device_below_m)), v_ac,
                              ned((0.0, 0.0, G0)), f_ext)
        cab = LumpedMassCable(params, 20, coupling=coupling)
        cab.initialize(CableEnds(ac0, dev.end()), env, mode='equilibrium', equilibrium=eq)
        hist = {}

        def cb(t, res, d):
            key = int(round(t / 0.2))
            if abs(t - 0.2 * key) < 1e-9:
                hist[key] = (d.r - aircraft(t, v_ned=(V_TOW, 0.0, 0.0)).r_ecef_m, res.outputs.tension_aircraft_N,
                             res.stiffness_device_Npm)
        run_coupled(cab, dev, env, dt, int(round(4.0 / dt)), lambda t: aircraft(t, v_ned=(V_TOW, 0.0, 0.0)), cb)
        return hist, cab

    ref, _ = run(0.002, 'instantaneous')
    big, cab = run(0.02, 'jacobian')
    keys = sorted(set(ref) & set(big))
    assert len(keys) >= 19
    dpos = max(np.linalg.norm(ref[k][0] - big[k][0]) for k in keys)
    t_ref = np.array([ref[k][1] for k in keys])
    t_big = np.array([big[k][1] for k in keys])
    assert dpos < 0.05
    # the CD path agrees to millimetres (measured 2.6 mm); the AC-end tension agrees on average (measured
    # 0.1 %), but the 20 ms run carries a bounded high-frequency ringing of the end segment (measured +-7 %,
    # docs/cable.md), so each sample is only bounded at 15 %
    assert abs(t_big.mean() / t_ref.mean() - 1.0) < 5e-3
    assert np.max(np.abs(t_big / t_ref - 1.0)) < 0.15
    k_eff = big[keys[-1]][2]
    e = (big[keys[-1]][0]) / np.linalg.norm(big[keys[-1]][0])
    k_ax = -e @ k_eff @ e
    assert params.ea_N / params.length_m < k_ax < params.ea_N / cab.l0_m


def test_impedance_matches_finite_differences():
    """K = dF_cd/dr_cd and C = dF_cd/dv_cd returned by step ('instantaneous' coupling; also
    ``instantaneous_impedance``) agree with central finite differences of the CD-end force at the same cable
    state (towed, drag on, nodes moving)."""
    params = CableParams(phi_rad=0.25)
    env = flat_env(RHO_12KM, g=G0, wind_ned=(-V_TOW, 0.0, 0.0))
    ac = aircraft()
    eq = towed_equilibrium(V_TOW, RHO_12KM, DEVICE_DRAG_N, DEVICE_WEIGHT_N, params, gravity_mps2=G0)
    r_att = cable_frame(params, ac)[0]
    r_cd = r_att + ned((-eq.device_behind_m, 0.3, eq.device_below_m + 0.05))
    v_cd = ned((0.5, -0.3, 0.2))
    cab = LumpedMassCable(params, 20, coupling='instantaneous')
    ends = CableEnds(ac, DeviceEnd(r_cd, v_cd))
    cab.initialize(ends, env, mode='equilibrium', equilibrium=eq)
    y = cab.get_state()
    rng = np.random.default_rng(3)
    y[y.size // 2:] += rng.normal(0.0, 0.5, y.size // 2)     # moving nodes (velocity terms of K)
    cab.set_state(y)
    f0 = cab.end_forces(ends, env).force_on_device_ecef_N
    res = cab.step(0.0, 0.005, ends, env)
    cab.set_state(y)
    assert np.allclose(res.force_on_device_ecef_N, f0, rtol=0, atol=1e-9 * np.linalg.norm(f0))
    k_fd, c_fd = np.zeros((3, 3)), np.zeros((3, 3))
    for j in range(3):
        for mat, eps, pos in ((k_fd, 1e-3, True), (c_fd, 1e-3, False)):
            fs = []
            for sgn in (1.0, -1.0):
                dr = np.zeros(3)
                dr[j] = sgn * eps
                dev = DeviceEnd(r_cd + dr, v_cd) if pos else DeviceEnd(r_cd, v_cd + dr)
                fs.append(cab.end_forces(CableEnds(ac, dev), env).force_on_device_ecef_N)
            mat[:, j] = (fs[0] - fs[1]) / (2.0 * eps)
    # Both are analytic derivatives of the same force (incl. the drag's dependence on the end tangent, ~50 N/m).
    # Bound: ECEF coordinates (6.4e6 m) carry 1.4e-9 m rounding, i.e. K * 1.4e-9 / (2 eps) ~ 2 N/m with
    # eps = 1 mm, plus the O(eps^2) truncation (T / l^3 eps^2 ~ 1e-2 N/m): 1e-5 of |K| ~ 30 N/m.
    assert np.linalg.norm(res.stiffness_device_Npm - k_fd) < 1e-5 * np.linalg.norm(k_fd)
    assert np.linalg.norm(res.damping_device_Nspm - c_fd) < 1e-6 * np.linalg.norm(c_fd)
    assert np.linalg.norm(k_fd) > 1e6      # taut last segment: EA/l0 ~ 3e6 N/m
    k_i, c_i = cab.instantaneous_impedance(ends, env)
    assert np.allclose(k_i, res.stiffness_device_Npm) and np.allclose(c_i, res.damping_device_Nspm)


def test_derivative_and_step_agree():
    """The continuous formulation (derivative, used by the monolithic runner, integrated by DOP853) and the
    sub-stepped step() give the same interior motion with the ends held (kinematic CD, released straight)."""
    from scipy.integrate import solve_ivp
    params = CableParams(phi_rad=0.3)
    env = flat_env(RHO_12KM, g=G0, wind_ned=(-V_TOW, 0.0, 0.0))
    ac = aircraft()
    r_att, _, c_ce = cable_frame(params, ac)
    ends = CableEnds(ac, DeviceEnd(r_att + 300.2 * c_ce[0], np.zeros(3)))   # taut: a smooth right-hand side
    cab = LumpedMassCable(params, 10, device_mass_kg=None, drag_update='substep', substep_safety=0.1)
    cab.initialize(ends, env)
    y0 = cab.get_state()
    sol = solve_ivp(lambda t, y: cab.derivative(t, y, ends, env)[0], (0.0, 0.1), y0, method='DOP853',
                    rtol=1e-8, atol=1e-8)
    for k in range(10):
        cab.step(0.01 * k, 0.01, ends, env)
    n = y0.size // 2
    err = np.abs(cab.get_state()[:n] - sol.y[:n, -1]).max()
    moved = np.abs(sol.y[:n, -1] - y0[:n]).max()
    assert moved > 0.03                 # m: the nodes move (sag, drag, the released axial wave)
    # symplectic Euler is first order; at h = 0.1 x the stability limit the axial wave released by the
    # straight start (omega ~ 345 rad/s, omega h ~ 0.1) carries ~2 % phase error: bound 5 %.
    assert err < 5e-2 * moved


def test_coriolis_in_rotating_earth():
    """In a rotating Earth a cable node moving with v relative to the Earth gets -2 w x v (derivative),
    the difference between rotating and non-rotating environments (same gravity field)."""
    from iac_core.atmosphere import ConstantAtmosphere
    from iac_core.environment import Environment
    from iac_core.gravity import CentralGravity
    from iac_core.constants import OMEGA_EARTH_RADPS
    params = CableParams(cd_normal=0.0, cd_tangential=0.0)
    ac = aircraft()
    r_att, _, c_ce = cable_frame(params, ac)
    ends = CableEnds(ac, DeviceEnd(r_att + 300.0 * c_ce[0], np.zeros(3)))
    cab = LumpedMassCable(params, 4)
    cab.initialize(ends, flat_env())
    y = cab.get_state()
    y[y.size // 2:] = np.tile(ned((100.0, 0.0, 0.0)), 3)
    env_rot = Environment(CentralGravity(), ConstantAtmosphere(0.0), earth_rotation=True)
    env_fix = Environment(CentralGravity(), ConstantAtmosphere(0.0), earth_rotation=False)
    a_rot = cab.derivative(0.0, y, ends, env_rot)[0][y.size // 2:].reshape(-1, 3)
    a_fix = cab.derivative(0.0, y, ends, env_fix)[0][y.size // 2:].reshape(-1, 3)
    w = np.array([0.0, 0.0, OMEGA_EARTH_RADPS])
    pts = cab.interpolation_points_ecef(ends)[1:-1]
    centrifugal = -np.cross(w, np.cross(w, pts))
    coriolis = -2.0 * np.cross(w, ned((100.0, 0.0, 0.0)))
    assert np.allclose(a_rot - a_fix, centrifugal + coriolis, rtol=1e-9, atol=1e-12)


def _plain_jacobian_step(cab, dt, ends, g, rho, wind, omega):
    """The 'jacobian' macro step written plainly (a batch of 7 full chains, no work arrays or light cone):
    (f_ac0, f_cd0, f_ac1, f_cd1, K, C, state y(t+dt), state Jacobian), for a state without a pending
    correction."""
    from iac_core.cable.base import end_paths
    from iac_core.cable.drag import drag_forces_core
    from iac_core.cable.lumped_mass import _drag_jacobian_one
    p, n, eps = cab.params, cab.n_segments, cab.JACOBIAN_EPS_M
    n_sub = cab.substeps_for(dt)
    h = dt / n_sub
    taus = h * np.arange(n_sub + 1)
    ra, va, rc, vc = end_paths(p, ends, taus)
    s = taus / dt
    pk, pkd = np.stack((s**3, s**4)), np.stack((3.0 * s**2, 4.0 * s**3)) / dt
    pc = np.empty((7, n_sub + 1, 6))
    pc[:] = np.hstack((rc, vc))
    for k in range(2):
        for j in range(3):
            pc[1 + 3 * k + j, :, j] += eps * pk[k]
            pc[1 + 3 * k + j, :, 3 + j] += eps * pkd[k]
    x0 = np.vstack((np.hstack((ra[0], va[0])), np.hstack((cab._r, cab._v)), np.hstack((rc[0], vc[0]))))
    q = 0.5 * cab._diam * rho[1:-1] * cab.l0_m
    ext = cab.m_node_kg * g[1:-1] + drag_forces_core(x0[1:-1, 3:] - wind[1:-1], x0[2:, :3] - x0[:-2, :3],
                                                      q * p.cd_normal, q * (p.cd_tangential * np.pi))
    wx = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
    cor_t = (-2.0 * cab.m_node_kg) * wx.T                       # f_cor = -2 m w x v = v @ cor_t
    xb = np.broadcast_to(x0, (7, n + 1, 6)).copy()
    f_seg = np.empty((7, n_sub + 1, 3))
    ends_fs = []
    for i in range(n_sub + 1):
        d, dv = xb[:, 1:, :3] - xb[:, :-1, :3], xb[:, 1:, 3:] - xb[:, :-1, 3:]
        ln = np.maximum(np.sqrt(np.einsum('bij,bij->bi', d, d)), 1e-12)
        ten = cab.k_seg_Npm * (ln - cab.l0_m) + cab.c_seg_Nspm * np.einsum('bij,bij->bi', d, dv) / ln
        fs = (np.maximum(ten, 0.0) * (ln > cab.l0_m) / ln)[..., None] * d
        f_seg[:, i] = fs[:, -1]
        if i in (0, n_sub):
            ends_fs.append((fs[0, 0], fs[0, -1], xb[0].copy()))
        if i == n_sub:
            break
        xb[:, 1:-1, 3:] += (h / cab.m_node_kg) * (fs[:, 1:] - fs[:, :-1] + ext + xb[:, 1:-1, 3:] @ cor_t)
        xb[:, 1:-1, :3] += h * xb[:, 1:-1, 3:]
        xb[:, 0], xb[:, -1] = np.hstack((ra[i + 1], va[i + 1])), pc[:, i + 1]
    dfs = -(f_seg[1:] - f_seg[0]) / eps
    design = np.concatenate((np.stack((pk[0], pkd[0]), axis=1), np.stack((pk[1], pkd[1]), axis=1)))
    kmat, cmat = np.empty((3, 3)), np.empty((3, 3))
    for j in range(3):
        sol = np.linalg.lstsq(design, np.concatenate((dfs[j], dfs[3 + j])), rcond=None)[0]
        kmat[:, j], cmat[:, j] = sol
    qe = 0.5 * cab._diam * cab.drag_length_m[0] * rho[[0, -1]]
    forces = []
    for fs_ac, fs_cd, x in ends_fs:
        fd = drag_forces_core(x[[0, -1], 3:] - wind[[0, -1]], np.stack((x[1, :3] - x[0, :3], x[-1, :3] - x[-2, :3])),
                              qe * p.cd_normal, qe * (p.cd_tangential * np.pi))
        forces += [fs_ac + cab.node_mass_kg[0] * g[0] + fd[0], cab.node_mass_kg[0] * g[-1] - fs_cd + fd[1]]
    d_cd = x0[-1, :3] - x0[-2, :3]
    cmat = cmat + _drag_jacobian_one(vc[0] - wind[-1], d_cd / np.linalg.norm(d_cd), qe[1] * p.cd_normal,
                                     qe[1] * p.cd_tangential * np.pi)
    yb = np.concatenate((xb[:, 1:-1, :3].reshape(7, -1), xb[:, 1:-1, 3:].reshape(7, -1)), axis=1)
    return forces + [kmat, cmat, yb[0], (yb[1:] - yb[0]).T / eps]


@pytest.mark.parametrize('n_seg, dt, omega', [(20, 0.02, (0.0, 0.0, 7.292115e-5)), (20, 0.02, (1e-5, -2e-5, 7e-5)),
                                              (3, 0.1, (0.0, 0.0, 7.292115e-5))])
def test_jacobian_step_matches_the_plain_batch_formula(n_seg, dt, omega):
    """The 'jacobian' step (work arrays, flat component-major layout, light cone of the perturbed paths,
    float arithmetic for the end pieces) against the plain formula of ``_plain_jacobian_step``: the same
    operations, so the same floats up to the order of a few sums (agreement to 1e-9; measured: bit for bit
    but for f(t+dt), compared via the returned rate).
    A cable near the origin (small coordinates: little rounding), stretched to the CD, with random node
    offsets (1 cm, 0.1 m/s: taut and slack segments), drag, the Earth rate along z (the fast Coriolis path)
    or general; (3, 0.1 s): more sub-steps than segments."""
    from types import SimpleNamespace
    from iac_core.cable.base import AircraftEnd
    params = CableParams(phi_rad=0.3)
    v_ac = np.array([150.0, 10.0, -5.0])
    ac = AircraftEnd(np.zeros(3), v_ac, np.eye(3), a_ecef_mps2=np.array([0.5, 0.0, -0.3]))
    r_att, _, c_ce = cable_frame(params, ac)
    ends = CableEnds(ac, DeviceEnd(r_att + 1.001 * params.length_m * c_ce[0] + np.array([0.0, 2.0, 1.0]),
                                   v_ac + np.array([0.0, 1.0, 0.5]), np.array([0.0, 0.2, -1.0])))
    cab = LumpedMassCable(params, n_seg, omega_ecef_radps=omega)
    cab.initialize(ends, mode='straight')
    y = cab.get_state()
    rng = np.random.default_rng(3)
    cab.set_state(y + np.concatenate((rng.normal(0.0, 0.01, y.size // 2), rng.normal(0.0, 0.1, y.size // 2))))
    n_pts = n_seg + 1
    g = np.tile([0.0, 0.0, -9.8], (n_pts, 1)) + rng.normal(0.0, 1e-3, (n_pts, 3))
    rho, wind = np.linspace(0.3, 0.31, n_pts), np.tile([-20.0, 5.0, 0.0], (n_pts, 1))
    plain = _plain_jacobian_step(cab, dt, ends, g, rho, wind, np.asarray(omega))
    res = cab.step(0.0, dt, ends, SimpleNamespace(gravity_ecef_mps2=g, density_kgpm3=rho, wind_ecef_mps=wind))
    fast = [res.force_on_aircraft_ecef_N, res.force_on_device_ecef_N,
            res.force_on_aircraft_ecef_N + dt * res.force_rate_aircraft_ecef_Nps,
            res.force_on_device_ecef_N + dt * res.force_rate_device_ecef_Nps,
            res.stiffness_device_Npm, res.damping_device_Nspm, cab.get_state(), cab._corr[0]]
    for a, b in zip(plain, fast):
        assert np.allclose(a, b, rtol=0, atol=1e-9 * np.abs(a).max())


def test_copied_cable_steps_like_the_original():
    """A deep copy (or pickle) of a stepped cable carries no work arrays of the 'jacobian' step (views into each
    other) and steps exactly like the original."""
    import copy
    import pickle
    env = flat_env(RHO_12KM, g=G0)
    ac = aircraft(v_ned=(V_TOW, 0.0, 0.0))
    r_att, _, c_ce = cable_frame(CableParams(), ac)
    ends = CableEnds(ac, DeviceEnd(r_att + 300.3 * c_ce[0], ac.v_ecef_mps))
    cab = LumpedMassCable(CableParams(), 10)
    cab.initialize(ends, env)
    cab.step(0.0, 0.02, ends, env)
    twins = (copy.deepcopy(cab), pickle.loads(pickle.dumps(cab)))
    a = cab.step(0.02, 0.02, ends, env)
    for twin in twins:
        b = twin.step(0.02, 0.02, ends, env)
        assert np.array_equal(a.stiffness_device_Npm, b.stiffness_device_Npm)
        assert np.array_equal(a.force_on_device_ecef_N, b.force_on_device_ecef_N)
        assert np.array_equal(cab.get_state(), twin.get_state())
