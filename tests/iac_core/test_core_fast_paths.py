"""The scalar / reused-buffer fast paths of the physics core agree with their general formulations.

Second formulations: ``vehicle_outputs`` on Python floats against the same outputs written with numpy (frames as
arrays, ``earth.geocentric_from_ecef``, ``earth.flight_path_angles``, ``dynamics.euler_from_dcm_body_from_ned``,
``dynamics.transport_rate_ned``) and against the generic ``env.sample`` path; ``LinearizedEnvironment.output_values``
against ``sample``; the per-step glider lookup ``AeroTable._mach_function`` against ``AeroTable.coefficients``; the
EGM96 evaluator's kept scratch arrays against fresh evaluations (other batch sizes in between, other threads, an
uncached size); ``is_stiff`` against the Frobenius norms with numpy; ``Ussa76.sample`` of a batch against one
altitude at a time as a one-element array (the branches taken only for some batches); ``EnvSample.point`` of a
one-point record.
"Same operations in the same order" claims are checked bit for bit, reformulations to 1e-12 relative.
"""
import math
import threading

import numpy as np
import pytest

from iac_core import dynamics, earth
from iac_core.aero import AeroTable, ConstantAero
from iac_core.atmosphere import Ussa76
from iac_core.coupling import ImpedanceForce
from iac_core.environment import Environment, LinearizedEnvironment
from iac_core.errors import RangeError
from iac_core.gravity import Egm96Gravity
from iac_core.vehicles import AircraftCommand, GliderCommand, load_vehicle

# two evaluations of the same formula in a different operation order (here: numpy's BLAS products with fused
# multiply-adds against Python float sums) differ by a few ulp; 1e-12 leaves three orders of margin
REL = 1e-12
LAT, LON = math.radians(45.0), math.radians(10.0)


def _rel(a, b, scale=None):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    s = max(np.max(np.abs(b)), 1e-300) if scale is None else scale
    return float(np.max(np.abs(a - b)) / s)


def _env(wind=(10.0, 5.0, -1.0)):
    return Environment(Egm96Gravity(8), Ussa76(), wind_ned_mps=wind)


def _lin(env, r0):
    s, g = env.sample_with_gradients(r0)
    return LinearizedEnvironment(s, g, r0, env.omega_ecef_radps)


class _SampleOnly:
    """Stand-in environment with only ``sample`` (``vehicle_outputs`` then takes its generic path)."""

    def __init__(self, env):
        self._env = env
        self.omega_ecef_radps = env.omega_ecef_radps
        self.flat_earth_origin = getattr(env, 'flat_earth_origin', None)

    def sample(self, r):
        return self._env.sample(r)


def _numpy_outputs(t, x, vehicle, command, env, f_ext):
    """The outputs of docs/core-api.md written with numpy arrays (the formulation before the float rewrite)."""
    cmd, _ = vehicle.saturate_command(command)
    es = env.sample(x[:3])
    rho, a_s, wind = float(es.density_kgpm3[0]), float(es.speed_of_sound_mps[0]), es.wind_ecef_mps[0]
    c_ne, g = es.dcm_ned_from_ecef[0], es.gravity_ecef_mps2[0]
    v = x[3:]
    f, d = dynamics.aero_thrust_force(v.tolist(), vehicle, cmd, rho, a_s, wind.tolist(), c_ne, full=True)
    f = np.array(f)
    fe = np.zeros(3) if f_ext is None else np.asarray(f_ext, dtype=float)
    m = vehicle.mass_kg
    acc = (f + fe) / m + g - 2.0 * np.cross(env.omega_ecef_radps, v)
    lat_gc, _, rad = earth.geocentric_from_ecef(x[:3])
    v_ned = c_ne @ v
    gamma, chi = earth.flight_path_angles(v_ned)
    n = (f + fe) / (m * 9.80665)
    # frames: wind axes x_w = v_air / V, y_w0 = unit(z_ned x x_w), z_w0 = x_w x y_w0 (banked by mu for a glider)
    vair = v - wind
    xw = vair / np.linalg.norm(vair)
    y0 = np.cross(c_ne[2], xw)
    y0 /= np.linalg.norm(y0)
    z0 = np.cross(xw, y0)
    c_bw = dynamics.dcm_body_from_wind(d['alpha_rad'], d['beta_rad'])
    if vehicle.kind == 'glider':
        mu = cmd.mu_rad
        c_we = np.array((xw, math.cos(mu) * y0 + math.sin(mu) * z0, -math.sin(mu) * y0 + math.cos(mu) * z0))
        c_be = c_bw @ c_we
    else:
        c_be = dynamics.dcm_body_from_ned(cmd.psi_rad, cmd.theta_rad) @ c_ne
        c_we = c_bw.T @ c_be
        mu = math.atan2(-c_we[2] @ y0, c_we[2] @ z0)
    c_bn = c_be @ c_ne.T
    psi, theta, phi = dynamics.euler_from_dcm_body_from_ned(c_bn)
    omega_b = c_bn @ dynamics.transport_rate_ned(float(es.lat_rad[0]), float(es.alt_m[0]), v_ned)
    return dict(lat_geocentric_rad=lat_gc, radius_geocentric_m=rad, v_ned_mps=v_ned, ground_speed_mps=np.linalg.norm(v),
                gamma_rad=gamma, chi_rad=chi, accel_ecef_mps2=acc, load_factor_wind=c_we @ n,
                load_factor_body=c_be @ n, load_factor_total=np.linalg.norm(n), psi_rad=psi, theta_rad=theta,
                phi_rad=phi, dcm_body_from_ecef=c_be, omega_body_radps=omega_b, f_aero_thrust_ecef_N=f,
                f_ext_ecef_N=fe, mu_rad=mu, load_factor=-(c_we @ n)[2])


