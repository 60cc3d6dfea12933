"""The per-step fast paths of the physics core agree with their second formulations.

The hot paths evaluate the same physics in a faster form (scripts/bench_core.py): the one-point expansion of
``LinearizedEnvironment`` on Python floats and the per-stage ``point_values`` used by ``dynamics``, the
float evaluator of ``ImpedanceForce``, the scalar force code of ``dynamics``, the complex-recursion EGM96 evaluator
and the batched ``Environment.sample_with_gradients``. Truths: the formulas as documented (docs/core-api.md frames;
LinearizedEnvironment docstring; Montenbruck & Gill 2000 eqs. 3.29-3.33 written as a plain scalar double loop),
evaluated independently here with numpy; "same operations in the same order" claims are checked bit for bit.
"""
import math

import numpy as np
import pytest

from iac_core import dynamics, earth
from iac_core.atmosphere import Ussa76
from iac_core.constants import EGM96_A_M, EGM96_GM_M3PS2, WGS84_A_M, WGS84_E2
from iac_core.coupling import ImpedanceForce
from iac_core.egm96 import read_coefficients
from iac_core.environment import Environment, LinearizedEnvironment
from iac_core.errors import RangeError
from iac_core.gravity import EGM96_DEG8_PATH, Egm96Gravity
from iac_core.vehicles import AircraftCommand, GliderCommand, load_vehicle

# Two evaluations of the same formula in a different operation order differ by a few ulp of the largest term;
# 1e-12 relative leaves three orders of magnitude of margin and still catches any wrong term or sign.
REL = 1e-12
LAT, LON = math.radians(45.0), math.radians(10.0)


def _env():
    return Environment(Egm96Gravity(8), Ussa76(), wind_ned_mps=(10.0, 5.0, -1.0))


def _lin(alt_m=8000.0):
    env = _env()
    r0 = earth.ecef_from_geodetic(LAT, LON, alt_m)
    s, g = env.sample_with_gradients(r0)
    return env, r0, s, g, LinearizedEnvironment(s, g, r0, env.omega_ecef_radps)


def _rel(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def test_linearized_one_point_path_equals_vectorized_path():
    """The float path for one point and the array path for many use the same operations: identical numbers."""
    _, r0, _, _, lin = _lin()
    d = np.random.default_rng(0).normal(size=(20, 3)) * 300.0
    batch = lin.sample(r0 + d)
    for i in range(d.shape[0]):
        one = lin.sample(r0 + d[i])
        for f in one.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(one, f)[0], getattr(batch, f)[i], err_msg=f)
        rho, a_s, wind, c_rows, g = lin.point_values((r0 + d[i]).tolist())
        assert rho == batch.density_kgpm3[i] and a_s == batch.speed_of_sound_mps[i]
        np.testing.assert_array_equal(g, batch.gravity_ecef_mps2[i])
        np.testing.assert_array_equal(wind, batch.wind_ecef_mps[i])
        np.testing.assert_array_equal(c_rows, batch.dcm_ned_from_ecef[i])


def test_linearized_matches_documented_formulas():
    """Second formulation: the expansion written out as in the class docstring (NED displacement, radii)."""
    _, r0, s, g, lin = _lin(12000.0)
    c = s.dcm_ned_from_ecef[0]
    lat0, h0 = s.lat_rad[0], s.alt_m[0]
    w = math.sqrt(1.0 - WGS84_E2 * math.sin(lat0) ** 2)
    rm = WGS84_A_M * (1.0 - WGS84_E2) / w**3 + h0
    rn = (WGS84_A_M / w + h0) * math.cos(lat0)
    for d in np.random.default_rng(1).normal(size=(10, 3)) * 500.0:
        out = lin.sample(r0 + d)
        dn = c @ d
        alt = h0 - dn[2]
        assert _rel(out.lat_rad, s.lat_rad + dn[0] / rm) < REL
        assert _rel(out.lon_rad, s.lon_rad + dn[1] / rn) < REL
        assert _rel(out.alt_m, alt) < REL
        assert _rel(out.gravitation_ecef_mps2[0],
                    s.gravitation_ecef_mps2[0] + g.gravitation_gradient_ecef_ps2[0] @ d) < REL
        assert _rel(out.gravity_ecef_mps2[0], s.gravity_ecef_mps2[0] + g.gravity_gradient_ecef_ps2[0] @ d) < REL
        assert _rel(out.density_kgpm3, s.density_kgpm3 + g.d_density_d_alt_kgpm4 * (alt - h0)) < REL
        assert _rel(out.pressure_Pa, s.pressure_Pa + g.d_pressure_d_alt_Papm * (alt - h0)) < REL


