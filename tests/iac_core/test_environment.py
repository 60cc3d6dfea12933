"""Environment sampling, its gradients and the linearized environment of the distributed runtime.

Truths: Laplace's equation (the gravitation gradient of a potential field is symmetric and trace-free
outside the masses; Montenbruck & Gill 2000 sec. 3.2), the closed-form gradient of the central field
GM/r^3 (3 r r^T/r^2 - I), USSA76 hydrostatics dp/dZ = -rho g0 (r0/(r0+Z))^2 (NOAA-S/T 76-1562 eqs. 17-18,
exact for the layer equations below 86 km), and Taylor's theorem (the first-order expansion's error
falls by 4 when the displacement halves).
"""
import numpy as np
import pytest

from iac_core import earth
from iac_core.atmosphere import ConstantAtmosphere, Ussa76
from iac_core.constants import EGM96_GM_M3PS2, OMEGA_EARTH_RADPS
from iac_core.environment import Environment, EnvGradients, LinearizedEnvironment
from iac_core.errors import ConfigError, RangeError
from iac_core.gravity import CentralGravity, Egm96Gravity

LAT, LON = np.radians(45.0), np.radians(10.0)


def _env(**kw):
    return Environment(Egm96Gravity(8), Ussa76(), wind_ned_mps=(10.0, 5.0, 0.0), **kw)


# Central differences with h = 10 m: truncation ~(h/r)^2 ~ 2.5e-12 and rounding ~1e-16 s^-2 against
# |G| ~ 3e-6 s^-2 -> 1e-9 relative to |G| leaves ample margin.
GRADIENT_REL = 1e-9


def test_central_gravity_gradient_closed_form():
    env = Environment(CentralGravity(), Ussa76(), earth_rotation=False)
    r = earth.ecef_from_geodetic(np.array([0.3, -0.9]), np.array([1.0, 2.5]), np.array([1000.0, 80e3]))
    _, g = env.sample_with_gradients(r)
    for k in range(2):
        rn = np.linalg.norm(r[k])
        exact = EGM96_GM_M3PS2 / rn**3 * (3.0 * np.outer(r[k], r[k]) / rn**2 - np.eye(3))
        assert np.max(np.abs(g.gravitation_gradient_ecef_ps2[k] - exact)) < GRADIENT_REL * np.linalg.norm(exact)
    np.testing.assert_array_equal(g.gravity_gradient_ecef_ps2, g.gravitation_gradient_ecef_ps2)  # rotation off


def test_egm96_gradient_symmetric_trace_free_and_centrifugal():
    """Laplace: trace(dg/dr) = 0, symmetric; gravity adds diag(w^2, w^2, 0) (trace 2 w^2)."""
    r = earth.ecef_from_geodetic(np.radians([45.0, -20.0, 80.0]), np.radians([10.0, 200.0, -60.0]),
                                 np.array([12e3, 0.0, 400e3]))
    _, g = _env().sample_with_gradients(r)
    G = g.gravitation_gradient_ecef_ps2
    scale = np.linalg.norm(G, axis=(1, 2))
    assert np.all(np.abs(np.trace(G, axis1=1, axis2=2)) < GRADIENT_REL * scale)
    assert np.all(np.max(np.abs(G - np.transpose(G, (0, 2, 1))), axis=(1, 2)) < GRADIENT_REL * scale)
    w2 = OMEGA_EARTH_RADPS**2
    np.testing.assert_allclose(g.gravity_gradient_ecef_ps2 - G, np.broadcast_to(np.diag([w2, w2, 0.0]), G.shape),
                               atol=1e-20)


# dp/dZ by central difference of the exact layer equations (h = 1 m): truncation h^2/(6 Hp^2) < 1e-8.
HYDROSTATIC_REL = 1e-7


@pytest.mark.parametrize('alt_m', [-4000.0, 5000.0, 12000.0, 30000.0, 60000.0, 83000.0])
def test_pressure_derivative_is_hydrostatic(alt_m):
    r = earth.ecef_from_geodetic(LAT, LON, alt_m)
    s, g = _env().sample_with_gradients(r)
    r0 = 6356766.0
    expected = -s.density_kgpm3[0] * 9.80665 * (r0 / (r0 + alt_m)) ** 2
    assert g.d_pressure_d_alt_Papm[0] == pytest.approx(expected, rel=HYDROSTATIC_REL)
    # density derivative from the ideal gas law: rho = p M0/(R* T_M) -> d ln rho = d ln p - d ln T_M
    # (T = T_M below 80 km); checked to the same tolerance
    if alt_m < 80e3:
        dlnrho = g.d_pressure_d_alt_Papm[0] / s.pressure_Pa[0] - g.d_temperature_d_alt_Kpm[0] / s.temperature_K[0]
        assert g.d_density_d_alt_kgpm4[0] / s.density_kgpm3[0] == pytest.approx(dlnrho, rel=HYDROSTATIC_REL)


def test_derivatives_one_sided_at_range_ends_and_zero_for_constant():
    env = Environment(CentralGravity(), Ussa76())
    r = earth.ecef_from_geodetic(np.array([LAT, LAT]), np.array([LON, LON]), np.array([-5000.0, 1e6]))
    _, g = env.sample_with_gradients(r)           # would raise RangeError if the step left the range
    assert np.all(g.d_pressure_d_alt_Papm < 0)
    env_c = Environment(CentralGravity(), ConstantAtmosphere())
    _, gc = env_c.sample_with_gradients(r)
    for f in ('d_temperature_d_alt_Kpm', 'd_pressure_d_alt_Papm', 'd_density_d_alt_kgpm4'):
        np.testing.assert_array_equal(getattr(gc, f), 0.0)


