"""The modal beam's fast paths agree with their general formulations.

``ModalBeamCable`` evaluates the step in a fused form (docs/cable.md, "Performance"): terms in the frame's body
rate w are skipped when w = 0 (they vanish exactly), the ends are extrapolated for both ends at once, the drag and
its Jacobian share their intermediate products, the sub-step count comes from LAPACK's eigenvalues with the
stability polynomial on Python complex numbers (the decoupled torsion block's eigenvalues computed once), and the
state's point kinematics are cached between calls.
Truths: the general expressions of the same model (w terms kept with w = 0, ``base.end_paths``), the shared drag
formulas of ``cable.drag`` and the sub-step rule written with numpy as in the module docstring.
"""
import math

import numpy as np
import pytest

from cable_testing import aircraft, flat_env, ned
from iac_core.cable import drag
from iac_core.cable.base import CableEnds, CableParams, DeviceEnd, cable_frame
from iac_core.cable.modal_beam import MAX_SUBSTEPS, RK4_IMAG_LIMIT, ModalBeamCable, _drag_cable, _unit_tangents
from iac_core.errors import StateError

# Two evaluations of the same formula in a different operation order differ by a few ulp of the largest term;
# 1e-12 relative leaves three orders of magnitude of margin and still catches any wrong term or sign.
REL = 1e-12


class _GeneralFrames(ModalBeamCable):
    """The same model evaluated with the general (rotating-frame) expressions although w = 0."""

    def _frame(self, ends):
        fr = super()._frame(ends)
        fr.rotating = True
        return fr


def _towed_ends(p, t, a_ned=(0.4, 0.0, -0.2), offset_m=(0.3, -0.1, 0.05)):
    ac0 = aircraft(0.0, v_ned=(250.0, 0.0, 0.0))
    ac = type(ac0)(ac0.r_ecef_m + ac0.v_ecef_mps * t, ac0.v_ecef_mps, ac0.dcm_body_from_ecef,
                   ac0.omega_body_radps, ned(a_ned))
    r_att, v_att, c = cable_frame(p, ac)
    r_cd = r_att + c.T @ (np.array([p.length_m, 0.0, 0.0]) + np.asarray(offset_m))
    return CableEnds(ac, DeviceEnd(r_cd, v_att + c.T @ np.array([0.0, 0.5, -0.3]), ned((0.1, 0.2, 0.0))))


