"""Shared cable pieces: the cross-flow drag helper (Hoerner 1965; MoorDyn, Hall & Goupee 2015;
shared/reference/README.md sec. 3), the end extrapolation of the contract, the factory and bad input."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from cable_testing import aircraft, flat_env, ned
from iac_core.cable import LumpedMassCable, RigidCable, make_cable, towed_equilibrium
from iac_core.cable.base import (AircraftEnd, CableEnds, CableParams, DeviceEnd, body_vector_path_ecef,
                                 cable_frame, end_paths)
from iac_core.cable.drag import cable_drag_ecef_N, cable_drag_jacobian_Nspm
from iac_core.errors import ConfigError, StateError

RHO, D, CDN, CDT = 0.311937, 0.0164, 1.2, 0.01


def _env(n, wind=(0.0, 0.0, 0.0), rho=RHO):
    return SimpleNamespace(density_kgpm3=np.full(n, rho), wind_ecef_mps=np.tile(np.asarray(wind, float), (n, 1)))


def test_drag_normal_and_tangential_limits():
    """Flow normal to the cable: 1/2 rho V^2 d l Cdn against v; along it: 1/2 rho V^2 pi d l Cdt."""
    v = np.array([[0.0, 260.0, 0.0], [0.0, 260.0, 0.0]])
    t = np.array([[1.0, 0.0, 0.0], [0.0, 5.0, 0.0]])      # normal; tangential (non-unit tangent)
    f = cable_drag_ecef_N(v, t, _env(2), D, CDN, CDT, 15.0)
    q = 0.5 * RHO * 260.0**2 * D * 15.0
    assert np.allclose(f[0], [0.0, -q * CDN, 0.0], rtol=1e-14)
    assert np.allclose(f[1], [0.0, -q * math.pi * CDT, 0.0], rtol=1e-14)


def test_drag_matches_cross_product_formulation():
    """Second formulation: |v_n| = |v x t|, v_n = t x (v x t) (unit t), for random states with wind."""
    rng = np.random.default_rng(7)
    n = 50
    v, t = rng.normal(0, 100, (n, 3)), rng.normal(0, 1, (n, 3))
    wind = rng.normal(0, 20, 3)
    lengths = rng.uniform(1, 10, n)
    f = cable_drag_ecef_N(v, t, _env(n, wind), D, CDN, CDT, lengths)
    u = t / np.linalg.norm(t, axis=1)[:, None]
    vr = v - wind
    vxt = np.cross(vr, u)
    vn = np.cross(u, vxt)
    vt = np.einsum('ij,ij->i', vr, u)
    ref = -(0.5 * RHO * D * lengths)[:, None] * (CDN * np.linalg.norm(vxt, axis=1)[:, None] * vn
                                                 + CDT * math.pi * np.abs(vt)[:, None] * vt[:, None] * u)
    assert np.allclose(f, ref, rtol=1e-12, atol=1e-12)


def test_drag_zero_tangent_is_pure_normal_and_broadcast_env():
    v = np.array([[3.0, -4.0, 0.0]])
    f = cable_drag_ecef_N(v, np.zeros((1, 3)), _env(1), D, CDN, CDT, 2.0)
    assert np.allclose(f[0], -0.5 * RHO * D * 2.0 * CDN * 5.0 * v[0])
    f3 = cable_drag_ecef_N(np.tile(v, (3, 1)), np.tile([[0.0, 0.0, 1.0]], (3, 1)), _env(1), D, CDN, CDT, 2.0)
    assert f3.shape == (3, 3) and np.allclose(f3, f3[0])


def test_drag_jacobian_matches_finite_differences():
    rng = np.random.default_rng(11)
    n = 5
    v, t = rng.normal(0, 50, (n, 3)), rng.normal(0, 1, (n, 3))
    env = _env(n, (3.0, -2.0, 1.0))
    jac = cable_drag_jacobian_Nspm(v, t, env, D, CDN, CDT, 4.0)
    eps = 1e-5
    for j in range(3):
        dv = np.zeros(3)
        dv[j] = eps
        fd = (cable_drag_ecef_N(v + dv, t, env, D, CDN, CDT, 4.0)
              - cable_drag_ecef_N(v - dv, t, env, D, CDN, CDT, 4.0)) / (2 * eps)
        # central difference of a smooth (piecewise quadratic) function: truncation ~0, rounding 1e-16 |F| / eps
        assert np.allclose(jac[:, :, j], fd, rtol=1e-6, atol=1e-7)


def test_drag_bad_input():
    env = _env(2)
    with pytest.raises(StateError):
        cable_drag_ecef_N(np.array([[np.nan, 0, 0], [0, 0, 0]]), np.ones((2, 3)), env, D, CDN, CDT, 1.0)
    with pytest.raises(ConfigError):
        cable_drag_ecef_N(np.ones((2, 3)), np.ones((3, 3)), env, D, CDN, CDT, 1.0)
    with pytest.raises(ConfigError):
        cable_drag_ecef_N(np.ones((2, 3)), np.ones((2, 3)), env, -D, CDN, CDT, 1.0)
    with pytest.raises(ConfigError):
        cable_drag_ecef_N(np.ones((2, 3)), np.ones((2, 3)), env, D, CDN, CDT, [1.0, -1.0])
    with pytest.raises(ConfigError):
        cable_drag_ecef_N(np.ones((4, 3)), np.ones((4, 3)), env, D, CDN, CDT, 1.0)   # env has 2 points


def test_end_paths_match_extrapolate_and_cable_frame():
    """The vectorized end paths equal CableEnds.extrapolate + cable_frame point by point (offset, rotation)."""
    params = CableParams(attachment_offset_body_m=(-20.0, 1.0, 3.0), phi_rad=0.3)
    c_bn = np.array([[math.cos(0.4), math.sin(0.4), 0.0], [-math.sin(0.4), math.cos(0.4), 0.0], [0.0, 0.0, 1.0]])
    ac = AircraftEnd(aircraft().r_ecef_m, ned((250.0, 10.0, -5.0)), c_bn @ aircraft().dcm_body_from_ecef,
                     np.array([0.02, -0.05, 0.1]), ned((0.5, 0.1, -0.2)))
    ends = CableEnds(ac, DeviceEnd(ac.r_ecef_m + 300.0, ned((240.0, 0.0, 0.0)), ned((0.0, 1.0, 0.0))))
    taus = np.array([0.0, 0.005, 0.02, 0.7])
    ra, va, rc, vc = end_paths(params, ends, taus)
    x_c_path = body_vector_path_ecef(ac, taus, [-math.cos(0.3), 0.0, math.sin(0.3)])
    for i, tau in enumerate(taus):
        e = ends.extrapolate(tau)
        r_att, v_att, c_ce = cable_frame(params, e.aircraft)
        assert np.allclose(ra[i], r_att, rtol=0, atol=1e-8)
        assert np.allclose(va[i], v_att, rtol=0, atol=1e-10)
        assert np.allclose(rc[i], e.device.r_ecef_m, rtol=0, atol=1e-8)
        assert np.allclose(vc[i], e.device.v_ecef_mps, rtol=0, atol=1e-12)
        assert np.allclose(x_c_path[i], c_ce[0], rtol=0, atol=1e-14)


def test_extrapolation_is_second_order_in_position():
    """r(t + tau) = r + v tau + a tau^2 / 2 exactly (constant acceleration), attitude by the body rate."""
    ends = CableEnds(aircraft(v_ned=(200.0, 0.0, 0.0)), DeviceEnd(np.zeros(3), np.ones(3), np.array([0.0, 0.0, 2.0])))
    e = ends.extrapolate(3.0)
    assert np.allclose(e.device.r_ecef_m, [3.0, 3.0, 12.0])
    assert np.allclose(e.device.v_ecef_mps, [1.0, 1.0, 7.0])


def test_factory_builds_every_model():
    params = CableParams()
    assert isinstance(make_cable('lumped_mass', params, n_segments=8), LumpedMassCable)
    assert make_cable('lumped_mass', params, n_segments=8).n_segments == 8
    assert isinstance(make_cable('rigid', params), RigidCable)
    with pytest.raises(ConfigError):
        make_cable('spaghetti', params)


@pytest.mark.parametrize('field, value', [('length_m', 0.0), ('length_m', -300.0), ('mass_kg', 0.0),
                                          ('mass_kg', -1.0), ('length_m', float('nan'))])
def test_bad_params(field, value):
    with pytest.raises(ConfigError, match=field):
        CableParams(**{field: value})


@pytest.mark.parametrize('n', [0, -3, 1.5, True])
def test_bad_segment_count(n):
    with pytest.raises(ConfigError, match='n_segments'):
        LumpedMassCable(CableParams(), n_segments=n)


def test_single_segment_is_allowed():
    cab = LumpedMassCable(CableParams(), n_segments=1)
    assert cab.state_size == 0


def test_nan_end_states_raise_state_error():
    with pytest.raises(StateError, match='r_ecef_m'):
        DeviceEnd(np.array([np.nan, 0.0, 0.0]), np.zeros(3))
    with pytest.raises(StateError, match='v_ecef_mps'):
        AircraftEnd(np.zeros(3), np.array([0.0, np.inf, 0.0]), np.eye(3))
    with pytest.raises(StateError):
        AircraftEnd(np.zeros(3), np.zeros(3), np.full((3, 3), np.nan))


def test_state_and_sequence_errors():
    params = CableParams()
    cab = LumpedMassCable(params, 4)
    ends = CableEnds(aircraft(), DeviceEnd(aircraft().r_ecef_m + 300.0, np.zeros(3)))
    with pytest.raises(StateError, match='initialize'):
        cab.step(0.0, 0.02, ends, flat_env())
    cab.initialize(ends, flat_env())
    with pytest.raises(StateError):
        cab.set_state(np.full(cab.state_size, np.nan))
    with pytest.raises(StateError):
        cab.set_state(np.zeros(cab.state_size + 1))
    with pytest.raises(ConfigError, match='dt'):
        cab.step(0.0, -0.02, ends, flat_env())
    with pytest.raises(ConfigError):
        cab.step(0.0, 0.02, 'not ends', flat_env())
    with pytest.raises(ConfigError, match='mode'):
        cab.initialize(ends, flat_env(), mode='banana')
    with pytest.raises(ConfigError, match='device_drag_N'):
        cab.initialize(ends, flat_env(0.3, wind_ned=(-200, 0, 0)), mode='equilibrium')
    bad_env = flat_env().sample(np.tile(aircraft().r_ecef_m, (2, 1)))   # 2 points for a 5-node cable
    with pytest.raises(ConfigError, match='points'):
        cab.step(0.0, 0.02, ends, bad_env)


def test_towed_equilibrium_bad_input():
    params = CableParams()
    with pytest.raises(ConfigError, match='device_drag_N'):
        towed_equilibrium(260.0, 0.3, -5.0, 1000.0, params)
    with pytest.raises(ConfigError, match='v_air_mps'):
        towed_equilibrium(float('nan'), 0.3, 5000.0, 1000.0, params)
    with pytest.raises(ConfigError, match='n'):
        towed_equilibrium(260.0, 0.3, 5000.0, 1000.0, params, n=1)


@pytest.mark.parametrize('kw', [{'coupling': 'psychic'}, {'jacobian_every': 0}, {'drag_update': 'never'},
                                {'substep_safety': 1.5}, {'max_coupling_number': -1.0}, {'device_mass_kg': 0.0}])
def test_bad_lumped_options(kw):
    with pytest.raises(ConfigError):
        LumpedMassCable(CableParams(), 10, **kw)