# natural scales of the compared fields (angles and load factors are O(1); zero-valued ones show round-off only)
_SCALES = {'lat_geocentric_rad': 1.0, 'gamma_rad': 1.0, 'chi_rad': 1.0, 'psi_rad': 1.0, 'theta_rad': 1.0,
           'phi_rad': 1.0, 'load_factor_wind': 1.0, 'load_factor_body': 1.0, 'load_factor_total': 1.0,
           'dcm_body_from_ecef': 1.0, 'omega_body_radps': 1e-4, 'mu_rad': 1.0, 'load_factor': 1.0}


def _cases():
    veh = {k: load_vehicle(k) for k in ('lv', 'ac', 'cd')}
    cmds = {'lv': GliderCommand(0.3, 0.2, 0.01), 'ac': AircraftCommand(0.6, 1.2, 1.4, 0.12),
            'cd': GliderCommand(0.05, -0.3, -0.02)}
    return veh, cmds


@pytest.mark.parametrize('name', ['lv', 'ac', 'cd'])
def test_vehicle_outputs_float_code_equals_numpy_formulation(name):
    veh, cmds = _cases()
    env = _env()
    rng = np.random.default_rng(11)
    for alt in (500.0, 9000.0, 15000.0):
        r0 = earth.ecef_from_geodetic(LAT + rng.normal() * 0.01, LON, alt)
        c = earth.dcm_ned_from_ecef(LAT, LON)
        lin = _lin(env, r0)
        for _ in range(3):
            x = np.concatenate((r0 + rng.normal(size=3) * 50.0, c.T @ (np.array([180.0, 20.0, 8.0])
                                                                        + rng.normal(size=3) * 20.0)))
            f_ext = None if alt < 1000.0 else rng.normal(size=3) * 1e3
            for e in (lin, env):
                o = dynamics.vehicle_outputs(1.5, x, veh[name], cmds[name], e, f_ext)
                ref = _numpy_outputs(1.5, x, veh[name], cmds[name], e, f_ext)
                for k, val in ref.items():
                    assert _rel(getattr(o, k), val, _SCALES.get(k)) < REL, k


@pytest.mark.parametrize('name', ['lv', 'ac'])
def test_vehicle_outputs_output_values_path_equals_generic_sample_path(name):
    """Through LinearizedEnvironment.output_values == through LinearizedEnvironment.sample, bit for bit; the
    flat-Earth environment (no transport rate) through its generic path as well."""
    veh, cmds = _cases()
    env = _env()
    r0 = earth.ecef_from_geodetic(LAT, LON, 8000.0)
    lin = _lin(env, r0)
    c = earth.dcm_ned_from_ecef(LAT, LON)
    x = np.concatenate((r0 + np.array([30.0, -20.0, 10.0]), c.T @ np.array([200.0, 5.0, 3.0])))
    for f_ext in (None, np.array([100.0, -50.0, 30.0])):
        fast = dynamics.vehicle_outputs(0.0, x, veh[name], cmds[name], lin, f_ext).to_dict()
        generic = dynamics.vehicle_outputs(0.0, x, veh[name], cmds[name], _SampleOnly(lin), f_ext).to_dict()
        assert fast == generic
    flat = Environment.flat_earth(LAT, LON, 0.0, Ussa76(), wind_ned_mps=(3.0, -2.0, 0.0))
    xf = np.concatenate((flat._r0 + c.T @ np.array([100.0, 50.0, -9000.0]), c.T @ np.array([120.0, 30.0, 5.0])))
    o = dynamics.vehicle_outputs(0.0, xf, veh[name], cmds[name], flat)
    np.testing.assert_array_equal(o.omega_body_radps, np.zeros(3))
    ref = _numpy_outputs(0.0, xf, veh[name], cmds[name], flat, None)
    for k in ('v_ned_mps', 'gamma_rad', 'chi_rad', 'load_factor_wind', 'dcm_body_from_ecef'):
        assert _rel(getattr(o, k), ref[k], _SCALES.get(k)) < REL, k


