"""Static equilibrium of the towed cable (steady, straight flight) in the vertical plane of the flight path.

Plane axes: x horizontal, pointing backward (opposite the horizontal air velocity), z down (along gravity).
The cable moves through the air with u = V (-cos gamma, -sin gamma) (gamma: flight-path angle, climb > 0).
Integrated along the unstretched arc length s from the device (s = 0) to the aircraft (s = L)
(an initial-value problem, since every load at the device end is known; scipy ``solve_ivp``, DOP853):

    dT/ds = -(mu g z_hat + (1 + |T|/EA) f_drag(t)),        dp/ds = (1 + |T|/EA) t,     t = T / |T|,
    T(0) = -(D u_hat_flow + W z_hat)                       (the device's drag D and weight W pull the cable),

with T the tension force the upper part exerts on the lower part (|T| the tension, t pointing towards the
aircraft), p the position relative to the device and f_drag the cross-flow drag per stretched length
(``drag.drag_forces_core``, normal Cd_n and tangential Cd_t on pi d). Classical towed-cable statics
(e.g. Pode 1951, DTMB report 687; the weightless normal-drag case has the closed form in
shared/reference/README.md sec. 3, which the tests check).

Angles are measured below the horizontal, backward: the cable leaves the aircraft at ``angle_aircraft_rad``
and meets the device at ``angle_device_rad``; ``chord_angle_rad`` is the straight line attachment -> device.
The cable frame's phi (``CableParams.phi_rad``) is measured from the AC body -x axis, which lies at the body
pitch below the backward horizontal, so phi = angle - pitch: ``phi_chord_rad`` (the natural initial phi of a
straight, clamped modal beam: its undeformed x axis is the chord) and ``phi_tangent_rad`` (the cable's tangent
at the aircraft).
"""
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import ConfigError, RangeError
from .drag import drag_forces_core
from .envfields import env_arrays


@dataclass(frozen=True)
class TowedEquilibrium:
    device_behind_m: float          # CD behind the attachment, horizontal [m]
    device_below_m: float           # CD below the attachment [m]
    tension_aircraft_N: float
    tension_device_N: float
    angle_aircraft_rad: float       # cable tangent below the backward horizontal, at the aircraft
    angle_device_rad: float         # ... at the device
    chord_angle_rad: float          # attachment -> device line below the backward horizontal
    phi_chord_rad: float            # chord angle - body pitch: initial phi of a straight (modal) beam
    phi_tangent_rad: float          # tangent angle at the aircraft - body pitch
    s_m: np.ndarray                 # (n,) unstretched arc length from the aircraft
    x_behind_m: np.ndarray          # (n,) shape points relative to the attachment
    z_below_m: np.ndarray           # (n,)
    tension_N: np.ndarray           # (n,)
    flight_path_angle_rad: float = 0.0

    @property
    def stretched_length_m(self):
        return float(np.sum(np.hypot(np.diff(self.x_behind_m), np.diff(self.z_below_m))))


def _num(name, v, lo=None, strict=False):
    if not (isinstance(v, (int, float, np.floating, np.integer)) and np.isfinite(v)):
        raise ConfigError(f'towed_equilibrium: {name} must be a finite number, got {v!r}')
    if lo is not None and (v < lo or (strict and v == lo)):
        raise ConfigError(f'towed_equilibrium: {name} must be {">" if strict else ">="} {lo}, got {v!r}')
    return float(v)


