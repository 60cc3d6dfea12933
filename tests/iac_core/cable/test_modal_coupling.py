"""Modal beam + capturing device in the distributed (macro-step) coupling.

The CD (the real `cd` vehicle: 135 kg glider) is integrated with ``iac_core.dynamics.step`` and the
``ImpedanceForce`` that ``ModalBeamCable.step`` returns, once per macro step, while the beam advances with the CD
on its extrapolated path (the exchange of the ROS runtime). Truth: the same loop at a 2 ms macro step (10x finer,
where the joint's frequency on the CD mass is resolved: sqrt(k/m) dt = 0.05); docs/cable.md, "Modal beam /
Coupling". Setup: flat Earth, rho = 0.311937 kg/m^3 (12 km, shared/reference/README.md towed case), AC at
260 m/s, CD at alpha 0.5 deg stepped to 1.0 deg at 1 s (study 1's excitation), cable at its static equilibrium.
"""
import math

import numpy as np
import pytest

from cable_testing import aircraft, flat_env
from iac_core.cable.base import CableEnds, CableParams, DeviceEnd, cable_frame
from iac_core.cable.modal_beam import COUPLING_NUMBER, ModalBeamCable, coupled_joint_stiffness_Npm
from iac_core.cable.statics import towed_equilibrium
from iac_core.coupling import ImpedanceForce
from iac_core.dynamics import state_derivative, step
from iac_core.errors import ConfigError, RangeError, StateError
from iac_core.vehicles import GliderCommand, load_vehicle

RHO_KGPM3 = 0.311937
V_MPS = 260.0
STEP_T_S = 1.0
CD = load_vehicle('cd')


def _command(t):
    return GliderCommand(alpha_rad=math.radians(1.0 if t >= STEP_T_S - 1e-9 else 0.5), mu_rad=0.0, beta_rad=0.0)


def _setup(k, order='second'):
    env = flat_env(density=RHO_KGPM3)
    ac0 = aircraft(0.0, v_ned=(V_MPS, 0.0, 0.0))
    x_ac = np.concatenate((ac0.r_ecef_m, ac0.v_ecef_mps))
    es = env.sample(ac0.r_ecef_m)
    f_aero = CD.mass_kg * (state_derivative(0.0, x_ac, CD, _command(0.0), env)[3:] - es.gravity_ecef_mps2[0])
    # CD drag and net weight at the AC's airspeed (level flight: NED x = north = flight direction, z down)
    c_ne = ac0.dcm_body_from_ecef
    f_ned = c_ne @ f_aero
    eq = towed_equilibrium(V_MPS, RHO_KGPM3, -f_ned[0], CD.mass_kg * 9.80665 + f_ned[2], CableParams())
    p = CableParams(phi_rad=eq.phi_chord_rad)
    mb = ModalBeamCable(p, order=order, joint_stiffness_Npm=k)
    r_att, v_att, c = cable_frame(p, ac0)
    ends = CableEnds(ac0, DeviceEnd(r_att + c.T @ np.array([p.length_m, 0.0, 0.0]), v_att))
    mb.set_state(np.concatenate((mb.static_equilibrium(ends, es), np.zeros(mb.nq))))
    return env, mb, ends


def _run(dt, k, t_end, order='second'):
    """Macro-step loop; returns (t, lengthening, xz deflection, device tension, CD - AC position (3)) per step."""
    env, mb, ends = _setup(k, order)
    x = np.concatenate((ends.device.r_ecef_m, ends.device.v_ecef_mps))
    f_cd = mb.derivative(0.0, mb.get_state(), ends, env)[1].force_on_device_ecef_N
    acc = state_derivative(0.0, x, CD, _command(0.0), env, f_cd)[3:]
    out = []
    for i in range(int(round(t_end / dt))):
        t = i * dt
        ac = aircraft(t, v_ned=(V_MPS, 0.0, 0.0))
        res = mb.step(t, dt, CableEnds(ac, DeviceEnd(x[:3], x[3:], acc)), env)
        imp = ImpedanceForce(res.force_on_device_ecef_N, res.stiffness_device_Npm, res.damping_device_Nspm,
                             x[:3].copy(), x[3:].copy(), acc.copy(), res.force_rate_device_ecef_Nps)
        cmd = _command(t)
        x = step(t, dt, x, CD, cmd, env, imp)
        acc = state_derivative(t + dt, x, CD, cmd, env, imp(dt, x))[3:]
        o = res.outputs
        out.append((t + dt, o.tip_lengthening_m, o.tip_deflection_xz_m, o.tension_device_N,
                    *(x[:3] - aircraft(t + dt, v_ned=(V_MPS, 0.0, 0.0)).r_ecef_m)))
    return np.array(out)


