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

from .constants import G0_MPS2, WGS84_A_M, WGS84_B_M, WGS84_E2
from .coupling import ConstantForce, ImpedanceForce
from .earth import flight_path_angles, geocentric_from_ecef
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


def _forces(v_list, vehicle, cmd, rho, a_sound, wind, c_ne, full=False, c_bn=None):
    """Aerodynamic + thrust force in ECEF [N] (tuple) from one point's environment; ``full``: also a dict of details.

    Scalar code on Python floats (numpy calls on 3-vectors cost more than the arithmetic). ``c_ne``: C_ned_from_ecef
    (3x3 array or rows of floats); ``c_bn``: rows of the aircraft's C_body_from_ned if already known (per step)."""
    if isinstance(c_ne, np.ndarray):
        c_ne = c_ne.tolist()
    vair = (v_list[0] - wind[0], v_list[1] - wind[1], v_list[2] - wind[2])
    vmag = math.sqrt(vair[0] * vair[0] + vair[1] * vair[1] + vair[2] * vair[2])
    qs = 0.5 * rho * vmag * vmag * vehicle.reference_area_m2
    mach = vmag / a_sound if a_sound > 0 else 0.0
    if vehicle.kind == 'glider':
        alpha, mu, beta = cmd.alpha_rad, cmd.mu_rad, cmd.beta_rad
        co = vehicle.aero.coefficients(alpha, mach, beta)
        cl, cd, cy = co.CL, co.CD, co.CY
        if vmag > _V_MIN_MPS:
            xw, yw, zw, y0, z0 = _wind_axes(vair, vmag, c_ne, mu)
            fx, fy, fz = -qs * cd, qs * cy, -qs * cl
            f = (fx * xw[0] + fy * yw[0] + fz * zw[0], fx * xw[1] + fy * yw[1] + fz * zw[1],
                 fx * xw[2] + fy * yw[2] + fz * zw[2])
        else:
            f = (0.0, 0.0, 0.0)
        if not full:
            return f
        thrust = 0.0
        if vmag > _V_MIN_MPS:
            c_we = np.array((xw, yw, zw))
            c_be = dcm_body_from_wind(alpha, beta) @ c_we
        else:
            c_be = np.array(c_ne)
            xw, yw, zw = tuple(c_ne[0]), tuple(c_ne[1]), tuple(c_ne[2])
    else:
        if c_bn is None:
            c_bn = _dcm_body_from_ned_rows(cmd.psi_rad, cmd.theta_rad, 0.0)
        n0, n1, n2 = c_ne
        b0, b1, b2 = c_bn
        # air velocity in NED, then in body axes (C_be = C_bn C_ne)
        vn = (n0[0] * vair[0] + n0[1] * vair[1] + n0[2] * vair[2], n1[0] * vair[0] + n1[1] * vair[1] + n1[2] * vair[2],
              n2[0] * vair[0] + n2[1] * vair[1] + n2[2] * vair[2])
        if vmag > _V_MIN_MPS:
            vb0 = b0[0] * vn[0] + b0[1] * vn[1] + b0[2] * vn[2]
            vb1 = b1[0] * vn[0] + b1[1] * vn[1] + b1[2] * vn[2]
            vb2 = b2[0] * vn[0] + b2[1] * vn[1] + b2[2] * vn[2]
            alpha = math.atan2(vb2, vb0)
            beta = math.asin(max(-1.0, min(1.0, vb1 / vmag)))
        else:
            alpha = beta = 0.0
        co = vehicle.aero.coefficients(alpha, mach, beta)
        cl, cd, cy = co.CL, co.CD * cmd.c_a, co.CY
        thrust = cmd.throttle * vehicle.propulsion.max_thrust_N(rho, mach)
        # body force C_bw [-D, Y, -L] + [T, 0, 0] (C_bw of dcm_body_from_wind), then to NED (C_bn^T), ECEF (C_ne^T)
        ca, sa = math.cos(alpha), math.sin(alpha)
        cb, sb = math.cos(beta), math.sin(beta)
        fw0, fw1, fw2 = -qs * cd, qs * cy, -qs * cl
        fb0 = ca * cb * fw0 + -ca * sb * fw1 + -sa * fw2 + thrust
        fb1 = sb * fw0 + cb * fw1
        fb2 = sa * cb * fw0 + -sa * sb * fw1 + ca * fw2
        fn0 = b0[0] * fb0 + b1[0] * fb1 + b2[0] * fb2
        fn1 = b0[1] * fb0 + b1[1] * fb1 + b2[1] * fb2
        fn2 = b0[2] * fb0 + b1[2] * fb1 + b2[2] * fb2
        f = (n0[0] * fn0 + n1[0] * fn1 + n2[0] * fn2, n0[1] * fn0 + n1[1] * fn1 + n2[1] * fn2,
             n0[2] * fn0 + n1[2] * fn1 + n2[2] * fn2)
        if not full:
            return f
        c_be = np.array(c_bn) @ np.array(c_ne)
        c_we = dcm_body_from_wind(alpha, beta).T @ c_be
        xw, yw, zw = tuple(c_we[0]), tuple(c_we[1]), tuple(c_we[2])
        if vmag > _V_MIN_MPS:
            _, _, _, y0, z0 = _wind_axes(vair, vmag, c_ne, 0.0)
            mu = math.atan2(-(zw[0] * y0[0] + zw[1] * y0[1] + zw[2] * y0[2]), zw[0] * z0[0] + zw[1] * z0[1] + zw[2] * z0[2])
        else:
            mu = 0.0
    details = dict(airspeed_mps=vmag, mach=mach, dynamic_pressure_Pa=qs / vehicle.reference_area_m2,
                   alpha_rad=alpha, beta_rad=beta, mu_rad=mu, CL=cl, CD=cd, CY=cy,
                   lift_N=qs * cl, drag_N=qs * cd, side_force_N=qs * cy, thrust_N=thrust,
                   aero_clamped=bool(co.clamped), c_be=c_be, c_we=np.array((xw, yw, zw)),
                   f_thrust_ecef_N=(c_be[0] * thrust))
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
        return f_ext._float_function()
    if type(f_ext) is ConstantForce:
        fc = np.asarray(f_ext.f_ecef_N, dtype=float).tolist()
        return lambda tau, x: fc
    if callable(f_ext):
        return lambda tau, x: f_ext(tau, np.array(x))
    fc = np.asarray(f_ext, dtype=float).tolist()
    return lambda tau, x: fc


