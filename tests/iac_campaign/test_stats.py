"""Campaign statistics against published values.

Truth: Newcombe, R. G. (1998), "Two-sided confidence intervals for the single proportion: comparison of seven
methods", Statistics in Medicine 17, 857-872, Table II, method 3 (Wilson score interval without continuity
correction), quoted there to 4 decimals."""
import pytest

from iac_campaign.stats import flatten, percentiles, wilson_interval

NEWCOMBE_1998_WILSON = {(81, 263): (0.2553, 0.3662), (15, 148): (0.0624, 0.1605), (0, 20): (0.0, 0.1611),
                        (1, 29): (0.0061, 0.1718)}
QUOTED = 0.5e-4        # the table's rounding to 4 decimals


@pytest.mark.parametrize('kn', sorted(NEWCOMBE_1998_WILSON))
def test_wilson_interval_matches_newcombe_1998(kn):
    lo, hi = wilson_interval(*kn)
    want = NEWCOMBE_1998_WILSON[kn]
    assert lo == pytest.approx(want[0], abs=QUOTED) and hi == pytest.approx(want[1], abs=QUOTED)


def test_wilson_interval_limits():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    lo, hi = wilson_interval(20, 20)            # all successes: the upper bound is 1, the lower one below it
    assert hi == 1.0 and lo == pytest.approx(1.0 - 0.1611, abs=QUOTED)   # mirror of 0/20
    with pytest.raises(ValueError, match='0 <= k <= n'):
        wilson_interval(3, 2)


def test_percentiles_and_flatten():
    p = percentiles([1.0, 2.0, 3.0, 4.0, 5.0, None, float('nan')])
    assert (p['n'], p['min'], p['p50'], p['max'], p['mean']) == (5, 1.0, 3.0, 5.0, 3.0)
    assert percentiles([]) == {'n': 0}
    assert flatten({'a': {'b': 1, 'c': {'d': 2}}, 'e': [1, 2]}) == {'a.b': 1, 'a.c.d': 2, 'e': [1, 2]}
