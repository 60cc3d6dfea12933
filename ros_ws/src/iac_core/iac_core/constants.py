"""Physical constants and ellipsoid parameters (SI).

Sources: WGS84 (NIMA TR8350.2, 3rd ed.); EGM96 native constants (Lemoine et al. 1998);
U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562). Values as quoted in shared/reference/README.md.
"""
import math

# WGS84 ellipsoid
WGS84_A_M = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_B_M = WGS84_A_M * (1.0 - WGS84_F)
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)          # 0.00669437999013
WGS84_GM_M3PS2 = 3.986004418e14                # belongs to the ellipsoid's normal gravity
OMEGA_EARTH_RADPS = 7.292115e-5                # WGS84 Earth rotation rate

# EGM96 native constants (use with the EGM96 coefficients)
EGM96_GM_M3PS2 = 3.986004415e14
EGM96_A_M = 6378136.3

# Somigliana normal gravity (WGS84)
SOMIGLIANA_GAMMA_E_MPS2 = 9.7803253359
SOMIGLIANA_K = 0.00193185265246

# Standard gravity (USSA76 g0)
G0_MPS2 = 9.80665

DEG = math.pi / 180.0

# Sim time is integer nanoseconds (the clock master's tick): t_k = k * dt_ns exactly, no float accumulation
NS_PER_S = 1_000_000_000
