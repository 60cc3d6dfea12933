"""3-DOF point-mass dynamics over the rotating Earth, in ECEF (docs/core-api.md).

State ``x = [r_ecef_m (3), v_ecef_mps (3)]`` (velocity relative to the rotating Earth).

    dr/dt = v
    dv/dt = (F_aero + F_thrust + F_ext) / m + g(r) - 2 w x v

``g(r) = EnvSample.gravity_ecef_mps2`` is gravitation plus centrifugal (-w x (w x r)); ``w = env.omega_ecef_radps``
(zero on the flat, non-rotating Earth). Standard rotating-frame equations, e.g. Stevens, Lewis & Johnson,
Aircraft Control and Simulation (3rd ed.), eq. 1.7-8 / Zipfel, Modeling and Simulation of Aerospace Vehicle
Dynamics, ch. 10.

Aerodynamics (docs/core-api.md frames)
* airspeed ``v_air = v - wind_ecef``, ``V = |v_air|``, ``M = V / a``, ``q = rho V^2 / 2``;
  ``L = q S CL``, ``D = q S CD``, ``Y = q S CY``.
* glider (LV, CD): commands alpha, mu, beta; wind frame x_w = v_air / V, y_w0 = unit(z_ned x x_w), z_w0 = x_w x y_w0,
  banked by mu about x_w; ``F_aero = -D x_w + Y y_w - L z_w``. (At vertical flight, y_w0 falls back to local east.)
  The "body" frame reported for a glider is the wind frame rotated by the commanded alpha, beta.
* aircraft (AC): body attitude 3-2-1 (psi, theta, phi = 0) from NED; ``alpha = atan2(w, u)``,
  ``beta = asin(v / V)`` of v_air in body axes; ``F_body = C_bw(alpha, beta) [-D, Y, -L] + [T, 0, 0]``,
  ``C_bw`` the standard wind-to-body rotation (Stevens & Lewis eq. 2.3-2), ``CD_eff = c_a CD``,
  ``T = throttle T_max(rho)``.

Load factors: ``n = (F_aero + F_thrust + F_ext) / (m g0)`` (the specific force over g0), given as
``load_factor_wind`` (components on x_w, y_w, z_w), ``load_factor_body`` (body axes), ``load_factor`` = -n_z,wind
(the lift-axis load factor: 1 in steady level flight) and ``load_factor_total = |n|``.

Integration
* ``rk4_step``: classical fixed-step RK4; the external force is ``f_ext(tau, x)`` with tau = t - t_step_start.
* ``step``: RK4, unless ``f_ext`` is an ``ImpedanceForce`` that is stiff for the step
  (``|K|/m dt^2 > STIFF_LIMIT`` or ``|C|/m dt > STIFF_LIMIT``, Frobenius norms; explicit RK4's stability bound on an oscillator is
  omega dt < 2.83, i.e. K/m dt^2 < 8, and its accuracy degrades well before): then a Strang splitting
  ``S(dt/2) N(dt) S(dt/2)`` is used, with
  S = the linear impedance sub-system ``r' = v, v' = (K r + C v + c(tau)) / m`` advanced by the trapezoidal rule
  (A-stable, 2nd order, exact for the linear drift; Hairer & Wanner, Solving ODEs II, sec. IV.3), and
  N = the non-stiff part ``r' = 0, v' = (F_aero + F_thrust) / m + g - 2 w x v`` advanced by RK4.
  Strang splitting of two 2nd-order-or-better solvers is 2nd order (Hairer, Lubich & Wanner, Geometric Numerical
  Integration, sec. II.5); the scheme stays stable for any K < 0 because S is A-stable and N is non-stiff.
"""
import math
from dataclasses import dataclass, fields

import numpy as np

from .aero import AeroTable
from .constants import G0_MPS2, WGS84_A_M, WGS84_B_M, WGS84_E2
from .coupling import ConstantForce, ImpedanceForce
from .errors import StateError

STIFF_LIMIT = 1.0
_V_MIN_MPS = 1e-6     # below this airspeed there is no aerodynamic force (and alpha = beta = 0)


def _dcm_body_from_ned_rows(psi_rad, theta_rad, phi_rad=0.0):
    """Rows of :func:`dcm_body_from_ned` as tuples of Python floats."""
    cps, sps = math.cos(psi_rad), math.sin(psi_rad)
    cth, sth = math.cos(theta_rad), math.sin(theta_rad)
    cph, sph = math.cos(phi_rad), math.sin(phi_rad)
    return ((cth * cps, cth * sps, -sth),
            (sph * sth * cps - cph * sps, sph * sth * sps + cph * cps, sph * cth),
            (cph * sth * cps + sph * sps, cph * sth * sps - sph * cps, cph * cth))


