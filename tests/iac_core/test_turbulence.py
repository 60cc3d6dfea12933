"""Dryden turbulence and discrete gusts (iac_core.turbulence) against MIL-F-8785C and the closed forms of
isotropic turbulence.

Truths: the standard's probability-of-exceedance table (8785C Fig. 7, as tabulated by MathWorks' Dryden block
and JSBSim's FGWinds, cited in the module) and low-altitude formulas (Figs. 10, 11); the Dryden spectra
Phi_u, Phi_v (8785C sec. 3.7) and their Fourier pairs, the correlation functions f(r) = exp(-r/L) and
g(r) = exp(-r/L) (1 - r/(2L)) (Pope 2000 eq. 6.45); Pope's relations E11, E22 <- E(k) (eqs. 6.211, 6.212);
the 1-cosine gust (8785C sec. 3.7).

Statistics. The field is random: its intensity is exact in every realization (the shells' polarizations
sum to the identity), its spectra and correlations hold in the ensemble. Two kinds of tolerance follow:

* sigma of one record of length T: the sampling error of a variance estimate from a correlated record,
  Var(s^2)/sigma^4 = (2/N^2) sum_ij rho(|i - j| dx)^2 (Bendat & Piersol, Random Data, sec. 8.2), evaluated
  with the Dryden rho of the component (f along, g across the line); s has half the relative error of s^2.
  A Gaussian process has this variance; the Fourier-mode field, whose infinite-record variance is exact,
  scatters by the same amount (measured over 40 seeds: within 4 %, test_intensity_does_not_scatter...).
* ensemble spectra and correlations: one statistic per seed (K seeds), the mean over seeds against the
  truth with the standard error SE = std/sqrt(K) from the seeds' own scatter (central limit theorem);
  |mean - truth| <= Z_MAX SE, and SE <= SE_MAX so that the check has power.
"""
import hashlib
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import integrate
from scipy.signal import get_window, welch

from iac_core import earth
from iac_core.errors import ConfigError
from iac_core.turbulence import (FT_M, KAPPA_MIN, KT_MPS, POE_ALTITUDES_FT, POE_SIGMA_FTPS, GustConfig,
                                 TurbulenceConfig, TurbulenceField, correlation_lateral, correlation_longitudinal,
                                 dryden_parameters, energy_spectrum, energy_spectrum_cdf, field_psd,
                                 one_minus_cosine_profile, psd_lateral, psd_longitudinal,
                                 turbulence_config_from_mapping)

LAT0, LON0 = math.radians(45.0), math.radians(10.0)
L_HIGH_M = 1750.0 * 0.3048          # 533.4 m, the scale length aloft (8785C convention)
ALT_HIGH_M = 10000.0                # a capture altitude (33 000 ft)
#: |z| <= 4: a correct model fails a check with probability 6e-5 (two-sided normal); an error of 4 SE fails.
Z_MAX = 4.0
#: Power: the relative standard error of an ensemble band or correlation must be <= 3.5 %, so that a model
#: error of 14 % (4 SE) cannot pass.
SE_MAX = 0.035
#: Table values are products with the exact foot (0.3048): equal to rounding.
REL_EXACT = 1e-12


def _field(severity='moderate', seed=1, wind=(0.0, 0.0, 0.0), **kw):
    return TurbulenceField(TurbulenceConfig(model='dryden', severity=severity, seed=seed, **kw), LAT0, LON0,
                           0.0, wind)


def _line(n, dx, axis=0):
    d = np.zeros((n, 3))
    d[:, axis] = np.arange(n) * dx
    return d


def _rel_sd_variance(n, dx, rho):
    """Relative standard deviation of the sample variance of n samples dx apart of a Gaussian record with
    correlation coefficient rho(r): sqrt((2/n^2) sum_ij rho(|i-j| dx)^2)."""
    k = np.arange(1, n)
    return math.sqrt(2.0 / n**2 * (n + 2.0 * np.sum((n - k) * rho(k * dx)**2)))


# ---------------------------------------------------------------------------------------------------- the standard
@pytest.mark.parametrize('poe', sorted(POE_SIGMA_FTPS))
def test_intensity_equals_the_table_at_its_altitudes(poe):
    """At every tabulated altitude from 2000 ft on, sigma_u = sigma_v = sigma_w = the table value and
    L_u = L_v = L_w = 1750 ft; above 80 000 ft the last value is held."""
    h_ft = np.array([h for h in POE_ALTITUDES_FT if h >= 2000.0] + [90000.0])
    table = np.array([s for h, s in zip(POE_ALTITUDES_FT, POE_SIGMA_FTPS[poe]) if h >= 2000.0]
                     + [POE_SIGMA_FTPS[poe][-1]])
    p = dryden_parameters(h_ft * 0.3048, poe, 10.0)
    for sig in p.sigma_mps:
        np.testing.assert_allclose(sig, table * 0.3048, rtol=REL_EXACT, atol=0.0)
    for L in p.L_m:
        np.testing.assert_allclose(L, L_HIGH_M, rtol=REL_EXACT)


def test_intensity_at_2000_ft_interpolates_the_table():
    """2000 ft lies between the 1750 and 3750 ft rows: moderate 9.6 + (10.6 - 9.6) 250/2000 = 9.725 ft/s."""
    p = dryden_parameters(2000.0 * 0.3048, 1e-3, 10.0)
    assert p.sigma_u_mps == pytest.approx(9.725 * 0.3048, rel=REL_EXACT)


@pytest.mark.parametrize('severity,poe,w20_kt', [('light', 1e-2, 15.0), ('moderate', 1e-3, 30.0),
                                                ('severe', 1e-5, 45.0)])
def test_severity_keywords(severity, poe, w20_kt):
    """light / moderate / severe = probability of exceedance 1e-2 / 1e-3 / 1e-5 aloft and W20 = 15 / 30 /
    45 kt near the ground (MathWorks, JSBSim); an explicit W20 overrides the severity's."""
    cfg = TurbulenceConfig(model='dryden', severity=severity)
    assert cfg.resolved_probability_of_exceedance == poe
    assert cfg.resolved_wind_speed_20ft_mps == pytest.approx(w20_kt * 1852.0 / 3600.0, rel=1e-15)
    assert TurbulenceConfig(model='dryden', severity=severity,
                            wind_speed_20ft_mps=3.0).resolved_wind_speed_20ft_mps == 3.0


