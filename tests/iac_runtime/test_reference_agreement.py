"""The distributed runtime against its monolithic reference, per cable model, through study 1's alpha step
(issue 10, "Agreement, shown"); and the reference's own accuracy.

The distributed side is the participants' step logic exchanging the CDR bytes of a ``single`` / ``processes`` run
(``tests/support/lockstep_emulation.py``; byte-identical to the ROS runs by
``test_run_sim_nodes.py::test_runs_are_deterministic_across_runs_modes_and_the_ros_free_cores``), the reference
``iac_core.assembly.reference_run`` of the same assembly. Window: study 1 with its first alpha step (0.5 -> 1.0 deg)
moved from 10 s to 1 s, 0-3 s (the same excitation, 2 s of response; the full 100 s runs are in
docs/verification.md).

Per model two checks at once:
* the issue's targets at the scenario's 10 ms: CD position within 0.1 m, the tension at both ends within 1 % of the
  reference's maximum;
* the difference is coupling error: it shrinks when the macro step is halved (SHRINK). An offset that does not
  shrink means the two runners integrate different systems. Before this branch the monolithic runner gave the
  cable the aircraft's acceleration without the cable's pull and recorded its outputs with zero end accelerations,
  and the cable participant published its end-of-previous-step outputs on extrapolated ends: modal beam, AC-end
  tension 20.2 N at 10 ms and 20.2 N at 5 ms (ratio 1.00: an offset, within the 1 % target; now 7.4 / 2.0 N, 0.27).

Kept with the ROS tests (out of ``make test-fast``): they run the distributed runtime's logic for 900 steps and the
reference twice, ~10-30 s of CPU per model (lumped mass the most: its reference's 4 ms stability-limited step).
"""
import numpy as np
import pytest

from agreement import differences, distributed_series, reference_series

pytestmark = pytest.mark.ros

SCENARIO = 'study1_ac_cd'
WINDOW = ['duration_s=3.0', 'vehicles.cd.schedule=[{t_s: 1.0, alpha_deg: 1.0}]']
MACRO_STEPS_S = (0.01, 0.005)

CD_POSITION_TARGET_M = 0.1        # issue 10: CD position within 0.1 m
TENSION_TARGET_FRACTION = 0.01    # issue 10: both end tensions within 1 % of the reference's maximum
# coupling error halving dt: first order gives 0.5, second order 0.25; an offset between the runners gives ~1
# (the old modal-beam AC-end tension: 1.00). Measured now: 0.27 / 0.46 (modal beam, AC / CD end); with the
# lumped-rigid branch: rigid 0.23 / 0.47, lumped mass 0.21 / 0.29.
SHRINK = 0.6

MODELS = {
    'modal_beam_second': ['cable.model=modal_beam'],
    # first order is refused at study 1's towed equilibrium (the axial force adds 1.7e5 x EI's lateral
    # stiffness, docs/cable.md): compared from the straight start, a numerical agreement check of its equations
    # (the shrinking difference only: the straight start yanks the CD, a 9 kN transient not in any offered
    # configuration, on which the 10 ms exchange differs by 106 N = 1.2 %; 21.7 N at 5 ms)
    'modal_beam_first': ['cable.model=modal_beam', 'cable.options.modal_beam.order=first', 'cable.init=straight'],
    'lumped_mass': ['cable.model=lumped_mass'],
    'rigid': ['cable.model=rigid'],
}

def _params():
    return [pytest.param(sets, id=name) for name, sets in MODELS.items()]


@pytest.mark.parametrize('sets', _params())
def test_distributed_agrees_with_the_reference_through_the_alpha_step(sets):
    errs = {}
    for dt in MACRO_STEPS_S:
        ov = WINDOW + sets + [f'macro_step_s={dt}']
        errs[dt] = differences(distributed_series(SCENARIO, ov), reference_series(SCENARIO, ov))
    e10, e5 = errs[MACRO_STEPS_S[0]], errs[MACRO_STEPS_S[1]]
    tol_n = TENSION_TARGET_FRACTION * e10['reference_max_N']
    assert e10['cd_m'] < CD_POSITION_TARGET_M, e10
    if 'cable.init=straight' not in sets:
        assert e10['tension_aircraft_N'] < tol_n, e10
        assert e10['tension_device_N'] < tol_n, e10
    for key in ('tension_aircraft_N', 'tension_device_N'):
        assert e5[key] < SHRINK * e10[key], (key, e10[key], e5[key])


# The reference's own accuracy: the default tolerance (REFERENCE_RTOL 1e-7, atol scaled with it) against 100x
# tighter, through the same excitation (window 0-2 s, the step at 0.5 s).
REF_WINDOW = ['duration_s=2.0', 'vehicles.cd.schedule=[{t_s: 0.5, alpha_deg: 1.0}]']
REF_POSITION_TOL_M = 1e-4     # 1/1000 of the 0.1 m agreement target (measured <= 6e-7 m)
REF_TENSION_TOL_N = 1.0       # ~1/60 of the 1 % target (57-78 N); measured 0.03 N (modal beam) - 0.3 N (lumped mass)


@pytest.mark.parametrize('model', ['modal_beam', 'rigid', 'lumped_mass'])
def test_reference_agrees_with_itself_at_100x_tighter_tolerance(model):
    from iac_core.monolithic import REFERENCE_RTOL
    ov = REF_WINDOW + [f'cable.model={model}']
    a = reference_series(SCENARIO, ov)
    b = reference_series(SCENARIO, ov, rtol=REFERENCE_RTOL / 100)
    e = differences(a, b)
    assert e['cd_m'] < REF_POSITION_TOL_M and e['ac_m'] < REF_POSITION_TOL_M, e
    assert e['tension_aircraft_N'] < REF_TENSION_TOL_N and e['tension_device_N'] < REF_TENSION_TOL_N, e
    assert np.all(np.isfinite(a['tension_aircraft_N']))