_CACHE = {}


def _cached(dt, k, t_end):
    key = (dt, k, t_end)
    if key not in _CACHE:
        _CACHE[key] = _run(dt, k, t_end)
    return _CACHE[key]


def test_coupled_joint_stiffness_rule_and_errors():
    """k = m (kappa/dt)^2: the joint's frequency on the CD mass times dt is kappa."""
    for dt in (0.01, 0.02):
        k = coupled_joint_stiffness_Npm(135.0, dt)
        assert math.isclose(math.sqrt(k / 135.0) * dt, COUPLING_NUMBER, rel_tol=1e-12)
    assert math.isclose(coupled_joint_stiffness_Npm(135.0, 0.01, 1.0), 1.35e6, rel_tol=1e-12)
    for bad in ((0.0, 0.01), (135.0, -0.01), (135.0, float('nan'))):
        with pytest.raises(ConfigError, match='must be a finite number > 0'):
            coupled_joint_stiffness_Npm(*bad)


def test_default_stiff_joint_is_not_robust_at_20ms():
    """The model's default joint (100 EA/L = 1.5e7 N/m, sqrt(k/m) dt = 6.6 at 20 ms) in this exchange: the
    oscillation grows (measured: |lengthening| > 100 m by 0.34 s) -- the reason for the coupled stiffness."""
    grew = False
    try:
        h = _run(0.02, None, 0.6)
        grew = not np.all(np.isfinite(h)) or np.max(np.abs(h[:, 1])) > 1.0
    except (StateError, RangeError):
        grew = True
    assert grew


# Tolerances (20 ms vs the 2 ms reference, same joint k(20 ms) = 8.4e4 N/m, 4 s incl. the alpha step at 1 s; the
# CD moves ~10 m in the floating frame over the run). Measured: CD position 0.0062 m, xz deflection 0.0062 m (the
# phase error of the slow in-plane swing, period ~17 s; 0.034 m before the joint damper saw the same tip velocity
# in the step and the derivative), lengthening 0.36 mm of a 41 mm range, mean tension 0.11 %; the bounds are
# ~3x that.
POS_TOL_M = 0.02
XZ_TOL_M = 0.02
UX_TOL_M = 1.5e-3
TENSION_MEAN_RTOL = 5e-3
T_COMPARE_S = 4.0
T_LONG_S = {0.02: 30.0, 0.01: 20.0}


def test_20ms_exchange_agrees_with_2ms_reference():
    k = coupled_joint_stiffness_Npm(CD.mass_kg, 0.02)
    ref = _cached(0.002, k, T_COMPARE_S)[9::10]           # the 2 ms run sampled at the 20 ms steps
    run = _cached(0.02, k, T_LONG_S[0.02])[:ref.shape[0]]
    np.testing.assert_allclose(run[:, 0], ref[:, 0], atol=1e-9)
    assert np.max(np.abs(run[:, 2])) > 5.0                      # the step really moves the CD
    assert np.max(np.linalg.norm(run[:, 4:] - ref[:, 4:], axis=1)) < POS_TOL_M
    assert np.max(np.abs(run[:, 2] - ref[:, 2])) < XZ_TOL_M
    assert np.max(np.abs(run[:, 1] - ref[:, 1])) < UX_TOL_M
    assert abs(run[:, 3].mean() / ref[:, 3].mean() - 1.0) < TENSION_MEAN_RTOL


# No growth: the axial (lengthening) ringing after the step must decay: its range over the last 5 s is at most
# GROWTH_LIMIT of that in the 5 s after the step (measured 0.010 at 20 ms, 0.0037 at 10 ms; a growing oscillation,
# as with the stiff joint, gives >> 1).
GROWTH_LIMIT = 0.5


@pytest.mark.parametrize('dt', [0.01, 0.02])
def test_exchange_does_not_grow(dt):
    k = coupled_joint_stiffness_Npm(CD.mass_kg, dt)
    t_end = T_LONG_S[dt]
    h = _cached(dt, k, t_end)
    t, ux = h[:, 0], h[:, 1]
    early = np.ptp(ux[(t > STEP_T_S) & (t <= STEP_T_S + 5.0)])
    late = np.ptp(ux[t > t_end - 5.0])
    assert early > 0.0
    assert late <= GROWTH_LIMIT * early
    assert np.all(np.abs(h[:, 2]) < 50.0)           # the in-plane swing stays bounded (measured max ~24 m)