def _close(a, b, scale=None):
    """|a - b| <= REL x the largest term; ``scale``: the magnitude of the terms a and b are computed from when it
    exceeds their own (a difference quotient (f1 - f0) / dt carries the rounding of f0, f1: REL |f| / dt)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    ref = max(np.max(np.abs(b), initial=0.0), 0.0 if scale is None else scale, 1e-300)
    assert np.max(np.abs(a - b), initial=0.0) <= REL * ref


@pytest.mark.parametrize('order, n_modes', [('first', 1), ('second', 2)])
def test_zero_body_rate_shortcuts_match_general_expressions(order, n_modes):
    """Steps without body rate (the w terms skipped, both ends extrapolated at once) equal the general
    rotating-frame path evaluated with w = 0 (``base.end_paths``, every w term kept)."""
    p = CableParams(phi_rad=0.2, attachment_offset_body_m=(1.0, 0.5, 2.0))
    env = flat_env(density=0.31, wind_ned=(5.0, -3.0, 0.5))
    fast, general = (cls(p, n_modes=n_modes, order=order, joint_stiffness_Npm=8e4)
                     for cls in (ModalBeamCable, _GeneralFrames))
    for mb in (fast, general):
        mb.initialize(_towed_ends(p, 0.0))
    for k in range(6):
        ends = _towed_ends(p, 0.02 * k)
        sample = env.sample(fast.interpolation_points_ecef(ends))
        _close(fast.interpolation_points_ecef(ends), general.interpolation_points_ecef(ends))
        r1, r2 = fast.step(0.02 * k, 0.02, ends, sample), general.step(0.02 * k, 0.02, ends, sample)
        assert r1.substeps == r2.substeps
        # the joint force k (r_CD - r_tip) is computed from the end-to-end offset (~L) minus the frame's tip
        # position: its largest term is k L, the rounding scale of every force (and L of the moment arm)
        f_scale = fast.joint_stiffness_Npm * p.length_m
        for name, scale in (('force_on_aircraft_ecef_N', f_scale), ('moment_on_aircraft_ecef_Nm', f_scale * p.length_m),
                            ('force_on_device_ecef_N', f_scale), ('force_rate_aircraft_ecef_Nps', f_scale / 0.02),
                            ('force_rate_device_ecef_Nps', f_scale / 0.02), ('stiffness_device_Npm', None),
                            ('damping_device_Nspm', None)):
            _close(getattr(r1, name), getattr(r2, name), scale)
        for name in ('points_ecef_m', 'tension_aircraft_N', 'tension_device_N', 'strain_energy_J',
                     'kinetic_energy_J', 'elastic_coordinates'):
            _close(getattr(r1.outputs, name), getattr(r2.outputs, name))
        dy1, ef1 = fast.derivative(0.0, fast.get_state(), ends, sample)
        dy2, ef2 = general.derivative(0.0, general.get_state(), ends, sample)
        _close(dy1, dy2)
        _close(ef1.moment_on_aircraft_ecef_Nm, ef2.moment_on_aircraft_ecef_Nm, f_scale * p.length_m)
    assert np.max(np.abs(fast.get_state())) > 1e-4          # the beam really moved


def test_drag_helper_matches_shared_drag_formulas():
    """Forces and Jacobian of the local drag helper against ``drag.drag_forces_core`` and
    ``drag.cable_drag_jacobian_Nspm`` (random velocities, tangents and coefficients, one zero tangent)."""
    rng = np.random.default_rng(7)
    n = 25
    v = rng.normal(size=(n, 3)) * 100.0
    t = rng.normal(size=(n, 3))
    t[3] = 0.0
    rho, length = rng.uniform(0.1, 1.2, n), rng.uniform(1.0, 20.0, n)
    d, cdn, cdt = 0.0164, 1.2, 0.01
    k_n, k_t = 0.5 * rho * d * length * cdn, 0.5 * rho * d * length * (cdt * math.pi)
    f, jac = _drag_cable(v, _unit_tangents(t), k_n, k_t, True)

    class _Env:
        density_kgpm3, wind_ecef_mps = rho, np.zeros((n, 3))
    _close(f, drag.drag_forces_core(v, t, k_n, k_t))
    _close(jac, drag.cable_drag_jacobian_Nspm(v, t, _Env, d, cdn, cdt, length))
    assert _drag_cable(v, _unit_tangents(t), k_n, k_t, False)[1] is None


def _substeps_numpy(a, dt):
    """The sub-step rule with numpy (module docstring): smallest n with h |lambda|max <= 2 and |R(lambda h)| <= 1."""
    lam = np.linalg.eigvals(a)
    n = max(1, int(math.ceil(dt * float(np.max(np.abs(lam))) / RK4_IMAG_LIMIT - 1e-12)))
    while n < MAX_SUBSTEPS:
        z = lam * (dt / n)
        if np.all(np.abs(1 + z + z * z / 2 + z**3 / 6 + z**4 / 24) <= 1.0 + 1e-12):
            return n
        n += 1
    raise AssertionError('no n')


def test_substep_rule_matches_numpy_formulation():
    """Random matrices with prescribed eigenvalues (stable, fast, and slightly unstable ones that force the
    stability loop past the first candidate) give the same sub-step count as the numpy formulation."""
    rng = np.random.default_rng(3)
    dt = 0.02
    counts = set()
    for i in range(300):
        m = 4 * (1 + i % 3)
        re = -np.abs(rng.normal(size=m // 2)) * 10.0 ** rng.uniform(-3, 3)
        im = rng.normal(size=m // 2) * 10.0 ** rng.uniform(-1, 3.5)
        if i % 4 == 0:
            re[0] = 10.0 ** rng.uniform(-10, -8)         # |R| > 1 + 1e-12 until h is small enough
            im[0] = rng.uniform(0.1, 5.0)
        blocks = np.zeros((m, m))
        for j, (r, w) in enumerate(zip(re, im)):
            blocks[2 * j:2 * j + 2, 2 * j:2 * j + 2] = [[r, w], [-w, r]]
        s = rng.normal(size=(m, m)) + 3.0 * np.eye(m)
        a = s @ blocks @ np.linalg.inv(s)
        n_ref = _substeps_numpy(a, dt)
        assert ModalBeamCable.rk4_substeps(a, dt) == n_ref
        counts.add(n_ref)
    assert len(counts) > 10 and max(counts) > 20
    with pytest.raises(StateError, match='not finite'):
        ModalBeamCable.rk4_substeps(np.full((4, 4), np.nan), dt)


@pytest.mark.parametrize('order, n_modes', [('first', 1), ('second', 3)])
def test_step_substeps_with_constant_torsion_eigenvalues_match_full_matrix(order, n_modes):
    """The step's sub-step count (eigenvalues of A without the decoupled torsion block, plus the constant torsion
    eigenvalues) equals the rule on the full matrix A, over macro steps that need 1 to many sub-steps."""
    p = CableParams(phi_rad=0.2)
    env = flat_env(density=0.31, wind_ned=(5.0, -3.0, 0.5))
    mb = ModalBeamCable(p, n_modes=n_modes, order=order)          # default (stiff) joint: several sub-steps
    assert mb._ix_no_torsion is not None
    ends = _towed_ends(p, 0.0)
    mb.initialize(ends)
    mb.set_state(mb.get_state() + 1e-3 * np.arange(mb.state_size))
    fr = mb._frame(ends)
    ea = mb._env(env, mb.interpolation_points_ecef(ends))
    a = mb.linear_system(mb.get_state(), fr, ea)[0]
    torsion = np.r_[mb._it, mb.nq + np.arange(mb.nq)[mb._it]]
    rest = np.setdiff1d(np.arange(mb.state_size), torsion)
    assert not a[np.ix_(rest, torsion)].any() and not a[np.ix_(torsion, rest)].any()
    counts = [ModalBeamCable.rk4_substeps(a, dt) for dt in (1e-3, 0.02, 0.1, 0.5)]
    assert counts == [mb._step_substeps(a, dt) for dt in (1e-3, 0.02, 0.1, 0.5)]
    assert counts[0] == 1 and counts[-1] > 50


def test_cached_kinematics_follow_the_state():
    """The point kinematics cached from the last step are replaced by set_state and initialize."""
    p = CableParams(phi_rad=0.2)
    env = flat_env(density=0.31)
    mb = ModalBeamCable(p, order='second', joint_stiffness_Npm=8e4)
    ends = _towed_ends(p, 0.0)
    mb.initialize(ends)
    mb.step(0.0, 0.02, ends, env)
    y = mb.get_state() + 0.01 * np.arange(mb.state_size)
    fresh = ModalBeamCable(p, order='second', joint_stiffness_Npm=8e4)
    fresh.set_state(y)
    mb.set_state(y)
    np.testing.assert_array_equal(mb.interpolation_points_ecef(ends), fresh.interpolation_points_ecef(ends))
    mb.initialize(ends)
    r_att, _, c = cable_frame(p, ends.aircraft)
    _close(mb.interpolation_points_ecef(ends), r_att + np.outer(mb.point_xi * p.length_m, c[0]))   # straight
