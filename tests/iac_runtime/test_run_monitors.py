"""The validity monitors and the energy balance in every runner: the participants' cores (ROS-free lock-step
emulation, the same cores the nodes run) and the monolithic bag writer. Cases of issue 10 that ended "done" with no
flag before: the user law that drove the AC past stall, the broken coupling of a too-large macro step, the
8,000 m/s dive; and the healthy studies, which must report nothing."""
import math

from lockstep_emulation import emulate

from iac_core.monitors import energy_summary

# Healthy runs: the largest relative residual is at the first judged steps, the start's few joules against a
# throughput just above ENERGY_MIN_THROUGHPUT_J (study 1: 1.6e-3 at t = 0.01 s, 17 J of 10.7 kJ; study 2: 5.0e-4
# at 0.02 s); afterwards it falls below 1e-4 (study 1 at 100 s: 9.6e-5; study 2 at 30 s: 5.2e-6). Bound: 1.5x the
# larger, a quarter of the warning threshold.
HEALTHY_RELATIVE_RESIDUAL = 2.5e-3


def _run(scenario, n, overrides=(), check_stability=True):
    cores = {}
    emulate(scenario, n, list(overrides), cores=cores, check_stability=check_stability)
    warns = [w for c in cores['vehicles'].values() if c.monitor is not None for w in c.monitor.warnings()]
    cab = cores['cable']
    if cab is not None:
        warns += cab.monitor.warnings()
    return cores, warns


def test_healthy_study2_reports_no_warning_and_its_energy_balance_closes():
    """5 s of study 2 (the full 30 s: docs/verification.md, same figures): no warning; the balance
    W_in - dE - W_drag - W_damp closes to < 1e-3 of the throughput, while W_in alone is ~all drag (~374 kW)."""
    cores, warns = _run('study2_formation', 500)
    assert warns == []
    s = energy_summary(cores['cable'].monitor.energy.series())
    assert s['max_relative_residual'] < HEALTHY_RELATIVE_RESIDUAL
    assert s['final_relative_residual'] < 1e-4
    assert s['final_drag_work_J'] > 0.99 * s['final_work_in_J'] > 1.5e6      # what the old residual reported


def test_healthy_study1_through_its_alpha_step_reports_no_warning():
    """Study 1 over 0-12 s (the CD's alpha step at 10 s inside): no warning. (After the alpha + bank step at 50 s
    the modal beam's largest deflection passes its 0.15 L validity limit, 0.150-0.169 L from 56.4 s: a true warning
    of the shipped run, docs/results.md "Warnings of the shipped studies".)"""
    cores, warns = _run('study1_ac_cd', 1200)
    assert warns == [], [w.message for w in warns]
    assert energy_summary(cores['cable'].monitor.energy.series())['max_relative_residual'] < HEALTHY_RELATIVE_RESIDUAL


def test_broken_coupling_is_flagged():
    """Study 2 at 40 ms past the refusal (sqrt(k/m_CD) dt = 2; measured on the old code: 4e7 N at 30 s, exit 0,
    "done"). Since the lumped-rigid merge (the stiff CD impedance integrated exponentially) the run degrades slowly:
    the energy balance no longer flags it within 30 s (it did at step 1 before: an open point, docs/
    verification.md), the compression monitor flags it at step 627 (25.1 s, -7.8 kN). The refusal before step 0
    (test_macro_step_beyond_the_joint_limit_is_refused_and_the_default_accepted) keeps it out of default runs."""
    cores, warns = _run('study2_formation', 700, ['macro_step_s=0.04'], check_stability=False)
    kinds = {w.kind: w for w in warns}
    assert 'cable_compression' in kinds
    w = kinds['cable_compression']
    assert w.source == 'cable' and w.worst < -1000.0


def test_user_law_flying_the_aircraft_past_stall_is_flagged():
    """Issue 10: a user guidance law drove the AC to 19.7 deg angle of attack (past stall), no flag. The law of
    tests/support/stall_law.py pitches the AC up at its 3 deg/s rate limit: flagged when alpha passes the stall
    alpha of ac.yaml's table at the current Mach (14.51 deg at Mach 0.46, passed at 3.09 s; the AC climbs, so its
    alpha rises slower than its pitch)."""
    cores, warns = _run('study2_guided', 400, ['guidance.pilot.plugin=stall_law:PitchUpLaw',
                                               'guidance.pilot.parameters={}'])
    stall = [w for w in warns if w.kind == 'stall']
    assert [w.source for w in stall] == ['ac']
    w = stall[0]
    assert 14.0 < w.limit < 15.0 and w.first_value > w.limit and w.count > 1
    assert 2.5 < w.first_t_s < 4.0          # pitch from 8.6 deg at 3 deg/s


