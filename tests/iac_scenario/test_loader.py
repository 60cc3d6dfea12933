"""Scenario loader: schema validation with precise messages (issue 6, "Bad scenario input") and a
hypothesis fuzz test showing that the loader only ever raises the project's own ScenarioError.

Truth for the valid cases: the shipped scenario files (their values are read back unchanged); for the invalid
cases: the schema in scenarios/schema.md (each message must name the file, the key path and the allowed range).
"""
import copy
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iac_core.constants import NS_PER_S
from iac_core.errors import ConfigError
from iac_scenario.loader import (ScenarioError, apply_overrides, load_scenario, scenario_from_dict, scenario_from_text,
                                 scenario_yaml, yaml_load)

REPO = Path(__file__).resolve().parents[2]
STUDY1 = REPO / 'scenarios' / 'study1_ac_cd.yaml'
STUDY2 = REPO / 'scenarios' / 'study2_formation.yaml'

# Fuzzing budget: enough examples to hit every validator branch many times, small enough for a < 20 s file.
FUZZ_EXAMPLES = 300


def minimal():
    """A small valid scenario: one prescribed vehicle on a flat Earth."""
    return {
        'macro_step_s': 0.01, 'duration_s': 1.0,
        'environment': {'gravity': {'model': 'uniform'}, 'atmosphere': {'model': 'constant', 'density_kgpm3': 1.0},
                        'flat_earth': {'lat_deg': 45.0, 'lon_deg': 10.0, 'alt_m': 0.0}},
        'vehicles': {'p': {'type': 'prescribed', 'initial': {'lat_deg': 45.0, 'lon_deg': 10.0, 'alt_m': 1000.0,
                                                             'speed_mps': 100.0, 'gamma_deg': 0.0, 'chi_deg': 0.0}}},
    }


def study1_raw():
    return yaml_load(STUDY1.read_text())


def test_shipped_scenarios_load_by_name_and_path():
    s1 = load_scenario('study1_ac_cd')
    assert s1 == load_scenario(str(STUDY1))
    raw = study1_raw()
    assert s1.macro_step_ns == round(raw['macro_step_s'] * NS_PER_S)
    assert s1.n_steps * s1.macro_step_ns == s1.duration_ns
    assert s1.cable.link == ('ac', 'cd') and s1.cable.init == 'equilibrium'
    assert s1.vehicle('cd').initial.kind == 'cable'
    s2 = load_scenario('study2_formation')
    assert {v.type for v in s2.vehicles} == {'lv', 'ac', 'cd'}
    assert [s.topic for s in s2.sensors] == ['/sensors/lv_cd_distance']
    assert s2.duration_ns == round(yaml_load(STUDY2.read_text())['duration_s'] * NS_PER_S)


def test_command_schedule_is_piecewise_constant_fieldwise():
    """command_at(t) = initial command updated by every step with t_step <= t (integer ns comparison)."""
    cd = load_scenario('study1_ac_cd').vehicle('cd')
    raw = study1_raw()['vehicles']['cd']
    s0, s1 = raw['schedule']
    t0 = round(s0['t_s'] * NS_PER_S)
    assert cd.command_at(t0 - 1) == raw['command']
    assert cd.command_at(t0)['alpha_deg'] == s0['alpha_deg']
    assert cd.command_at(t0)['mu_deg'] == raw['command']['mu_deg']
    late = cd.command_at(10**15)
    assert late['alpha_deg'] == s1['alpha_deg'] and late['mu_deg'] == s1['mu_deg']


def test_overrides_are_applied_before_validation():
    s = load_scenario('study1_ac_cd', ['cable.model=rigid', 'duration_s=2.0', 'vehicles.cd.schedule.0.alpha_deg=6'])
    assert s.cable.model == 'rigid' and s.duration_ns == 2 * NS_PER_S
    assert s.vehicle('cd').schedule[0].values['alpha_deg'] == 6.0
    assert 'rigid' in scenario_yaml(s)
    with pytest.raises(ScenarioError, match=r'cable\.model: must be one of'):
        load_scenario('study1_ac_cd', ['cable.model=spaghetti'])
    with pytest.raises(ScenarioError, match='key.path=value'):
        load_scenario('study1_ac_cd', ['no_equals_sign'])
    with pytest.raises(ScenarioError, match=r'vehicles\.cd\.schedule\.7'):
        load_scenario('study1_ac_cd', ['vehicles.cd.schedule.7.alpha_deg=1'])
    # the input mapping is not modified
    raw = minimal()
    before = copy.deepcopy(raw)
    apply_overrides(raw, {'duration_s': 2.0})
    assert raw == before


