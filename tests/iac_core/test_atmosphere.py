"""U.S. Standard Atmosphere 1976 against the check values of shared/reference/README.md sec. 1
(NOAA-S/T 76-1562: Table 4 layer bases, Table I check points, kinetic temperatures above 86 km)."""
import numpy as np
import pytest

from iac_core.atmosphere import (ConstantAtmosphere, Ussa76, _P_B, _T_B, geopotential_from_geometric,
                                 make_atmosphere)
from iac_core.errors import ConfigError, RangeError

# The README prints T, p, rho, a, mu to 5-6 significant digits: rel 1e-4 covers the last printed digit
# (e.g. 0.364801 is good to 1.4e-6; 1.4223e-5 to 3.5e-5), without hiding a real model error (a wrong layer
# constant shifts values by >1e-3).
REL_PRINTED = 1e-4

CHECK = [  # Z m, T K, p Pa, rho kg/m^3, a m/s, mu Pa s (None: not printed)
    (0.0, 288.150, 101325.0, 1.2250, 340.294, 1.7894e-5),
    (5000.0, 255.676, 54048.3, 0.736428, 320.546, 1.62825e-5),
    (11000.0, 216.774, 22699.9, 0.364801, 295.154, 1.4223e-5),
    (20000.0, 216.650, 5529.29, 0.0889097, 295.069, 1.4216e-5),
    (32162.0, 228.650, 868.014, 0.0132249, 303.131, 1.4868e-5),
    (47350.0, 270.650, 110.906, 1.42752e-3, 329.799, 1.7037e-5),
    (71802.0, 214.650, 3.95639, 6.42105e-5, 293.704, 1.4106e-5),
    (12000.0, 216.650, 19399.4, 0.311938, 295.070, None),
    (10000.0, 223.252, 26499.9, 0.41351, 299.532, None),
]
# The README's Z for the H = 32, 47, 71 km rows is rounded to 1 m (32.162 km): 0.5 m of altitude moves p by
# 0.5/H_p ~ 7e-5 at most (H_p >= 6.3 km there), still inside REL_PRINTED.


@pytest.mark.parametrize('z,t,p,rho,a,mu', CHECK)
def test_check_values_below_86km(z, t, p, rho, a, mu):
    s = Ussa76().sample(z)
    assert float(s.temperature_K) == pytest.approx(t, rel=REL_PRINTED)
    assert float(s.pressure_Pa) == pytest.approx(p, rel=REL_PRINTED)
    assert float(s.density_kgpm3) == pytest.approx(rho, rel=REL_PRINTED)
    assert float(s.speed_of_sound_mps) == pytest.approx(a, rel=REL_PRINTED)
    if mu is not None:
        assert float(s.dynamic_viscosity_Pas) == pytest.approx(mu, rel=REL_PRINTED)


def test_layer_base_values():
    """Table 4: the recursion from T0, p0 reproduces the standard's base T_M,b and p_b (7 digits printed:
    rel 1e-6)."""
    np.testing.assert_allclose(_T_B, [288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65], rtol=1e-12)
    np.testing.assert_allclose(_P_B, [101325, 22632.06, 5474.889, 868.0187, 110.9063, 66.93887, 3.956420],
                               rtol=1e-6)
    # and the sampled atmosphere at each base's geometric altitude Z = r0 H / (r0 - H)
    r0 = 6356766.0
    hb = np.array([11e3, 20e3, 32e3, 47e3, 51e3, 71e3])
    s = Ussa76().sample(r0 * hb / (r0 - hb))
    np.testing.assert_allclose(s.pressure_Pa, _P_B[1:], rtol=1e-12)
    np.testing.assert_allclose(geopotential_from_geometric(r0 * hb / (r0 - hb)), hb, rtol=1e-14)


def test_86km_and_mm0_correction():
    """86 km: T = 186.87 K (kinetic, i.e. T_M = 186.946 K times M/M0 = 0.999579), p = 0.37338 Pa,
    rho = 6.958e-6 (README; 4-5 digits printed -> REL_PRINTED, rho rel 1e-4 of 4 digits ~ 7e-5)."""
    s = Ussa76().sample(np.array([86000.0 - 1e-6, 86000.0, 86000.0 + 1e-6]))
    np.testing.assert_allclose(s.temperature_K, 186.87, rtol=REL_PRINTED)
    np.testing.assert_allclose(s.pressure_Pa, 0.37338, rtol=REL_PRINTED)
    np.testing.assert_allclose(s.density_kgpm3, 6.958e-6, rtol=REL_PRINTED)
    # the README's more precise kinetic value 186.8673 K, both from the layer side and the upper profile
    # (agree to the 7 printed digits: rel 1e-6)
    np.testing.assert_allclose(s.temperature_K, 186.8673, rtol=1e-6)
    # the correction is real: at 83 km T differs from T_M (M/M0 = 0.999870 there)
    s83 = Ussa76().sample(83000.0)
    tm83 = float(s83.speed_of_sound_mps) ** 2 / (1.4 * 8314.32 / 28.9644)
    assert float(s83.temperature_K) / tm83 == pytest.approx(0.999870, rel=1e-9)
    # below 80 km kinetic and molecular-scale temperature coincide (M = M0)
    s79 = Ussa76().sample(79000.0)
    tm79 = float(s79.speed_of_sound_mps) ** 2 / (1.4 * 8314.32 / 28.9644)
    assert float(s79.temperature_K) == pytest.approx(tm79, rel=1e-12)