@pytest.mark.parametrize('h_ft', [10.0, 20.0, 50.0, 100.0, 300.0, 500.0, 999.0])
def test_low_altitude_formulas(h_ft):
    """Below 1000 ft (8785C Figs. 10, 11): L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4 (h in ft)."""
    w20 = 30.0 * KT_MPS
    p = dryden_parameters(h_ft * FT_M, 1e-3, w20)
    c = 0.177 + 0.000823 * h_ft
    assert p.L_w_m == pytest.approx(h_ft * FT_M, rel=1e-14)
    assert p.L_u_m == pytest.approx(h_ft / c**1.2 * FT_M, rel=1e-14)
    assert p.L_v_m == p.L_u_m
    assert p.sigma_w_mps == pytest.approx(0.1 * w20, rel=1e-14)
    assert p.sigma_u_mps == pytest.approx(0.1 * w20 / c**0.4, rel=1e-14)
    assert p.sigma_v_mps == p.sigma_u_mps


def test_low_altitude_clip_and_continuity_at_1000_ft():
    """Below 10 ft (and below ground) the 10 ft values hold; at 1000 ft the low-altitude formulas give
    c = 1: all sigma = 0.1 W20 and all L = 1000 ft, which the interpolation starts from (continuity)."""
    w20 = 20.0
    at10 = dryden_parameters(10.0 * FT_M, 1e-3, w20)
    for h in (0.0, 1.0, -5.0):
        p = dryden_parameters(h, 1e-3, w20)
        assert (p.L_u_m, p.L_w_m, p.sigma_u_mps) == (at10.L_u_m, at10.L_w_m, at10.sigma_u_mps)
    p = dryden_parameters(np.array([1000.0 - 1e-7, 1000.0]) * FT_M, 1e-3, w20)
    for arr in p.sigma_mps:
        np.testing.assert_allclose(arr, 0.1 * w20, rtol=1e-9)
    for arr in p.L_m:
        np.testing.assert_allclose(arr, 1000.0 * FT_M, rtol=1e-9)


@pytest.mark.parametrize('poe,w20', [(1e-2, 15.0 * KT_MPS), (1e-3, 30.0 * KT_MPS), (1e-5, 45.0 * KT_MPS)])
def test_interpolation_between_1000_and_2000_ft(poe, w20):
    """sigma and L linear in h from their 1000 ft values (0.1 W20, 1000 ft) to their 2000 ft values (the
    table at 2000 ft, 1750 ft); continuous at both ends."""
    sig2000 = float(np.interp(2000.0, POE_ALTITUDES_FT, POE_SIGMA_FTPS[poe])) * FT_M
    h_ft = np.array([1000.0, 1250.0, 1500.0, 1999.9999999, 2000.0])
    frac = (h_ft - 1000.0) / 1000.0
    p = dryden_parameters(h_ft * FT_M, poe, w20)
    for sig in p.sigma_mps:
        np.testing.assert_allclose(sig, (1 - frac) * 0.1 * w20 + frac * sig2000, rtol=1e-12)
    for L in p.L_m:
        np.testing.assert_allclose(L, ((1 - frac) * 1000.0 + frac * 1750.0) * FT_M, rtol=1e-12)


def test_spectra_normalization_fourier_pairs_and_1797_convention():
    """int_0^inf Phi dOmega = sigma^2; Phi_u and Phi_v are the cosine transforms (2 sigma^2/pi) int f cos,
    (2 sigma^2/pi) int g cos of f = exp(-r/L) and g = exp(-r/L)(1 - r/2L); MIL-HDBK-1797's lateral form with
    half the scale length is the same function."""
    sig, L = 1.7, 300.0
    for phi in (psd_longitudinal, psd_lateral):
        total = integrate.quad(lambda o: phi(o, sig, L), 0.0, np.inf, limit=400)[0]
        assert total == pytest.approx(sig**2, rel=1e-8)
    for omega in (1e-4, 1e-3, 3e-3, 1e-2, 0.1):
        for phi, rho in ((psd_longitudinal, correlation_longitudinal), (psd_lateral, correlation_lateral)):
            tr = 2.0 * sig**2 / np.pi * integrate.quad(lambda r: rho(r, L), 0.0, np.inf, weight='cos',
                                                       wvar=omega, limit=400)[0]
            assert phi(omega, sig, L) == pytest.approx(tr, rel=1e-7)
        lv = L / 2.0                                      # MIL-HDBK-1797: 2 sigma^2 L_v/pi (1 + 12 x^2)/(1 + 4 x^2)^2
        x = lv * omega
        hdbk = sig**2 * 2.0 * lv / np.pi * (1.0 + 12.0 * x * x) / (1.0 + 4.0 * x * x)**2
        assert psd_lateral(omega, sig, L) == pytest.approx(hdbk, rel=1e-13)


def test_energy_spectrum_gives_the_dryden_1d_spectra():
    """The field's 3D spectrum E(k) reproduces the standard's 1D spectra through the isotropic relations
    E11(k1) = int_k1^inf E/k (1 - k1^2/k^2) dk and E22(k1) = 1/2 int_k1^inf E/k (1 + k1^2/k^2) dk (Pope eqs.
    6.211, 6.212); int E = 3/2 sigma^2 and the closed-form CDF agree with quadrature."""
    sig, L = 2.0, 533.4
    assert integrate.quad(lambda k: energy_spectrum(k, sig, L), 0.0, np.inf, limit=400)[0] == \
        pytest.approx(1.5 * sig**2, rel=1e-8)
    for kappa in (0.01, 0.3, 1.0, 4.0, 50.0):
        q = integrate.quad(lambda x: energy_spectrum(x, 1.0, 1.0), 0.0, kappa, limit=200)[0]
        assert energy_spectrum_cdf(kappa) == pytest.approx(q, rel=1e-9)
    for k1 in (1e-5, 1e-3, 3e-3, 1e-2, 0.1):
        e11 = integrate.quad(lambda k: energy_spectrum(k, sig, L) / k * (1 - k1**2 / k**2), k1, np.inf,
                             limit=400)[0]
        e22 = 0.5 * integrate.quad(lambda k: energy_spectrum(k, sig, L) / k * (1 + k1**2 / k**2), k1, np.inf,
                                   limit=400)[0]
        assert e11 == pytest.approx(psd_longitudinal(k1, sig, L), rel=1e-7)
        assert e22 == pytest.approx(psd_lateral(k1, sig, L), rel=1e-7)


