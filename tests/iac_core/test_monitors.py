"""Validity monitors, the energy balance and the checks before step 0 (iac_core.monitors, iac_core.stability).

Each case of issue 10 ("Runs that go wrong say so") that went unflagged before has its test here (the runner-level
ones, through the participants and the monolithic writer, are in tests/iac_runtime/test_run_monitors.py)."""
import math
from types import SimpleNamespace

import numpy as np
import pytest

from iac_core.assembly import assemble
from iac_core.cable.modal_beam import MAX_DEFLECTION_RATIO
from iac_core.config import VehicleType
from iac_core.dynamics import vehicle_outputs
from iac_core.environment import Environment
from iac_core.errors import ScenarioError
from iac_core.monitors import (COMPRESSION_TOL, ENERGY_MIN_THROUGHPUT_J, ENERGY_RESIDUAL_MAX, EnergyBalance,
                               VehicleMonitor, WarningTracker, cable_monitor, collect_warnings, stall_alpha_table,
                               status_entries)
from iac_core.stability import LUMPED_COUPLING_NUMBER, RIGID_COUPLING_NUMBER, RK4_LIMIT, stability_limits
from iac_core.vehicles import GliderCommand, load_vehicle
from iac_scenario.loader import Timing, load_scenario


def _env():
    from iac_core.atmosphere import make_atmosphere
    from iac_core.gravity import make_gravity
    return Environment(make_gravity('j2'), make_atmosphere('ussa76'), (0.0, 0.0, 0.0))


def _geodetic_x(alt_m, speed_mps, gamma_deg):
    from iac_core.assembly import initial_state
    from iac_core.config import InitialKind, InitialState
    return initial_state(InitialState(InitialKind.GEODETIC, lat_deg=45.0, lon_deg=10.0, alt_m=alt_m,
                                      speed_mps=speed_mps, gamma_deg=gamma_deg, chi_deg=90.0))


# ------------------------------------------------------------------------------------------- vehicles
def test_vertical_dive_at_8000_mps_is_flagged_once_with_its_worst_value():
    """Issue 10: an 8,000 m/s vertical dive finished at 790 g with no flag. The LV's |n| there is hundreds of g
    against its 2.5 g structural limit (lv.yaml validity.load_factor_max); Mach ~27 is beyond its table (15)."""
    lv = load_vehicle('lv')
    env = _env()
    mon = VehicleMonitor('lv', lv)
    cmd = GliderCommand(math.radians(18.0))
    new = []
    worst = 0.0
    for k, alt in enumerate((20000.0, 15000.0, 10000.0)):
        o = vehicle_outputs(0.0, _geodetic_x(alt, 8000.0, -90.0), lv, cmd, env)
        worst = max(worst, o.load_factor_total)
        new += mon.check(k, 0.1 * k, o)
    kinds = {w.kind for w in new}
    assert kinds == {'load_factor', 'mach_range'}, kinds
    (w,) = [x for x in mon.warnings() if x.kind == 'load_factor']
    assert w.first_step == 0 and w.count == 3 and w.limit == lv.load_factor_max == 2.5
    assert w.worst == pytest.approx(worst) and worst > 100.0      # reported once, worst kept
    assert len([x for x in new if x.kind == 'load_factor']) == 1


def test_stall_alpha_is_where_the_table_reaches_cl_max():
    """The stall alpha comes from the data: the first table alpha of maximum CL per Mach node. For the linear-polar
    tables it is the first node at or beyond alpha0 + CL_max / CL_alpha (the lift curve is held at CL_max)."""
    cd = load_vehicle('cd')
    mach, hi, lo = stall_alpha_table(cd.aero)
    cla = np.array([3.5, 3.8, 4.1, 4.3, 4.3])
    clmax = np.array([1.1, 1.0, 0.9, 0.8, 0.75])
    exact = np.degrees(clmax / cla)
    nodes = cd.aero.alpha_deg
    expect = [nodes[np.argmax(nodes >= e - 1e-9)] if np.any(nodes >= e - 1e-9) else nodes[-1] for e in exact]
    assert np.allclose(np.degrees(hi), expect)
    assert np.allclose(np.degrees(lo), -10.0)            # the table's end: CL_alpha * -10 deg > -CL_max
    j = 1
    i = int(np.argmin(np.abs(cd.aero.alpha_rad - hi[j])))
    assert cd.aero.CL[i, j] == pytest.approx(clmax[j]) and cd.aero.CL[i - 1, j] < clmax[j]


