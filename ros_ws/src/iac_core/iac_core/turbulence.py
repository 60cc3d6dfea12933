"""Atmospheric turbulence: continuous Dryden turbulence after MIL-F-8785C / MIL-HDBK-1797 and discrete
1-cosine gusts, as one seeded, deterministic velocity field of time and place.

Sources (the numbers below are copied from them; where they differ, the choice is said next to it)
-------------------------------------------------------------------------------------------------
[8785C]  MIL-F-8785C, Military Specification: Flying Qualities of Piloted Airplanes, 5 Nov 1980,
         sec. 3.7 (atmospheric disturbances): the continuous random model in its Dryden form, low-altitude
         scale lengths and intensities (Figs. 10, 11), medium/high-altitude intensities vs. probability of
         exceedance (Fig. 7), the discrete gust model. (The figure numbers are those [JSB] cites; the text of
         the standard itself was not at hand, its content is taken through [MW] and [JSB].)
[1797]   MIL-HDBK-1797, Flying Qualities of Piloted Aircraft, 19 Dec 1997 (its atmospheric disturbance models,
         as given side by side with 8785C in [MW]).
[MW]     MathWorks Aerospace Blockset, "Dryden Wind Turbulence Model (Continuous)" and "Discrete Wind Gust
         Model" block documentation: the spectra of both documents, the low-altitude formulas, the
         severity -> W20 values (15/30/45 kt) and the block's list of the seven probability-of-exceedance
         curves; the table values below are the block's lookup table (``h_vec`` / ``sigma_vec`` in code
         generated from it).
[JSB]    JSBSim, ``FGWinds.cpp`` / ``FGWinds.h`` (the "Milspec" model after Yeager, NASA CR-1998-206937):
         the same table "Figure 7 from p. 49 of MIL-F-8785C", severity index 3/4/6 = light/moderate/severe,
         W20 25/50/75 ft/s, the linear interpolation of sigma and L between 1000 and 2000 ft, the clip of the
         low-altitude formulas at 10 ft.
[Pope]   S. B. Pope, Turbulent Flows (2000), sec. 6.5: isotropic spectra, E11 and E22 from E(k) (eqs. 6.211,
         6.212), f and g (eq. 6.45).

Dryden spectra [8785C], [MW] (one-sided, spatial frequency Omega in rad/m, integral over [0, inf) = sigma^2)::

    Phi_u(Omega) = sigma_u^2 (2 L_u / pi) / (1 + (L_u Omega)^2)
    Phi_v(Omega) = sigma_v^2 (L_v / pi) (1 + 3 (L_v Omega)^2) / (1 + (L_v Omega)^2)^2        (w: same with L_w)

[1797] writes the same spectra with half the lateral/vertical scale lengths (L_v = L_u / 2 at altitude,
2 L_w = h near the ground) and Phi_v = sigma_v^2 (2 L_v / pi) (1 + 12 (L_v Omega)^2) / (1 + 4 (L_v Omega)^2)^2:
substituting L_v(1797) = L_v(8785C) / 2 gives exactly the 8785C form, so the two are one model. This module
uses the 8785C convention throughout (L_u = L_v = L_w = 1750 ft aloft).

Scale lengths and intensities (h = height above ground in ft, clipped below at 10 ft as in [JSB]):

* low altitude, h < 1000 ft [8785C Figs. 10, 11]: L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2;
  sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4 (W20 = mean wind at 20 ft;
  light 15 kt, moderate 30 kt, severe 45 kt [MW], [JSB]). The axes: u along the horizontal mean wind,
  w vertical (down), v completing the right-handed set [MW].
* medium/high altitude, h >= 2000 ft: isotropic, L_u = L_v = L_w = 1750 ft; sigma_u = sigma_v = sigma_w from
  the probability-of-exceedance table ``POE_SIGMA_FTPS`` (ft/s vs. altitude, linear interpolation in
  altitude, the 80 000 ft value held above [MW], [JSB]).
* 1000 ft <= h < 2000 ft: sigma and L linear in h between their low-altitude values at 1000 ft (there all
  sigmas equal 0.1 W20 and all L equal 1000 ft) and their high-altitude values at 2000 ft. The sources differ
  here: [JSB] interpolates sigma and L too, but weights the table value at h instead of at 2000 ft (< 1 % of
  sigma apart); [MW] interpolates the two models' output velocities instead, which a single field cannot
  (it would blend two fields). This module interpolates sigma and L between the two end values.

The spatial field and why (correlation in space and time)
---------------------------------------------------------
The standard gives spectra along one straight flight path. A simulation with several vehicles and a cable
needs one field that every point samples at the same (t, r): a random velocity field u(x) of 3D position,
frozen in the air mass and carried with the mean wind (Taylor's hypothesis, the standard's own assumption:
"frozen turbulence", valid while sigma << airspeed), so u(t, r) = u_frozen(r - W t), W = the mean wind.
Aloft the standard's turbulence is isotropic; its Dryden u and v/w spectra are exactly the longitudinal
and lateral 1D spectra of an isotropic, divergence-free field with the correlation functions
f(r) = exp(-r/L) and g(r) = f + (r/2) f' = exp(-r/L) (1 - r/(2L)) [Pope eq. 6.45], whose energy spectrum is
(from Pope eq. 6.203 applied to Phi_u)::

    E(k) = (8 / pi) sigma^2 L (k L)^4 / (1 + (k L)^2)^3,    int_0^inf E dk = 3/2 sigma^2.

The field is a sum of random Fourier modes with this spectrum (kinematic simulation, Kraichnan 1970):
``n_modes / 3`` shells of wavenumber, log-spaced between KAPPA_MIN / L_max and 2 pi / min_wavelength_m; in
each shell one random wavenumber (log-uniform inside the shell) and one uniformly random rotation (Shoemake's
quaternion) whose orthonormal columns d1, d2, d3 are the 3 wave directions; mode j of the shell points along
d_j with its velocity along d_(j+1) (perpendicular: divergence-free) and a random phase::

    u(x) = sum_shells A_s sum_j d_(j+1) cos(k_s d_j . x + phi_sj)

The three polarizations d2, d3, d1 of a shell sum to d2 d2^T + d3 d3^T + d1 d1^T = I, so every realization has
*exactly* the variance sigma^2 in each component and zero cross-covariance at a point (no seed-to-seed
scatter of the intensity); the random rotation makes the field isotropic in the ensemble, and the shell
amplitudes A_s^2 = 2 sigma^2 w_s with w_s proportional to E(k_s) k_s (the importance weight of the
log-uniform draw) normalized to sum 1 make the ensemble spectrum E(k). Cost: one cosine per mode and point.

Altitude. sigma and L change with height (below 2000 ft the scale lengths also differ per component). The
modes are fixed in *physical* wavenumber; each point weights them with the spectrum of its own altitude and
component: A_s,i(h) = sigma_i(h) sqrt(2 w_s(L_i(h))). At any one altitude the field is therefore exactly the
Dryden field of that altitude (in the ensemble), points at nearby heights share the same modes (the
vertical correlation is that of the Fourier modes, nothing is re-drawn with height), and nothing depends on
the distance from the origin. (Evaluating one unit field in coordinates scaled by L(h), x / L(h), would
shear the field: at 10 km from the origin a 1 m climb would shift the argument by 10 km x dL/dh / L^2,
decorrelating the field over a few metres of height wherever L varies.) Aloft (>= 2000 ft) the weights do
not change with height and the field is the homogeneous isotropic field scaled by sigma(h). Below 2000 ft
the per-component weights make the field anisotropic as the standard is; it is then no longer exactly
divergence-free (irrelevant to the vehicles, which only sample it).

Resolution. The shells span KAPPA_MIN / 1750 ft to k_max = 2 pi / ``min_wavelength_m`` (pi rad/m by default).
A line samples wave vectors at every angle, so the 1D spectrum at Omega only gets the shells with k >= Omega
and falls below the Dryden form near the cut, by (1 - (Omega/k_max)^2)^2 for u and
1 - 2/3 (Omega/k_max)^2 - 1/3 (Omega/k_max)^4 for v, w (``field_psd``): u is within 5 % of Dryden up to
Omega = k_max / 6.5 (a 13 m wavelength by default: 20 Hz at 260 m/s). One realization has a line spectrum
(about 0.22 n_modes lines per decade along any line); its statistics hold over seeds (docs/models.md).

Seeded and deterministic: every random number is drawn once at construction from
``numpy.random.Generator(PCG64(seed))``; evaluation is a pure elementwise function of (t, r), so the same
seed gives the same numbers bit for bit in any process, any call order, and a point's value does not depend
on which other points are in the same call (tested). (Bit-identity holds on one platform and numpy build; a
different libm or CPU may round sin/cos differently in the last bit.)

Frames: the field lives in a local tangent plane (LTP) fixed at construction at an origin (lat0, lon0,
alt0): positions are NED offsets d = C0 (r_ecef - r0_ecef), velocities are returned along the origin's NED
axes (``velocity_ltp_mps``) or in ECEF (``velocity_ecef_mps``). The altitude that selects sigma and L is the
point's own height (geodetic, or the environment's ``alt_m`` passed in), minus ``ground_alt_m``. Within
20 km of the origin the origin's NED axes and a point's local NED axes differ by < 0.2 deg.
"""
import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence, Tuple

