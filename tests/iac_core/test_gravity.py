"""Gravity models against independent truths.

Sources: shared/reference/README.md sec. 2 (EGM96 table values computed with Montenbruck & Gill 2000,
eq. 3.33; J2 = -sqrt(5) C20bar; WGS84 Somigliana normal gravity, NIMA TR8350.2 eq. 4-1; the 45N/10E/12 km
ENU gravity value).
"""
import time

import numpy as np
import pytest

from iac_core import earth
from iac_core.constants import (OMEGA_EARTH_RADPS, SOMIGLIANA_GAMMA_E_MPS2,
                                SOMIGLIANA_K, WGS84_E2)
from iac_core.errors import ConfigError
from iac_core.gravity import (EGM96_DEG8_PATH, CentralGravity, Egm96Gravity, J2Gravity, UniformGravity,
                              make_gravity)

# Tolerance per component: half a unit in the last digit the README prints (the components near 9.8 m/s^2
# are printed with 8 decimals, so 5e-9 m/s^2 is the best that can be checked there; the small components
# are checked to 5e-13..5e-16 m/s^2, far below the 1e-9 m/s^2 asked for).
EGM96_TABLE = [
    ((6378136.3, 0.0, 0.0), 0, (-9.79828762, 0.0, 0.0), (5e-9, 1e-12, 1e-12)),
    ((6378136.3, 0.0, 0.0), 2, (-9.81433830, -5.31343779e-5, -7.0959199e-9), (5e-9, 5e-14, 5e-16)),
    ((6378136.3, 0.0, 0.0), 8, (-9.81427931, -6.13919046e-5, 3.14562469e-5), (5e-9, 5e-14, 5e-14)),
    ((0.0, 0.0, 6356752.3), 8, (1.23331965e-4, -2.06237158e-6, -9.83227162), (5e-13, 5e-15, 5e-9)),
]


@pytest.mark.parametrize('r,deg,expected,tol', EGM96_TABLE)
def test_egm96_against_reference_table(r, deg, expected, tol):
    """README sec. 2 table (Montenbruck & Gill 2000 eq. 3.33), gravitation only, all four rows."""
    a = Egm96Gravity(degree=deg).gravitation_ecef(np.array(r))
    for k in range(3):
        assert abs(a[k] - expected[k]) <= tol[k], (k, a[k], expected[k])


def test_degree_zero_is_central_field():
    """Degree 0 is GM/r^2 exactly (closed form)."""
    pts = np.random.default_rng(1).normal(size=(20, 3)) * 7e6
    np.testing.assert_allclose(Egm96Gravity(degree=0).gravitation_ecef(pts),
                               CentralGravity().gravitation_ecef(pts), rtol=1e-14, atol=0)


# Zonal-only degree 2 and J2Gravity are the same function written two ways: only rounding differs.
J2_CONSISTENCY_REL = 1e-12


def test_zonal_degree2_equals_j2_model():
    """EGM96 (n=2, m=0) vs the closed-form J2 field with J2 = -sqrt(5) C20bar (README sec. 2)."""
    pts = np.random.default_rng(2).normal(size=(50, 3)) * 7e6
    a_sh = Egm96Gravity(degree=2, order=0).gravitation_ecef(pts)
    a_j2 = J2Gravity().gravitation_ecef(pts)
    err = np.linalg.norm(a_sh - a_j2, axis=1) / np.linalg.norm(a_j2, axis=1)
    assert err.max() < J2_CONSISTENCY_REL
    c20 = float(open(EGM96_DEG8_PATH).read().split('\n 2   0 ')[1].split()[0])
    assert J2Gravity().j2 == pytest.approx(-np.sqrt(5.0) * c20, rel=1e-15)


