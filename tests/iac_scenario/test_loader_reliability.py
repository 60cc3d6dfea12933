"""Bad scenario input (issue 6), cases beyond tests/iac_scenario/test_loader.py (which covers unknown keys, wrong types,
missing top-level fields, negative AC mass, zero cable length, altitude below the ground / above the ussa76 model,
macro step <= 0 and not a whole number of nanoseconds, plus three hypothesis fuzz tests).

Added here, on the study-2 file (all three vehicle types and the cable): every vehicle type's negative or zero mass,
negative cable length and mass, non-finite numbers (YAML .nan / .inf), booleans where numbers belong (Python's bool
is an int: it must not pass as 1), nested missing fields, unknown enumeration values, and a property-based test that
mutates every numeric leaf of both shipped scenarios with arbitrary floats: the loader either accepts the value or
raises ScenarioError with exactly one line "<file>: <key path>: <reason>" whose key path is the mutated leaf or, for
a value that breaks a relation between keys (macro step vs duration, schedule order), one of the related keys.
Truth: the schema in scenarios/schema.md (ranges quoted in the messages) and the issue's message format.
"""
import copy
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iac_core.errors import ConfigError
from iac_scenario.loader import ScenarioError, scenario_from_dict, yaml_load

REPO = Path(__file__).resolve().parents[2]
STUDY1 = REPO / 'scenarios' / 'study1_ac_cd.yaml'
STUDY2 = REPO / 'scenarios' / 'study2_formation.yaml'
SOURCE = 's2.yaml'
# Fuzz budget: ~40 numeric leaves x a few float classes; small enough for a few seconds.
FUZZ_EXAMPLES = 250


def study(path=STUDY2):
    return yaml_load(path.read_text())


def set_path(raw, path, value):
    node = raw
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return raw


def del_path(raw, path):
    node = raw
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]
    return raw


def error_of(raw):
    with pytest.raises(ScenarioError) as ei:
        scenario_from_dict(raw, SOURCE)
    assert isinstance(ei.value, ConfigError)           # the project's own validation error
    msg = str(ei.value)
    assert '\n' not in msg, msg                        # one line
    return msg


@pytest.mark.parametrize('path, value, key, allowed', [
    (('vehicles', 'lv', 'overrides'), {'mass_kg': -205000.0}, 'vehicles.lv.overrides.mass_kg', '(0, 1e+07] [kg]'),
    (('vehicles', 'cd', 'overrides'), {'mass_kg': 0.0}, 'vehicles.cd.overrides.mass_kg', '(0, 1e+07] [kg]'),
    (('vehicles', 'ac', 'overrides'), {'mass_kg': True}, 'vehicles.ac.overrides.mass_kg', '(0, 1e+07] [kg]'),
    (('cable', 'params', 'length_m'), -300.0, 'cable.params.length_m', '(0, 100000] [m]'),
    (('cable', 'params', 'length_m'), 'long', 'cable.params.length_m', '(0, 100000] [m]'),
    (('cable', 'params', 'mass_kg'), 0.0, 'cable.params.mass_kg', '(0, 1e+06] [kg]'),
    (('macro_step_s',), math.nan, 'macro_step_s', '(0, 86400] [s]'),
    (('macro_step_s',), -0.01, 'macro_step_s', '(0, 86400] [s]'),
    (('macro_step_s',), 0.0100000001, 'macro_step_s', 'whole number of clock ticks (1 ns)'),
    (('duration_s',), 0, 'duration_s', '(0, 86400] [s]'),
    (('vehicles', 'lv', 'initial', 'alt_m'), math.inf, 'vehicles.lv.initial.alt_m', '[0, 1e+06] [m]'),
    (('vehicles', 'lv', 'initial', 'alt_m'), -0.5, 'vehicles.lv.initial.alt_m', 'below the ground'),
    (('vehicles', 'ac', 'initial', 'alt_m'), 1000001.0, 'vehicles.ac.initial.alt_m',
     'outside the ussa76 atmosphere model [0, 1e+06] m'),
    (('vehicles', 'ac', 'initial', 'speed_mps'), -1, 'vehicles.ac.initial.speed_mps', '[1, 8000] [m/s]'),
    (('vehicles', 'lv', 'initial', 'lat_deg'), 91, 'vehicles.lv.initial.lat_deg', '[-89, 89] [deg]'),
    (('vehicles', 'lv', 'type'), 'rocket', 'vehicles.lv.type', "one of ['lv', 'ac', 'cd', 'prescribed']"),
    (('environment', 'atmosphere', 'model'), 'mars', 'environment.atmosphere.model', "one of ['ussa76', 'constant']"),
    (('environment', 'gravity', 'degree'), 2.5, 'environment.gravity.degree', 'integer in [0, 8]'),
    (('recording', 'storage'), 'tape', 'recording.storage', "one of ['mcap', 'sqlite3']"),
    (('vehicles',), [1, 2], 'vehicles', 'non-empty mapping'),
    (('extra',), 1, 'extra', 'unknown key; allowed keys here'),
])
def test_physically_impossible_or_mistyped_values_are_named_with_their_range(path, value, key, allowed):
    msg = error_of(set_path(study(), path, value))
    assert msg.startswith(f'{SOURCE}: {key}: '), msg
    assert allowed in msg, msg


