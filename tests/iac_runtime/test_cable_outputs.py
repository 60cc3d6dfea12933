"""The cable participant publishes its outputs at t_k on the ends it received for t_k (issue 10, lead 2).

Check: the CD-end tension in ``/cable/state`` (the outputs) is the magnitude of the CD-end force in
``/cable/force`` (the force at t_k, computed by ``step`` on the received ends) at every step, for every cable
model -- both are the same quantity on the same ends (modal beam: |F_J|; rigid and lumped mass: the end force's
magnitude). Before the fix the outputs were the model's end-of-step-(k-1) outputs on the CD's extrapolated path:
measured with the old participant (study 1, first 30 steps): modal beam 3.96 N (t = 0.01 s), rigid 1359 N (its
start transient), lumped mass likewise failed; the lumped mass needs ``CableModel.sync`` (its pending state
correction) before ``outputs``. Emulated participants (the step logic of the ROS nodes, CDR bytes byte for
byte), study 1,
the first 30 steps.
"""
import numpy as np
import pytest

from iac_analysis.typestore import make_typestore
from lockstep_emulation import emulate

N_STEPS = 30
# the lumped mass's outputs take the end half segments' weight and drag from the environment sample of its last
# evaluation (step k-1's), the force from step k's: ~1e-4 N apart over 10 ms; the other models are exact to rounding
TENSION_TOL_N = 1e-2


@pytest.mark.parametrize('model', ['modal_beam', 'rigid', 'lumped_mass'])
def test_published_device_tension_is_the_published_device_force(model):
    raw = emulate('study1_ac_cd', N_STEPS, [f'cable.model={model}'])
    ts = make_typestore()
    forces = [ts.deserialize_cdr(b, 'iac_interfaces/msg/InterfaceForce') for b in raw['/cable/force']]
    states = [ts.deserialize_cdr(b, 'iac_interfaces/msg/CableState') for b in raw['/cable/state']]
    assert len(forces) == len(states) == N_STEPS + 1
    f = np.array([np.linalg.norm([m.force_on_device.x, m.force_on_device.y, m.force_on_device.z]) for m in forces])
    t = np.array([m.tension_device for m in states])
    assert np.max(np.abs(f - t)) < TENSION_TOL_N, (np.argmax(np.abs(f - t)), np.max(np.abs(f - t)))
