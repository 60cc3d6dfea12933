"""Aerodynamic coefficient tables (iac_core.aero).

Truth: scipy's RegularGridInterpolator (independent bilinear implementation) and the defining properties of
multilinear interpolation (nodes reproduced exactly; values bounded by the neighbouring nodes).
"""
import math

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from iac_core.aero import AeroTable, ConstantAero
from iac_core.errors import ConfigError, RangeError
from iac_core.vehicles import load_vehicle

# bilinear weights are computed in double precision from node differences: a few ulp of O(1) values
INTERP_TOL = 1e-12


def _table(policy='clamp'):
    rng = np.random.default_rng(1)
    alpha = np.array([0.0, 4.0, 10.0, 18.0, 30.0])
    mach = np.array([0.3, 0.8, 1.2, 3.0])
    cl = rng.uniform(-0.5, 1.5, (5, 4))
    cd = rng.uniform(0.01, 0.5, (5, 4))
    cyb = rng.uniform(-1.0, 0.0, (5, 4))
    return AeroTable(alpha, mach, cl, cd, CY_beta=cyb, out_of_table=policy, name='t'), alpha, mach, cl, cd, cyb


def test_nodes_reproduced_exactly():
    """At every node the table value is returned (multilinear interpolation property)."""
    t, alpha, mach, cl, cd, cyb = _table()
    for i, a in enumerate(alpha):
        for j, m in enumerate(mach):
            c = t.coefficients(math.radians(a), m, 0.1)
            assert c.CL == pytest.approx(cl[i, j], abs=INTERP_TOL)
            assert c.CD == pytest.approx(cd[i, j], abs=INTERP_TOL)
            assert c.CY == pytest.approx(cyb[i, j] * 0.1, abs=INTERP_TOL)
            assert not c.clamped


def test_matches_scipy_regular_grid_interpolator():
    """Fast bilinear lookup equals scipy RegularGridInterpolator(method='linear') at random interior points."""
    t, alpha, mach, cl, cd, _ = _table()
    ref_cl = RegularGridInterpolator((alpha, mach), cl)
    ref_cd = RegularGridInterpolator((alpha, mach), cd)
    rng = np.random.default_rng(2)
    pts = np.column_stack((rng.uniform(0, 30, 300), rng.uniform(0.3, 3.0, 300)))
    for a, m in pts:
        c = t.coefficients(math.radians(a), m)
        assert c.CL == pytest.approx(float(ref_cl((a, m))), abs=INTERP_TOL)
        assert c.CD == pytest.approx(float(ref_cd((a, m))), abs=INTERP_TOL)


def test_between_neighbours():
    """Inside a cell the value lies between the min and max of the 4 corner nodes."""
    t, alpha, mach, cl, cd, _ = _table()
    rng = np.random.default_rng(3)
    for _ in range(200):
        i, j = rng.integers(0, 4), rng.integers(0, 3)
        a = rng.uniform(alpha[i], alpha[i + 1])
        m = rng.uniform(mach[j], mach[j + 1])
        c = t.coefficients(math.radians(a), m)
        corners = cl[i:i + 2, j:j + 2]
        assert corners.min() - INTERP_TOL <= c.CL <= corners.max() + INTERP_TOL


def test_out_of_table_clamp_flags_and_uses_edge():
    """Clamp policy: value at the clamped point, clamped=True (documented in aero.py)."""
    t, alpha, mach, cl, cd, _ = _table('clamp')
    c = t.coefficients(math.radians(45.0), 5.0)
    assert c.clamped
    assert c.CL == pytest.approx(cl[-1, -1], abs=INTERP_TOL)
    c = t.coefficients(math.radians(-3.0), 0.8)
    assert c.clamped and c.CD == pytest.approx(cd[0, 1], abs=INTERP_TOL)
    assert not t.coefficients(math.radians(5.0), 1.0).clamped


def test_out_of_table_error_names_variable_value_range():
    t = _table('error')[0]
    with pytest.raises(RangeError, match=r'alpha=45.*\[0, 30\]'):
        t.coefficients(math.radians(45.0), 1.0)
    with pytest.raises(RangeError, match=r'mach=5.*\[0.3, 3\]'):
        t.coefficients(math.radians(5.0), 5.0)


@pytest.mark.parametrize('kw,field', [
    (dict(alpha_deg=[]), 'alpha_deg'),
    (dict(mach=[0.5, 0.4]), 'mach'),
    (dict(alpha_deg=[0.0, 0.0]), 'alpha_deg'),
    (dict(CL=[[0.1, 0.2], [0.3]]), 'CL'),
    (dict(CD=[[0.1, float('nan')], [0.1, 0.1]]), 'CD'),
    (dict(CL=[[0.1, 0.2, 0.3], [0.1, 0.2, 0.3]]), 'CL'),
    (dict(out_of_table='extrapolate'), 'out_of_table'),
])
def test_bad_tables_raise_config_error_naming_field(kw, field):
    args = dict(alpha_deg=[0.0, 10.0], mach=[0.3, 0.9], CL=[[0.0, 0.0], [0.5, 0.6]], CD=[[0.02, 0.03], [0.1, 0.1]])
    args.update(kw)
    with pytest.raises(ConfigError, match=field):
        AeroTable(**args, name='bad')


def test_constant_aero():
    c = ConstantAero(0.5, 0.05, CY_beta=-1.0).coefficients(0.1, 0.5, 0.02)
    assert (c.CL, c.CD, c.CY, c.clamped) == (0.5, 0.05, -0.02, False)
    with pytest.raises(ConfigError, match='CD'):
        ConstantAero(0.5, float('nan'))


def test_vehicle_tables_match_scipy():
    """The three vehicles' built tables interpolate like RegularGridInterpolator (second formulation)."""
    rng = np.random.default_rng(4)
    for name in ('lv', 'ac', 'cd'):
        t = load_vehicle(name).aero
        ref = RegularGridInterpolator((t.alpha_deg, t.mach), t.CD)
        for a, m in zip(rng.uniform(t.alpha_deg[0], t.alpha_deg[-1], 50), rng.uniform(t.mach[0], t.mach[-1], 50)):
            assert t.coefficients(math.radians(a), m).CD == pytest.approx(float(ref((a, m))), abs=INTERP_TOL)