import numpy as np

from .earth import dcm_ned_from_ecef, ecef_from_geodetic, geodetic_from_ecef
from .errors import ConfigError

# scalars or arrays of them (every function below broadcasts; annotation only)
ArrayLike = Any

FT_M = 0.3048                       # international foot, exact
KT_MPS = 1852.0 / 3600.0            # knot, exact

#: Altitude breakpoints [ft] of the medium/high-altitude intensity table [8785C Fig. 7] as digitized in
#: [MW] (``h_vec``) and [JSB] (``POE_Table``); both list the same 12 altitudes.
POE_ALTITUDES_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0,
                    75000.0, 80000.0)
#: RMS turbulence intensity sigma [ft/s] at those altitudes for the seven probability-of-exceedance curves of
#: [8785C Fig. 7]. Values: [JSB] ``FGWinds.cpp`` rows 1-7 and [MW] ``sigma_vec`` (identical, number for
#: number). Curve labels: [MW]'s parameter list (2e-1, 1e-1, 1e-2 light, 1e-3 moderate, 1e-4, 1e-5 severe,
#: 1e-6); the light/moderate/severe rows are confirmed by [JSB] (severity index 3/4/6 of 1..7).
POE_SIGMA_FTPS = {
    2e-1: (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-1: (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-2: (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    1e-3: (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    1e-4: (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),
    1e-5: (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
    1e-6: (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),
}
#: Severity keyword -> probability of exceedance of the medium/high-altitude intensity [MW], [JSB].
SEVERITY_POE = {'light': 1e-2, 'moderate': 1e-3, 'severe': 1e-5}
#: Severity keyword -> wind speed at 20 ft [kt] for the low-altitude intensity [MW], [JSB] (25/50/75 ft/s).
SEVERITY_W20_KT = {'light': 15.0, 'moderate': 30.0, 'severe': 45.0}
LOW_ALTITUDE_TOP_FT = 1000.0        # below: the low-altitude model [8785C]
HIGH_ALTITUDE_BOTTOM_FT = 2000.0    # from here: the medium/high-altitude model [8785C]
HIGH_ALTITUDE_SCALE_FT = 1750.0     # L_u = L_v = L_w aloft (8785C convention) [8785C]
LOW_ALTITUDE_MIN_FT = 10.0          # the low-altitude formulas are clipped here [JSB]; L_w = h -> 0 below

#: Lowest shell wavenumber times the largest scale length (1750 ft). The energy below is
#: C(0.05) = (8/pi) 0.05^5 / 5 = 1.6e-7 of 3/2 sigma^2; the 1D spectra's low-frequency plateau comes from all
#: shells above Omega and is unaffected.
KAPPA_MIN = 0.05
N_MODES_RANGE = (30, 3000)
MIN_WAVELENGTH_RANGE_M = (0.1, 50.0)
GROUND_ALT_RANGE_M = (-500.0, 9000.0)
W20_RANGE_MPS = (0.0, 50.0)         # 45 kt (severe) = 23 m/s; 50 m/s catches ft/s or kt entered as m/s
SEED_RANGE = (0, 2**63 - 1)
CHUNK_POINTS = 1024                 # points per block of an evaluation: the (points x modes) arrays stay in cache
MODELS = ('none', 'dryden')
_PREFIX = 'environment.turbulence'


# -------------------------------------------------------------------------------------------------------------
# The standard: intensities, scale lengths, spectra, correlation functions
# -------------------------------------------------------------------------------------------------------------
def _poe_key(probability_of_exceedance: float) -> float:
    """The table key equal to the given probability (to 1e-9 in log10), else ConfigError."""
    p = probability_of_exceedance
    if isinstance(p, (bool, np.bool_)) or not isinstance(p, (int, float, np.floating, np.integer)) \
            or not math.isfinite(float(p)) or float(p) <= 0.0:
        raise ConfigError(f'{_PREFIX}.probability_of_exceedance must be one of {sorted(POE_SIGMA_FTPS)} '
                          f'(the curves of MIL-F-8785C Fig. 7), got {p!r}')
    for key in POE_SIGMA_FTPS:
        if abs(math.log10(float(p)) - math.log10(key)) < 1e-9:
            return key
    raise ConfigError(f'{_PREFIX}.probability_of_exceedance must be one of {sorted(POE_SIGMA_FTPS)} '
                      f'(the curves of MIL-F-8785C Fig. 7), got {p!r}')


def high_altitude_sigma_mps(alt_m: ArrayLike, probability_of_exceedance: float) -> np.ndarray:
    """Medium/high-altitude intensity sigma [m/s] at altitude(s) alt_m [m] for one probability-of-exceedance
    curve of [8785C Fig. 7]: linear interpolation in altitude, end values held outside 500..80000 ft."""
    sig = POE_SIGMA_FTPS[_poe_key(probability_of_exceedance)]
    h_ft = np.asarray(alt_m, dtype=float) / FT_M
    return np.interp(h_ft, POE_ALTITUDES_FT, sig) * FT_M


@dataclass(frozen=True)
class DrydenParameters:
    """Intensities [m/s] and scale lengths [m] (8785C convention) at N heights; u, v, w in the turbulence
    axes (u along the horizontal mean wind, w down)."""
    sigma_u_mps: ArrayLike      # scalar for a scalar height
    sigma_v_mps: ArrayLike      # scalar for a scalar height
    sigma_w_mps: ArrayLike      # scalar for a scalar height
    L_u_m: ArrayLike      # scalar for a scalar height
    L_v_m: ArrayLike      # scalar for a scalar height
    L_w_m: ArrayLike      # scalar for a scalar height

    @property
    def sigma_mps(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.sigma_u_mps, self.sigma_v_mps, self.sigma_w_mps

    @property
    def L_m(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.L_u_m, self.L_v_m, self.L_w_m


def dryden_parameters(h_agl_m: ArrayLike, probability_of_exceedance: float,
                      wind_speed_20ft_mps: float) -> DrydenParameters:
    """sigma_u,v,w and L_u,v,w at heights above ground h_agl_m [m] (scalar or array) after [8785C]:
    low-altitude formulas below 1000 ft (W20 = ``wind_speed_20ft_mps``), the probability-of-exceedance table
    from 2000 ft, linear interpolation of sigma and L in between (module docstring)."""
    table = POE_SIGMA_FTPS[_poe_key(probability_of_exceedance)]
    h_ft = np.maximum(np.atleast_1d(np.asarray(h_agl_m, dtype=float)) / FT_M, LOW_ALTITUDE_MIN_FT)
    scalar = np.ndim(h_agl_m) == 0
    sig_uv = np.empty_like(h_ft)
    sig_w = np.empty_like(h_ft)
    L_uv = np.empty_like(h_ft)
    L_w = np.empty_like(h_ft)
    w20 = float(wind_speed_20ft_mps)
    low = h_ft < LOW_ALTITUDE_TOP_FT
    high = h_ft >= HIGH_ALTITUDE_BOTTOM_FT
    if low.any():           # [8785C Figs. 10, 11]
        h = h_ft[low]
        c = 0.177 + 0.000823 * h
        sig_w[low] = 0.1 * w20
        sig_uv[low] = 0.1 * w20 / c**0.4
        L_w[low] = h * FT_M
        L_uv[low] = h / c**1.2 * FT_M
    if high.any():          # [8785C Fig. 7], isotropic
        sig_w[high] = sig_uv[high] = np.interp(h_ft[high], POE_ALTITUDES_FT, table) * FT_M
        L_w[high] = L_uv[high] = HIGH_ALTITUDE_SCALE_FT * FT_M
    mid = ~(low | high)
    if mid.any():           # linear in h from the 1000 ft values (all sigma = 0.1 W20, all L = 1000 ft) to 2000 ft
        f = (h_ft[mid] - LOW_ALTITUDE_TOP_FT) / (HIGH_ALTITUDE_BOTTOM_FT - LOW_ALTITUDE_TOP_FT)
        sig_2000 = float(np.interp(HIGH_ALTITUDE_BOTTOM_FT, POE_ALTITUDES_FT, table)) * FT_M
        sig_w[mid] = sig_uv[mid] = (1.0 - f) * (0.1 * w20) + f * sig_2000
        L_w[mid] = L_uv[mid] = ((1.0 - f) * LOW_ALTITUDE_TOP_FT + f * HIGH_ALTITUDE_SCALE_FT) * FT_M
    if scalar:
        s_uv, s_w, l_uv, l_w = (np.float64(v[0]) for v in (sig_uv, sig_w, L_uv, L_w))
        return DrydenParameters(s_uv, s_uv, s_w, l_uv, l_uv, l_w)
    return DrydenParameters(sig_uv, sig_uv.copy(), sig_w, L_uv, L_uv.copy(), L_w)


def psd_longitudinal(omega_radpm: ArrayLike, sigma_mps: ArrayLike, L_m: ArrayLike) -> np.ndarray:
    """Dryden longitudinal spectrum Phi_u(Omega) = sigma^2 (2L/pi) / (1 + (L Omega)^2) [m^3/s^2 per rad/m],
    one-sided in Omega >= 0 [8785C]."""
    x = np.asarray(L_m, dtype=float) * np.asarray(omega_radpm, dtype=float)
    return np.asarray(sigma_mps, dtype=float)**2 * 2.0 * np.asarray(L_m, dtype=float) / np.pi / (1.0 + x * x)


def psd_lateral(omega_radpm: ArrayLike, sigma_mps: ArrayLike, L_m: ArrayLike) -> np.ndarray:
    """Dryden lateral/vertical spectrum Phi_v(Omega) = sigma^2 (L/pi) (1 + 3 (L Omega)^2) / (1 + (L Omega)^2)^2,
    one-sided [8785C]."""
    L = np.asarray(L_m, dtype=float)
    x2 = (L * np.asarray(omega_radpm, dtype=float))**2
    return np.asarray(sigma_mps, dtype=float)**2 * L / np.pi * (1.0 + 3.0 * x2) / (1.0 + x2)**2


def correlation_longitudinal(r_m: ArrayLike, L_m: ArrayLike) -> np.ndarray:
    """Dryden longitudinal correlation coefficient f(r) = exp(-r/L) (Fourier pair of Phi_u)."""
    return np.exp(-np.abs(np.asarray(r_m, dtype=float)) / L_m)


def correlation_lateral(r_m: ArrayLike, L_m: ArrayLike) -> np.ndarray:
    """Dryden lateral correlation coefficient g(r) = f + (r/2) f' = exp(-r/L) (1 - r/(2L)) [Pope eq. 6.45]
    (Fourier pair of Phi_v)."""
    r = np.abs(np.asarray(r_m, dtype=float))
    return np.exp(-r / L_m) * (1.0 - r / (2.0 * L_m))


def energy_spectrum(k_radpm: ArrayLike, sigma_mps: ArrayLike, L_m: ArrayLike) -> np.ndarray:
    """3D energy spectrum of the isotropic Dryden field, E(k) = (8/pi) sigma^2 L (kL)^4 / (1 + (kL)^2)^3
    (Pope eq. 6.203 applied to Phi_u); int_0^inf E dk = 3/2 sigma^2."""
    x = np.asarray(k_radpm, dtype=float) * L_m
    return 8.0 / np.pi * np.asarray(sigma_mps, dtype=float)**2 * L_m * x**4 / (1.0 + x * x)**3


def energy_spectrum_cdf(kappa: ArrayLike) -> np.ndarray:
    """int_0^kappa of the unit (sigma = L = 1) energy spectrum: (8/pi) [3/8 atan(x) - x (5x^2 + 3) / (8 (1+x^2)^2)]."""
    x = np.asarray(kappa, dtype=float)
    return 8.0 / np.pi * (0.375 * np.arctan(x) - x * (5.0 * x * x + 3.0) / (8.0 * (1.0 + x * x)**2))


def field_psd(omega_radpm: ArrayLike, sigma_mps: ArrayLike, L_m: ArrayLike, k_min_radpm: float, k_max_radpm: float,
              lateral: bool) -> np.ndarray:
    """Ensemble 1D spectrum of the Fourier-mode field along a line: the isotropic relations (Pope eqs. 6.211,
    6.212) over the energy spectrum E(k) kept only for k_min <= k <= k_max and renormalized to sigma^2 (as the
    field does). Closed form, with x = kL, a = Omega L, u = 1 + x^2 over x in [max(a, k_min L), k_max L]:
    E11 = (8/pi) sigma^2 L c [1/2 (-1/u + 1/(2u^2)) + a^2/(4u^2)], E22 the same with 1/2 and -a^2/(4u^2).
    For k_max -> inf it is Phi_u (``lateral=False``) or Phi_v; near the cut it is lower: by
    (1 - (Omega/k_max)^2)^2 for u and 1 - 2/3 (Omega/k_max)^2 - 1/3 (Omega/k_max)^4 for v, w, since a line
    samples the wave vectors at every angle (only k >= Omega reach Omega)."""
    om = np.asarray(omega_radpm, dtype=float)
    L = float(L_m)
    a = om * L
    sign = -1.0 if lateral else 1.0

    def prim(x):
        u = 1.0 + x * x
        return 0.5 * (-1.0 / u + 0.5 / (u * u)) + sign * a * a * 0.25 / (u * u)
    lo = np.maximum(a, k_min_radpm * L)
    hi = k_max_radpm * L
    val = np.where(lo < hi, prim(hi) - prim(np.minimum(lo, hi)), 0.0)
    norm = 1.5 / float(energy_spectrum_cdf(hi) - energy_spectrum_cdf(k_min_radpm * L))
    return (0.5 if lateral else 1.0) * 8.0 / np.pi * np.asarray(sigma_mps, dtype=float)**2 * L * norm * val


# -------------------------------------------------------------------------------------------------------------
# Discrete gusts
# -------------------------------------------------------------------------------------------------------------
def one_minus_cosine_profile(x_m: ArrayLike, amplitude_mps: float, length_m: float, hold_m: float = 0.0) -> np.ndarray:
    """Gust speed along the penetration coordinate x [m] [8785C discrete gust]: 0 for x < 0;
    v_m/2 (1 - cos(pi x / d_m)) for 0 <= x <= d_m (d_m = ``length_m``, the distance to the peak v_m);
    v_m for d_m < x <= d_m + hold; then the mirror image of the rise, down to 0 at x = 2 d_m + hold, and 0
    after. ``hold_m = inf`` is the standard's form (held at v_m for every x > d_m); ``hold_m = 0`` the full
    1-cosine pulse of length 2 d_m."""
    x = np.asarray(x_m, dtype=float)
    d = float(length_m)
    half = 0.5 * amplitude_mps
    rise = half * (1.0 - np.cos(np.pi / d * np.clip(x, 0.0, d)))      # 0 before the edge, v_m from x = d on
    if math.isinf(hold_m):
        return rise
    fall = half * (1.0 - np.cos(np.pi / d * np.clip(2.0 * d + hold_m - x, 0.0, d)))   # its mirror image
    return np.minimum(rise, fall)


def _vec3(name, value, nonzero=False):
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        a = None
    if a is None or a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ConfigError(f'{name} must be 3 finite numbers, got {value!r}')
    if nonzero and not np.linalg.norm(a) > 0.0:
        raise ConfigError(f'{name} must be a non-zero vector, got {value!r}')
    return tuple(float(v) for v in a)


def _number(name, value, lo=-math.inf, hi=math.inf, lo_open=False, allow_inf=False):
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ConfigError(f'{name} must be a number, got {value!r}')
    v = float(value)
    finite_ok = math.isfinite(v) or (allow_inf and v == math.inf)
    lo_ok = v > lo if lo_open else v >= lo
    if not (finite_ok and lo_ok and v <= hi):
        lb = '(' if lo_open else '['
        raise ConfigError(f'{name} must be in {lb}{lo}, {hi}], got {value!r}')
    return v


@dataclass(frozen=True)
class GustConfig:
    """One discrete 1-cosine gust [8785C], a planar gust frozen in the air mass like the turbulence.

    The gust speed is ``one_minus_cosine_profile(x)`` along the unit vector ``direction_ned`` (any direction;
    e.g. (0, 0, -1) for an up-gust), where the penetration coordinate is
    x = n . (d - start_position_ned_m - W (t - start_time_s)), n = the unit vector ``penetration_ned``, d the
    point's LTP offset, W the mean wind: at ``start_time_s`` the gust's leading face (x = 0) passes through
    ``start_position_ned_m``; a vehicle flying along +n meets the rising edge first. ``length_m`` is the
    standard's gust length d_m (distance from the edge to the peak), ``amplitude_mps`` its v_m, ``hold_m``
    the plateau (0: a full 1-cosine pulse of length 2 d_m; inf: the standard's ramp held at v_m).
    """
    amplitude_mps: float
    length_m: float
    direction_ned: Tuple[float, float, float]
    penetration_ned: Tuple[float, float, float]
    start_position_ned_m: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_time_s: float = 0.0
    hold_m: float = 0.0

    def __post_init__(self):
        p = f'{_PREFIX}.gusts[].'
        object.__setattr__(self, 'amplitude_mps', _number(p + 'amplitude_mps', self.amplitude_mps, 0.0, 100.0,
                                                          lo_open=True))
        object.__setattr__(self, 'length_m', _number(p + 'length_m', self.length_m, 0.0, 1e6, lo_open=True))
        object.__setattr__(self, 'hold_m', _number(p + 'hold_m', self.hold_m, 0.0, math.inf, allow_inf=True))
        object.__setattr__(self, 'start_time_s', _number(p + 'start_time_s', self.start_time_s))
        object.__setattr__(self, 'direction_ned', _vec3(p + 'direction_ned', self.direction_ned, nonzero=True))
        object.__setattr__(self, 'penetration_ned', _vec3(p + 'penetration_ned', self.penetration_ned,
                                                          nonzero=True))
        object.__setattr__(self, 'start_position_ned_m', _vec3(p + 'start_position_ned_m',
                                                               self.start_position_ned_m))


# -------------------------------------------------------------------------------------------------------------
# Configuration
# -------------------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TurbulenceConfig:
    """Turbulence settings, validated here once (messages name the key under ``environment.turbulence``).

    * ``model``: ``'none'`` (no continuous turbulence; gusts still apply) or ``'dryden'``.
    * ``severity``: ``'light'`` | ``'moderate'`` | ``'severe'`` (probability of exceedance 1e-2 / 1e-3 / 1e-5 and
      W20 15 / 30 / 45 kt), or instead ``probability_of_exceedance``: one of the seven curves of [8785C Fig. 7]
      (2e-1, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6; then ``wind_speed_20ft_mps`` is required).
    * ``wind_speed_20ft_mps``: W20 for the low-altitude intensity [0, 50] m/s (default: the severity's).
    * ``seed`` [0, 2^63 - 1]; ``n_modes``: Fourier modes, a multiple of 3 in [30, 3000] (shells of 3);
      ``min_wavelength_m`` [0.1, 50]: the shortest wavelength represented; ``ground_alt_m`` [-500, 9000]:
      ground height above the ellipsoid (the standard's h is height above ground).
    * ``gusts``: a tuple of :class:`GustConfig`.
    * ``origin``: (lat_deg [-89, 89], lon_deg [-180, 360], alt_m [-500, 1e6]) of the local tangent plane, or
      None: the run's default (:meth:`TurbulenceField.from_config`). Gust positions are offsets from it.
    """
    model: str = 'none'
    severity: Optional[str] = None
    probability_of_exceedance: Optional[float] = None
    wind_speed_20ft_mps: Optional[float] = None
    seed: int = 0
    n_modes: int = 192
    min_wavelength_m: float = 2.0
    ground_alt_m: float = 0.0
    gusts: Tuple[GustConfig, ...] = ()
    origin: Optional[Tuple[float, float, float]] = None

    def __post_init__(self):
        p = _PREFIX + '.'
        if self.model not in MODELS:
            raise ConfigError(f'{p}model must be one of {list(MODELS)}, got {self.model!r}')
        if self.model == 'none':
            for key in ('severity', 'probability_of_exceedance', 'wind_speed_20ft_mps'):
                if getattr(self, key) is not None:
                    raise ConfigError(f'{p}{key} is given but {p}model is \'none\' (set model: dryden)')
        else:
            if (self.severity is None) == (self.probability_of_exceedance is None):
                raise ConfigError(f'{p}model dryden needs exactly one of {p}severity '
                                  f'({sorted(SEVERITY_POE)}) and {p}probability_of_exceedance, got '
                                  f'severity={self.severity!r}, probability_of_exceedance='
                                  f'{self.probability_of_exceedance!r}')
            if self.severity is not None and self.severity not in SEVERITY_POE:
                raise ConfigError(f'{p}severity must be one of {sorted(SEVERITY_POE)}, got {self.severity!r}')
            if self.probability_of_exceedance is not None:
                object.__setattr__(self, 'probability_of_exceedance', _poe_key(self.probability_of_exceedance))
                if self.wind_speed_20ft_mps is None:
                    raise ConfigError(f'{p}probability_of_exceedance needs {p}wind_speed_20ft_mps (the wind at '
                                      f'20 ft for the low-altitude model, {list(W20_RANGE_MPS)} m/s); or give '
                                      f'{p}severity instead')
            if self.wind_speed_20ft_mps is not None:
                object.__setattr__(self, 'wind_speed_20ft_mps',
                                   _number(p + 'wind_speed_20ft_mps', self.wind_speed_20ft_mps, *W20_RANGE_MPS))
        s = self.seed
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)) \
                or not SEED_RANGE[0] <= int(s) <= SEED_RANGE[1]:
            raise ConfigError(f'{p}seed must be an integer in [0, 2^63 - 1], got {s!r}')
        object.__setattr__(self, 'seed', int(s))
        n = self.n_modes
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) \
                or not N_MODES_RANGE[0] <= int(n) <= N_MODES_RANGE[1] or int(n) % 3:
            raise ConfigError(f'{p}n_modes must be a multiple of 3 in {list(N_MODES_RANGE)} (shells of 3 '
                              f'orthogonal wave vectors), got {n!r}')
        object.__setattr__(self, 'n_modes', int(n))
        object.__setattr__(self, 'min_wavelength_m',
                           _number(p + 'min_wavelength_m', self.min_wavelength_m, *MIN_WAVELENGTH_RANGE_M))
        object.__setattr__(self, 'ground_alt_m', _number(p + 'ground_alt_m', self.ground_alt_m, *GROUND_ALT_RANGE_M))
        gusts = self.gusts
        if isinstance(gusts, (str, bytes)) or not isinstance(gusts, Sequence):
            raise ConfigError(f'{p}gusts must be a list of gusts, got {gusts!r}')
        for i, g in enumerate(gusts):
            if not isinstance(g, GustConfig):
                raise ConfigError(f'{p}gusts[{i}] must be a GustConfig, got {g!r}')
        object.__setattr__(self, 'gusts', tuple(gusts))
        if self.origin is not None:
            o = _vec3(p + 'origin', self.origin)
            lims = (('lat_deg', -89.0, 89.0), ('lon_deg', -180.0, 360.0), ('alt_m', -500.0, 1e6))
            for v, (name, lo, hi) in zip(o, lims):
                _number(f'{p}origin.{name}', v, lo, hi)
            object.__setattr__(self, 'origin', o)

    @property
    def resolved_probability_of_exceedance(self) -> Optional[float]:
        """The probability of exceedance in use (from the severity if given that way); None for model none."""
        if self.model == 'none':
            return None
        return SEVERITY_POE[self.severity] if self.severity is not None else self.probability_of_exceedance

    @property
    def resolved_wind_speed_20ft_mps(self) -> Optional[float]:
        """W20 in use [m/s] (the severity's 15/30/45 kt unless given); None for model none."""
        if self.model == 'none':
            return None
        if self.wind_speed_20ft_mps is not None:
            return self.wind_speed_20ft_mps
        assert self.severity is not None    # the config's validation: a severity when W20 is not given
        return SEVERITY_W20_KT[self.severity] * KT_MPS


_CONFIG_KEYS = ('model', 'severity', 'probability_of_exceedance', 'wind_speed_20ft_mps', 'seed', 'n_modes',
                'min_wavelength_m', 'ground_alt_m', 'gusts', 'origin')
_GUST_KEYS = ('amplitude_mps', 'length_m', 'direction_ned', 'penetration_ned', 'start_position_ned_m',
              'start_time_s', 'hold_m')
_GUST_REQUIRED = ('amplitude_mps', 'length_m', 'direction_ned', 'penetration_ned')


def turbulence_config_from_mapping(mapping: Optional[Mapping[str, Any]]) -> TurbulenceConfig:
    """TurbulenceConfig from the scenario's ``environment.turbulence`` mapping (None or {}: no turbulence).
    Unknown keys, missing gust keys and bad values raise ConfigError naming the key."""
    if mapping is None:
        return TurbulenceConfig()
    if not isinstance(mapping, Mapping):
        raise ConfigError(f'{_PREFIX} must be a mapping with keys {list(_CONFIG_KEYS)}, got {mapping!r}')
    unknown = sorted(set(mapping) - set(_CONFIG_KEYS))
    if unknown:
        raise ConfigError(f'{_PREFIX}: unknown key(s) {unknown}; allowed: {list(_CONFIG_KEYS)}')
    kw = dict(mapping)
    origin = kw.pop('origin', None)
    if origin is not None:
        if not isinstance(origin, Mapping) or sorted(origin) != ['alt_m', 'lat_deg', 'lon_deg']:
            raise ConfigError(f'{_PREFIX}.origin must be a mapping {{lat_deg, lon_deg, alt_m}}, got {origin!r}')
        kw['origin'] = (origin['lat_deg'], origin['lon_deg'], origin['alt_m'])
    gusts = kw.pop('gusts', ()) or ()
    if isinstance(gusts, (str, bytes, Mapping)) or not isinstance(gusts, Sequence):
        raise ConfigError(f'{_PREFIX}.gusts must be a list of mappings, got {gusts!r}')
    out = []
    for i, g in enumerate(gusts):
        where = f'{_PREFIX}.gusts[{i}]'
        if not isinstance(g, Mapping):
            raise ConfigError(f'{where} must be a mapping with keys {list(_GUST_KEYS)}, got {g!r}')
        bad = sorted(set(g) - set(_GUST_KEYS))
        if bad:
            raise ConfigError(f'{where}: unknown key(s) {bad}; allowed: {list(_GUST_KEYS)}')
        missing = [k for k in _GUST_REQUIRED if k not in g]
        if missing:
            raise ConfigError(f'{where}: missing key(s) {missing} (required: {list(_GUST_REQUIRED)})')
        try:
            out.append(GustConfig(**g))
        except ConfigError as e:                   # name the gust's index in the message
            raise ConfigError(str(e).replace(f'{_PREFIX}.gusts[].', f'{where}.')) from None
    return TurbulenceConfig(gusts=tuple(out), **kw)


# -------------------------------------------------------------------------------------------------------------
# The field
# -------------------------------------------------------------------------------------------------------------
def _random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """n uniformly distributed rotation matrices (n, 3, 3) from unit quaternions of 4 normal deviates (Shoemake
    1992: a normalized 4D Gaussian is uniform on S^3, and S^3 -> SO(3) preserves the uniform measure)."""
    q = rng.standard_normal((n, 4))
    q /= np.sqrt(np.sum(q * q, axis=1))[:, None]
    w, x, y, z = q.T
    return np.stack((
        np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)), axis=-1),
        np.stack((2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)), axis=-1),
        np.stack((2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)), axis=-1)), axis=1)