# ---------------------------------------------------------------------------------------------------- the field
SIGMA_CASES = [  # (altitude above ground m, severity, mean wind NED)
    (ALT_HIGH_M, 'light', (0.0, 0.0, 0.0)),
    (ALT_HIGH_M, 'moderate', (0.0, 0.0, 0.0)),
    (ALT_HIGH_M, 'severe', (0.0, 0.0, 0.0)),
    (1500.0 * FT_M, 'light', (0.0, 0.0, 0.0)),           # transition
    (500.0 * FT_M, 'moderate', (0.0, 12.0, 0.0)),         # low altitude, wind to the east: u along east
    (100.0 * FT_M, 'severe', (-8.0, -8.0, 0.0)),          # low altitude, wind to the south-west
]


def _record(alt, severity, wind, seed=7, n=20000):
    """n samples along the mean wind's horizontal direction (north if calm), dx = the longest scale length apart
    (nearly independent samples: the variance estimate's error is smallest per evaluated point); returns the
    velocities along (longitudinal, lateral horizontal, down), the parameters and dx."""
    f = _field(severity, seed, wind)
    p = f.parameters(alt)
    dx = float(max(p.L_u_m, p.L_w_m))
    psi = f.axes_heading_rad
    along = np.array([math.cos(psi), math.sin(psi), 0.0])
    across = np.array([-math.sin(psi), math.cos(psi), 0.0])
    d = np.arange(n)[:, None] * dx * along
    v = f.velocity_ltp_mps(0.0, d, np.full(n, alt))
    return np.stack((v @ along, v @ across, v[:, 2]), axis=1), p, dx


@pytest.mark.parametrize('alt,severity,wind', SIGMA_CASES)
def test_field_sigma_along_a_line(alt, severity, wind):
    """The RMS of u, v, w along a line (in the turbulence axes: u along the mean wind) equals the standard's
    sigma within Z_MAX standard deviations of a record of that length."""
    v, p, dx = _record(alt, severity, wind)
    n = v.shape[0]
    rms = np.sqrt(np.mean(v**2, axis=0))
    for i, (sig, L, rho) in enumerate(((p.sigma_u_mps, p.L_u_m, correlation_longitudinal),
                                       (p.sigma_v_mps, p.L_v_m, correlation_lateral),
                                       (p.sigma_w_mps, p.L_w_m, correlation_lateral))):
        tol = Z_MAX * 0.5 * _rel_sd_variance(n, dx, lambda r: rho(r, float(L)))
        print(f'\nsigma {"uvw"[i]} at {alt:.0f} m {severity}: {rms[i]:.4f} m/s vs {float(sig):.4f} '
              f'({rms[i] / float(sig) - 1.0:+.4f}, tol {tol:.4f})', end='')
        assert abs(rms[i] / float(sig) - 1.0) <= tol, (i, rms[i], float(sig), tol)


def test_intensity_does_not_scatter_from_seed_to_seed():
    """The seed-to-seed scatter of a record's RMS is no more than the record's own sampling error (the
    Gaussian-record value above): the intensity is exact in each realization, not only in the ensemble.
    40 seeds x 5000 samples L apart; the sample standard deviation of 40 values is itself uncertain by
    1/sqrt(2 x 39) = 11 %, hence the factor 1 + Z_MAX x 0.113. (Random mode amplitudes or polarizations would
    add a seed-to-seed intensity scatter of order 1/sqrt(number of energetic modes), several per cent.)"""
    n, n_seeds = 5000, 40
    L = L_HIGH_M
    d = _line(n, L)
    alt = np.full(n, ALT_HIGH_M)
    sig = float(dryden_parameters(ALT_HIGH_M, 1e-3, 1.0).sigma_u_mps)
    err = np.array([np.sqrt(np.mean(_field('moderate', seed=300 + s).continuous_ltp_mps(0.0, d, alt)**2, axis=0))
                    / sig - 1.0 for s in range(n_seeds)])
    predicted = [0.5 * _rel_sd_variance(n, L, lambda r: rho(r, L))
                 for rho in (correlation_longitudinal, correlation_lateral, correlation_lateral)]
    spread = err.std(axis=0, ddof=1)
    print(f'\nintensity scatter over {n_seeds} seeds (u, v, w): {np.round(spread, 4)}; Gaussian-record sd '
          f'{np.round(predicted, 4)}; mean error {np.round(err.mean(axis=0), 4)}')
    assert np.all(spread <= np.array(predicted) * (1.0 + Z_MAX / math.sqrt(2.0 * (n_seeds - 1))))


def test_components_uncorrelated_along_a_line():
    """Cross-correlations u-v, u-w, v-w along the line vanish (isotropy), within Z_MAX standard deviations of
    the sample cross-covariance of independent records: Var = (1/n^2) sum_ij rho_a rho_b."""
    v, p, dx = _record(ALT_HIGH_M, 'moderate', (0.0, 0.0, 0.0))
    n = v.shape[0]
    L = float(p.L_u_m)
    k = np.arange(1, n) * dx
    for a, b, ra, rb in ((0, 1, correlation_longitudinal, correlation_lateral),
                         (0, 2, correlation_longitudinal, correlation_lateral),
                         (1, 2, correlation_lateral, correlation_lateral)):
        sd = math.sqrt((n + 2.0 * np.sum((n - np.arange(1, n)) * ra(k, L) * rb(k, L))) / n**2)
        rho = np.mean(v[:, a] * v[:, b]) / float(p.sigma_u_mps)**2
        print(f'\nrho_{"uvw"[a]}{"uvw"[b]} = {rho:+.4f} (tol {Z_MAX * sd:.4f})', end='')
        assert abs(rho) <= Z_MAX * sd, (a, b, rho, sd)