def towed_equilibrium(v_air_mps, density_kgpm3, device_drag_N, device_weight_N, params, gravity_mps2=9.80665,
                      n=101, flight_path_angle_rad=0.0, body_pitch_rad=0.0, extensible=True, s_eval_m=None,
                      rtol=1e-10):
    """Towed static equilibrium (see module docstring) -> TowedEquilibrium.

    v_air_mps: airspeed; density_kgpm3: air density (uniform along the cable); device_drag_N, device_weight_N:
    the device's drag (along the flow) and weight (minus any lift) at this airspeed; params: CableParams
    (length, mass, EA, diameter, Cd_n, Cd_t); gravity_mps2 acts on the cable (0: weightless cable);
    n: number of shape points (equally spaced in s) unless ``s_eval_m`` (arc lengths from the aircraft) is given;
    extensible: include the stretch |T|/EA.
    """
    v = _num('v_air_mps', v_air_mps, 0.0)
    rho = _num('density_kgpm3', density_kgpm3, 0.0)
    dd = _num('device_drag_N', device_drag_N, 0.0)
    dw = _num('device_weight_N', device_weight_N)
    g = _num('gravity_mps2', gravity_mps2, 0.0)
    gam = _num('flight_path_angle_rad', flight_path_angle_rad)
    pitch = _num('body_pitch_rad', body_pitch_rad)
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ConfigError(f'towed_equilibrium: n must be an integer >= 2, got {n!r}')
    if dd == 0.0 and dw == 0.0 and g == 0.0:
        raise RangeError('towed_equilibrium: no load on the cable (device_drag_N = device_weight_N = 0 and '
                         'gravity_mps2 = 0): the tension is zero and the shape undefined')
    p = params
    length = p.length_m
    mu = p.mass_per_length_kgpm
    ea = p.ea_N if extensible else np.inf
    u = v * np.array([-np.cos(gam), -np.sin(gam)])          # cable velocity relative to the air (x back, z down)
    flow = -u / v if v > 0.0 else np.array([1.0, 0.0])      # direction of the relative flow past the cable
    q = 0.5 * rho * p.diameter_m
    kn, kt = q * p.cd_normal, q * p.cd_tangential * np.pi
    u3 = np.array([[u[0], 0.0, u[1]]])
    weight = np.array([0.0, mu * g])

    def rhs(_s, y):
        tv = y[:2]
        tn = float(np.hypot(tv[0], tv[1]))
        if tn <= 0.0:
            raise RangeError('towed_equilibrium: the tension vanished along the cable (slack cable): '
                             'no towed equilibrium for these loads')
        t = tv / tn
        stretch = 1.0 + tn / ea
        fd = drag_forces_core(u3, np.array([[t[0], 0.0, t[1]]]), kn, kt)[0]
        dt_ds = -(weight + stretch * np.array([fd[0], fd[2]]))
        return np.concatenate((dt_ds, stretch * t))

    y0 = np.concatenate((-(dd * flow + dw * np.array([0.0, 1.0])), np.zeros(2)))
    if s_eval_m is None:
        s_ac = np.linspace(0.0, length, n)
    else:
        s_ac = np.asarray(s_eval_m, dtype=float).reshape(-1)
        if np.any(s_ac < 0.0) or np.any(s_ac > length) or not np.all(np.isfinite(s_ac)):
            raise ConfigError(f'towed_equilibrium: s_eval_m must lie in [0, {length}] m')
    s_dev = np.sort(np.unique(np.concatenate((length - s_ac, [0.0, length]))))
    sol = solve_ivp(rhs, (0.0, length), y0, method='DOP853', t_eval=s_dev, rtol=rtol,
                    atol=1e-9 * max(1.0, abs(dd) + abs(dw)))
    if not sol.success:
        raise RangeError(f'towed_equilibrium: integration failed: {sol.message}')
    y_end = sol.y[:, -1]
    p_ac = y_end[2:]                                 # aircraft relative to the device
    idx = np.clip(np.searchsorted(sol.t, length - s_ac), 0, sol.t.size - 1)   # t_eval holds these points
    x_rel = sol.y[2, idx] - p_ac[0]
    z_rel = sol.y[3, idx] - p_ac[1]
    ten = np.hypot(sol.y[0, idx], sol.y[1, idx])
    t_ac = y_end[:2] / np.hypot(*y_end[:2])
    t_dev = y0[:2] / np.hypot(*y0[:2])
    ang_ac = float(np.arctan2(-t_ac[1], -t_ac[0]))
    ang_dev = float(np.arctan2(-t_dev[1], -t_dev[0]))
    behind, below = float(-p_ac[0]), float(-p_ac[1])
    chord = float(np.arctan2(below, behind))
    return TowedEquilibrium(behind, below, float(np.hypot(*y_end[:2])), float(np.hypot(*y0[:2])), ang_ac, ang_dev,
                            chord, chord - pitch, ang_ac - pitch, s_ac, x_rel, z_rel, ten, gam)


@dataclass(frozen=True)
class EquilibriumPlane:
    """The vertical plane of the attachment's air velocity, where the towed statics lives (ECEF unit vectors)."""
    e_back: np.ndarray              # horizontal, opposite the horizontal air velocity
    e_down: np.ndarray              # along the local gravity
    airspeed_mps: float
    density_kgpm3: float
    gravity_mps2: float
    flight_path_angle_rad: float    # of the air velocity (climb > 0)