def dcm_body_from_ned(psi_rad, theta_rad, phi_rad=0.0):
    """3-2-1 (yaw psi, pitch theta, roll phi) rotation: v_body = C @ v_ned (Stevens & Lewis eq. 1.3-20)."""
    return np.array(_dcm_body_from_ned_rows(psi_rad, theta_rad, phi_rad))


def dcm_body_from_wind(alpha_rad, beta_rad):
    """v_body = C_bw @ v_wind (Stevens & Lewis eq. 2.3-2; first column = airspeed direction in body axes)."""
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    cb, sb = math.cos(beta_rad), math.sin(beta_rad)
    return np.array([[ca * cb, -ca * sb, -sa],
                     [sb, cb, 0.0],
                     [sa * cb, -sa * sb, ca]])


def euler_from_dcm_body_from_ned(c):
    """(psi, theta, phi) [rad] of a 3-2-1 DCM C_bn."""
    return (math.atan2(c[0, 1], c[0, 0]), -math.asin(max(-1.0, min(1.0, c[0, 2]))), math.atan2(c[1, 2], c[2, 2]))


def _unit_cross(a, b):
    x = a[1] * b[2] - a[2] * b[1]
    y = a[2] * b[0] - a[0] * b[2]
    z = a[0] * b[1] - a[1] * b[0]
    n = math.sqrt(x * x + y * y + z * z)
    return (x / n, y / n, z / n) if n > 1e-9 else None


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _wind_axes(vair, vmag, c_ne, mu):
    """(x_w, y_w, z_w, y_w0, z_w0) as tuples in ECEF for a banked wind frame (``c_ne``: rows of C_ned_from_ecef)."""
    xw = (vair[0] / vmag, vair[1] / vmag, vair[2] / vmag)
    y0 = _unit_cross(c_ne[2], xw)      # z_ned x x_w
    if y0 is None:                     # vertical flight: use local east as the reference
        e = c_ne[1]
        y0 = (e[0], e[1], e[2])
    z0 = _cross(xw, y0)
    cm, sm = math.cos(mu), math.sin(mu)
    yw = (cm * y0[0] + sm * z0[0], cm * y0[1] + sm * z0[1], cm * y0[2] + sm * z0[2])
    zw = (-sm * y0[0] + cm * z0[0], -sm * y0[1] + cm * z0[1], -sm * y0[2] + cm * z0[2])
    return xw, yw, zw, y0, z0


def _glider_coefficient_function(aero, alpha_rad, beta_rad):
    """mach -> (CL, CD, CY, clamped) of ``aero.coefficients(alpha_rad, mach, beta_rad)`` (a glider's fixed command;
    an ``AeroTable`` locates alpha once)."""
    if type(aero) is AeroTable:
        return aero._mach_function(alpha_rad, beta_rad)

    def coefficients(mach):
        co = aero.coefficients(alpha_rad, mach, beta_rad)
        return co.CL, co.CD, co.CY, co.clamped
    return coefficients


def _coefficient_function(aero):
    """(alpha, mach, beta) -> (CL, CD, CY, clamped) of ``aero.coefficients`` as a tuple (an ``AeroTable``'s
    lookup directly: the same numbers without building an AeroCoefficients per call)."""
    if type(aero) is AeroTable:
        lookup = aero.lookup

        def coefficients(alpha, mach, beta):
            cl, cd, cyb, clamped = lookup(alpha, mach)
            return cl, cd, cyb * float(beta), clamped
        return coefficients

    def coefficients(alpha, mach, beta):
        co = aero.coefficients(alpha, mach, beta)
        return co.CL, co.CD, co.CY, co.clamped
    return coefficients