def test_linearized_point_values_range_error():
    _, r0, s, g, _ = _lin()
    lin = LinearizedEnvironment(s, g, r0, np.zeros(3), max_displacement_m=100.0)
    with pytest.raises(RangeError, match=r'\|r - r_ref\| = 200.0 m outside the allowed range \[0, 100.0\] m'):
        lin.point_values((r0 + np.array([0.0, 200.0, 0.0])).tolist())
    with pytest.raises(RangeError, match=r'\|r - r_ref\| = 200.0 m'):
        lin.sample(r0 + np.array([0.0, 200.0, 0.0]))


def test_impedance_float_function_equals_call():
    rng = np.random.default_rng(2)
    for _ in range(20):
        imp = ImpedanceForce(rng.normal(size=3) * 1e4, rng.normal(size=(3, 3)) * 50.0, rng.normal(size=(3, 3)) * 20.0,
                             rng.normal(size=3) * 6e6, rng.normal(size=3) * 200.0, rng.normal(size=3),
                             rng.normal(size=3) * 100.0)
        f = imp.float_function()
        x = np.concatenate((imp.r0_ecef_m + rng.normal(size=3) * 5.0, imp.v0_ecef_mps + rng.normal(size=3)))
        for tau in (0.0, 0.005, 0.01):
            assert _rel(f(tau, x.tolist()), imp(tau, x)) < REL


def _wind_frame_force_numpy(v, wind, c_ne, qs, cl, cd, cy, mu):
    """docs/core-api.md wind frame: x_w along v_air, y_w0 = unit(z_ned x x_w), z_w0 = x_w x y_w0, bank mu."""
    xw = (v - wind) / np.linalg.norm(v - wind)
    y0 = np.cross(c_ne[2], xw)
    y0 /= np.linalg.norm(y0)
    z0 = np.cross(xw, y0)
    yw = math.cos(mu) * y0 + math.sin(mu) * z0
    zw = -math.sin(mu) * y0 + math.cos(mu) * z0
    return -qs * cd * xw + qs * cy * yw - qs * cl * zw


@pytest.mark.parametrize('name', ['lv', 'cd'])
def test_glider_force_equals_numpy_formulation(name):
    veh = load_vehicle(name)
    c_ne = earth.dcm_ned_from_ecef(LAT, LON)
    rng = np.random.default_rng(3)
    for _ in range(10):
        v = c_ne.T @ (np.array([250.0, 0.0, 20.0]) + rng.normal(size=3) * 30.0)
        wind = rng.normal(size=3) * 5.0
        cmd = GliderCommand(rng.uniform(0.0, 0.15), rng.uniform(-0.5, 0.5), rng.uniform(-0.02, 0.02))
        rho, a_s = 0.5, 300.0
        f = dynamics.aero_thrust_force(v.tolist(), veh, cmd, rho, a_s, wind.tolist(), c_ne)
        vm = np.linalg.norm(v - wind)
        co = veh.aero.coefficients(cmd.alpha_rad, vm / a_s, cmd.beta_rad)
        ref = _wind_frame_force_numpy(v, wind, c_ne, 0.5 * rho * vm**2 * veh.reference_area_m2, co.CL, co.CD, co.CY,
                                      cmd.mu_rad)
        assert _rel(f, ref) < REL