def test_alpha_past_stall_and_beyond_the_table_are_flagged():
    cd = load_vehicle('cd')
    mon = VehicleMonitor('cd', cd)
    o = SimpleNamespace(load_factor_total=1.0, mach=0.6, alpha_rad=math.radians(17.0), alt_geodetic_m=1000.0)
    (w,) = mon.check(0, 0.0, o)
    assert w.kind == 'stall' and w.limit == pytest.approx(16.0)
    o.alpha_rad = math.radians(22.0)
    new = mon.check(1, 0.01, o)
    assert [x.kind for x in new] == ['alpha_range']       # stall already reported: counted, not repeated
    assert {x.kind: x.count for x in mon.warnings()} == {'stall': 2, 'alpha_range': 1}
    o = SimpleNamespace(load_factor_total=1.0, mach=0.6, alpha_rad=math.radians(5.0), alt_geodetic_m=-1.0)
    assert [x.kind for x in VehicleMonitor('cd', cd).check(0, 0.0, o)] == ['below_ground']


def test_every_vehicle_has_a_sourced_structural_limit():
    for name in ('lv', 'ac', 'cd'):
        m = load_vehicle(name)
        assert m.load_factor_max is not None and m.load_factor_max > 1.0
        assert m.provenance['validity.load_factor_max'].startswith(('source:', 'assumption:'))


# ------------------------------------------------------------------------------------------- cable
def _study1():
    return assemble(load_scenario('study1_ac_cd'))


def test_bent_modal_beam_is_flagged():
    """Issue 10: a user law bent the modal beam 153-160 m on 300 m, no flag. The beam's own outputs for a state with
    its bending coordinates scaled to ~0.3 L: flagged against MAX_DEFLECTION_RATIO; the equilibrium is not."""
    b = _study1()
    cab = b.cable
    mon = cable_monitor('cable', b.scenario.cable.model, b.cable_params, b.environment)
    out0 = cab.outputs(b.ends0)
    assert mon.check(0, 0.0, out0) == []
    q0 = cab.get_state().copy()
    d0 = out0.max_deflection_m
    assert 0.0 < d0 / b.cable_params.length_m < MAX_DEFLECTION_RATIO
    cab.set_state(q0 * (0.3 * b.cable_params.length_m / d0))
    out = cab.outputs(b.ends0)
    ws = mon.check(1, 0.01, out)
    assert 'cable_bending' in {w.kind for w in ws}
    (w,) = [x for x in ws if x.kind == 'cable_bending']
    assert w.first_value == pytest.approx(out.max_deflection_m / 300.0) and w.limit == MAX_DEFLECTION_RATIO


def test_cable_stress_compression_and_ground():
    b = _study1()
    p = b.cable_params
    mon = cable_monitor('cable', b.scenario.cable.model, p, b.environment)
    out = b.cable.outputs(b.ends0)
    towing_lv = 4.3e5          # ~ the LV's drag (2 MN / L/D 4.6): the notes' tow-phase estimate, 2.0 GPa
    o = SimpleNamespace(**{**vars(out), 'tension_aircraft_N': towing_lv})
    (w,) = mon.check(0, 0.0, o)
    assert w.kind == 'cable_stress' and w.first_value == pytest.approx(towing_lv / p.area_m2)
    assert 1.6e9 < w.first_value < 2.4e9 and w.limit == p.tensile_strength_Pa
    tol = COMPRESSION_TOL * p.mass_kg * 9.80665
    o = SimpleNamespace(**{**vars(out), 'min_axial_force_N': -0.5 * tol})
    assert mon.check(1, 0.01, o) == []
    o = SimpleNamespace(**{**vars(out), 'min_axial_force_N': -2.0 * tol})
    assert [w.kind for w in mon.check(2, 0.02, o)] == ['cable_compression']
    pts = np.asarray(out.points_ecef_m).copy()
    pts[-1] *= (6_378_137.0 - 2.0e4) / np.linalg.norm(pts[-1])     # 20 km under the surface
    o = SimpleNamespace(**{**vars(out), 'points_ecef_m': pts})
    assert [w.kind for w in mon.check(3, 0.03, o)] == ['cable_below_ground']