def _force_function(vehicle, cmd, c_bn=None):
    """force(v, rho, a_sound, wind, c_ne) -> aerodynamic + thrust force in ECEF [N] (tuple) at one point, for one
    vehicle and one (validated, saturated) command; ``c_ne``: rows of C_ned_from_ecef, v and wind: 3 floats each.
    ``force(..., full=True)`` -> (force, (airspeed, q S, mach, alpha, beta, CL, CD (times c_a), CY, clamped, thrust,
    wind axes (x_w, y_w, z_w) of a moving glider or None)).

    Scalar code on Python floats (numpy calls on 3-vectors cost more than the arithmetic); the per-step constants
    (vehicle data, command, an aircraft's C_body_from_ned rows ``c_bn``, the coefficient lookup) resolved once."""
    area = vehicle.reference_area_m2
    if vehicle.kind == 'glider':
        alpha, mu, beta = cmd.alpha_rad, cmd.mu_rad, cmd.beta_rad
        coefficients = _glider_coefficient_function(vehicle.aero, alpha, beta)
        cm, sm = math.cos(mu), math.sin(mu)

        def force(v, rho, a_sound, wind, c_ne, full=False):
            vair0, vair1, vair2 = v[0] - wind[0], v[1] - wind[1], v[2] - wind[2]
            vmag = math.sqrt(vair0 * vair0 + vair1 * vair1 + vair2 * vair2)
            qs = 0.5 * rho * vmag * vmag * area
            mach = vmag / a_sound if a_sound > 0 else 0.0
            cl, cd, cy, clamped = coefficients(mach)
            if not vmag > _V_MIN_MPS:
                f = (0.0, 0.0, 0.0)
                return (f, (vmag, qs, mach, alpha, beta, cl, cd, cy, clamped, 0.0, None)) if full else f
            # wind axes (_wind_axes, inlined)
            xw0, xw1, xw2 = vair0 / vmag, vair1 / vmag, vair2 / vmag
            d = c_ne[2]
            y00, y01, y02 = d[1] * xw2 - d[2] * xw1, d[2] * xw0 - d[0] * xw2, d[0] * xw1 - d[1] * xw0
            nrm = math.sqrt(y00 * y00 + y01 * y01 + y02 * y02)
            if nrm > 1e-9:
                y00, y01, y02 = y00 / nrm, y01 / nrm, y02 / nrm
            else:                      # vertical flight: use local east as the reference
                y00, y01, y02 = c_ne[1][0], c_ne[1][1], c_ne[1][2]
            z00, z01, z02 = xw1 * y02 - xw2 * y01, xw2 * y00 - xw0 * y02, xw0 * y01 - xw1 * y00
            yw0, yw1, yw2 = cm * y00 + sm * z00, cm * y01 + sm * z01, cm * y02 + sm * z02      # banked by mu
            zw0, zw1, zw2 = -sm * y00 + cm * z00, -sm * y01 + cm * z01, -sm * y02 + cm * z02
            fx, fy, fz = -qs * cd, qs * cy, -qs * cl
            f = (fx * xw0 + fy * yw0 + fz * zw0, fx * xw1 + fy * yw1 + fz * zw1, fx * xw2 + fy * yw2 + fz * zw2)
            if not full:
                return f
            return f, (vmag, qs, mach, alpha, beta, cl, cd, cy, clamped, 0.0,
                       ((xw0, xw1, xw2), (yw0, yw1, yw2), (zw0, zw1, zw2)))
        return force

    if c_bn is None:
        c_bn = _dcm_body_from_ned_rows(cmd.psi_rad, cmd.theta_rad, 0.0)
    b0, b1, b2 = c_bn
    throttle, c_a = cmd.throttle, cmd.c_a
    coefficients = _coefficient_function(vehicle.aero)
    max_thrust = vehicle.propulsion.max_thrust_N

    def force(v, rho, a_sound, wind, c_ne, full=False):
        vair0, vair1, vair2 = v[0] - wind[0], v[1] - wind[1], v[2] - wind[2]
        vmag = math.sqrt(vair0 * vair0 + vair1 * vair1 + vair2 * vair2)
        qs = 0.5 * rho * vmag * vmag * area
        mach = vmag / a_sound if a_sound > 0 else 0.0
        alpha, beta = _aircraft_angles(vair0, vair1, vair2, vmag, c_ne, b0, b1, b2)
        cl, cd, cy, clamped = coefficients(alpha, mach, beta)
        thrust = throttle * max_thrust(rho, mach)
        # body force C_bw [-D, Y, -L] + [T, 0, 0] (C_bw of dcm_body_from_wind), then to NED (C_bn^T), ECEF (C_ne^T)
        ca, sa = math.cos(alpha), math.sin(alpha)
        cb, sb = math.cos(beta), math.sin(beta)
        fw0, fw1, fw2 = -qs * (cd * c_a), qs * cy, -qs * cl
        fb0 = ca * cb * fw0 + -ca * sb * fw1 + -sa * fw2 + thrust
        fb1 = sb * fw0 + cb * fw1
        fb2 = sa * cb * fw0 + -sa * sb * fw1 + ca * fw2
        fn0 = b0[0] * fb0 + b1[0] * fb1 + b2[0] * fb2
        fn1 = b0[1] * fb0 + b1[1] * fb1 + b2[1] * fb2
        fn2 = b0[2] * fb0 + b1[2] * fb1 + b2[2] * fb2
        n0, n1, n2 = c_ne
        f = (n0[0] * fn0 + n1[0] * fn1 + n2[0] * fn2, n0[1] * fn0 + n1[1] * fn1 + n2[1] * fn2,
             n0[2] * fn0 + n1[2] * fn1 + n2[2] * fn2)
        return (f, (vmag, qs, mach, alpha, beta, cl, cd * c_a, cy, clamped, thrust, None)) if full else f
    return force