def _point(es, i=0):
    return (float(es.density_kgpm3[i]), float(es.speed_of_sound_mps[i]), es.wind_ecef_mps[i].tolist(),
            es.dcm_ned_from_ecef[i], es.gravity_ecef_mps2[i])


def _env_point_function(env):
    """r (3 floats) -> (density, speed of sound, wind (3), C_ned_from_ecef rows, gravity (3)) as Python floats.

    An environment may provide ``_point_values(r)`` doing exactly this (``LinearizedEnvironment``: a scalar
    evaluation of its expansion); otherwise one ``env.sample`` call per evaluation."""
    fast = getattr(env, '_point_values', None)
    if fast is not None:
        return fast

    def point(r):
        es = env.sample(np.array(r))
        return (float(es.density_kgpm3[0]), float(es.speed_of_sound_mps[0]), es.wind_ecef_mps[0].tolist(),
                np.asarray(es.dcm_ned_from_ecef[0]).tolist(), es.gravity_ecef_mps2[0].tolist())
    return point


def _accel_function(vehicle, cmd, env, f_ext):
    """acc(tau, x) -> (ax, ay, az) [m/s^2] for a state x of 6 Python floats at stage time tau, with the per-step
    constants (mass, rotation rate, an aircraft's C_body_from_ned, the environment access, the external force's
    form) resolved once. ``cmd`` must already be validated and saturated."""
    m = vehicle.mass_kg
    w = float(env.omega_ecef_radps[2])
    point = _env_point_function(env)
    c_bn = _dcm_body_from_ned_rows(cmd.psi_rad, cmd.theta_rad, 0.0) if vehicle.kind != 'glider' else None
    ext = _ext_force_function(f_ext)

    def acc(tau, x):
        rho, a_s, wind, c_ne, g = point(x[:3])
        v = x[3:]
        f = _forces(v, vehicle, cmd, rho, a_s, wind, c_ne, c_bn=c_bn)
        ax = f[0] / m + g[0] + 2.0 * w * v[1]
        ay = f[1] / m + g[1] - 2.0 * w * v[0]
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


def rk4_step(t, dt, x, vehicle, command, env, f_ext=None):
    """One classical RK4 step of length dt from (t, x); f_ext(tau, x) sees tau = 0, dt/2, dt."""
    cmd, _ = vehicle.saturate_command(command)
    x = np.asarray(x, dtype=float)
    _check_state(x, vehicle, t)
    x_new = _rk4(t, dt, x, vehicle, cmd, env, f_ext)
    _check_state(x_new, vehicle, t + dt)
    return x_new


def is_stiff(f_ext, mass_kg, dt):
    """True if an ImpedanceForce is too stiff for explicit RK4 at step dt (see module docstring)."""
    if not isinstance(f_ext, ImpedanceForce):
        return False
    # Frobenius norms: cheap upper bounds of the spectral norms (conservative: may pick the implicit path early)
    k = float(np.sqrt(np.sum(np.square(f_ext.stiffness_Npm))))
    c = float(np.sqrt(np.sum(np.square(f_ext.damping_Nspm))))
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
    w = float(env.omega_ecef_radps[2])
    c_bn = _dcm_body_from_ned_rows(cmd.psi_rad, cmd.theta_rad, 0.0) if vehicle.kind != 'glider' else None

    def acc(vl):
        f = _forces(vl, vehicle, cmd, rho, a_s, wind, c_ne, c_bn=c_bn)
        return (f[0] / m + g[0] + 2.0 * w * vl[1], f[1] / m + g[1] - 2.0 * w * vl[0], f[2] / m + g[2])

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
    cmd, _ = vehicle.saturate_command(command)
    x = np.asarray(x, dtype=float)
    _check_state(x, vehicle, t)
    x_new = _splitting_step(t, dt, x, vehicle, cmd, env, impedance)
    _check_state(x_new, vehicle, t + dt)
    return x_new