# Normal gravity is the field of the level ellipsoid; real gravity on the ellipsoid differs by the geoid
# height effect (|N| <~ 110 m times the free-air gradient 3.1e-6 s^-2 -> <~ 3.5e-5 relative) plus the
# degree-8 gravity anomalies (<~ 30 mGal -> 3e-5 relative). Bound 1e-4 relative (0.01 %): above these
# (measured max 4.7e-5), yet it catches a wrong GM (3e-4 for GM off by 3e-4), a missing centrifugal term
# (3.4e-3 at the equator) or a J2 sign error (>1e-3).
SOMIGLIANA_REL = 1e-4


@pytest.mark.parametrize('lat_deg', [0.0, 30.0, 45.0, 60.0, 89.0])
def test_somigliana_sanity_bound(lat_deg):
    """|g| (EGM96 deg 8 + centrifugal) at h = 0 vs Somigliana (README sec. 2, NIMA TR8350.2 eq. 4-1)."""
    lat = np.radians(lat_deg)
    s2 = np.sin(lat) ** 2
    gamma = SOMIGLIANA_GAMMA_E_MPS2 * (1 + SOMIGLIANA_K * s2) / np.sqrt(1 - WGS84_E2 * s2)
    lons = np.radians(np.arange(0.0, 360.0, 45.0))
    r = earth.ecef_from_geodetic(np.full_like(lons, lat), lons, np.zeros_like(lons))
    g = np.linalg.norm(Egm96Gravity(8).gravity_ecef(r), axis=1)
    assert np.max(np.abs(g / gamma - 1.0)) < SOMIGLIANA_REL


def test_gravity_45n_10e_12km_enu():
    """README sec. 2: gravity incl. centrifugal, 45N 10E h=12 km, n=8, ENU (-7.049e-5, -6.276e-5, -9.769427)."""
    lat, lon = np.radians(45.0), np.radians(10.0)
    g = Egm96Gravity(8).gravity_ecef(earth.ecef_from_geodetic(lat, lon, 12000.0), OMEGA_EARTH_RADPS)
    ned = earth.dcm_ned_from_ecef(lat, lon) @ g
    enu = np.array([ned[1], ned[0], -ned[2]])
    # tolerance: half a unit in the last printed digit of each component
    assert abs(enu[0] - -7.049e-5) <= 0.5e-8
    assert abs(enu[1] - -6.276e-5) <= 0.5e-8
    assert abs(enu[2] - -9.769427) <= 0.5e-6


def test_user_coefficient_file_round_trip(tmp_path):
    """The package file rewritten by the user (comments, blank lines, Fortran-D exponents) gives identical
    results; a tiny degree-2 file holding only the EGM96 C20 gives the closed-form J2 field."""
    lines = [ln for ln in open(EGM96_DEG8_PATH) if ln.strip() and not ln.startswith('#')]
    f = tmp_path / 'coeffs.txt'
    f.write_text('# my file\n\n' + ''.join(ln.replace('e', 'D') for ln in lines))
    pts = np.random.default_rng(3).normal(size=(10, 3)) * 7e6
    np.testing.assert_array_equal(Egm96Gravity(8, coeff_path=f).gravitation_ecef(pts),
                                  Egm96Gravity(8).gravitation_ecef(pts))
    # a tiny file: degree 2 only, C20 = the EGM96 value -> J2 field
    c20 = float(lines[0].split()[2])
    tiny = tmp_path / 'tiny.txt'
    tiny.write_text(f'2 0 {c20!r} 0\n2 1 0 0\n2 2 0 0\n')
    np.testing.assert_allclose(Egm96Gravity(2, coeff_path=tiny).gravitation_ecef(pts),
                               J2Gravity().gravitation_ecef(pts), rtol=J2_CONSISTENCY_REL)