@pytest.mark.parametrize('z,t', [(90e3, 186.87), (110e3, 240.00), (130e3, 469.27)])
def test_kinetic_temperature_above_86km(z, t):
    """README: kinetic T 90 km 186.87 K, 110 km 240.00 K, 130 km 469.27 K (5 digits: half-unit 5e-3 K)."""
    assert float(Ussa76().sample(z).temperature_K) == pytest.approx(t, abs=5e-3)


# Table I values above 86 km held in the package file (rows flagged T) must be reproduced exactly at the
# nodes (interpolation in log is exact at nodes: rel 1e-12); values quoted here from NOAA-S/T 76-1562
# Table I: p to 5 digits, rho to 4.
TABLE_I = [(100e3, 3.2011e-2, 5.604e-7), (150e3, 4.5422e-4, 2.076e-9), (300e3, 8.7704e-6, 1.916e-11),
           (1000e3, 7.5138e-9, 3.561e-15)]


@pytest.mark.parametrize('z,p,rho', TABLE_I)
def test_table_values_above_86km(z, p, rho):
    s = Ussa76().sample(z)
    assert float(s.pressure_Pa) == pytest.approx(p, rel=1e-12)
    assert float(s.density_kgpm3) == pytest.approx(rho, rel=1e-12)


def test_upper_profile_monotone_and_log_interpolated():
    """Between nodes p and rho fall monotonically and lie between the neighbouring rows (log-linear)."""
    z = np.linspace(86e3, 1000e3, 5001)
    s = Ussa76().sample(z)
    assert np.all(np.diff(s.pressure_Pa) < 0) and np.all(np.diff(s.density_kgpm3) < 0)
    assert np.all(np.isfinite(s.speed_of_sound_mps)) and np.all(s.dynamic_viscosity_Pas > 0)
    # log-linear: at the midpoint of 100-101 km, ln p is the mean of the nodes' ln p
    mid = Ussa76().sample(np.array([100e3, 100.5e3, 101e3]))
    assert np.log(mid.pressure_Pa[1]) == pytest.approx(np.log(mid.pressure_Pa[[0, 2]]).mean(), rel=1e-12)


def test_extrapolated_sound_speed_and_viscosity_above_86km():
    """Documented extrapolation: a = sqrt(1.4 R T_kinetic), Sutherland with T_kinetic."""
    s = Ussa76().sample(200e3)
    t = float(s.temperature_K)
    assert float(s.speed_of_sound_mps) == pytest.approx(np.sqrt(1.4 * 8314.32 / 28.9644 * t), rel=1e-14)
    assert float(s.dynamic_viscosity_Pas) == pytest.approx(1.458e-6 * t**1.5 / (t + 110.4), rel=1e-14)


def test_vectorized_equals_scalar_calls():
    z = np.array([-5000.0, 0.0, 10999.0, 11000.0, 50000.0, 80500.0, 85999.0, 86000.0, 86001.0, 95500.0,
                  400e3, 1e6])
    s = Ussa76().sample(z.reshape(3, 4))
    assert s.pressure_Pa.shape == (3, 4)
    for i, zi in enumerate(z):
        si = Ussa76().sample(zi)
        for f in ('temperature_K', 'pressure_Pa', 'density_kgpm3', 'speed_of_sound_mps', 'dynamic_viscosity_Pas'):
            assert getattr(s, f).flat[i] == getattr(si, f)


@pytest.mark.parametrize('bad', [-5000.1, 1e6 + 1, float('nan'), float('inf')])
def test_out_of_range_raises(bad):
    with pytest.raises(RangeError, match=r'atmosphere.alt_m = .* outside the USSA76 range \[-5000, 1000000\] m'):
        Ussa76().sample(bad)
    with pytest.raises(RangeError):
        Ussa76().sample(np.array([0.0, bad]))


def test_make_atmosphere():
    assert isinstance(make_atmosphere('ussa76'), Ussa76)
    c = make_atmosphere('constant', density_kgpm3=0.5, temperature_K=250.0, pressure_Pa=4e4)
    assert isinstance(c, ConstantAtmosphere) and float(c.sample(0.0).density_kgpm3) == 0.5
    with pytest.raises(ConfigError, match='one of ussa76, constant'):
        make_atmosphere('isa')
    with pytest.raises(ConfigError, match='unknown parameters'):
        make_atmosphere('constant', rho=1.0)
    with pytest.raises(ConfigError, match='takes no parameters'):
        make_atmosphere('ussa76', density_kgpm3=1.0)
