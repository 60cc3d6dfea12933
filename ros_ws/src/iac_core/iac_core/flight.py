"""Flight quantities of a point moving in the environment: geodetic position, NED velocity, flight-path angles,
airspeed, Mach number and dynamic pressure (pure functions, SI, frames in the names).

``vehicle_outputs`` (``iac_core.dynamics``) computes these for a vehicle with its aerodynamics; this module gives
the same kinematic quantities for a body without a model (a prescribed vehicle) from one ``env.sample``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .earth import flight_path_angles, geocentric_from_ecef

__all__ = ['KinematicFlight', 'kinematic_flight', 'mach_number', 'dynamic_pressure_Pa']


def mach_number(airspeed_mps: float, speed_of_sound_mps: float) -> float:
    return airspeed_mps / speed_of_sound_mps


def dynamic_pressure_Pa(density_kgpm3: float, airspeed_mps: float) -> float:
    return 0.5 * density_kgpm3 * airspeed_mps * airspeed_mps


@dataclass(frozen=True)
class KinematicFlight:
    lat_geodetic_rad: float
    lon_rad: float
    alt_m: float                    # above the WGS84 ellipsoid (flat Earth: above the origin's plane)
    lat_geocentric_rad: float
    radius_geocentric_m: float
    v_ned_mps: np.ndarray           # ground velocity in the local NED frame
    gamma_rad: float                # flight-path angle of the ground velocity
    chi_rad: float                  # azimuth of the ground velocity
    airspeed_mps: float
    mach: float
    dynamic_pressure_Pa: float


def kinematic_flight(x: np.ndarray, env: Any) -> KinematicFlight:
    """The flight quantities of a state x = [r_ecef_m, v_ecef_mps] in ``env`` (one ``env.sample``)."""
    x = np.asarray(x, dtype=float)
    es = env.sample(x[:3])
    v_ned = es.dcm_ned_from_ecef[0] @ x[3:]
    gamma, chi = flight_path_angles(v_ned)
    lat_gc, _, rad = geocentric_from_ecef(x[:3])
    va = float(np.linalg.norm(x[3:] - es.wind_ecef_mps[0]))
    return KinematicFlight(float(es.lat_rad[0]), float(es.lon_rad[0]), float(es.alt_m[0]), float(lat_gc), float(rad),
                           v_ned, float(gamma), float(chi), va, mach_number(va, float(es.speed_of_sound_mps[0])),
                           dynamic_pressure_Pa(float(es.density_kgpm3[0]), va))