def test_high_degree_user_file(tmp_path):
    """A file beyond degree 8 (synthetic coefficients to degree 30) loads and agrees with the package
    file where the extra coefficients are zero (any-degree support)."""
    lines = [ln for ln in open(EGM96_DEG8_PATH) if ln.strip() and not ln.startswith('#')]
    extra = [f'{n} {m} 0.0 0.0\n' for n in range(9, 31) for m in range(n + 1)]
    f = tmp_path / 'deg30.txt'
    f.write_text(''.join(lines + extra))
    pts = np.random.default_rng(4).normal(size=(5, 3)) * 7e6
    np.testing.assert_allclose(Egm96Gravity(30, coeff_path=f).gravitation_ecef(pts),
                               Egm96Gravity(8).gravitation_ecef(pts), rtol=1e-13)


def test_degree_above_file_raises(tmp_path):
    with pytest.raises(ConfigError, match=r'missing coefficient n=9 m=0'):
        Egm96Gravity(degree=9)
    tiny = tmp_path / 't.txt'
    tiny.write_text('2 0 -4.8e-4 0\n2 1 0 0\n')
    with pytest.raises(ConfigError, match=r't\.txt.*missing coefficient n=2 m=2'):
        Egm96Gravity(degree=2, coeff_path=tiny)


@pytest.mark.parametrize('text,match', [('2 0 1.0\n', 'line 1: expected 4 fields'),
                                        ('# c\n2 0 abc 0\n', 'line 2: n, m must be integers'),
                                        ('2 3 0 0\n', 'line 1: need 0 <= m <= n'),
                                        ('2 0 0 0\n2 0 0 0\n', 'line 2: duplicate'),
                                        ('2 0 nan 0\n', 'line 1: C, S must be finite')])
def test_malformed_file_names_file_and_line(tmp_path, text, match):
    f = tmp_path / 'bad.txt'
    f.write_text(text)
    with pytest.raises(ConfigError, match='bad.txt') as exc:
        Egm96Gravity(degree=2, coeff_path=f)
    assert match in str(exc.value)


def test_missing_file_and_bad_degree():
    with pytest.raises(ConfigError, match='cannot read'):
        Egm96Gravity(2, coeff_path='/nonexistent/egm.txt')
    with pytest.raises(ConfigError, match='gravity.degree'):
        Egm96Gravity(-1)
    with pytest.raises(ConfigError, match='gravity.order'):
        Egm96Gravity(4, order=5)


def test_make_gravity():
    assert isinstance(make_gravity('central'), CentralGravity)
    assert isinstance(make_gravity('j2'), J2Gravity)
    g = make_gravity('egm96', degree=4, order=2)
    assert isinstance(g, Egm96Gravity) and (g.degree, g.order) == (4, 2)
    u = make_gravity('uniform', g_ecef_mps2=(0, 0, -9.8))
    assert isinstance(u, UniformGravity)
    with pytest.raises(ConfigError, match='g_ecef_mps2 is required'):
        make_gravity('uniform')
    with pytest.raises(ConfigError, match="one of central, j2, egm96, uniform, got 'egm2008'"):
        make_gravity('egm2008')


def test_vectorized_shape_and_matches_pointwise():
    pts = np.random.default_rng(5).normal(size=(7, 3)) * 7e6
    g = Egm96Gravity(8)
    batch = g.gravitation_ecef(pts)
    single = np.array([g.gravitation_ecef(p) for p in pts])
    np.testing.assert_allclose(batch, single, rtol=1e-15, atol=0)
    assert g.gravitation_ecef(pts.reshape(7, 1, 3)).shape == (7, 1, 3)


# The distributed runtime evaluates ~30 points per macro step; the brief asks well under 1 ms at degree 8.
# Budget 1 ms median on this 2-core machine (measured ~0.2 ms).
PERF_BUDGET_S = 1e-3


def test_performance_30_points_degree8():
    g = Egm96Gravity(8)
    pts = np.random.default_rng(6).normal(size=(30, 3)) * 7e6
    g.gravitation_ecef(pts)
    times = []
    for _ in range(200):
        t0 = time.perf_counter()
        g.gravitation_ecef(pts)
        times.append(time.perf_counter() - t0)
    assert np.median(times) < PERF_BUDGET_S
