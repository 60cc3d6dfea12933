"""Campaign specs (validated once, errors name the key path) and the per-run sampling.

Truths: the distributions' closed-form moments (uniform, normal, truncated normal: mean m + s (phi(a) - phi(b)) /
(Phi(b) - Phi(a)) with a, b the standardized bounds; choice: the weights), checked on N draws within 5 standard
errors (a false failure has probability < 1e-6); NumPy's SeedSequence contract (a child's seed depends on the
master seed and its spawn key only)."""
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import norm

from iac_campaign.sampling import case_seed, draw, sample_case
from iac_campaign.spec import Dist, load_spec, spec_from_mapping
from iac_core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]
N = 20000
SE = 5.0            # standard errors allowed for a sample mean / proportion


def spec(**kw):
    raw = {'scenario': 'study2_formation', 'master_seed': 1,
           'dispersions': {'vehicles.lv.initial.alt_m': {'dist': 'normal', 'mean': 11500.0, 'std': 50.0}}}
    raw.update(kw)
    return spec_from_mapping(raw)


@pytest.mark.parametrize('raw, match', [
    ({'master_seed': 1}, 'scenario: required'),
    ({'scenario': 's', 'master_seed': -1}, r'master_seed: must be an integer in \[0,'),
    ({'scenario': 's', 'master_seed': 1, 'runs': 0}, r'runs: must be an integer in \[1,'),
    ({'scenario': 's', 'master_seed': 1, 'mode': 'fast'}, "mode: 'fast' is not one of"),
    ({'scenario': 's', 'master_seed': 1, 'colour': 1}, r"unknown key\(s\) \['colour'\]"),
    ({'scenario': 's', 'master_seed': 1, 'dispersions': {'a.b': {'dist': 'gauss'}}},
     "dispersions.a.b.dist: 'gauss' is not one of"),
    ({'scenario': 's', 'master_seed': 1, 'dispersions': {'a.b': {'dist': 'normal', 'mean': 0.0}}},
     r"dispersions.a.b: normal takes \['mean', 'std'\]; missing \['std'\]"),
    ({'scenario': 's', 'master_seed': 1, 'dispersions': {'a.b': {'dist': 'normal', 'mean': 0.0, 'std': 0.0}}},
     'dispersions.a.b.std: must be > 0'),
    ({'scenario': 's', 'master_seed': 1, 'dispersions': {'a.b': {'dist': 'uniform', 'low': 2.0, 'high': 1.0}}},
     'low must be < high'),
    ({'scenario': 's', 'master_seed': 1,
      'dispersions': {'a': {'dist': 'truncnormal', 'mean': 5.0, 'std': 1.0, 'low': 0.0, 'high': 1.0}}},
     r'mean 5.0 must lie in \[low, high\]'),
    ({'scenario': 's', 'master_seed': 1, 'dispersions': {'a': {'dist': 'choice', 'values': [1, 2], 'weights': [1]}}},
     'weights: must be a list of 2 numbers'),
    ({'scenario': 's', 'master_seed': 1, 'set': {'a': 1}, 'dispersions': {'a': {'dist': 'seed'}}},
     'either fixed .set. or dispersed'),
    ({'scenario': 's', 'master_seed': 1, 'success': {'metric': 'x'}}, 'success: must be'),
    ({'scenario': 's', 'master_seed': 1, 'bags': 'some'}, 'bags: must be a list of run indices or "all"'),
])
def test_bad_specs_are_refused_naming_the_key(raw, match):
    with pytest.raises(ConfigError, match=match):
        spec_from_mapping(raw, 'c.yaml')


def test_the_shipped_spec_loads_and_its_cases_are_valid_scenarios():
    from iac_campaign.engine import validate_cases
    s = load_spec(ROOT / 'campaigns' / 'study2_dispersions.yaml')
    assert s.mode == 'batch' and s.runs == 100 and s.success is not None
    validate_cases(s, [sample_case(s, i) for i in range(5)])


def test_a_case_whose_scenario_is_invalid_is_refused_before_anything_runs(tmp_path):
    from iac_campaign.engine import validate_cases
    s = spec(dispersions={'vehicles.lv.initial.alt_m': {'dist': 'uniform', 'low': -50.0, 'high': -10.0}})
    with pytest.raises(ConfigError, match=r'run 0 \(seed \d+, .*vehicles.lv.initial.alt_m'):
        validate_cases(s, [sample_case(s, 0)])


def test_seeds_depend_on_master_seed_and_index_only():
    a = [case_seed(7, i) for i in range(50)]
    assert len(set(a)) == 50 and all(0 <= x < 2**63 for x in a)
    assert case_seed(7, 31) == a[31] and case_seed(8, 31) != a[31]
    s = spec()
    assert sample_case(s, 12) == sample_case(s, 12)      # the same values whenever and wherever run 12 runs
    # a key added at the end of the spec does not change the values of the others
    s2 = spec(dispersions={'vehicles.lv.initial.alt_m': {'dist': 'normal', 'mean': 11500.0, 'std': 50.0},
                           'vehicles.lv.initial.speed_mps': {'dist': 'uniform', 'low': 120.0, 'high': 140.0}})
    assert sample_case(s2, 12).values[0] == sample_case(s, 12).values[0]


def _draws(d):
    u = np.random.default_rng(1).random(N)
    return np.array([draw(d, float(x)) for x in u])


def test_distributions_have_their_moments():
    s = spec(dispersions={
        'u': {'dist': 'uniform', 'low': 2.0, 'high': 6.0},
        'n': {'dist': 'normal', 'mean': 10.0, 'std': 3.0},
        't': {'dist': 'truncnormal', 'mean': 0.0, 'std': 1.0, 'low': -0.5, 'high': 2.0},
        'c': {'dist': 'choice', 'values': ['a', 'b', 'c'], 'weights': [1.0, 2.0, 1.0]},
        'k': {'dist': 'seed'}})
    d = {x.key: x for x in s.dispersions}
    u = _draws(d['u'])
    assert u.min() >= 2.0 and u.max() <= 6.0 and abs(u.mean() - 4.0) < SE * (4.0 / math.sqrt(12)) / math.sqrt(N)
    n = _draws(d['n'])
    assert abs(n.mean() - 10.0) < SE * 3.0 / math.sqrt(N) and abs(n.std() / 3.0 - 1.0) < SE / math.sqrt(2 * N)
    t = _draws(d['t'])
    a, b = -0.5, 2.0
    z = norm.cdf(b) - norm.cdf(a)
    mean = (norm.pdf(a) - norm.pdf(b)) / z
    var = 1.0 + (a * norm.pdf(a) - b * norm.pdf(b)) / z - mean ** 2
    assert t.min() >= a and t.max() <= b and abs(t.mean() - mean) < SE * math.sqrt(var / N)
    c = np.array([draw(d['c'], float(x)) for x in np.random.default_rng(2).random(N)])
    p_b = float(np.mean(c == 'b'))
    assert abs(p_b - 0.5) < SE * math.sqrt(0.25 / N) and set(c) == {'a', 'b', 'c'}
    k = _draws(d['k'])
    assert k.dtype.kind == 'i' and k.min() >= 0 and k.max() < 2**31 and len(set(k)) > 0.99 * N
    assert d['k'].dist is Dist.SEED