@pytest.mark.parametrize('n_modes,n', [(30, 8000), (192, 8000), (3000, 2000)])
def test_point_variance_exact_for_any_mode_count(n_modes, n):
    """Every realization has variance sigma^2 in each component and no cross-covariance at a point (the
    shells' polarizations sum to the identity): the one-point statistics of n independent random points
    (a 1e7 m box, >> the longest wavelength 67 km) within Z_MAX of a sample of that size."""
    f = _field('severe', seed=11, n_modes=n_modes)
    d = np.random.default_rng(5).uniform(-5e6, 5e6, (n, 3))
    v = f.continuous_ltp_mps(0.0, d, np.full(n, ALT_HIGH_M))
    sig = float(f.parameters(ALT_HIGH_M).sigma_u_mps)
    m4 = np.mean(v**4, axis=0) / sig**4                     # Var(s^2)/sigma^4 = (m4 - 1)/n for independent samples
    tol = Z_MAX * 0.5 * np.sqrt((m4 - 1.0) / n)
    assert np.all(np.abs(np.sqrt(np.mean(v**2, axis=0)) / sig - 1.0) <= tol)
    for a, b in ((0, 1), (0, 2), (1, 2)):
        assert abs(np.mean(v[:, a] * v[:, b])) / sig**2 <= Z_MAX / math.sqrt(n)