def test_aircraft_force_equals_numpy_formulation():
    """docs/core-api.md body frame: C_be = C_bn(psi, theta) C_ne, alpha = atan2(w, u), beta = asin(v/V),
    F_body = C_bw [-D, Y, -L] + [T, 0, 0]."""
    veh = load_vehicle('ac')
    c_ne = earth.dcm_ned_from_ecef(LAT, LON)
    rng = np.random.default_rng(4)
    for _ in range(10):
        v = c_ne.T @ (np.array([200.0, 10.0, 5.0]) + rng.normal(size=3) * 20.0)
        wind = rng.normal(size=3) * 5.0
        cmd = AircraftCommand(rng.uniform(0, 1), rng.uniform(1, 2), rng.uniform(-1, 1), rng.uniform(-0.1, 0.1))
        rho, a_s = 0.6, 310.0
        f = dynamics.aero_thrust_force(v.tolist(), veh, cmd, rho, a_s, wind.tolist(), c_ne)
        c_be = dynamics.dcm_body_from_ned(cmd.psi_rad, cmd.theta_rad) @ c_ne
        vb = c_be @ (v - wind)
        vm = np.linalg.norm(vb)
        alpha, beta = math.atan2(vb[2], vb[0]), math.asin(vb[1] / vm)
        co = veh.aero.coefficients(alpha, vm / a_s, beta)
        qs = 0.5 * rho * vm**2 * veh.reference_area_m2
        fb = dynamics.dcm_body_from_wind(alpha, beta) @ np.array([-qs * co.CD * cmd.c_a, qs * co.CY, -qs * co.CL])
        fb[0] += cmd.throttle * veh.propulsion.max_thrust_N(rho, vm / a_s)
        assert _rel(f, c_be.T @ fb) < REL


class _SampleOnly:
    """Stand-in environment with only ``sample`` (dynamics then takes its generic per-stage path)."""

    def __init__(self, env):
        self._env = env
        self.omega_ecef_radps = env.omega_ecef_radps
        self.flat_earth_origin = None

    def sample(self, r):
        return self._env.sample(r)


@pytest.mark.parametrize('name', ['lv', 'ac'])
def test_step_with_point_values_equals_generic_sample_path(name):
    """dynamics.step through LinearizedEnvironment.point_values == through LinearizedEnvironment.sample."""
    env, r0, s, g, lin = _lin()
    veh = load_vehicle(name)
    cmd = GliderCommand(0.1, 0.2, 0.0) if name == 'lv' else AircraftCommand(0.5, 1.0, 0.05, 0.04)
    x = np.concatenate((r0, s.dcm_ned_from_ecef[0].T @ np.array([220.0, 5.0, 3.0])))
    imp = ImpedanceForce(np.array([-2e4, 1e3, -5e3]), -50.0 * np.eye(3), -20.0 * np.eye(3), r0, x[3:])
    for f_ext in (None, imp, np.array([100.0, -50.0, 30.0])):
        fast = dynamics.step(0.0, 0.02, x, veh, cmd, lin, f_ext)
        generic = dynamics.step(0.0, 0.02, x, veh, cmd, _SampleOnly(lin), f_ext)
        np.testing.assert_array_equal(fast, generic)