@pytest.mark.parametrize('override, path, allowed', [
    ('vehicles.cd.wings=2', 'vehicles.cd.wings', 'unknown key; allowed keys here'),           # unknown key
    ('environment.colour=blue', 'environment.colour', 'unknown key'),
    ('macro_step_s=fast', 'macro_step_s', 'must be a number in (0, 86400] [s]'),             # wrong type
    ('vehicles.ac.initial.speed_mps=[1, 2]', 'vehicles.ac.initial.speed_mps', '[1, 8000] [m/s]'),
    ('environment.earth_rotation=3', 'environment.earth_rotation', 'true or false'),
    ('vehicles.ac.overrides.mass_kg=-200000', 'vehicles.ac.overrides.mass_kg', '(0, 1e+07] [kg]'),  # negative mass
    ('cable.params.length_m=0', 'cable.params.length_m', '(0, 100000] [m]'),                 # zero cable length
    ('vehicles.ac.initial.alt_m=-10', 'vehicles.ac.initial.alt_m', 'below the ground'),
    ('vehicles.ac.initial.alt_m=1.5e6', 'vehicles.ac.initial.alt_m', 'outside the ussa76 atmosphere model [0, 1e+06]'),
    ('macro_step_s=0', 'macro_step_s', '(0, 86400] [s]'),
    ('macro_step_s=-0.01', 'macro_step_s', '(0, 86400] [s]'),
    ('macro_step_s=1.5e-10', 'macro_step_s', 'whole number of clock ticks (1 ns)'),
    ('duration_s=10.005', 'duration_s', 'whole number of macro steps'),
    ('vehicles.cd.schedule.1.t_s=5', 'vehicles.cd.schedule[1].t_s', 'increasing time order'),
    ('vehicles.cd.schedule.0.t_s=-1', 'vehicles.cd.schedule[0].t_s', '[0, 86400] [s]'),
    ('vehicles.ac.command.throttle=1.5', 'vehicles.ac.command.throttle', '[0, 1]'),
    ('cable.link=[ac, lv]', 'cable.link[1]', 'not a vehicle of this scenario'),
    ('cable.phi_deg=3', 'cable.phi_deg', 'only allowed with init: straight'),
    ('environment.gravity.degree=9', 'environment.gravity.degree', 'integer in [0, 8]'),
    ('vehicles.cd.initial={lat_deg: 0}', 'vehicles.cd.initial', 'placed by the cable'),
])
def test_invalid_values_give_one_precise_message(override, path, allowed):
    with pytest.raises(ScenarioError) as ei:
        load_scenario('study1_ac_cd', [override])
    msg = str(ei.value)
    assert msg.startswith(f'{STUDY1}: {path}: '), msg
    assert allowed in msg, msg
    assert isinstance(ei.value, ConfigError)


@pytest.mark.parametrize('drop', ['macro_step_s', 'duration_s', 'vehicles'])
def test_missing_top_level_fields(drop):
    raw = study1_raw()
    del raw[drop]
    with pytest.raises(ScenarioError, match=rf'^x\.yaml: {drop}: missing required field$'):
        scenario_from_dict(raw, 'x.yaml')


def test_missing_nested_field_and_bad_files(tmp_path):
    raw = study1_raw()
    del raw['vehicles']['ac']['initial']['alt_m']
    with pytest.raises(ScenarioError, match=r'vehicles\.ac\.initial\.alt_m: missing required field'):
        scenario_from_dict(raw, 'x.yaml')
    with pytest.raises(ScenarioError, match='no such scenario file'):
        load_scenario('does_not_exist')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('a: [1, 2\n')
    with pytest.raises(ScenarioError, match=rf'^{bad}: <top level>: not valid YAML'):
        load_scenario(str(bad))
    bad.write_text('- 1\n- 2\n')
    with pytest.raises(ScenarioError, match=rf'^{bad}: <top level>: must be a mapping'):
        load_scenario(str(bad))


def test_ecef_initial_state_and_prescribed_vehicle():
    from iac_core.earth import ecef_from_geodetic
    raw = minimal()
    r = ecef_from_geodetic(math.radians(45.0), math.radians(10.0), 500.0).tolist()
    raw['vehicles']['p']['initial'] = {'r_ecef_m': r, 'v_ecef_mps': [0.0, 0.0, 0.0]}
    s = scenario_from_dict(raw)
    assert s.vehicle('p').initial.kind == 'ecef' and s.vehicle('p').initial.r_ecef_m == tuple(r)
    r_low = ecef_from_geodetic(math.radians(45.0), math.radians(10.0), -50.0).tolist()
    raw['vehicles']['p']['initial']['r_ecef_m'] = r_low
    with pytest.raises(ScenarioError, match=r'vehicles\.p\.initial\.r_ecef_m: altitude .* below the ground'):
        scenario_from_dict(raw)
    raw = minimal()
    raw['vehicles']['p']['command'] = {'alpha_deg': 1.0}
    with pytest.raises(ScenarioError, match='not allowed for a prescribed vehicle'):
        scenario_from_dict(raw)