def test_flat_earth_gradients_vanish():
    env = Environment.flat_earth(LAT, LON, 12000.0, Ussa76())
    r = earth.ecef_from_geodetic(LAT, LON, 12000.0)
    _, g = env.sample_with_gradients(r)
    np.testing.assert_array_equal(g.gravity_gradient_ecef_ps2, 0.0)


FIELDS = ('gravity_ecef_mps2', 'gravitation_ecef_mps2', 'temperature_K', 'pressure_Pa', 'density_kgpm3',
          'speed_of_sound_mps', 'dynamic_viscosity_Pas', 'alt_m')
# Halving the displacement must divide the error of a first-order expansion by 4 (second-order error).
# Allowed band 3.6 .. 4.4: the measured ratios are 3.99..4.01 from 100 m to 6.25 m (third-order terms and
# rounding are < 1e-2 of the error there); a first-order-only error would give 2.
RATIO_LO, RATIO_HI = 3.6, 4.4


@pytest.mark.parametrize('alt_m,direction', [(5000.0, (0.3, -0.8, 0.5)), (12000.0, (1.0, 0.2, -0.4)),
                                             (30000.0, (-0.2, 0.1, 1.0))])
def test_linearized_environment_is_second_order(alt_m, direction):
    env = _env()
    r0 = earth.ecef_from_geodetic(LAT, LON, alt_m)
    s, g = env.sample_with_gradients(r0)
    lin = LinearizedEnvironment(s, g, r0, env.omega_ecef_radps)
    u = np.asarray(direction) / np.linalg.norm(direction)
    errs = []
    for d in (100.0, 50.0, 25.0, 12.5, 6.25):
        full, approx = env.sample(r0 + d * u), lin.sample(r0 + d * u)
        row = []
        for f in FIELDS:
            a, b = np.asarray(getattr(full, f)), np.asarray(getattr(approx, f))
            row.append(np.linalg.norm(a - b))
        errs.append(row)
    errs = np.array(errs)
    for k, f in enumerate(FIELDS):
        if f in ('temperature_K', 'speed_of_sound_mps', 'dynamic_viscosity_Pas') and alt_m == 12000.0:
            assert np.all(errs[:, k] == 0.0)       # isothermal layer: T, a, mu are exactly constant
            continue
        ratios = errs[:-1, k] / errs[1:, k]
        assert np.all((ratios > RATIO_LO) & (ratios < RATIO_HI)), (f, ratios)
    # wind and dcm held at the reference
    approx = lin.sample(np.stack((r0, r0 + 50 * u)))
    np.testing.assert_array_equal(approx.wind_ecef_mps, np.broadcast_to(s.wind_ecef_mps[0], (2, 3)))
    np.testing.assert_array_equal(approx.dcm_ned_from_ecef[1], s.dcm_ned_from_ecef[0])


def test_linearized_environment_at_reference_and_interface():
    env = _env()
    r0 = earth.ecef_from_geodetic(LAT, LON, 12000.0)
    s, g = env.sample_with_gradients(r0)
    lin = LinearizedEnvironment(s, g, r0, env.omega_ecef_radps)
    at = lin.sample(r0)
    for f in s.__dataclass_fields__:
        np.testing.assert_allclose(getattr(at, f), getattr(s, f), rtol=1e-15, atol=1e-15)
    assert lin.earth_rotation and np.array_equal(lin.omega_ecef_radps, env.omega_ecef_radps)
    lat, lon, alt, c = lin.local_frame(r0 + np.array([0.0, 0.0, 10.0]))
    assert c.shape == (1, 3, 3) and alt.shape == (1,)
    assert not LinearizedEnvironment(s, g, r0, np.zeros(3)).earth_rotation


def test_linearized_environment_errors():
    env = _env()
    r = earth.ecef_from_geodetic(np.array([LAT, LAT]), np.array([LON, LON]), np.array([0.0, 1000.0]))
    s, g = env.sample_with_gradients(r)
    with pytest.raises(ConfigError, match='length 1'):
        LinearizedEnvironment(s, g, r[0], env.omega_ecef_radps)
    lin = LinearizedEnvironment(s.point(0), g.point(0), r[0], env.omega_ecef_radps, max_displacement_m=500.0)
    assert isinstance(g.point(1), EnvGradients) and len(g.point(1)) == 1
    with pytest.raises(RangeError, match=r'\|r - r_ref\| = 1000.0.* \[0, 500.0\] m'):
        lin.sample(r[0] + np.array([1000.0, 0.0, 0.0]))
    with pytest.raises(ConfigError, match='r_ref_ecef_m'):
        LinearizedEnvironment(s.point(0), g.point(0), [1.0, float('nan'), 0.0], env.omega_ecef_radps)


def test_sample_shapes_and_consistency():
    env = _env()
    r = earth.ecef_from_geodetic(np.radians([45.0, 0.0]), np.radians([10.0, 0.0]), np.array([12000.0, 0.0]))
    s = env.sample(r)
    assert len(s) == 2 and s.dcm_ned_from_ecef.shape == (2, 3, 3)
    np.testing.assert_allclose(s.alt_m, [12000.0, 0.0], atol=1e-6)
    # wind back in NED equals the configured wind
    np.testing.assert_allclose(np.einsum('nij,nj->ni', s.dcm_ned_from_ecef, s.wind_ecef_mps),
                               [[10.0, 5.0, 0.0]] * 2, atol=1e-12)
    assert float(s.temperature_K[0]) == pytest.approx(216.65, rel=1e-12)