def test_output_values_equal_sample_and_range_error():
    env = _env()
    r0 = earth.ecef_from_geodetic(LAT, LON, 12000.0)
    lin = _lin(env, r0)
    for d in np.random.default_rng(12).normal(size=(10, 3)) * 400.0:
        lat, lon, alt, rho, a_s, wind, c_rows, g = lin.output_values((r0 + d).tolist())
        s = lin.sample(r0 + d)
        assert (lat, lon, alt, rho, a_s) == (s.lat_rad[0], s.lon_rad[0], s.alt_m[0], s.density_kgpm3[0],
                                             s.speed_of_sound_mps[0])
        np.testing.assert_array_equal(g, s.gravity_ecef_mps2[0])
        np.testing.assert_array_equal(wind, s.wind_ecef_mps[0])
        np.testing.assert_array_equal(c_rows, s.dcm_ned_from_ecef[0])
    small = LinearizedEnvironment(lin.ref, lin.gradients, r0, np.zeros(3), max_displacement_m=100.0)
    with pytest.raises(RangeError, match=r'\|r - r_ref\| = 200.0 m outside the allowed range \[0, 100.0\] m'):
        small.output_values((r0 + np.array([0.0, 0.0, 200.0])).tolist())
    assert not small.earth_rotation and lin.earth_rotation


@pytest.mark.parametrize('policy', ['clamp', 'error'])
def test_glider_mach_function_equals_coefficients(policy):
    """AeroTable._mach_function (alpha and beta fixed, per step) == AeroTable.coefficients, inside and outside
    the table; the 'error' policy raises the same RangeError."""
    base = load_vehicle('lv').aero
    tab = AeroTable(base.alpha_deg, base.mach, base.CL, base.CD, base.CY_beta, out_of_table=policy, name='t')
    lo, hi = float(base.mach[0]), float(base.mach[-1])
    machs = np.concatenate((np.linspace(lo, hi, 57), [lo - 0.1, hi + 0.3, hi]))
    for alpha in (math.radians(-3.0), math.radians(12.0), math.radians(18.0), float(tab.alpha_rad[-1])):
        for beta in (0.0, 0.03):
            for m in machs:
                try:
                    ref = tab.coefficients(alpha, m, beta)
                except RangeError as e:
                    with pytest.raises(RangeError, match=str(e).replace('[', r'\[').replace(']', r'\]')):
                        tab._mach_function(alpha, beta)(m)
                    continue
                assert tab._mach_function(alpha, beta)(m) == (ref.CL, ref.CD, ref.CY, ref.clamped)
    with pytest.raises(RangeError, match='mach is NaN'):
        tab._mach_function(0.1)(float('nan'))


def test_glider_coefficient_function_other_aero_and_step_with_constant_aero():
    const = ConstantAero(0.5, 0.05, CY_beta=-0.2)
    f = dynamics._glider_coefficient_function(const, 0.1, 0.02)
    co = const.coefficients(0.1, 0.7, 0.02)
    assert f(0.7) == (co.CL, co.CD, co.CY, co.clamped)
    veh = load_vehicle('cd')
    env = _env()
    r0 = earth.ecef_from_geodetic(LAT, LON, 8000.0)
    lin = _lin(env, r0)
    c = earth.dcm_ned_from_ecef(LAT, LON)
    x = np.concatenate((r0, c.T @ np.array([150.0, 0.0, 5.0])))
    cmd = GliderCommand(0.1, 0.2, 0.02)
    fast = dynamics.step(0.0, 0.01, x, veh, cmd, lin)
    generic = dynamics.step(0.0, 0.01, x, veh, cmd, _SampleOnly(lin))
    np.testing.assert_array_equal(fast, generic)