def step(t, dt, x, vehicle, command, env, f_ext=None):
    """Advance one vehicle by dt: RK4, or the implicit-impedance splitting for a stiff ImpedanceForce."""
    cmd, _ = vehicle.saturate_command(command)
    x = np.asarray(x, dtype=float)
    _check_state(x, vehicle, t)
    if is_stiff(f_ext, vehicle.mass_kg, dt):
        x_new = _splitting_step(t, dt, x, vehicle, cmd, env, f_ext)
    else:
        x_new = _rk4(t, dt, x, vehicle, cmd, env, f_ext)
    _check_state(x_new, vehicle, t + dt)
    return x_new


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


def transport_rate_ned(lat_rad, alt_m, v_ned_mps):
    """Rotation rate of the NED frame w.r.t. ECEF, in NED [rad/s] (Titterton & Weston, Strapdown INS, eq. 3.72)."""
    s = math.sin(lat_rad)
    w = math.sqrt(1.0 - WGS84_E2 * s * s)
    rn = WGS84_A_M / w
    rm = WGS84_A_M * (1.0 - WGS84_E2) / w ** 3
    vn, ve = float(v_ned_mps[0]), float(v_ned_mps[1])
    return np.array((ve / (rn + alt_m), -vn / (rm + alt_m), -ve * math.tan(lat_rad) / (rn + alt_m)))


def vehicle_outputs(t, x, vehicle, command, env, f_ext_ecef_N=None):
    """All outputs of one vehicle (``VehicleOutputs``); ``f_ext_ecef_N``: the external force acting now [N]."""
    cmd, saturated = vehicle.saturate_command(command)
    x = np.asarray(x, dtype=float)
    es = env.sample(x[:3])
    rho, a_s, wind, c_ne, g = _point(es)
    v = x[3:]
    f, d = _forces(v.tolist(), vehicle, cmd, rho, a_s, wind, c_ne, full=True)
    f = np.array(f)
    fe = np.zeros(3) if f_ext_ecef_N is None else np.asarray(f_ext_ecef_N, dtype=float).reshape(3)
    m = vehicle.mass_kg
    w = env.omega_ecef_radps
    acc = (f + fe) / m + g - 2.0 * np.array(_cross(np.asarray(w, dtype=float).tolist(), v.tolist()))
    lat_gc, lon_gc, rad = geocentric_from_ecef(x[:3])
    r_ell = WGS84_A_M * WGS84_B_M / math.hypot(WGS84_B_M * math.cos(lat_gc), WGS84_A_M * math.sin(lat_gc))
    v_ned = c_ne @ v
    gamma, chi = flight_path_angles(v_ned)
    n = (f + fe) / (m * G0_MPS2)
    n_w = d['c_we'] @ n
    c_be = d['c_be']
    c_bn = c_be @ c_ne.T
    psi, theta, phi = euler_from_dcm_body_from_ned(c_bn)
    if getattr(env, 'flat_earth_origin', None) is None:
        omega_b = c_bn @ transport_rate_ned(float(es.lat_rad[0]), float(es.alt_m[0]), v_ned)
    else:
        omega_b = np.zeros(3)
    return VehicleOutputs(
        t_s=float(t), lat_geodetic_rad=float(es.lat_rad[0]), lon_rad=float(es.lon_rad[0]),
        alt_geodetic_m=float(es.alt_m[0]), lat_geocentric_rad=float(lat_gc), radius_geocentric_m=float(rad),
        alt_geocentric_m=float(rad - r_ell), r_ecef_m=x[:3].copy(), v_ecef_mps=v.copy(), v_ned_mps=v_ned,
        ground_speed_mps=float(np.linalg.norm(v)), gamma_rad=float(gamma), chi_rad=float(chi),
        airspeed_mps=d['airspeed_mps'], mach=d['mach'], dynamic_pressure_Pa=d['dynamic_pressure_Pa'],
        density_kgpm3=rho, alpha_rad=d['alpha_rad'], beta_rad=d['beta_rad'], mu_rad=d['mu_rad'],
        CL=d['CL'], CD=d['CD'], CY=d['CY'], lift_N=d['lift_N'], drag_N=d['drag_N'], side_force_N=d['side_force_N'],
        thrust_N=d['thrust_N'], f_aero_thrust_ecef_N=f, f_ext_ecef_N=fe, accel_ecef_mps2=acc,
        load_factor_wind=n_w, load_factor_body=c_be @ n, load_factor=float(-n_w[2]),
        load_factor_total=float(np.linalg.norm(n)), aero_clamped=d['aero_clamped'],
        command_saturated=bool(saturated), psi_rad=psi, theta_rad=theta, phi_rad=phi,
        dcm_body_from_ecef=c_be, omega_body_radps=omega_b,
        throttle=float(getattr(cmd, 'throttle', 0.0)), c_a=float(getattr(cmd, 'c_a', 1.0)))