@pytest.mark.parametrize('path', [('vehicles', 'lv', 'type'), ('cable', 'link'), ('vehicles', 'ac', 'initial'),
                                  ('vehicles', 'lv', 'initial', 'gamma_deg')])
def test_missing_nested_fields_are_named(path):
    msg = error_of(del_path(study(), path))
    assert msg.startswith(f'{SOURCE}: {".".join(path)}: missing required field'), msg


def _numeric_leaves(node, prefix=()):
    if isinstance(node, bool):
        return
    if isinstance(node, (int, float)):
        yield prefix
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from _numeric_leaves(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _numeric_leaves(v, prefix + (i,))


BASES = {'study1': study(STUDY1), 'study2': study(STUDY2)}
LEAVES = [(b, p) for b, raw in BASES.items() for p in _numeric_leaves(raw)]
# keys whose validity depends on another key (the message may name either)
RELATED = {'macro_step_s': ('duration_s',), 'duration_s': ('macro_step_s',)}


def _dotted(path):
    out = ''
    for p in path:
        out += f'[{p}]' if isinstance(p, int) else (f'.{p}' if out else str(p))
    return out


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(LEAVES), st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                                          st.integers(-10**20, 10**20), st.sampled_from([0, -1, 0.0, -0.0, 1e-300])))
def test_fuzz_every_numeric_leaf_is_accepted_or_named_precisely(leaf, value):
    base, path = leaf
    raw = set_path(copy.deepcopy(BASES[base]), path, value)
    try:
        scenario_from_dict(raw, SOURCE)
        return
    except ScenarioError as e:
        msg = str(e)
    assert '\n' not in msg and msg.startswith(f'{SOURCE}: '), msg
    named = msg[len(SOURCE) + 2:].split(': ', 1)[0]
    dotted = _dotted(path)
    # the named key is the mutated leaf, a prefix of it (e.g. a vector / a schedule entry), or a related key
    alternatives = (dotted,) + RELATED.get(dotted, ())
    ok = any(named == a or a.startswith(named + '.') or a.startswith(named + '[') for a in alternatives)
    # a schedule time out of order is reported at the later entry of the pair
    if not ok and '.schedule[' in dotted and named.rsplit('[', 1)[0] == dotted.rsplit('[', 1)[0]:
        ok = True
    # a dotted path written with the '.index' form of --set (vehicles.cd.schedule.1.t_s) is the same key
    assert ok or named.replace('[', '.').replace(']', '') == dotted.replace('[', '.').replace(']', ''), (dotted, msg)