def _aircraft_angles(vair0, vair1, vair2, vmag, c_ne, b0, b1, b2):
    """(alpha, beta) of the air velocity (ECEF components) in body axes C_bn C_ne (alpha = beta = 0 at rest)."""
    if not vmag > _V_MIN_MPS:
        return 0.0, 0.0
    n0, n1, n2 = c_ne
    # air velocity in NED, then in body axes (C_be = C_bn C_ne)
    vn0 = n0[0] * vair0 + n0[1] * vair1 + n0[2] * vair2
    vn1 = n1[0] * vair0 + n1[1] * vair1 + n1[2] * vair2
    vn2 = n2[0] * vair0 + n2[1] * vair1 + n2[2] * vair2
    vb0 = b0[0] * vn0 + b0[1] * vn1 + b0[2] * vn2
    vb1 = b1[0] * vn0 + b1[1] * vn1 + b1[2] * vn2
    vb2 = b2[0] * vn0 + b2[1] * vn1 + b2[2] * vn2
    return math.atan2(vb2, vb0), math.asin(max(-1.0, min(1.0, vb1 / vmag)))


def _rows_times_rows(a, b):
    """Rows of A B for 3x3 matrices given as rows of floats."""
    (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = b
    out = []
    for r0, r1, r2 in a:
        out.append((r0 * b00 + r1 * b10 + r2 * b20, r0 * b01 + r1 * b11 + r2 * b21, r0 * b02 + r1 * b12 + r2 * b22))
    return tuple(out)


def _rows_times_vector(a, v):
    """A v for a 3x3 matrix given as rows of floats."""
    v0, v1, v2 = v
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = a
    return (a00 * v0 + a01 * v1 + a02 * v2, a10 * v0 + a11 * v1 + a12 * v2, a20 * v0 + a21 * v1 + a22 * v2)


def _dcm_body_from_wind_rows(alpha_rad, beta_rad):
    """Rows of :func:`dcm_body_from_wind` as tuples of Python floats."""
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    cb, sb = math.cos(beta_rad), math.sin(beta_rad)
    return ((ca * cb, -ca * sb, -sa), (sb, cb, 0.0), (sa * cb, -sa * sb, ca))


def aero_thrust_force(v_list, vehicle, cmd, rho, a_sound, wind, c_ne, full=False, c_bn=None):
    """Aerodynamic + thrust force in ECEF [N] (tuple) from one point's environment; ``full``: also a dict of details.

    The force is :func:`_force_function`'s (the integrators' code). ``c_ne``: C_ned_from_ecef (3x3 array or rows of
    floats); ``c_bn``: rows of the aircraft's C_body_from_ned if already known (per step). The details' frames
    ``c_be`` (C_body_from_ecef) and ``c_we`` (rows x_w, y_w, z_w) are rows of Python floats."""
    if isinstance(c_ne, np.ndarray):
        c_ne = c_ne.tolist()
    if not full:
        return _force_function(vehicle, cmd, c_bn)(v_list, rho, a_sound, wind, c_ne)
    if vehicle.kind != 'glider' and c_bn is None:
        c_bn = _dcm_body_from_ned_rows(cmd.psi_rad, cmd.theta_rad, 0.0)
    f, (vmag, qs, mach, alpha, beta, cl, cd, cy, clamped, thrust, axes) = _force_function(vehicle, cmd, c_bn)(
        v_list, rho, a_sound, wind, c_ne, full=True)
    if vehicle.kind == 'glider':
        mu = cmd.mu_rad
        if axes is not None:
            c_we = axes
            c_be = _rows_times_rows(_dcm_body_from_wind_rows(alpha, beta), c_we)
        else:
            c_be = c_we = tuple(tuple(row) for row in c_ne)
    else:
        c_be = _rows_times_rows(c_bn, c_ne)
        c_bw = _dcm_body_from_wind_rows(alpha, beta)
        c_we = _rows_times_rows(tuple(zip(*c_bw)), c_be)            # C_wb C_be, C_wb = C_bw^T
        if vmag > _V_MIN_MPS:
            vair = (v_list[0] - wind[0], v_list[1] - wind[1], v_list[2] - wind[2])
            _, _, _, y0, z0 = _wind_axes(vair, vmag, c_ne, 0.0)
            zw = c_we[2]
            mu = math.atan2(-(zw[0] * y0[0] + zw[1] * y0[1] + zw[2] * y0[2]), zw[0] * z0[0] + zw[1] * z0[1] + zw[2] * z0[2])
        else:
            mu = 0.0
    details = dict(airspeed_mps=vmag, mach=mach, dynamic_pressure_Pa=qs / vehicle.reference_area_m2,
                   alpha_rad=alpha, beta_rad=beta, mu_rad=mu, CL=cl, CD=cd, CY=cy,
                   lift_N=qs * cl, drag_N=qs * cd, side_force_N=qs * cy, thrust_N=thrust,
                   aero_clamped=bool(clamped), c_be=c_be, c_we=c_we,
                   f_thrust_ecef_N=tuple(c * thrust for c in c_be[0]))
    return f, details


def _ext_force(f_ext, tau, x):
    if f_ext is None:
        return None
    if callable(f_ext):
        return f_ext(tau, x)
    return f_ext


def _ext_force_function(f_ext):
    """``f_ext`` as None or a function (tau, x (6 floats)) -> 3 numbers, resolved once per step."""
    if f_ext is None:
        return None
    if type(f_ext) is ImpedanceForce:
        return f_ext.float_function()
    if type(f_ext) is ConstantForce:
        fc = np.asarray(f_ext.f_ecef_N, dtype=float).tolist()
        return lambda tau, x: fc
    if callable(f_ext):
        return lambda tau, x: f_ext(tau, np.array(x))
    fc = np.asarray(f_ext, dtype=float).tolist()
    return lambda tau, x: fc


def sample_point_values(es, i=0):
    return (float(es.density_kgpm3[i]), float(es.speed_of_sound_mps[i]), es.wind_ecef_mps[i].tolist(),
            es.dcm_ned_from_ecef[i], es.gravity_ecef_mps2[i])


def _env_point_function(env):
    """r (3 floats) -> (density, speed of sound, wind (3), C_ned_from_ecef rows, gravity (3)) as Python floats.

    An environment may provide ``point_values(r)`` doing exactly this (``LinearizedEnvironment``: a scalar
    evaluation of its expansion); otherwise one ``env.sample`` call per evaluation."""
    fast = getattr(env, 'point_values', None)
    if fast is not None:
        return fast

    def point(r):
        es = env.sample(np.array(r))
        return (float(es.density_kgpm3[0]), float(es.speed_of_sound_mps[0]), es.wind_ecef_mps[0].tolist(),
                np.asarray(es.dcm_ned_from_ecef[0]).tolist(), es.gravity_ecef_mps2[0].tolist())
    return point


def _accel_function(vehicle, cmd, env, f_ext):
    """acc(tau, x) -> (ax, ay, az) [m/s^2] for a state x of 6 Python floats at stage time tau, with the per-step
    constants (mass, rotation rate, the force code with an aircraft's C_body_from_ned, the environment access, the
    external force's form) resolved once. ``cmd`` must already be validated and saturated."""
    m = vehicle.mass_kg
    w2 = 2.0 * float(env.omega_ecef_radps[2])
    point = _env_point_function(env)
    force = _force_function(vehicle, cmd)
    ext = _ext_force_function(f_ext)

    def acc(tau, x):
        rho, a_s, wind, c_ne, g = point(x[:3])
        v = x[3:]
        f = force(v, rho, a_s, wind, c_ne)
        ax = f[0] / m + g[0] + w2 * v[1]
        ay = f[1] / m + g[1] - w2 * v[0]
        az = f[2] / m + g[2]
        if ext is None:
            return (ax, ay, az)
        fe = ext(tau, x)
        if fe is None:
            return (ax, ay, az)
        return (ax + fe[0] / m, ay + fe[1] / m, az + fe[2] / m)
    return acc


def _accel(x, vehicle, cmd, env, f_ext, tau):
    return np.array(_accel_function(vehicle, cmd, env, f_ext)(tau, np.asarray(x, dtype=float).tolist()))


def prepare_command(vehicle, command):
    """Validate (CommandError for non-finite) and saturate -> (command, saturated_fields)."""
    return vehicle.saturate_command(command)


def state_derivative(t, x, vehicle, command, env, f_ext=None, tau=0.0):
    """dx/dt (6,) at time t. ``f_ext``: None, a (3,) force [N] in ECEF, or a callable f(tau, x).

    The command is validated and saturated to the vehicle limits here (CommandError if non-finite)."""
    cmd, _ = vehicle.saturate_command(command)
    x = np.asarray(x, dtype=float)
    return np.concatenate((x[3:], _accel(x, vehicle, cmd, env, f_ext, tau)))


def _check_state(x, vehicle, t):
    """StateError unless every entry of x (array or list of floats) is finite."""
    xl = x.tolist() if isinstance(x, np.ndarray) else x
    if not all(map(math.isfinite, xl)):
        raise StateError(f'vehicle {vehicle.name}: state became non-finite at t = {t:.6g} s: {list(xl)}')


def _axpy(a, h, k):
    """[a_i + h k_i] on Python floats."""
    return [ai + h * ki for ai, ki in zip(a, k)]


def _rk4(t, dt, x, vehicle, cmd, env, f_ext):
    """Classical RK4 on Python floats (x: (6,) array; returns a (6,) array); ``cmd`` already validated."""
    acc = _accel_function(vehicle, cmd, env, f_ext)
    x0 = x.tolist()
    r0, v0 = x0[:3], x0[3:]
    h2 = 0.5 * dt
    k1v = acc(0.0, x0)
    k1r = v0
    x2 = _axpy(r0, h2, k1r) + _axpy(v0, h2, k1v)
    k2v = acc(h2, x2)
    k2r = x2[3:]
    x3 = _axpy(r0, h2, k2r) + _axpy(v0, h2, k2v)
    k3v = acc(h2, x3)
    k3r = x3[3:]
    x4 = _axpy(r0, dt, k3r) + _axpy(v0, dt, k3v)
    k4v = acc(dt, x4)
    k4r = x4[3:]
    s6 = dt / 6.0
    return np.array([a + s6 * (k1 + 2.0 * (k2 + k3) + k4) for a, k1, k2, k3, k4 in
                     zip(x0, k1r + list(k1v), k2r + list(k2v), k3r + list(k3v), k4r + list(k4v))])


def _checked_step(stepper, t, dt, x, vehicle, command, env, f_ext):
    """stepper(t, dt, x, vehicle, saturated command, env, f_ext) with the state checked before and after."""
    cmd, _ = vehicle.saturate_command(command)
    x = np.asarray(x, dtype=float)
    _check_state(x, vehicle, t)
    x_new = stepper(t, dt, x, vehicle, cmd, env, f_ext)
    _check_state(x_new, vehicle, t + dt)
    return x_new


def rk4_step(t, dt, x, vehicle, command, env, f_ext=None):
    """One classical RK4 step of length dt from (t, x); f_ext(tau, x) sees tau = 0, dt/2, dt."""
    return _checked_step(_rk4, t, dt, x, vehicle, command, env, f_ext)


def is_stiff(f_ext, mass_kg, dt):
    """True if an ImpedanceForce is too stiff for explicit RK4 at step dt (see module docstring)."""
    if not isinstance(f_ext, ImpedanceForce):
        return False
    # Frobenius norms: cheap upper bounds of the spectral norms (conservative: may pick the implicit path early)
    k = math.sqrt(sum(v * v for v in np.asarray(f_ext.stiffness_Npm, dtype=float).ravel().tolist()))
    c = math.sqrt(sum(v * v for v in np.asarray(f_ext.damping_Nspm, dtype=float).ravel().tolist()))
    return k / mass_kg * dt * dt > STIFF_LIMIT or c / mass_kg * dt > STIFF_LIMIT


def _splitting_step(t, dt, x, vehicle, cmd, env, imp):
    """Strang splitting S(dt/2) N(dt) S(dt/2) (module docstring); ``cmd`` already validated."""
    m = vehicle.mass_kg
    kmat = np.asarray(imp.stiffness_Npm, dtype=float)
    cmat = np.asarray(imp.damping_Nspm, dtype=float)
    r0 = x[:3].copy()

    def c_of(tau):
        r_ref, v_ref = imp.reference(tau)
        return imp.f0_ecef_N + imp.fdot_ecef_Nps * tau + kmat @ (r0 - r_ref) - cmat @ v_ref

    h = 0.5 * dt                               # each S sub-step is dt/2
    amat = np.zeros((6, 6))
    amat[:3, 3:] = np.eye(3)
    amat[3:, :3] = kmat / m
    amat[3:, 3:] = cmat / m
    eye = np.eye(6)
    m_minus_inv = np.linalg.inv(eye - 0.5 * h * amat)
    m_plus = eye + 0.5 * h * amat
    c0, c1, c2 = c_of(0.0), c_of(h), c_of(dt)

    def s_step(z, ca, cb):
        rhs = m_plus @ z
        rhs[3:] += 0.5 * h * (ca + cb) / m
        return m_minus_inv @ rhs

    z = np.concatenate((np.zeros(3), x[3:]))
    z = s_step(z, c0, c1)
    # N: r frozen at r0 + z[:3]; v' = non-stiff acceleration (one environment sample), RK4 in v
    r_mid = r0 + z[:3]
    rho, a_s, wind, c_ne, g = _env_point_function(env)(r_mid.tolist())
    w2 = 2.0 * float(env.omega_ecef_radps[2])
    force = _force_function(vehicle, cmd)

    def acc(vl):
        f = force(vl, rho, a_s, wind, c_ne)
        return (f[0] / m + g[0] + w2 * vl[1], f[1] / m + g[1] - w2 * vl[0], f[2] / m + g[2])

    v = z[3:].tolist()
    k1 = acc(v)
    k2 = acc(_axpy(v, 0.5 * dt, k1))
    k3 = acc(_axpy(v, 0.5 * dt, k2))
    k4 = acc(_axpy(v, dt, k3))
    s6 = dt / 6.0
    z[3:] = [vi + s6 * (a + 2.0 * (b + c) + d) for vi, a, b, c, d in zip(v, k1, k2, k3, k4)]
    z = s_step(z, c1, c2)
    return np.concatenate((r0 + z[:3], z[3:]))


def impedance_splitting_step(t, dt, x, vehicle, command, env, impedance):
    """One step with the ImpedanceForce's linear part integrated implicitly (whatever its stiffness)."""
    if not isinstance(impedance, ImpedanceForce):
        raise StateError(f'vehicle {vehicle.name}: impedance_splitting_step needs an ImpedanceForce, got {type(impedance).__name__}')
    return _checked_step(_splitting_step, t, dt, x, vehicle, command, env, impedance)


def step(t, dt, x, vehicle, command, env, f_ext=None):
    """Advance one vehicle by dt: RK4, or the implicit-impedance splitting for a stiff ImpedanceForce."""
    stepper = _splitting_step if is_stiff(f_ext, vehicle.mass_kg, dt) else _rk4
    return _checked_step(stepper, t, dt, x, vehicle, command, env, f_ext)


@dataclass
class VehicleOutputs:
    """Every output of one vehicle at one time (SI; angles in rad)."""
    t_s: float
    lat_geodetic_rad: float
    lon_rad: float
    alt_geodetic_m: float
    lat_geocentric_rad: float
    radius_geocentric_m: float
    alt_geocentric_m: float           # |r| minus the ellipsoid's geocentric radius at the geocentric latitude
    r_ecef_m: np.ndarray
    v_ecef_mps: np.ndarray
    v_ned_mps: np.ndarray
    ground_speed_mps: float
    gamma_rad: float
    chi_rad: float
    airspeed_mps: float
    mach: float
    dynamic_pressure_Pa: float
    density_kgpm3: float
    alpha_rad: float
    beta_rad: float
    mu_rad: float
    CL: float
    CD: float
    CY: float
    lift_N: float
    drag_N: float
    side_force_N: float
    thrust_N: float
    f_aero_thrust_ecef_N: np.ndarray
    f_ext_ecef_N: np.ndarray
    accel_ecef_mps2: np.ndarray       # total dv/dt in the rotating frame
    load_factor_wind: np.ndarray      # (F_aero + F_thrust + F_ext)/(m g0) on x_w, y_w, z_w
    load_factor_body: np.ndarray      # the same in body axes
    load_factor: float                # -n_z,wind: lift-axis load factor (1 in level flight)
    load_factor_total: float          # |n|
    aero_clamped: bool
    command_saturated: bool
    psi_rad: float
    theta_rad: float
    phi_rad: float
    dcm_body_from_ecef: np.ndarray    # v_body = C @ v_ecef (glider: wind frame rotated by alpha, beta)
    omega_body_radps: np.ndarray      # body rate w.r.t. ECEF for constant commanded attitude (transport rate), body axes
    throttle: float
    c_a: float

    def to_dict(self):
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


def _transport_rate_ned_floats(lat_rad, alt_m, vn_mps, ve_mps):
    """:func:`transport_rate_ned` on Python floats -> tuple."""
    s = math.sin(lat_rad)
    w = math.sqrt(1.0 - WGS84_E2 * s * s)
    rn = WGS84_A_M / w
    rm = WGS84_A_M * (1.0 - WGS84_E2) / w ** 3
    return (ve_mps / (rn + alt_m), -vn_mps / (rm + alt_m), -ve_mps * math.tan(lat_rad) / (rn + alt_m))


def transport_rate_ned(lat_rad, alt_m, v_ned_mps):
    """Rotation rate of the NED frame w.r.t. ECEF, in NED [rad/s] (Titterton & Weston, Strapdown INS, eq. 3.72)."""
    return np.array(_transport_rate_ned_floats(lat_rad, alt_m, float(v_ned_mps[0]), float(v_ned_mps[1])))


def _env_output_values(env, r):
    """(lat, lon, alt, density, speed of sound, wind (3), C_ned_from_ecef rows, gravity (3)) at one point r ((3,)
    array) as Python floats: ``env.output_values`` if the environment has it (``LinearizedEnvironment``: its
    expansion, the numbers of its ``sample``), else one ``env.sample``."""
    fast = getattr(env, 'output_values', None)
    if fast is not None:
        return fast(r.tolist())
    es = env.sample(r)
    return (float(es.lat_rad[0]), float(es.lon_rad[0]), float(es.alt_m[0]), float(es.density_kgpm3[0]),
            float(es.speed_of_sound_mps[0]), es.wind_ecef_mps[0].tolist(), np.asarray(es.dcm_ned_from_ecef[0]).tolist(),
            es.gravity_ecef_mps2[0].tolist())


def vehicle_outputs(t, x, vehicle, command, env, f_ext_ecef_N=None):
    """All outputs of one vehicle (``VehicleOutputs``); ``f_ext_ecef_N``: the external force acting now [N].

    Scalar code on Python floats (the 3-vectors and 3x3 frames of one vehicle); arrays are built for the record."""
    cmd, saturated = vehicle.saturate_command(command)
    x = np.asarray(x, dtype=float)
    xl = x.tolist()
    r, v = xl[:3], xl[3:]
    lat, lon, alt, rho, a_s, wind, c_ne, g = _env_output_values(env, x[:3])
    f, d = aero_thrust_force(v, vehicle, cmd, rho, a_s, wind, c_ne, full=True)
    fe = [0.0, 0.0, 0.0] if f_ext_ecef_N is None else np.asarray(f_ext_ecef_N, dtype=float).reshape(3).tolist()
    m = vehicle.mass_kg
    wv = _cross(np.asarray(env.omega_ecef_radps, dtype=float).tolist(), v)
    ft = [f[0] + fe[0], f[1] + fe[1], f[2] + fe[2]]
    acc = [ft[i] / m + g[i] - 2.0 * wv[i] for i in range(3)]
    # geocentric latitude and radius (earth.geocentric_from_ecef); ellipsoid radius there
    rad = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    lat_gc = math.atan2(r[2], math.hypot(r[0], r[1]))
    r_ell = WGS84_A_M * WGS84_B_M / math.hypot(WGS84_B_M * math.cos(lat_gc), WGS84_A_M * math.sin(lat_gc))
    v_ned = _rows_times_vector(c_ne, v)
    gamma = math.atan2(-v_ned[2], math.hypot(v_ned[0], v_ned[1]))         # earth.flight_path_angles
    chi = math.atan2(v_ned[1], v_ned[0])
    mg = m * G0_MPS2
    n = [ft[0] / mg, ft[1] / mg, ft[2] / mg]
    c_be, c_we = d['c_be'], d['c_we']
    n_w = _rows_times_vector(c_we, n)
    c_bn = _rows_times_rows(c_be, tuple(zip(*c_ne)))                      # C_be C_ne^T
    psi = math.atan2(c_bn[0][1], c_bn[0][0])                              # euler_from_dcm_body_from_ned
    theta = -math.asin(max(-1.0, min(1.0, c_bn[0][2])))
    phi = math.atan2(c_bn[1][2], c_bn[2][2])
    if getattr(env, 'flat_earth_origin', None) is None:
        omega_b = _rows_times_vector(c_bn, _transport_rate_ned_floats(lat, alt, v_ned[0], v_ned[1]))
    else:
        omega_b = (0.0, 0.0, 0.0)
    return VehicleOutputs(
        t_s=float(t), lat_geodetic_rad=lat, lon_rad=lon, alt_geodetic_m=alt, lat_geocentric_rad=lat_gc,
        radius_geocentric_m=rad, alt_geocentric_m=rad - r_ell, r_ecef_m=x[:3].copy(), v_ecef_mps=x[3:].copy(),
        v_ned_mps=np.array(v_ned), ground_speed_mps=math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]),
        gamma_rad=gamma, chi_rad=chi,
        airspeed_mps=d['airspeed_mps'], mach=d['mach'], dynamic_pressure_Pa=d['dynamic_pressure_Pa'],
        density_kgpm3=rho, alpha_rad=d['alpha_rad'], beta_rad=d['beta_rad'], mu_rad=d['mu_rad'],
        CL=d['CL'], CD=d['CD'], CY=d['CY'], lift_N=d['lift_N'], drag_N=d['drag_N'], side_force_N=d['side_force_N'],
        thrust_N=d['thrust_N'], f_aero_thrust_ecef_N=np.array(f), f_ext_ecef_N=np.array(fe),
        accel_ecef_mps2=np.array(acc),
        load_factor_wind=np.array(n_w), load_factor_body=np.array(_rows_times_vector(c_be, n)), load_factor=-n_w[2],
        load_factor_total=math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), aero_clamped=d['aero_clamped'],
        command_saturated=bool(saturated), psi_rad=psi, theta_rad=theta, phi_rad=phi,
        dcm_body_from_ecef=np.array(c_be), omega_body_radps=np.array(omega_b),
        throttle=float(getattr(cmd, 'throttle', 0.0)), c_a=float(getattr(cmd, 'c_a', 1.0)))