def test_single_and_monolithic_runs_give_the_same_warnings(tmp_path):
    """The same scenario warns the same way in the participants and the monolithic reference: study 1 with the AC
    at 285 m/s (Mach 0.97, beyond its table's 0.9; the CD too, beyond 0.95), rigid cable (a cheap reference), 0.1 s."""
    from iac_analysis.metrics import run_warnings
    from iac_core.assembly import assemble
    from iac_runtime.monolithic_bag import write_bag
    from iac_scenario.loader import load_scenario
    over = ['vehicles.ac.initial.speed_mps=285', 'cable.model=rigid', 'duration_s=0.1']
    _, warns = _run('study1_ac_cd', None, over)
    single = sorted((w.kind, w.source, w.first_step, w.count) for w in warns)
    assert ('mach_range', 'ac', 0, 11) in single
    write_bag(assemble(load_scenario('study1_ac_cd', over)), tmp_path)
    mono = sorted((w['kind'], w['source'], w['first_step'], w['count']) for w in run_warnings(tmp_path / 'bag'))
    assert mono == single


def test_monolithic_dive_at_8000_mps_is_flagged(tmp_path):
    """Issue 10: an 8,000 m/s vertical dive finished at 790 g with no flag; in the monolithic writer's bag now a
    load-factor warning (worst hundreds of g, limit 2.5) and Mach beyond the LV's table."""
    from iac_analysis.metrics import run_warnings
    from iac_core.assembly import assemble
    from iac_runtime.monolithic_bag import write_bag
    from iac_scenario.loader import scenario_from_text
    text = """
name: dive
macro_step_s: 0.01
duration_s: 1.0
vehicles:
  lv:
    type: lv
    initial: {lat_deg: 45.0, lon_deg: 10.0, alt_m: 20000.0, speed_mps: 8000.0, gamma_deg: -90.0, chi_deg: 90.0}
    command: {alpha_deg: 18.0, mu_deg: 0.0, beta_deg: 0.0}
"""
    write_bag(assemble(scenario_from_text(text, '<dive>')), tmp_path)
    w = {x['kind']: x for x in run_warnings(tmp_path / 'bag')}
    assert set(w) == {'load_factor', 'mach_range'}
    assert w['load_factor']['first_step'] == 0 and w['load_factor']['count'] == 101
    assert w['load_factor']['worst'] > 100.0 and w['load_factor']['limit'] == 2.5
    assert not math.isnan(w['mach_range']['worst'])


def test_online_balance_equals_the_bag_analysis(tmp_path):
    """The cable participant's online balance and iac_analysis.metrics.energy_residual on the recorded messages are
    the same arithmetic on the same numbers (bit for bit)."""
    import numpy as np
    from rosbags.rosbag2 import Writer

    from iac_analysis.bagio import read_bag
    from iac_analysis.metrics import energy_residual
    from iac_analysis.typestore import make_typestore
    from iac_scenario.loader import load_scenario, scenario_yaml
    cores = {}
    n = 40
    out = emulate('study2_formation', n, [], cores=cores)
    ts = make_typestore()
    types = {'/cable/state': 'CableState', '/cable/force': 'InterfaceForce', '/ac/state': 'VehicleState',
             '/cd/state': 'VehicleState'}
    with Writer(tmp_path / 'bag', version=9) as w:
        c = w.add_connection('/sim/scenario', 'std_msgs/msg/String', typestore=ts)
        msg = ts.types['std_msgs/msg/String'](data=scenario_yaml(load_scenario('study2_formation')))
        w.write(c, 0, ts.serialize_cdr(msg, 'std_msgs/msg/String'))
        for topic, typ in types.items():
            c = w.add_connection(topic, f'iac_interfaces/msg/{typ}', typestore=ts)
            for k, raw in enumerate(out[topic]):
                w.write(c, k * 10_000_000, raw)
    er = energy_residual(read_bag(tmp_path / 'bag'))
    on = cores['cable'].monitor.energy.series()
    assert er['t_s'].size == n + 1
    for k in ('w_in_J', 'delta_e_J', 'w_drag_J', 'w_damp_J', 'throughput_J', 'residual_J'):
        assert np.array_equal(er[k], on[k]), k
    assert er['summary']['dissipation_included'] and er['summary']['potential_included']