def test_egm96_scratch_arrays_do_not_change_results():
    """Kept scratch arrays: the same numbers whatever was evaluated before, in another thread, or uncached."""
    g = Egm96Gravity(8)
    rng = np.random.default_rng(13)
    u = rng.normal(size=(300, 3))
    pts = u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(6.36e6, 7.4e6, size=(300, 1))
    fresh = {n: Egm96Gravity(8).gravitation_ecef(pts[:n]) for n in (1, 7, 25, 175, 300)}
    for n in (175, 1, 7, 175, 25, 300, 2, 3, 4, 5, 175, 7):       # more sizes than are kept: eviction too
        if n in fresh:
            np.testing.assert_array_equal(g.gravitation_ecef(pts[:n]), fresh[n])
        else:
            g.gravitation_ecef(pts[:n])
    results = {}

    def work(key, n):
        results[key] = [g.gravitation_ecef(pts[:n]) for _ in range(20)]
    threads = [threading.Thread(target=work, args=(i, (175, 7)[i % 2])) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for i, res in results.items():
        for r in res:
            np.testing.assert_array_equal(r, fresh[(175, 7)[i % 2]])
    small = Egm96Gravity(8)
    small._sh.SCRATCH_MAX_POINTS = 10                 # 25 points: scratch arrays not kept
    np.testing.assert_array_equal(small.gravitation_ecef(pts[:25]), fresh[25])
    assert 25 not in small._sh._tls.cache
    np.testing.assert_array_equal(Egm96Gravity(0).gravitation_ecef(pts[:7]),
                                  Egm96Gravity(0)._sh.gravitation(pts[:7]))


def test_is_stiff_equals_numpy_frobenius_norms():
    rng = np.random.default_rng(14)
    for _ in range(200):
        k = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(1, 7)
        c = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(0, 5)
        imp = ImpedanceForce(np.zeros(3), k, c, np.zeros(3), np.zeros(3))
        m, dt = 135.0, 0.01
        ref = (np.linalg.norm(k) / m * dt * dt > dynamics.STIFF_LIMIT
               or np.linalg.norm(c) / m * dt > dynamics.STIFF_LIMIT)
        assert dynamics.is_stiff(imp, m, dt) == ref
    assert not dynamics.is_stiff(np.zeros(3), 1.0, 0.01)


def test_ussa76_batch_equals_single_altitudes():
    """Batches that are all below 80 km, all in 80-86 km, all above 86 km or mixed take different branches
    (clipping, M/M0 table, upper table); each altitude's values must not depend on the batch."""
    atm = Ussa76()
    rng = np.random.default_rng(15)
    for z in (rng.uniform(-5000.0, 79999.0, 40), rng.uniform(80000.0, 86000.0, 20), rng.uniform(86000.0, 1e6, 20),
              np.concatenate((rng.uniform(-5000.0, 1e6, 30), [80000.0, 86000.0, 11000.0]))):
        batch = atm.sample(z)
        for i, zi in enumerate(z):
            one = atm.sample(np.array([zi]))
            for f in one.__dataclass_fields__:
                assert getattr(one, f)[0] == getattr(batch, f)[i], (f, zi)


def test_point_of_one_point_record():
    env = _env()
    r = earth.ecef_from_geodetic(np.array([LAT, LAT + 0.01]), np.array([LON, LON]), np.array([5000.0, 9000.0]))
    s2, g2 = env.sample_with_gradients(r)
    for rec in (s2, g2):
        one = rec.point(1)
        assert len(one) == 1
        assert one.point(0) is one                   # a one-point record is its own point 0
        for f in rec.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(one, f), getattr(rec, f)[1:2])
            np.testing.assert_array_equal(getattr(one.point(0), f), getattr(rec, f)[1:2])
    s1, _ = env.sample_with_gradients(r[0])
    lst = type(s1)(*(getattr(s1, f).tolist() for f in s1.__dataclass_fields__))    # fields not arrays: converted
    p = lst.point(0)
    assert p is not lst and isinstance(p.alt_m, np.ndarray)


def test_sample_with_gradients_for_some_points_equals_all_points():
    """gradient_points: the listed points' gradients are those of the full call (bit for bit), the others NaN, the
    sample equals sample(r); indices, a mask and no point at all; bad indices raise ConfigError."""
    from iac_core.errors import ConfigError
    env = _env()
    rng = np.random.default_rng(16)
    r = earth.ecef_from_geodetic(rng.uniform(-1.4, 1.4, 24), rng.uniform(-3, 3, 24), rng.uniform(-4e3, 300e3, 24))
    s_all, g_all = env.sample_with_gradients(r)
    ref = env.sample(r)
    for sel in ([0, 1, 2], [5, 23, 5], np.arange(24) % 7 == 0, [], np.arange(24)):
        s, g = env.sample_with_gradients(r, gradient_points=sel)
        for f in s.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(s, f), getattr(ref, f), err_msg=f)
        idx = np.flatnonzero(sel) if np.asarray(sel).dtype == bool else np.asarray(sel, dtype=int)
        other = np.setdiff1d(np.arange(24), idx)
        assert len(g) == 24
        for f in g.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(g, f)[idx], getattr(g_all, f)[idx], err_msg=f)
            assert np.all(np.isnan(getattr(g, f)[other])), f
    for bad in ([24], [-1], [0.5], np.ones(3, dtype=bool)):
        with pytest.raises(ConfigError, match='gradient_points'):
            env.sample_with_gradients(r, gradient_points=bad)