# ------------------------------------------------------------------------------------------- ensemble spectra
def _expected_welch(n_seg, dx, phi, k_hi, oversample=16):
    """Expected one-sided Welch density [per cycle/m] at the segment's FFT bins of a record sampled every dx of
    a field with one-sided spectrum phi(Omega) [per rad/m] up to k_hi, for a Hann window without detrending:
    E[P(f)] = 2 / (fs sum w^2) int S_d(f') |W(f - f')|^2 df' (the window's kernel over the sampled two-sided
    spectrum S_d, whose aliasing S_d(f) = pi sum_n phi(2 pi |f + n fs|) is exact for sampled signals)."""
    fs = 1.0 / dx
    m = n_seg * oversample
    nu = np.fft.fftfreq(m, d=1.0 / fs)                       # the fine grid, step fs/m, on [-fs/2, fs/2)
    s_d = np.zeros(m)
    n_max = int(k_hi / (2.0 * np.pi * fs)) + 2
    for n in range(-n_max, n_max + 1):
        om = 2.0 * np.pi * np.abs(nu + n * fs)
        s_d += np.where(om <= k_hi, np.pi * phi(np.maximum(om, 1e-300)), 0.0)
    w = get_window('hann', n_seg)                            # the window welch uses (periodic Hann)
    kernel = np.abs(np.fft.fft(w, m))**2                     # |W(nu_k)|^2 on the same grid
    conv = np.real(np.fft.ifft(np.fft.fft(s_d) * np.fft.fft(kernel))) * (fs / m)   # circular convolution
    bins = np.arange(n_seg // 2 + 1) * oversample
    out = 2.0 / (fs * np.sum(w * w)) * conv[bins]
    out[0] /= 2.0                                            # scipy's one-sided DC (and Nyquist) bins
    out[-1] /= 2.0
    return out


def _ensemble_band_ratios(alt, severity, band_centres_radpm, n_seeds, n_pts=256, seed0=1000, truth='dryden'):
    """For each seed and octave band [Omega_c/sqrt 2, Omega_c sqrt 2]: Welch PSD (Hann, 3 half-overlapping
    segments, no detrending) of a line record (north, dx = pi/(8 Omega_c): Nyquist at 8 Omega_c) averaged over
    the band, over the estimator's expectation under the Dryden forms averaged over the same bins.
    -> (n_seeds, n_bands, 3) for u (longitudinal), v, w (lateral)."""
    cfg = TurbulenceConfig(model='dryden', severity=severity)
    p = dryden_parameters(alt, cfg.resolved_probability_of_exceedance, cfg.resolved_wind_speed_20ft_mps)
    k_hi = 2.0 * np.pi / cfg.min_wavelength_m
    if truth == 'dryden':
        models = (lambda o: psd_longitudinal(o, p.sigma_u_mps, p.L_u_m),
                  lambda o: psd_lateral(o, p.sigma_v_mps, p.L_v_m), lambda o: psd_lateral(o, p.sigma_w_mps, p.L_w_m))
    else:                   # the field's own ensemble spectrum: E(k) cut at the shells' range
        k_lo = KAPPA_MIN / L_HIGH_M
        models = (lambda o: field_psd(o, p.sigma_u_mps, p.L_u_m, k_lo, k_hi, False),
                  lambda o: field_psd(o, p.sigma_v_mps, p.L_v_m, k_lo, k_hi, True),
                  lambda o: field_psd(o, p.sigma_w_mps, p.L_w_m, k_lo, k_hi, True))
    n_seg = n_pts // 2
    bands, lines = [], []
    for om_c in band_centres_radpm:
        dx = np.pi / (8.0 * om_c)
        freq = np.fft.rfftfreq(n_seg, dx)
        sel = (2 * np.pi * freq >= om_c / math.sqrt(2.0)) & (2 * np.pi * freq <= om_c * math.sqrt(2.0))
        truth = [float(np.mean(_expected_welch(n_seg, dx, m, k_hi)[sel])) for m in models]
        bands.append((dx, sel, truth))
        lines.append(_line(n_pts, dx))
    d = np.concatenate(lines)                                # all bands in one evaluation
    alt_v = np.full(d.shape[0], alt)
    out = np.empty((n_seeds, len(bands), 3))
    for s in range(n_seeds):
        v = _field(severity, seed=seed0 + s).continuous_ltp_mps(0.0, d, alt_v)
        for j, (dx, sel, truth) in enumerate(bands):
            _, psd = welch(v[j * n_pts:(j + 1) * n_pts].T, fs=1.0 / dx, window='hann', nperseg=n_seg,
                           detrend=False, axis=-1)
            out[s, j] = [np.mean(psd[i][sel]) / truth[i] for i in range(3)]
    return out


HIGH_BANDS_KAPPA = (0.3, 1.0, 10.0, 100.0)         # Omega L


@pytest.fixture(scope='module')
def high_altitude_bands():
    return _ensemble_band_ratios(ALT_HIGH_M, 'moderate', [k / L_HIGH_M for k in HIGH_BANDS_KAPPA], n_seeds=300)


def _check_ratios(ratios, label):
    k = ratios.shape[0]
    mean = ratios.mean(axis=0)
    se = ratios.std(axis=0, ddof=1) / math.sqrt(k)
    z = (mean - 1.0) / se
    for j in range(mean.shape[0]):
        print(f'\n{label} band {j}: PSD / expected (u, v, w) = ' + ', '.join(
            f'{m:.3f}+-{e:.3f}' for m, e in zip(mean[j], se[j])) + f'  (z {np.round(z[j], 2)})', end='')
    assert np.all(se <= SE_MAX), (label, se)
    assert np.all(np.abs(z) <= Z_MAX), (label, mean, se, z)


def test_psd_follows_dryden_aloft(high_altitude_bands):
    """Welch PSD of u (longitudinal), v, w (lateral) along the flight line, ensemble over 300 seeds, in octave
    bands at Omega L = 0.3, 1, 10, 100 (the plateau, the knee, the -20 dB/decade tail): the band means equal
    the Dryden forms within Z_MAX standard errors (measured: docs/verification.md)."""
    _check_ratios(high_altitude_bands, 'aloft')


def test_psd_rolloff_is_20_db_per_decade(high_altitude_bands):
    """Between the Omega L = 10 and 100 bands Phi_u falls by the Dryden form's factor; its log slope there is
    -2 (-20 dB/decade) to within 2 % and the measured slope equals it within Z_MAX of its standard error."""
    p = dryden_parameters(ALT_HIGH_M, 1e-3, 15.0)
    lo, hi = (k / L_HIGH_M for k in (10.0, 100.0))
    truth = math.log10(float(psd_longitudinal(hi, p.sigma_u_mps, L_HIGH_M) / psd_longitudinal(lo, p.sigma_u_mps,
                                                                                               L_HIGH_M)))
    assert truth == pytest.approx(-2.0, abs=0.04)
    r = high_altitude_bands[:, 2:4, 0]                       # u in the two bands, relative to the model
    k = r.shape[0]
    m, se = r.mean(axis=0), r.std(axis=0, ddof=1) / math.sqrt(k)
    slope = truth + math.log10(m[1] / m[0])
    slope_se = math.sqrt((se[0] / m[0])**2 + (se[1] / m[1])**2) / math.log(10.0)
    print(f'\nPhi_u slope Omega L 10 -> 100: {slope:.4f} +- {slope_se:.4f} per decade (Dryden {truth:.4f})')
    assert abs(slope - truth) <= Z_MAX * slope_se, (slope, truth, slope_se)
    assert slope_se <= 0.02


def test_psd_follows_dryden_at_low_altitude():
    """At 300 ft (moderate) the components have their own scale lengths (L_w = 300 ft, L_u = L_v = 840 ft)
    and intensities; the ensemble PSD along the (calm: north) u axis follows each component's Dryden form."""
    alt = 300.0 * FT_M
    p = dryden_parameters(alt, 1e-3, 30.0 * KT_MPS)
    ratios = _ensemble_band_ratios(alt, 'moderate', [k / float(p.L_w_m) for k in (0.3, 3.0, 30.0)], n_seeds=300)
    _check_ratios(ratios, 'low altitude')


def test_psd_near_the_cutoff_follows_the_truncated_field():
    """The field holds wave numbers up to k_max = 2 pi / min_wavelength_m (pi rad/m by default). A line samples
    wave vectors at every angle, so its 1D spectrum at Omega only gets the shells k >= Omega and falls below the
    Dryden form well before k_max: at Omega = k_max/3 by (1 - 1/9)^2 = 0.79 for u and 0.93 for v, w. The ensemble
    PSD there equals the field's truncated spectrum (field_psd) within Z_MAX standard errors; docs/models.md
    states the resulting valid band (u within 5 % up to Omega = k_max/6.5)."""
    k_max = 2.0 * np.pi / TurbulenceConfig().min_wavelength_m
    om = k_max / 3.0
    p = dryden_parameters(ALT_HIGH_M, 1e-3, 1.0)
    ratio_u = field_psd(om, 1.0, L_HIGH_M, KAPPA_MIN / L_HIGH_M, k_max, False) / psd_longitudinal(om, 1.0, L_HIGH_M)
    assert ratio_u == pytest.approx((1.0 - 1.0 / 9.0)**2, abs=0.01)
    assert float(p.L_u_m) == L_HIGH_M
    _check_ratios(_ensemble_band_ratios(ALT_HIGH_M, 'moderate', [om], n_seeds=200, truth='field'), 'cutoff')


def test_spatial_correlation_is_f_along_and_g_across():
    """Two points r apart: the correlation of the velocity component along the separation is
    f(r) = exp(-r/L), of a component across it g(r) = exp(-r/L) (1 - r/(2L)) (the isotropic Dryden field,
    Pope eq. 6.45), for r/L = 0.25, 0.5, 1, 2 along north, east and down; ensemble of 100 seeds x 256 random
    point pairs, within Z_MAX standard errors."""
    lags = np.array([0.25, 0.5, 1.0, 2.0]) * L_HIGH_M
    n_pts, n_seeds = 256, 100
    rng = np.random.default_rng(3)
    base = rng.uniform(-3e6, 3e6, (n_pts, 3))
    pts = [base] + [base + lag * np.eye(3)[j] for j in range(3) for lag in lags]
    d = np.concatenate(pts)
    alt = np.full(d.shape[0], ALT_HIGH_M)
    est = np.empty((n_seeds, 3, len(lags), 3))             # seed, separation axis, lag, component
    sig2 = float(dryden_parameters(ALT_HIGH_M, 1e-3, 1.0).sigma_u_mps)**2
    for s in range(n_seeds):
        v = _field('moderate', seed=5000 + s).continuous_ltp_mps(0.0, d, alt).reshape(1 + 3 * len(lags), n_pts, 3)
        for j in range(3):
            for il in range(len(lags)):
                est[s, j, il] = np.mean(v[0] * v[1 + j * len(lags) + il], axis=0) / sig2
    mean = est.mean(axis=0)
    se = est.std(axis=0, ddof=1) / math.sqrt(n_seeds)
    assert np.all(se <= SE_MAX)
    for j in range(3):
        for i in range(3):
            truth = (correlation_longitudinal if i == j else correlation_lateral)(lags, L_HIGH_M)
            z = (mean[j, :, i] - truth) / se[j, :, i]
            print(f'\ncorrelation of {"NED"[i]} over r along {"NED"[j]} (r/L 0.25, 0.5, 1, 2): '
                  + ', '.join(f'{m:.3f}+-{e:.3f} ({t:.3f})' for m, e, t in zip(mean[j, :, i], se[j, :, i], truth)),
                  end='')
            assert np.all(np.abs(z) <= Z_MAX), (j, i, mean[j, :, i], truth, se[j, :, i])


# --------------------------------------------------------------------------------------- time, frames, altitude
def test_frozen_field_advected_with_the_mean_wind():
    """Taylor's hypothesis: u(t, r) = u(0, r - W t) (and so for the gusts)."""
    wind = (12.0, -7.0, 0.5)
    g = GustConfig(amplitude_mps=5.0, length_m=300.0, direction_ned=(0, 0, -1), penetration_ned=(1, 0, 0),
                   start_position_ned_m=(-200.0, 0.0, 0.0))
    f = TurbulenceField(TurbulenceConfig(model='dryden', severity='severe', gusts=(g,)), LAT0, LON0, 0.0, wind)
    d = np.random.default_rng(0).uniform(-2000.0, 2000.0, (50, 3))
    alt = np.concatenate((np.full(25, ALT_HIGH_M), np.full(25, 150.0)))
    t = 37.25
    a = f.velocity_ltp_mps(t, d, alt)
    b = f.velocity_ltp_mps(0.0, d - np.array(wind) * t, alt)
    np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9)
    assert np.max(np.abs(a - f.velocity_ltp_mps(0.0, d, alt))) > 0.1      # and it does move