def _shell_weights(k_radpm: np.ndarray, L_m: ArrayLike) -> np.ndarray:
    """Normalized shell weights w_s(L) proportional to E(k_s) k_s (log-uniform importance weight), for one L
    (-> (S,)) or per point (L (P,) -> (P, S)); rows sum to 1."""
    kappa = np.multiply.outer(np.asarray(L_m, dtype=float), k_radpm)
    k2 = kappa * kappa
    q = k2 * k2 * kappa / ((1.0 + k2) * (1.0 + k2) * (1.0 + k2))
    return q / np.sum(q, axis=-1, keepdims=True)


def _rotate(c: np.ndarray, v: np.ndarray) -> np.ndarray:
    """c (3, 3) times each row of v (P, 3) (einsum without BLAS: the same operations for any P)."""
    return np.einsum('ij,pj->pi', c, v)


class TurbulenceField:
    """The disturbance velocity field (Dryden turbulence + gusts) of one run, a pure function of (t, r).

    ``TurbulenceField(config, origin_lat_rad, origin_lon_rad, origin_alt_m, mean_wind_ned_mps)``: the local
    tangent plane is fixed at the origin; ``mean_wind_ned_mps`` (the environment's constant wind, along the
    origin's NED axes) advects the frozen field and sets the low-altitude turbulence axes (u along its
    horizontal direction; north when it is calm).

    * ``velocity_ltp_mps(t_s, d_ned_m, alt_m)``: at LTP offsets d (N, 3) with heights alt_m (N,) [m above the
      ellipsoid] -> (N, 3) along the origin's NED axes;
    * ``velocity_ned_mps(t_s, r_ecef_m, alt_m=None)``: the same at ECEF positions (alt: geodetic height unless
      given, e.g. the environment's ``EnvSample.alt_m``);
    * ``velocity_ecef_mps(...)``: the same rotated to ECEF (what the environment adds to ``wind_ecef_mps``).
    """

    def __init__(self, config: TurbulenceConfig, origin_lat_rad: float, origin_lon_rad: float,
                 origin_alt_m: float, mean_wind_ned_mps: ArrayLike = (0.0, 0.0, 0.0)):
        if not isinstance(config, TurbulenceConfig):
            raise ConfigError(f'TurbulenceField needs a TurbulenceConfig, got {config!r}')
        lat0 = _number('TurbulenceField origin_lat_rad', origin_lat_rad, -math.pi / 2, math.pi / 2)
        lon0 = _number('TurbulenceField origin_lon_rad', origin_lon_rad, -2 * math.pi, 2 * math.pi)
        h0 = _number('TurbulenceField origin_alt_m', origin_alt_m, -1e4, 1e6)
        self.config = config
        self.origin = (lat0, lon0, h0)
        self.r0_ecef_m = np.asarray(ecef_from_geodetic(lat0, lon0, h0), dtype=float)
        self.dcm_ltp_from_ecef = np.asarray(dcm_ned_from_ecef(lat0, lon0), dtype=float)
        self.mean_wind_ned_mps = np.array(_vec3('environment.wind_ned_mps', mean_wind_ned_mps))
        wn, we = self.mean_wind_ned_mps[:2]
        self.axes_heading_rad = math.atan2(we, wn) if (wn != 0.0 or we != 0.0) else 0.0
        self._cpsi, self._spsi = math.cos(self.axes_heading_rad), math.sin(self.axes_heading_rad)
        self.probability_of_exceedance = config.resolved_probability_of_exceedance
        self.wind_speed_20ft_mps = config.resolved_wind_speed_20ft_mps
        self._gusts = [(np.asarray(g.direction_ned) / np.linalg.norm(g.direction_ned),
                        np.asarray(g.penetration_ned) / np.linalg.norm(g.penetration_ned),
                        np.asarray(g.start_position_ned_m), g) for g in config.gusts]
        if config.model == 'dryden':
            self._build_modes()

    @classmethod
    def from_config(cls, config: TurbulenceConfig, default_origin: Tuple[float, float, float],
                    mean_wind_ned_mps: ArrayLike = (0.0, 0.0, 0.0)) -> 'TurbulenceField':
        """The run's field: the tangent plane at ``config.origin`` (degrees) if given, else at
        ``default_origin`` = (lat_rad, lon_rad, alt_m) (e.g. the flat-Earth origin or a vehicle's start)."""
        if config.origin is not None:
            lat_deg, lon_deg, alt = config.origin
            return cls(config, math.radians(lat_deg), math.radians(lon_deg), alt, mean_wind_ned_mps)
        lat, lon, alt = default_origin
        return cls(config, lat, lon, alt, mean_wind_ned_mps)

    def _build_modes(self):
        """Draw the modes (the only random numbers; fixed order: wavenumbers, rotations, phases)."""
        cfg = self.config
        n_shells = cfg.n_modes // 3
        rng = np.random.Generator(np.random.PCG64(cfg.seed))
        k_lo = KAPPA_MIN / (HIGH_ALTITUDE_SCALE_FT * FT_M)
        k_hi = 2.0 * math.pi / cfg.min_wavelength_m
        edges = np.exp(np.linspace(math.log(k_lo), math.log(k_hi), n_shells + 1))
        self.k_shell_radpm = edges[:-1] * np.exp(rng.random(n_shells) * np.log(edges[1:] / edges[:-1]))
        rot = _random_rotations(rng, n_shells)                       # columns d1, d2, d3
        phases = rng.random(cfg.n_modes) * (2.0 * math.pi)
        d = np.transpose(rot, (0, 2, 1))                              # d[s, j] = column j of shell s
        waves = (self.k_shell_radpm[:, None, None] * d).reshape(-1, 3)  # mode m = 3 s + j along d_j
        pol_ned = d[:, [1, 2, 0], :].reshape(-1, 3)                   # velocity along d_(j+1)
        c, s = self._cpsi, self._spsi                                 # NED -> turbulence axes (yaw by psi)
        pol_axes = np.stack((c * pol_ned[:, 0] + s * pol_ned[:, 1], -s * pol_ned[:, 0] + c * pol_ned[:, 1],
                             pol_ned[:, 2]), axis=1)
        self._waves = np.ascontiguousarray(waves.T)                   # (3, M) wave vectors k_m along NED
        self._phase = phases
        self._pol_axes = np.ascontiguousarray(pol_axes.T)            # (3, M): u, v, w components of p_m
        # aloft all three components share sigma and L = 1750 ft: NED coefficients a_m p_m (3, M), built once
        a_hi = np.repeat(np.sqrt(2.0 * _shell_weights(self.k_shell_radpm, HIGH_ALTITUDE_SCALE_FT * FT_M)), 3)
        self._coef_high_ned = np.ascontiguousarray((a_hi[:, None] * pol_ned).T)
        self._sigma_table_ftps = np.asarray(POE_SIGMA_FTPS[self.probability_of_exceedance])

    # ---------------------------------------------------------------------------------------------------------
    def parameters(self, alt_m: ArrayLike) -> Optional[DrydenParameters]:
        """Dryden intensities and scale lengths at heights alt_m [m above the ellipsoid] (None for model none)."""
        if self.config.model == 'none':
            return None
        assert self.probability_of_exceedance is not None and self.wind_speed_20ft_mps is not None
        return dryden_parameters(np.asarray(alt_m, dtype=float) - self.config.ground_alt_m,
                                 self.probability_of_exceedance, self.wind_speed_20ft_mps)

    def continuous_ltp_mps(self, t_s: float, d_ned_m: ArrayLike, alt_m: ArrayLike) -> np.ndarray:
        """Dryden turbulence (no gusts) at LTP offsets d (N, 3) and heights alt_m (N,) -> (N, 3) NED [m/s]."""
        d, alt, t = self._inputs(t_s, d_ned_m, alt_m)
        return self._continuous(t, d, alt)

    def gust_ltp_mps(self, t_s: float, d_ned_m: ArrayLike) -> np.ndarray:
        """Sum of the discrete gusts at LTP offsets d (N, 3) -> (N, 3) NED [m/s]."""
        d, _, t = self._inputs(t_s, d_ned_m, None)
        return self._gust(t, d)

    def velocity_ltp_mps(self, t_s: float, d_ned_m: ArrayLike, alt_m: ArrayLike) -> np.ndarray:
        """Turbulence + gusts at LTP offsets d (N, 3) [m] and heights alt_m (N,) [m above the ellipsoid]
        -> (N, 3) along the origin's NED axes [m/s]."""
        d, alt, t = self._inputs(t_s, d_ned_m, alt_m)
        v = self._continuous(t, d, alt)
        return v + self._gust(t, d) if self._gusts else v

    def ltp_offsets_m(self, r_ecef_m: ArrayLike) -> np.ndarray:
        """ECEF positions (N, 3) -> LTP offsets d = C0 (r - r0) (N, 3)."""
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        return _rotate(self.dcm_ltp_from_ecef, r - self.r0_ecef_m)

    def velocity_ned_mps(self, t_s: float, r_ecef_m: ArrayLike, alt_m: Optional[ArrayLike] = None) -> np.ndarray:
        """Turbulence + gusts at ECEF positions r (N, 3) -> (N, 3) along the origin's NED (LTP) axes [m/s].
        alt_m (N,): the heights to use (default: the geodetic heights of r)."""
        r = np.atleast_2d(np.asarray(r_ecef_m, dtype=float))
        if alt_m is None:
            alt_m = np.atleast_1d(geodetic_from_ecef(r)[2])
        return self.velocity_ltp_mps(t_s, self.ltp_offsets_m(r), alt_m)

    def velocity_ecef_mps(self, t_s: float, r_ecef_m: ArrayLike, alt_m: Optional[ArrayLike] = None) -> np.ndarray:
        """As ``velocity_ned_mps``, rotated to ECEF (N, 3) [m/s]."""
        return _rotate(self.dcm_ltp_from_ecef.T, self.velocity_ned_mps(t_s, r_ecef_m, alt_m))

    # ---------------------------------------------------------------------------------------------------------
    def _inputs(self, t_s, d_ned_m, alt_m):
        t = _number('turbulence: t_s', t_s)
        d = np.atleast_2d(np.asarray(d_ned_m, dtype=float))
        if d.ndim != 2 or d.shape[1] != 3:
            raise ConfigError(f'turbulence: positions must have shape (N, 3), got {np.shape(d_ned_m)}')
        if not np.all(np.isfinite(d)):
            raise ConfigError('turbulence: positions must be finite')
        if alt_m is None:
            return d, None, t
        alt = np.atleast_1d(np.asarray(alt_m, dtype=float))
        if alt.shape != (d.shape[0],) or not np.all(np.isfinite(alt)):
            raise ConfigError(f'turbulence: alt_m must be {d.shape[0]} finite heights, got shape {alt.shape}')
        return d, alt, t

    def _continuous(self, t, d, alt):
        n = d.shape[0]
        if self.config.model == 'none':
            return np.zeros((n, 3))
        if n > CHUNK_POINTS:    # bounded temporaries (N x n_modes); rows are independent, so chunks change nothing
            return np.concatenate([self._continuous(t, d[i:i + CHUNK_POINTS], alt[i:i + CHUNK_POINTS])
                                   for i in range(0, n, CHUNK_POINTS)])
        x = d - self.mean_wind_ned_mps * t                        # frozen field advected with the mean wind
        theta = np.einsum('pj,jm->pm', x, self._waves)            # k_m . x (einsum without BLAS: fixed order per
        theta += self._phase                                      # point, whatever the batch; tested)
        c = np.cos(theta, out=theta)                              # (N, M)
        h_ft = (alt - self.config.ground_alt_m) / FT_M
        high = h_ft >= HIGH_ALTITUDE_BOTTOM_FT
        # Every point takes the path of its own regime, so its value never depends on the other points. Aloft all
        # components share sigma and L = 1750 ft: NED coefficients a_m p_m, built once.
        if high.all():
            sig = np.interp(h_ft, POE_ALTITUDES_FT, self._sigma_table_ftps) * FT_M
            return np.einsum('pm,im->pi', c, self._coef_high_ned) * sig[:, None]
        out = None
        if high.any():
            out = np.empty((n, 3))
            sig = np.interp(h_ft[high], POE_ALTITUDES_FT, self._sigma_table_ftps) * FT_M
            out[high] = np.einsum('pm,im->pi', c[high], self._coef_high_ned) * sig[:, None]
            lo = ~high
            c, h_ft = c[lo], h_ft[lo]
        # below 2000 ft: each point weights the shells with its own L_i(h), per component
        par = dryden_parameters(h_ft * FT_M, self.probability_of_exceedance, self.wind_speed_20ft_mps)
        a_uv = np.sqrt(2.0 * _shell_weights(self.k_shell_radpm, par.L_u_m))         # L_v = L_u
        a_w = np.sqrt(2.0 * _shell_weights(self.k_shell_radpm, par.L_w_m))
        amp = np.repeat(np.stack((a_uv, a_uv, a_w), axis=1), 3, axis=2) * self._pol_axes   # (N_lo, 3, M)
        sig = np.stack(par.sigma_mps, axis=1)
        ax = np.einsum('pm,pim->pi', c, amp) * sig                                     # turbulence axes u, v, w
        cp, sp = self._cpsi, self._spsi                                                # -> NED
        v_lo = np.stack((cp * ax[:, 0] - sp * ax[:, 1], sp * ax[:, 0] + cp * ax[:, 1], ax[:, 2]), axis=1)
        if out is None:
            return v_lo
        out[lo] = v_lo
        return out

    def _gust(self, t, d):
        v = np.zeros((d.shape[0], 3))
        for e, nrm, p0, g in self._gusts:
            face = p0 + self.mean_wind_ned_mps * (t - g.start_time_s)    # the leading face moves with the air
            x = np.sum((d - face) * nrm, axis=1)
            v += one_minus_cosine_profile(x, g.amplitude_mps, g.length_m, g.hold_m)[:, None] * e
        return v