def test_energy_balance_closes_on_a_consistent_history_and_sees_created_energy():
    """P_in = dE/dt + drag + damping exactly: the trapezoid residual is O(h^2) of the throughput; an input 5 %
    above what the cable stores and dissipates (the throughput counts input and dissipation: ~2.5 % of it) is
    flagged."""
    t = np.linspace(0.0, 10.0, 1001)
    e = 1e5 * np.sin(t)                      # stored energy swinging by 100 kJ
    drag, damp = 3.6e5, 2e3                  # W
    p_in = 1e5 * np.cos(t) + drag + damp
    bal = EnergyBalance()
    for i in range(t.size):
        rel = bal.add(t[i], p_in[i], e[i], drag, damp)
    assert rel < 1e-6
    bal = EnergyBalance()
    for i in range(t.size):
        rel = bal.add(t[i], 1.05 * p_in[i], e[i], drag, damp)
    assert ENERGY_RESIDUAL_MAX < rel < 0.03
    assert math.isnan(EnergyBalance().add(0.0, 1.0, 0.0, 0.0, 0.0))
    assert ENERGY_MIN_THROUGHPUT_J > 0


def test_warnings_round_trip_through_status_entries():
    tr = WarningTracker()
    tr.record('stall', 'ac', 3, 0.03, 15.0, 14.0)
    tr.record('stall', 'ac', 4, 0.04, 16.5, 14.0)
    first = status_entries(3, tr.warnings()[:1], 'first')
    final = status_entries(9, tr.warnings(), 'final')

    def arr(entries):
        return SimpleNamespace(status=[SimpleNamespace(values=[SimpleNamespace(key=a, value=b)
                                                               for a, b in e['values']]) for e in entries])
    (only_first,) = collect_warnings([arr(first)])
    assert only_first['count'] == -1 and only_first['worst'] is None and only_first['first_step'] == 3
    (w,) = collect_warnings([arr(first), arr(final)])
    assert w['count'] == 2 and w['worst'] == 16.5 and w['limit'] == 14.0 and w['kind'] == 'stall'


# ------------------------------------------------------------------------------------------- before step 0
def test_aircraft_at_20_m_puts_the_cd_below_the_ground_refused():
    """Issue 10: an AC at 20 m put the CD 44 m below ground at step 0 and was accepted (study 2's slow tow; the
    modal beam refuses that equilibrium already for its deflection, the rigid and lumped cables place the CD)."""
    for model in ('rigid', 'lumped_mass'):
        with pytest.raises(ScenarioError, match=r'vehicles\.cd\.initial: cd starts 44\.[0-9]+ m below the ground'):
            assemble(load_scenario('study2_formation', ['vehicles.ac.initial.alt_m=20', f'cable.model={model}']))
    # (a geodetic vehicle below the ground is refused by the loader already; the assembly adds what it places)


def test_macro_step_beyond_the_joint_limit_is_refused_and_the_default_accepted():
    """Issue 10: study2_formation --macro-step 0.05 ran to 8 km/s and 5.5e8 N, exit 0. The limit is the modal beam's
    ball-joint exchange sqrt(k/m_CD) dt <= 0.5: 10 ms for the scenarios' k = 337500 N/m on the 135 kg CD (measured
    unstable: 40 ms in study 2; docs/verification.md)."""
    with pytest.raises(ScenarioError, match=r'macro_step_s: 0\.05 s exceeds the stability limit of the modal-beam '
                                            r'ball-joint exchange .* largest admissible macro step 0\.01 s'):
        assemble(load_scenario('study2_formation', timing=Timing(50_000_000, None)))
    b = assemble(load_scenario('study2_formation'))             # the default 10 ms: at the limit, accepted
    lims = {lim.key: lim.max_dt_s for lim in stability_limits(b)}
    assert lims['cable.options.modal_beam.joint_stiffness_Npm'] == pytest.approx(0.01)
    for name, v in b.vehicles.items():           # the vehicles' RK4 limits are seconds away
        assert v.type != VehicleType.PRESCRIBED and lims[f'vehicles.{name}'] > 1.0
    assert assemble(load_scenario('study2_formation', timing=Timing(50_000_000, None)), check_stability=False)