def test_continuous_in_altitude_at_the_regime_boundaries():
    """The field is continuous through 10 ft (the clip), 1000 ft and 2000 ft (where the evaluation switches
    paths): the change across the boundary (h - e to h + e) is no larger than twice the larger change over the
    same step on either side (a jump would exceed it by orders of magnitude: e = 1 um, sigma ~ 1-7 m/s)."""
    f = _field('severe', seed=3)
    d = np.random.default_rng(1).uniform(-1000.0, 1000.0, (40, 3))
    e = 1e-6
    for h_ft in (10.0, 1000.0, 2000.0):
        h = h_ft * FT_M
        v = [f.continuous_ltp_mps(0.0, d, np.full(40, h + k * e)) for k in (-3, -1, 1, 3)]
        across = np.max(np.abs(v[2] - v[1]))
        beside = max(np.max(np.abs(v[1] - v[0])), np.max(np.abs(v[3] - v[2])))
        assert across <= 2.0 * beside + 1e-12, (h_ft, across, beside)
        assert across < 1e-4, h_ft


def test_ground_altitude_shifts_the_height_above_ground():
    """The standard's h is height above ground: ground_alt_m moves the low-altitude profile."""
    f0 = _field('moderate', seed=2)
    f1 = _field('moderate', seed=2, ground_alt_m=800.0)
    d = np.zeros((3, 3))
    np.testing.assert_array_equal(f1.continuous_ltp_mps(0.0, d, np.full(3, 900.0)),
                                  f0.continuous_ltp_mps(0.0, d, np.full(3, 100.0)))
    assert f1.parameters(900.0).L_w_m == pytest.approx(100.0)