def equilibrium_plane(r_att_ecef_m, v_att_ecef_mps, env) -> EquilibriumPlane:
    """The statics' plane and air data at the attachment (env sampled there: density, wind, gravity)."""
    r_att = np.asarray(r_att_ecef_m, dtype=float).reshape(3)
    v_att = np.asarray(v_att_ecef_mps, dtype=float).reshape(3)
    if env is None:
        raise ConfigError("cable initialize mode='equilibrium' needs env (air density, wind, gravity)")
    g, rho, wind, _ = env_arrays(env, r_att[None, :])
    sample = env.sample(r_att[None, :]) if hasattr(env, 'sample') else env
    gn = float(np.linalg.norm(g[0]))
    e_down = g[0] / gn if gn > 0.0 else np.asarray(sample.dcm_ned_from_ecef, dtype=float).reshape(-1, 3, 3)[0, 2]
    v_air = v_att - wind[0]
    v_h = v_air - (v_air @ e_down) * e_down
    vh = float(np.linalg.norm(v_h))
    if vh <= 0.0:
        raise ConfigError("cable initialize mode='equilibrium' needs a horizontal airspeed at the attachment")
    return EquilibriumPlane(-v_h / vh, e_down, float(np.linalg.norm(v_air)), float(rho[0]), gn,
                            float(np.arctan2(-(v_air @ e_down), vh)))


def device_loads_in_plane(load_ecef_N, plane: EquilibriumPlane) -> tuple:
    """(device_drag_N, device_weight_N) for ``towed_equilibrium`` from the device's total load ``load_ecef_N`` (its
    aerodynamic force plus its weight, ECEF): the oblique components along the flow and along down whose sum is
    the load's projection on the plane, load = D e_flow + W e_down (+ a sideways rest the planar statics drops).
    Orthogonal projections (D = load . e_flow) would be off by the flight-path angle times the other load when the
    flow is not horizontal (45 N of 3 kN for the 1 deg descent of study 1)."""
    f = np.asarray(load_ecef_N, dtype=float).reshape(3)
    gam = plane.flight_path_angle_rad
    e_flow = np.cos(gam) * plane.e_back + np.sin(gam) * plane.e_down   # -u_hat of the module docstring
    a, b, c = float(f @ e_flow), float(f @ plane.e_down), float(e_flow @ plane.e_down)
    det = 1.0 - c * c
    return (a - c * b) / det, (b - c * a) / det


def device_pull_ecef_N(equilibrium: TowedEquilibrium, plane: EquilibriumPlane) -> np.ndarray:
    """The force the cable exerts on the device in the equilibrium (ECEF): the device-end tension along the tangent
    towards the aircraft, T_dev (-cos a e_back - sin a e_down), a = ``angle_device_rad``; it balances the device's
    drag and net weight (``T(0)`` of the module docstring)."""
    a = equilibrium.angle_device_rad
    return equilibrium.tension_device_N * -(np.cos(a) * plane.e_back + np.sin(a) * plane.e_down)


def equilibrium_for(params, plane: EquilibriumPlane, device_drag_N, device_weight_N, s_eval_m=None):
    """``towed_equilibrium`` at the plane's air data for the device's drag and weight (ConfigError if missing)."""
    if device_drag_N is None or device_weight_N is None:
        raise ConfigError("cable initialize mode='equilibrium' needs equilibrium=TowedEquilibrium or "
                          'device_drag_N and device_weight_N')
    return towed_equilibrium(plane.airspeed_mps, plane.density_kgpm3, device_drag_N, device_weight_N, params,
                             gravity_mps2=plane.gravity_mps2, flight_path_angle_rad=plane.flight_path_angle_rad,
                             s_eval_m=s_eval_m)


def equilibrium_points_ecef(params, r_att_ecef_m, v_att_ecef_mps, env, s_points_m, equilibrium=None,
                            device_drag_N=None, device_weight_N=None):
    """Positions (n, 3) and velocities (n, 3) of cable points at unstretched arc lengths ``s_points_m`` from the
    attachment on the towed equilibrium shape, placed in the vertical plane of the attachment's air velocity
    (env sampled at the attachment: density, wind, gravity); all points move with the attachment."""
    r_att = np.asarray(r_att_ecef_m, dtype=float).reshape(3)
    v_att = np.asarray(v_att_ecef_mps, dtype=float).reshape(3)
    plane = equilibrium_plane(r_att, v_att, env)
    s = np.asarray(s_points_m, dtype=float).reshape(-1)
    if equilibrium is None:
        equilibrium = equilibrium_for(params, plane, device_drag_N, device_weight_N, s_eval_m=s)
        x, z = equilibrium.x_behind_m, equilibrium.z_below_m
    else:
        x = np.interp(s, equilibrium.s_m, equilibrium.x_behind_m)
        z = np.interp(s, equilibrium.s_m, equilibrium.z_below_m)
    r = r_att + x[:, None] * plane.e_back + z[:, None] * plane.e_down
    return r, np.broadcast_to(v_att, r.shape).copy()