def _egm96_scalar_reference(r, cbar, sbar, nmax, gm=EGM96_GM_M3PS2, a=EGM96_A_M):
    """Montenbruck & Gill (2000) eqs. 3.29-3.33 with fully normalized factors, one point, plain double loops."""
    x, y, z = r
    r2 = x * x + y * y + z * z
    v = np.zeros((nmax + 2, nmax + 2))
    w = np.zeros((nmax + 2, nmax + 2))
    v[0, 0] = a / math.sqrt(r2)
    for m in range(nmax + 2):
        if m > 0:
            s = math.sqrt((2 * m + 1) / (2 * m) * (2.0 if m == 1 else 1.0))
            v[m, m] = s * (x * a / r2 * v[m - 1, m - 1] - y * a / r2 * w[m - 1, m - 1])
            w[m, m] = s * (x * a / r2 * w[m - 1, m - 1] + y * a / r2 * v[m - 1, m - 1])
        for n in range(m + 1, nmax + 2):
            an = math.sqrt((2 * n + 1) * (2 * n - 1) / ((n - m) * (n + m)))
            bn = (math.sqrt((2 * n + 1) * (n + m - 1) * (n - m - 1) / ((2 * n - 3) * (n + m) * (n - m)))
                  if n >= m + 2 else 0)
            v[n, m] = an * z * a / r2 * v[n - 1, m] - (bn * a * a / r2 * v[n - 2, m] if bn else 0.0)
            w[n, m] = an * z * a / r2 * w[n - 1, m] - (bn * a * a / r2 * w[n - 2, m] if bn else 0.0)
    ax = ay = az = 0.0
    for n in range(nmax + 1):
        for m in range(n + 1):
            c, s = cbar[n, m], sbar[n, m]
            fz = math.sqrt((2 * n + 1) * (n + m + 1) * (n - m + 1) / (2 * n + 3))
            az += fz * (-c * v[n + 1, m] - s * w[n + 1, m])
            if m == 0:
                f1 = math.sqrt((2 * n + 1) * (n + 1) * (n + 2) / (2 * (2 * n + 3)))
                ax += f1 * (-c * v[n + 1, 1])
                ay += f1 * (-c * w[n + 1, 1])
            else:
                f1 = 0.5 * math.sqrt((2 * n + 1) * (n + m + 1) * (n + m + 2) / (2 * n + 3))
                f2 = 0.5 * math.sqrt((2.0 if m == 1 else 1.0) * (2 * n + 1) * (n - m + 1) * (n - m + 2) / (2 * n + 3))
                ax += (f1 * (-c * v[n + 1, m + 1] - s * w[n + 1, m + 1])
                       + f2 * (c * v[n + 1, m - 1] + s * w[n + 1, m - 1]))
                ay += (f1 * (-c * w[n + 1, m + 1] + s * v[n + 1, m + 1])
                       + f2 * (-c * w[n + 1, m - 1] + s * v[n + 1, m - 1]))
    return gm / (a * a) * np.array([ax, ay, az])


def test_egm96_evaluator_equals_scalar_recursion_and_is_batch_independent():
    cbar, sbar = read_coefficients(EGM96_DEG8_PATH, 8)
    g = Egm96Gravity(8)
    rng = np.random.default_rng(5)
    u = rng.normal(size=(12, 3))
    pts = u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(6.36e6, 7.4e6, size=(12, 1))
    batch = g.gravitation_ecef(pts)
    for i, p in enumerate(pts):
        assert _rel(batch[i], _egm96_scalar_reference(p, cbar, sbar, 8)) < REL
        np.testing.assert_array_equal(g.gravitation_ecef(p), batch[i])     # result independent of the batch


def test_sample_with_gradients_sample_equals_sample():
    """The batched call (gravity at 7N points, atmosphere at 3N altitudes) returns exactly sample(r)."""
    env = _env()
    rng = np.random.default_rng(6)
    r = earth.ecef_from_geodetic(rng.uniform(-1.4, 1.4, 25), rng.uniform(-3, 3, 25), rng.uniform(-4e3, 300e3, 25))
    s, _ = env.sample_with_gradients(r)
    ref = env.sample(r)
    for f in s.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(s, f), getattr(ref, f), err_msg=f)
    one = env.sample(r[3])
    for f in s.__dataclass_fields__:
        np.testing.assert_array_equal(getattr(one, f)[0], getattr(ref, f)[3], err_msg=f)


def test_geodetic_one_point_path_equals_vectorized_path():
    """geodetic_from_ecef on Python floats for one point gives the array path's numbers and types."""
    rng = np.random.default_rng(7)
    r = earth.ecef_from_geodetic(rng.uniform(-1.57, 1.57, 200), rng.uniform(-3.14, 3.14, 200),
                                 rng.uniform(-5e3, 1e6, 200))
    r = np.vstack((r, [[0.0, 0.0, 6.4e6], [0.0, 0.0, -6.3e6], [6.4e6, 0.0, 0.0]]))
    batch = earth.geodetic_from_ecef(r)
    for i in range(r.shape[0]):
        one, row = earth.geodetic_from_ecef(r[i]), earth.geodetic_from_ecef(r[i:i + 1])
        for k in range(3):
            assert isinstance(one[k], np.float64) and row[k].shape == (1,)
            assert one[k] == batch[k][i] and row[k][0] == batch[k][i]