def test_ecef_ned_and_offsets_are_consistent():
    """LTP offsets are C0 (r - r0); velocity_ned_mps at ECEF points equals velocity_ltp_mps at their offsets
    with their geodetic heights; velocity_ecef_mps is the same vector rotated by C0^T."""
    f = TurbulenceField(TurbulenceConfig(model='dryden', severity='light', seed=4), LAT0, LON0, 9000.0)
    lat = LAT0 + np.array([0.0, 1e-3, -2e-3])
    lon = LON0 + np.array([0.0, 2e-3, 1e-3])
    alt = np.array([9000.0, 9500.0, 300.0])
    r = earth.ecef_from_geodetic(lat, lon, alt)
    d = f.ltp_offsets_m(r)
    np.testing.assert_allclose(d[0], 0.0, atol=1e-8)
    v_ned = f.velocity_ned_mps(12.0, r)
    np.testing.assert_array_equal(v_ned, f.velocity_ltp_mps(12.0, d, earth.geodetic_from_ecef(r)[2]))
    c0 = earth.dcm_ned_from_ecef(LAT0, LON0)
    np.testing.assert_allclose(f.velocity_ecef_mps(12.0, r), v_ned @ c0, rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(f.velocity_ned_mps(12.0, r, alt_m=np.full(3, 400.0)),
                                  f.velocity_ltp_mps(12.0, d, np.full(3, 400.0)))


# --------------------------------------------------------------------------------------------------------- gusts
def test_one_minus_cosine_shape_peak_length_and_zero_outside():
    """v = v_m/2 (1 - cos(pi x/d_m)) for 0 <= x <= d_m (8785C discrete gust), peak v_m at x = d_m, mirrored back to 0
    at 2 d_m + hold, zero outside; hold = inf is the standard's ramp held at v_m."""
    vm, dm = 7.5, 120.0
    x = np.linspace(-100.0, 400.0, 5001)
    v = one_minus_cosine_profile(x, vm, dm)
    rise = (x >= 0) & (x <= dm)
    np.testing.assert_allclose(v[rise], vm / 2 * (1 - np.cos(np.pi * x[rise] / dm)), rtol=1e-15, atol=1e-15)
    assert one_minus_cosine_profile(np.array([dm]), vm, dm)[0] == vm
    assert v.max() == vm
    np.testing.assert_array_equal(v[(x < 0) | (x >= 2 * dm)], 0.0)
    fall = (x > dm) & (x <= 2 * dm)
    np.testing.assert_allclose(v[fall], vm / 2 * (1 - np.cos(np.pi * (2 * dm - x[fall]) / dm)), atol=1e-14)
    held = one_minus_cosine_profile(x, vm, dm, hold_m=math.inf)
    np.testing.assert_array_equal(held[x > dm], vm)
    np.testing.assert_array_equal(held[rise], v[rise])
    plateau = one_minus_cosine_profile(x, vm, dm, hold_m=50.0)
    np.testing.assert_array_equal(plateau[(x > dm) & (x <= dm + 50.0)], vm)
    np.testing.assert_array_equal(plateau[x > 2 * dm + 50.0], 0.0)
    assert plateau[np.argmin(np.abs(x - (1.5 * dm + 50.0)))] == pytest.approx(vm / 2, abs=1e-3)


def test_gust_in_the_field_direction_position_time_and_superposition():
    """A gust's velocity is along its (normalized) direction, its profile runs along the penetration axis from
    the start position at the start time, it moves with the mean wind, and gusts add."""
    wind = (20.0, 0.0, 0.0)
    g1 = GustConfig(amplitude_mps=6.0, length_m=100.0, direction_ned=(0.0, 0.0, -2.0), penetration_ned=(2.0, 0, 0),
                    start_position_ned_m=(1000.0, 50.0, 0.0), start_time_s=10.0)
    g2 = GustConfig(amplitude_mps=3.0, length_m=40.0, direction_ned=(0.0, 1.0, 0.0), penetration_ned=(0, 1.0, 0),
                    start_position_ned_m=(0.0, 0.0, 0.0), hold_m=math.inf)
    f = TurbulenceField(TurbulenceConfig(gusts=(g1, g2)), LAT0, LON0, 0.0, wind)
    x = np.array([-10.0, 0.0, 25.0, 100.0, 150.0, 200.0, 250.0])
    for t in (10.0, 13.5):
        d = np.stack((1000.0 + x + wind[0] * (t - 10.0), np.full_like(x, -5.0), np.zeros_like(x)), axis=1)
        v = f.gust_ltp_mps(t, d)
        np.testing.assert_allclose(v[:, 2], -one_minus_cosine_profile(x, 6.0, 100.0), atol=1e-12)
        np.testing.assert_array_equal(v[:, :2], 0.0)            # y = -5 m: before g2's face (x2 < 0)
    d = np.array([[1000.0, 20.0, 0.0], [1050.0, 60.0, 0.0]])
    v = f.gust_ltp_mps(10.0, d)
    np.testing.assert_allclose(v[:, 1], [one_minus_cosine_profile(np.array([20.0]), 3.0, 40.0)[0], 3.0])
    np.testing.assert_allclose(v[:, 2], -one_minus_cosine_profile(np.array([0.0, 50.0]), 6.0, 100.0))
    # the total is turbulence (none here) plus gusts; altitude does not matter for a gust
    np.testing.assert_array_equal(f.velocity_ltp_mps(10.0, d, np.array([10.0, 1e4])), v)


# -------------------------------------------------------------------------------------------------- determinism
MIXED_ALT = np.array([ALT_HIGH_M, 2000 * FT_M, 1999.9 * FT_M, 1500 * FT_M, 999.9 * FT_M, 300.0, 30.0, 1.0, -3.0,
                      20000.0, 5000.0, 150.0, 800.0, 12000.0, 3.0, 450.0, 700.0, 9000.0, 100.0, 60.0, 25000.0,
                      610.0, 305.0, 200.0, 11000.0])


def _mixed_field(seed=21):
    g = GustConfig(amplitude_mps=4.0, length_m=150.0, direction_ned=(0.3, 0.0, -1.0), penetration_ned=(1, 1, 0))
    return TurbulenceField(TurbulenceConfig(model='dryden', severity='severe', seed=seed, gusts=(g,)), LAT0, LON0,
                           0.0, (5.0, -3.0, 0.0))


def _mixed_points():
    return np.random.default_rng(9).uniform(-3000.0, 3000.0, (len(MIXED_ALT), 3))


def test_same_seed_same_field_different_seed_different_field():
    d, alt = _mixed_points(), MIXED_ALT
    a = _mixed_field(21).velocity_ltp_mps(3.0, d, alt)
    np.testing.assert_array_equal(a, _mixed_field(21).velocity_ltp_mps(3.0, d, alt))
    b = _mixed_field(22).velocity_ltp_mps(3.0, d, alt)
    assert np.median(np.abs(a - b)) > 0.2                   # severe: sigma ~ 2-7 m/s


def test_a_point_does_not_depend_on_the_other_points_of_the_call():
    """Bit for bit: all 25 points (every regime, a gust) in one call = one call per point = reversed order =
    the points repeated in a 3000-point call (several evaluation chunks)."""
    f = _mixed_field()
    d, alt = _mixed_points(), MIXED_ALT
    batch = f.velocity_ltp_mps(3.0, d, alt)
    single = np.concatenate([f.velocity_ltp_mps(3.0, d[i:i + 1], alt[i:i + 1]) for i in range(len(alt))])
    np.testing.assert_array_equal(batch, single)
    np.testing.assert_array_equal(batch[::-1], f.velocity_ltp_mps(3.0, d[::-1], alt[::-1]))
    idx = np.random.default_rng(2).integers(0, len(alt), 3000)
    np.testing.assert_array_equal(batch[idx], f.velocity_ltp_mps(3.0, d[idx], alt[idx]))


_PROBE = """
import hashlib, math, numpy as np
from iac_core.turbulence import GustConfig, TurbulenceConfig, TurbulenceField
g = GustConfig(amplitude_mps=4.0, length_m=150.0, direction_ned=(0.3, 0.0, -1.0), penetration_ned=(1, 1, 0))
f = TurbulenceField(TurbulenceConfig(model='dryden', severity='severe', seed=21, gusts=(g,)), math.radians(45.0),
                    math.radians(10.0), 0.0, (5.0, -3.0, 0.0))
d = np.random.default_rng(9).uniform(-3000.0, 3000.0, (25, 3))
alt = np.array(%s)
print(hashlib.sha256(f.velocity_ltp_mps(3.0, d, alt).tobytes()).hexdigest())
"""


def test_same_numbers_in_another_process():
    here = hashlib.sha256(_mixed_field().velocity_ltp_mps(3.0, _mixed_points(), MIXED_ALT).tobytes()).hexdigest()
    out = subprocess.run([sys.executable, '-c', _PROBE % repr(MIXED_ALT.tolist())], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.strip() == here


def test_no_turbulence_model_is_zero():
    f = TurbulenceField(TurbulenceConfig(), LAT0, LON0, 0.0)
    np.testing.assert_array_equal(f.velocity_ltp_mps(1.0, _mixed_points(), MIXED_ALT), 0.0)
    assert f.parameters(1000.0) is None


# ----------------------------------------------------------------------------------------------- configuration
def test_default_config():
    c = TurbulenceConfig()
    assert (c.model, c.seed, c.n_modes, c.min_wavelength_m, c.ground_alt_m, c.gusts, c.origin) == \
        ('none', 0, 192, 2.0, 0.0, (), None)
    assert c.resolved_probability_of_exceedance is None


BAD_CONFIGS = [
    (dict(model='karman'), 'environment.turbulence.model must be one of'),
    (dict(model='none', severity='light'), 'environment.turbulence.severity is given but'),
    (dict(model='dryden'), 'needs exactly one of'),
    (dict(model='dryden', severity='light', probability_of_exceedance=1e-2), 'needs exactly one of'),
    (dict(model='dryden', severity='extreme'), "severity must be one of ['light', 'moderate', 'severe']"),
    (dict(model='dryden', probability_of_exceedance=5e-3, wind_speed_20ft_mps=5.0),
     'probability_of_exceedance must be one of'),
    (dict(model='dryden', probability_of_exceedance=1e-4), 'needs environment.turbulence.wind_speed_20ft_mps'),
    (dict(model='dryden', severity='light', wind_speed_20ft_mps=80.0), 'wind_speed_20ft_mps must be in [0.0, 50.0]'),
    (dict(model='dryden', severity='light', wind_speed_20ft_mps=float('nan')), 'wind_speed_20ft_mps must be in'),
    (dict(seed=-1), 'seed must be an integer in [0, 2^63 - 1]'),
    (dict(seed=1.5), 'seed must be an integer'),
    (dict(seed=True), 'seed must be an integer'),
    (dict(n_modes=100), 'n_modes must be a multiple of 3 in [30, 3000]'),
    (dict(n_modes=3003), 'n_modes must be a multiple of 3 in [30, 3000]'),
    (dict(min_wavelength_m=0.01), 'min_wavelength_m must be in [0.1, 50.0]'),
    (dict(ground_alt_m=1e5), 'ground_alt_m must be in [-500.0, 9000.0]'),
    (dict(gusts=({'amplitude_mps': 1.0},)), 'gusts[0] must be a GustConfig'),
]


@pytest.mark.parametrize('kw,msg', BAD_CONFIGS)
def test_bad_config_names_the_key_and_range(kw, msg):
    with pytest.raises(ConfigError) as e:
        TurbulenceConfig(**kw)
    assert msg in str(e.value)


GOOD_GUST = dict(amplitude_mps=5.0, length_m=100.0, direction_ned=(0, 0, 1), penetration_ned=(1, 0, 0))
BAD_GUSTS = [
    (dict(amplitude_mps=0.0), 'amplitude_mps must be in (0.0, 100.0]'),
    (dict(amplitude_mps=-2.0), 'amplitude_mps must be in (0.0, 100.0]'),
    (dict(length_m=float('inf')), 'length_m must be in (0.0, 1000000.0]'),
    (dict(hold_m=-1.0), 'hold_m must be in [0.0, inf]'),
    (dict(direction_ned=(0, 0, 0)), 'direction_ned must be a non-zero vector'),
    (dict(penetration_ned=(1, 2)), 'penetration_ned must be 3 finite numbers'),
    (dict(start_position_ned_m=(0, float('nan'), 0)), 'start_position_ned_m must be 3 finite numbers'),
    (dict(start_time_s='soon'), 'start_time_s must be a number'),
]


@pytest.mark.parametrize('kw,msg', BAD_GUSTS)
def test_bad_gust_names_the_key_and_range(kw, msg):
    with pytest.raises(ConfigError) as e:
        GustConfig(**{**GOOD_GUST, **kw})
    assert msg in str(e.value)


def test_scenario_mapping():
    """The proposed scenario keys under environment.turbulence (docs/models.md) build the same config; unknown
    or missing keys are named, with the gust's index."""
    m = {'model': 'dryden', 'severity': 'severe', 'seed': 42, 'gusts': [
        {'amplitude_mps': 5.0, 'length_m': 100.0, 'direction_ned': [0, 0, -1], 'penetration_ned': [1, 0, 0],
         'start_time_s': 3.0, 'hold_m': math.inf}]}
    c = turbulence_config_from_mapping(m)
    assert c == TurbulenceConfig(model='dryden', severity='severe', seed=42, gusts=(GustConfig(
        5.0, 100.0, (0, 0, -1), (1, 0, 0), start_time_s=3.0, hold_m=math.inf),))
    assert turbulence_config_from_mapping(None) == TurbulenceConfig()
    c = turbulence_config_from_mapping({'origin': {'lat_deg': 45.0, 'lon_deg': 10.0, 'alt_m': 500.0}})
    assert c.origin == (45.0, 10.0, 500.0)
    f = TurbulenceField.from_config(c, (0.1, 0.2, 0.0))
    assert f.origin == (math.radians(45.0), math.radians(10.0), 500.0)
    assert TurbulenceField.from_config(TurbulenceConfig(), (0.1, 0.2, 3.0)).origin == (0.1, 0.2, 3.0)
    for bad, msg in (({'modle': 'dryden'}, "unknown key(s) ['modle']"),
                     ({'gusts': [{'amplitude_mps': 1.0}]}, "environment.turbulence.gusts[0]: missing key(s)"),
                     ({'gusts': [{**GOOD_GUST, 'amplitude_mps': -1.0}]},
                      'environment.turbulence.gusts[0].amplitude_mps must be in'),
                     ({'gusts': {'a': 1}}, 'gusts must be a list'),
                     ({'origin': {'lat_deg': 45.0}}, 'origin must be a mapping {lat_deg, lon_deg, alt_m}'),
                     ({'origin': {'lat_deg': 95.0, 'lon_deg': 0.0, 'alt_m': 0.0}},
                      'environment.turbulence.origin.lat_deg must be in [-89.0, 89.0]'),
                     ([1, 2], 'environment.turbulence must be a mapping')):
        with pytest.raises(ConfigError) as e:
            turbulence_config_from_mapping(bad)
        assert msg in str(e.value), str(e.value)


def test_bad_evaluation_input():
    f = _field()
    with pytest.raises(ConfigError, match=r'positions must have shape \(N, 3\)'):
        f.velocity_ltp_mps(0.0, np.zeros((4, 2)), np.zeros(4))
    with pytest.raises(ConfigError, match='alt_m must be 4 finite heights'):
        f.velocity_ltp_mps(0.0, np.zeros((4, 3)), np.zeros(3))
    with pytest.raises(ConfigError, match='positions must be finite'):
        f.velocity_ltp_mps(0.0, np.full((1, 3), np.nan), np.zeros(1))
    with pytest.raises(ConfigError, match='t_s must be in'):
        f.velocity_ltp_mps(float('nan'), np.zeros((1, 3)), np.zeros(1))