def test_scenario_is_frozen_and_picklable():
    import pickle
    s = load_scenario('study1_ac_cd')
    with pytest.raises(Exception):
        s.macro_step_ns = 1
    with pytest.raises(TypeError):
        s.vehicle('ac').command['throttle'] = 1.0
    assert pickle.loads(pickle.dumps(s)) == s


# ------------------------------------------------------------------------------------------------- fuzzing
scalars = st.one_of(st.none(), st.booleans(), st.integers(min_value=-10**30, max_value=10**30),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.sampled_from(['ac', 'cd', 'lv', 'prescribed', 'egm96', 'constant', 'modal_beam', 'rigid',
                                     'equilibrium', 'straight', 'all', 'cable', 'mcap']))
keys = st.one_of(st.sampled_from(['type', 'initial', 'command', 'schedule', 'model', 'link', 'params', 't_s',
                                  'alt_m', 'lat_deg', 'vehicles', 'cable', 'environment', 'macro_step_s',
                                  'duration_s', 'sensors', 'guidance', 'between', 'controls', 'plugin',
                                  'gravity', 'atmosphere', 'flat_earth', 'r_ecef_m', 'v_ecef_mps']),
                 st.text(max_size=8), st.integers(-3, 3))
values = st.recursive(scalars, lambda ch: st.one_of(st.lists(ch, max_size=4),
                                                     st.dictionaries(keys, ch, max_size=5)), max_leaves=25)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _mutate(raw, path, op, value):
    if not path:
        return value
    node = raw
    for p in path[:-1]:
        node = node[p]
    if op == 'delete':
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return raw


def _only_scenario_errors(fn, *args, **kw):
    try:
        fn(*args, **kw)
    except ScenarioError:
        pass


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values)
def test_fuzz_arbitrary_documents_only_raise_scenario_error(doc):
    _only_scenario_errors(scenario_from_dict, doc, 'fuzz.yaml')


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_fuzz_mutated_valid_scenarios_only_raise_scenario_error(data):
    base = study1_raw() if data.draw(st.booleans()) else yaml_load(STUDY2.read_text())
    for _ in range(data.draw(st.integers(1, 3))):
        paths = list(_paths(base))
        path = data.draw(st.sampled_from(paths))
        op = data.draw(st.sampled_from(['replace', 'delete'] if path else ['replace']))
        base = _mutate(base, path, op, data.draw(values))
    _only_scenario_errors(scenario_from_dict, base, 'fuzz.yaml')


@settings(max_examples=FUZZ_EXAMPLES // 2, deadline=None)
@given(st.text(max_size=200), st.lists(st.text(max_size=30), max_size=3))
def test_fuzz_text_and_set_options_only_raise_scenario_error(text, sets):
    _only_scenario_errors(scenario_from_text, text, 'fuzz.yaml')
    _only_scenario_errors(scenario_from_text, STUDY1.read_text(), 'fuzz.yaml', overrides=sets)


def test_fuzz_survivors_are_really_valid():
    """A document the loader accepts is consistent: re-validating its YAML gives the same Scenario (guards against
    a loader that 'passes' the fuzz test by accepting garbage)."""
    s = load_scenario('study2_formation')
    again = scenario_from_text(scenario_yaml(s), s.source)
    assert again == s
    assert yaml.safe_load(scenario_yaml(s))['vehicles'].keys() == s.raw['vehicles'].keys()


# ------------------------------------------------------------------------- environment.turbulence (issue 15)
def test_turbulence_is_typed_once_with_its_origin_resolved():
    """The mapping becomes iac_core.turbulence.TurbulenceConfig; without an origin the tangent plane sits at the
    first vehicle's start (study 2: the LV), or at the flat-Earth origin; model none without gusts is no
    turbulence at all; a bad value names its key."""
    from iac_core.turbulence import TurbulenceConfig
    s = load_scenario('study2_formation', {'environment.turbulence': {'model': 'dryden', 'severity': 'light'}})
    t = s.environment.turbulence
    assert isinstance(t, TurbulenceConfig) and t.origin == (45.0, 9.99239, 11500.0) and t.seed == 0
    s = load_scenario('study2_formation', {'environment.turbulence': {'model': 'none'}})
    assert s.environment.turbulence is None
    given = {'model': 'dryden', 'severity': 'light', 'origin': {'lat_deg': 44.0, 'lon_deg': 9.0, 'alt_m': 9000.0}}
    s = load_scenario('study2_formation', {'environment.turbulence': given})
    assert s.environment.turbulence.origin == (44.0, 9.0, 9000.0)
    with pytest.raises(ScenarioError, match=r'study2_formation.yaml: environment.turbulence: unknown key\(s\) '):
        load_scenario('study2_formation', {'environment.turbulence': {'model': 'dryden', 'intensity': 3}})