def test_cable_exchange_limits_of_every_model_and_the_vehicles_rate():
    """Measured limits (docs/verification.md; scripts/stability_sweep.py): lumped mass bounded at 20 ms and diverged
    at 27.5 ms whatever the number of segments -> sqrt(EA/(L m_CD)) dt <= 0.5 (15 ms); rigid bounded at 30 ms,
    growing at 40 ms -> w_c dt <= 1 (20 ms). Each refuses above its limit and accepts the default 10 ms."""
    for n in (10, 20, 40):
        b = assemble(load_scenario('study1_ac_cd', ['cable.model=lumped_mass',
                                                    f'cable.options.lumped_mass.n_segments={n}']))
        (lim,) = [lim for lim in stability_limits(b) if lim.note == 'cable']
        p = b.cable_params
        assert lim.max_dt_s == pytest.approx(LUMPED_COUPLING_NUMBER / math.sqrt(p.ea_N / p.length_m / 135.0))
        assert 0.0149 < lim.max_dt_s < 0.0152
    with pytest.raises(ScenarioError, match=r'lumped-mass axial exchange .* largest admissible macro step 0\.015'):
        assemble(load_scenario('study1_ac_cd', ['cable.model=lumped_mass'], Timing(20_000_000, None)))
    b = assemble(load_scenario('study1_ac_cd', ['cable.model=rigid']))
    (lim,) = [lim for lim in stability_limits(b) if lim.note == 'cable']
    assert lim.max_dt_s == pytest.approx(RIGID_COUPLING_NUMBER / 50.0)
    with pytest.raises(ScenarioError, match=r'rigid-cable penalty exchange .* largest admissible macro step 0\.02 s'):
        assemble(load_scenario('study1_ac_cd', ['cable.model=rigid'], Timing(25_000_000, None)))
    # a vehicle's own RK4 limit against the closed form: with alpha commanded the lift does not depend on the
    # cross-flow velocity, and beyond the table's last Mach (CD clamped) the speed perturbation decays at
    # d(D/m)/dV = rho V S CD / m (drag ~ V^2): the CD diving at 8 km/s at 1 km, rho = 1.1117 kg/m^3, CD = 0.17
    cd = load_vehicle('cd')
    from iac_core.stability import vehicle_rate_radps
    lam = vehicle_rate_radps(cd, _geodetic_x(1000.0, 8000.0, -90.0), GliderCommand(0.0), _env())
    rho = float(_env().sample(_geodetic_x(1000.0, 0.0, 0.0)[:3]).density_kgpm3[0])
    assert lam == pytest.approx(rho * 8000.0 * 2.0 * 0.17 / 135.0, rel=1e-3)     # gravity terms ~1e-6 of it
    assert RK4_LIMIT / lam == pytest.approx(0.089, rel=0.01)                   # 89 ms: beyond 10 ms, not binding


def test_energy_balance_is_not_judged_without_the_models_dissipation():
    """A model that reports NaN dissipation (CableOutputs: 'NaN = the model does not report it'): reading it as 0
    would call the drag power a coupling error (study 1 with such a cable: 'residual' 1.03 of the throughput); the
    balance is kept but not judged, and its summary says so."""
    from iac_core.monitors import energy_summary
    t = np.linspace(0.0, 1.0, 101)
    bal = EnergyBalance()
    for x in t:
        rel = bal.add(x, 3.6e5, 0.0, math.nan, math.nan)
    assert math.isnan(rel) and not bal.complete
    s = energy_summary(bal.series())
    assert s['max_relative_residual'] is None and s['final_relative_residual'] is None
    assert s['dissipation_reported'] is False and s['final_residual_J'] == pytest.approx(3.6e5)


def test_a_vehicle_whose_rk4_rate_is_absurd_is_refused():
    """A 1e-300 kg LV (the reliability test's overflowing vehicle) is refused before step 0 by its RK4 limit."""
    from iac_scenario.loader import scenario_from_text
    text = """
name: tiny
macro_step_s: 0.01
duration_s: 0.3
vehicles:
  lv:
    type: lv
    overrides: {mass_kg: 1.0e-300}
    initial: {lat_deg: 45.0, lon_deg: 10.0, alt_m: 10000.0, speed_mps: 131.0, gamma_deg: -20.0, chi_deg: 90.0}
    command: {alpha_deg: 18.0, mu_deg: 0.0, beta_deg: 0.0}
"""
    with pytest.raises(ScenarioError, match=r'stability limit of the lv RK4 on its aerodynamic damping rate'):
        assemble(scenario_from_text(text, '<tiny>'))
