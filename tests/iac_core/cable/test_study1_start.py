"""Study 1 with the lumped-mass and the rigid cable starts in the model's own equilibrium and holds still until
its first excitation (the CD's alpha step at 10 s).

Before: the lumped chain was placed on the continuous statics' shape (its last segment slack: 90 N on the CD
instead of 2,968 N, interior nodes at up to 61 m/s^2) and the rigid cable's CD at exactly L (229 N instead of
2,968 N): both runners rang with +-1 kN axial waves from t = 0. Now ``initialize(mode='equilibrium')`` returns
the DeviceEnd of the model's own static solution (the CD's own loads in its motion with the AC balanced: the
assembly's ``device_load``) and the assembly starts the CD there.
"""
import numpy as np
import pytest

from lockstep_emulation import emulate, make_typestore
from iac_core.assembly import assemble
from iac_core.cable.base import cable_frame
from iac_core.cable.statics import device_pull_ecef_N, equilibrium_plane
from iac_core.dynamics import state_derivative
from iac_scenario.loader import load_scenario

# Interior nodes at t = 0 (derivative with the assembled ends and the scenario's environment) against the AC's
# acceleration (the chain starts moving with the attachment): rounding of the ECEF positions times EA/l0 (measured
# 4.5e-5 m/s^2); bound 1e-3 m/s^2
START_NODE_ACCEL_TOL_MPS2 = 1e-3
# The CD at t = 0 with the cable's force on it (and the cable mass riding on it): its acceleration is the AC's, i.e.
# the cable balances the CD's own aerodynamics, weight, Coriolis force and inertia (the assembly's device_load):
# (m + m_e) |a_cd - a_ac| measured 2.4e-4 N (lumped) and 1.4e-4 N (rigid); bound 0.05 N. (With the statics' pull
# alone, as before, 3.3 N / 3.8 N: the AC's 0.027 m/s^2 trim acceleration and the CD's Coriolis force.)
START_BALANCE_TOL_N = 0.05
# The cable's force on the CD against the statics' device pull (an independent check of its size): the CD's
# Coriolis force (5.1 N sideways) and inertia (3.7 N) that the statics does not have; bound 10 N of 2,962 N
START_PULL_TOL_N = 10.0
# The tensions over the first 5 s (500 steps at 10 ms): the scenario's own slow drift (the AC's trim: both models
# drift the same, +15 N at the AC end and +10 N at the CD end over 5 s, measured), no axial ringing; bound 30 N of
# ~5.7 / 3.0 kN (it was +-1 kN)
HOLD_TENSION_RANGE_N = 30.0


@pytest.mark.parametrize('model', ['lumped_mass', 'rigid'])
def test_study1_starts_in_the_models_own_equilibrium(model):
    b = assemble(load_scenario('study1_ac_cd', [f'cable.model={model}']))
    cab, ends = b.cable, b.ends0
    a_ac = ends.aircraft.a_ecef_mps2
    dy, ef = cab.derivative(0.0, cab.get_state(), ends, b.environment)
    if dy.size:
        assert np.abs(dy[dy.size // 2:].reshape(-1, 3) - a_ac).max() < START_NODE_ACCEL_TOL_MPS2
    cd = b.vehicles['cd']
    m_e = cab.end_masses_kg[1]
    a_cd = state_derivative(0.0, cd.x0, cd.model, b.initial_commands()['cd'], b.environment,
                            ef.force_on_device_ecef_N, added_mass_kg=m_e)[3:]
    assert (cd.model.mass_kg + m_e) * np.linalg.norm(a_cd - a_ac) < START_BALANCE_TOL_N
    r_att, v_att, _ = cable_frame(cab.params, ends.aircraft)
    pull = device_pull_ecef_N(b.equilibrium, equilibrium_plane(r_att, v_att, b.environment))
    assert np.linalg.norm(ef.force_on_device_ecef_N - pull) < START_PULL_TOL_N
    # the assembly started the CD where the model put it
    np.testing.assert_array_equal(cd.x0[:3], ends.device.r_ecef_m)


@pytest.mark.parametrize('model', ['lumped_mass', 'rigid'])
def test_study1_holds_still_until_the_first_excitation(model):
    """The distributed participants' cores (ROS-free lock-step emulation) over the first 5 s."""
    out = emulate('study1_ac_cd', 500, [f'cable.model={model}'])
    ts = make_typestore()
    states = [ts.deserialize_cdr(raw, 'iac_interfaces/msg/CableState') for raw in out['/cable/state']]
    for field in ('tension_aircraft', 'tension_device'):
        t = np.array([getattr(s, field) for s in states])
        assert t.min() > 2500.0                           # taut throughout (N)
        assert t.max() - t.min() < HOLD_TENSION_RANGE_N, (field, t.min(), t.max())
