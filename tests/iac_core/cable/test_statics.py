"""Towed-cable statics (cable/statics.py) against closed forms: the weightless normal-drag towed cable
(shared/reference/README.md sec. 3), the elastic catenary without drag (Irvine, *Cable Structures* 1981,
ch. 1) and the hanging cable's stretch 0.02540 m (README sec. 3)."""
import math

import numpy as np
import pytest

from iac_core.cable import towed_equilibrium
from iac_core.cable.base import CableParams

G0 = 9.80665
RHO, V, D = 0.311937, 260.0, 0.0164
MU = 500.0 / 300.0
WEIGHTLESS = CableParams(density_kgpm3=4.0 * MU / (math.pi * D**2), cd_normal=1.2, cd_tangential=0.0)


def test_weightless_towed_cable_closed_form():
    """README sec. 3: T = 5172.30 N everywhere, 3.6188 deg at the aircraft, 14.8304 deg at the device, device
    297.543 m behind and 35.292 m below; and the shape x(s), z(s) from d(cot phi)/ds = -K (printed digits)."""
    eq = towed_equilibrium(V, RHO, 5000.0, 1323.90, WEIGHTLESS, gravity_mps2=0.0, extensible=False, n=61)
    assert eq.tension_aircraft_N == pytest.approx(5172.30, abs=0.005)
    assert np.ptp(eq.tension_N) < 1e-6 * 5172.30            # constant tension (normal load only)
    assert math.degrees(eq.angle_aircraft_rad) == pytest.approx(3.6188, abs=5e-5)
    assert math.degrees(eq.angle_device_rad) == pytest.approx(14.8304, abs=5e-5)
    assert eq.device_behind_m == pytest.approx(297.543, abs=5e-4)
    assert eq.device_below_m == pytest.approx(35.292, abs=5e-4)
    # shape: u = cot(angle) decreases linearly from the aircraft, x = (sqrt(1+u0^2) - sqrt(1+u^2)) / K, ...
    k = 0.5 * RHO * V**2 * D * 1.2 / eq.tension_aircraft_N
    u0 = 1.0 / math.tan(eq.angle_aircraft_rad)
    u = u0 - k * eq.s_m
    x = (np.sqrt(1 + u0**2) - np.sqrt(1 + u**2)) / k
    z = (math.asinh(u0) - np.arcsinh(u)) / k
    # the integration's own accuracy (rtol 1e-10) is far below 1e-6 m
    assert np.allclose(eq.x_behind_m, x, rtol=0, atol=1e-6)
    assert np.allclose(eq.z_below_m, z, rtol=0, atol=1e-6)


def test_elastic_catenary_without_drag():
    """No air (rho = 0), a horizontal device pull H and weight W: horizontal tension constant, vertical
    V(s) = W + w s; x = H/w (asinh(V_L/H) - asinh(W/H)) (1 + H/EA terms), z likewise (Irvine 1981, eq. 1.25)."""
    params = CableParams()
    h, w_dev = 3000.0, 1323.90
    eq = towed_equilibrium(V, 0.0, h, w_dev, params, gravity_mps2=G0, extensible=True)
    w = MU * G0
    L, ea = params.length_m, params.ea_N
    vl = w_dev + w * L
    x = h / w * (math.asinh(vl / h) - math.asinh(w_dev / h)) + h * L / ea
    z = h / w * (math.sqrt(1 + (vl / h) ** 2) - math.sqrt(1 + (w_dev / h) ** 2)) + (vl**2 - w_dev**2) / (2 * w * ea)
    assert eq.device_behind_m == pytest.approx(x, rel=1e-9)
    assert eq.device_below_m == pytest.approx(z, rel=1e-9)
    assert eq.tension_aircraft_N == pytest.approx(math.hypot(h, vl), rel=1e-10)
    assert eq.tension_device_N == pytest.approx(math.hypot(h, w_dev), rel=1e-12)


def test_hanging_cable_stretch():
    """Hanging 300 m / 500 kg cable with the 135 kg CD (vertical, no air): stretch 0.02540 m (README sec. 3;
    4 printed digits)."""
    params = CableParams()
    assert params.ea_N == pytest.approx(4.459e7, rel=1e-3)
    eq = towed_equilibrium(0.0, 0.0, 0.0, 135.0 * G0, params, gravity_mps2=G0)
    assert eq.device_behind_m == pytest.approx(0.0, abs=1e-9)
    assert eq.device_below_m - params.length_m == pytest.approx(0.02540, abs=5e-6)
    assert math.degrees(eq.angle_aircraft_rad) == pytest.approx(90.0, abs=1e-9)


def test_phi_definitions_and_defaults():
    """phi_chord = chord angle - body pitch, phi_tangent = aircraft tangent angle - body pitch; for the
    default heavy cable the chord lies between the two end tangents."""
    params = CableParams()
    pitch = math.radians(3.0)
    eq = towed_equilibrium(V, RHO, 5000.0, 1323.90, params, body_pitch_rad=pitch)
    assert eq.phi_chord_rad == pytest.approx(math.atan2(eq.device_below_m, eq.device_behind_m) - pitch, abs=1e-15)
    assert eq.phi_tangent_rad == pytest.approx(eq.angle_aircraft_rad - pitch, abs=1e-15)
    lo, hi = sorted((eq.angle_aircraft_rad, eq.angle_device_rad))
    assert lo < eq.chord_angle_rad < hi
    # the extensible cable's stretched length = L + int T / EA ds (trapezoid over 101 points)
    stretch = np.trapezoid(eq.tension_N, eq.s_m) / params.ea_N
    assert eq.stretched_length_m - params.length_m == pytest.approx(stretch, rel=1e-3)
