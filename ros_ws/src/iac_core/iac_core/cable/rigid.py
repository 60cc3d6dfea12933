"""Rigid cable: the paper's option with the elastic coordinates removed.

The cable is the straight, undeformed line r(s) = r_att + s x_c, 0 <= s <= L, clamped at the AC attachment
(``cable_frame``: body -x rotated by phi about body y) and moving rigidly with the AC:
v(s) = v_att + w_ecef x (s x_c), w_ecef = C_be^T w_body. It has no state of its own.

The CD (ball joint at the tip) is held at the undeformed tip r_tip = r_att + L x_c by a stiff penalty
spring-damper (a constraint realized by penalty; e.g. Wriggers, *Computational Contact Mechanics* 2006, ch. 6):

    F_cd = -k_p (r_cd - r_tip) - c_p (v_cd - v_tip),   k_p = M_cd w_c^2,   c_p = 2 zeta_c M_cd w_c,

with the CD mass M_cd, the constraint frequency w_c and damping ratio zeta_c (parameters). The force is linear
in the CD state, so the returned impedance K = -k_p I, C = -c_p I is exact; the CD's dynamics integrates it
exactly over the macro step (``dynamics.step``'s exponential integrator), so any w_c is stable and the force at
the step boundaries is the continuous solution's; the constraint error |r_cd - r_tip| = |F| / k_p shrinks as
1 / w_c^2.

Distributed loads at ``n_points`` equally spaced points (ends included, trapezoidal weights w_i): the weight
mu w_i g(r), the cross-flow drag of ``drag.cable_drag_ecef_N`` with each point's own airspeed and atmosphere, and
the Coriolis and relative inertia force of the cable's mass, -mu w_i (2 W x v_i + a_i - a_ac), a_i - a_ac =
w x (w x (o + s x_c)) the points' centripetal acceleration about the AC's centre of mass (o the attachment offset;
the body's angular acceleration is not in the contract). They are carried by the clamp: the force on the AC is
minus the force on the CD plus their resultant, and the moment about the attachment is their first moment plus
the tip moment L x_c x (-F_cd) and the first moment of the inertia -m_i a_ac. The cable's translational inertia
-m a_ac is not in the force: the whole cable moves with the AC (``end_masses_kg`` = (m, 0)), so the AC's
integrator carries it (``dynamics.step(..., added_mass_kg=m)``, ``MonolithicRunner``).

Start: ``initialize(mode='equilibrium')`` places the CD at its static penalty offset from the tip,
r_tip - F_pull / k_p, where the spring carries the statics' device pull (``statics.device_pull_ecef_N``) and the
CD's Coriolis force, and returns that ``DeviceEnd``.
"""
import math

import numpy as np

from ..errors import ConfigError, StateError
from .base import (CableEnds, CableModel, CableOutputs, CableParams, CableStepResult, DeviceEnd, EndForces,
                   _cross3, body_vector_path_ecef, cable_axis_body, end_paths)
from .common import check_dt, check_ends, resolve_ends
from .drag import drag_forces_core
from .envfields import _finite, env_arrays


# Fixed-point passes of the equilibrium start with a device load: the CD moves by |F| / k_p (~9 mm in study 1), its
# aerodynamic load changes by ~1e-6 of itself per mm, so two passes converge to rounding; three for margin
RIGID_START_ITERATIONS = 3


class RigidCable(CableModel):
    """Rigid straight cable with a penalty ball joint to the CD (see the module docstring).

    Options: ``device_mass_kg`` (135, the paper's CD), ``constraint_frequency_radps`` (w_c, 50 rad/s),
    ``constraint_damping_ratio`` (zeta_c, 1: critically damped), ``n_points`` (load points, >= 2).
    """

    name = 'rigid'

    def __init__(self, params: CableParams, device_mass_kg: float = 135.0, constraint_frequency_radps: float = 50.0,
                 constraint_damping_ratio: float = 1.0, n_points: int = 21):
        super().__init__(params)
        for name, v in (('device_mass_kg', device_mass_kg), ('constraint_frequency_radps', constraint_frequency_radps)):
            if not (isinstance(v, (int, float, np.floating, np.integer)) and np.isfinite(v) and v > 0):
                raise ConfigError(f'cable.{name} must be a finite number > 0, got {v!r}')
        if not (np.isfinite(constraint_damping_ratio) and constraint_damping_ratio >= 0):
            raise ConfigError('cable.constraint_damping_ratio must be finite and >= 0, '
                              f'got {constraint_damping_ratio!r}')
        if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 2:
            raise ConfigError(f'cable.n_points must be an integer >= 2, got {n_points!r}')
        self.device_mass_kg = float(device_mass_kg)
        self.k_p_Npm = self.device_mass_kg * constraint_frequency_radps**2
        self.c_p_Nspm = 2.0 * constraint_damping_ratio * self.device_mass_kg * constraint_frequency_radps
        self.n_points = int(n_points)
        L = params.length_m
        self.s_m = np.linspace(0.0, L, self.n_points)
        w = np.full(self.n_points, L / (self.n_points - 1))
        w[0] = w[-1] = 0.5 * w[0]
        self.weights_m = w                       # trapezoidal quadrature weights
        self._m_points_kg = params.mass_per_length_kgpm * w
        self._x_c_b = cable_axis_body(params)
        self._off_b = np.asarray(params.attachment_offset_body_m, dtype=float)
        self._has_offset = bool(np.any(self._off_b != 0.0))
        self._k = -self.k_p_Npm * np.eye(3)
        self._c = -self.c_p_Nspm * np.eye(3)
        self._last_ends = None
        self._held_env = None

    @property
    def state_size(self) -> int:
        return 0

    @property
    def end_masses_kg(self) -> tuple:
        """(AC end, CD end): the whole cable moves with the AC, whose integrator carries its translational
        inertia (module docstring)."""
        return (self.params.mass_kg, 0.0)

    def get_state(self) -> np.ndarray:
        return np.zeros(0)

    def set_state(self, y: np.ndarray) -> None:
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.size != 0:
            raise StateError(f'rigid cable has no state, got {y.size} values')

    def initialize(self, ends: CableEnds, env=None, mode: str = 'straight', equilibrium=None,
                   device_drag_N: 'float | None' = None, device_weight_N: 'float | None' = None,
                   device_load=None) -> 'DeviceEnd | None':
        """The cable is always the straight line of the cable frame (start near the towed equilibrium by setting
        ``params.phi_rad`` from ``statics.towed_equilibrium(...).phi_chord_rad``). 'straight': returns None (the
        CD stays where ``ends`` put it). 'equilibrium': returns the ``DeviceEnd`` at the penalty spring's static
        offset from the tip, r_tip - F_pull / k_p, moving with the tip (velocity and acceleration), where F_pull
        balances the CD's own load in that motion: -``device_load(r, v, a)`` (m (a_own(r, v) - a): its
        aerodynamics, weight and Coriolis force less its inertia; the assembly passes it; evaluated at the offset
        point, ``RIGID_START_ITERATIONS`` fixed-point passes), else the statics' device pull (``equilibrium``, a
        TowedEquilibrium, or ``device_drag_N`` and ``device_weight_N``; env needed) plus the CD's Coriolis force
        2 M_cd w x v (steady, unaccelerated motion with the tip)."""
        check_ends(ends)
        if mode not in ('straight', 'equilibrium'):
            raise ConfigError(f"cable initialize mode must be 'straight' or 'equilibrium', got {mode!r}")
        device = None
        if mode == 'equilibrium':
            r_att, v_att, x_c, w = self._frame(ends)
            pts, vel = self._kinematics(r_att, v_att, x_c, w)
            if device_load is not None:
                a_tip = np.asarray(ends.aircraft.a_ecef_mps2, dtype=float) + self._point_accel(ends, x_c, w)[-1]
                r_cd = pts[-1]
                for _ in range(RIGID_START_ITERATIONS):   # the CD's aerodynamics at its own point (mm away)
                    pull = -np.asarray(device_load(r_cd, vel[-1], a_tip), dtype=float).reshape(3)
                    r_cd = pts[-1] - pull / self.k_p_Npm
                device = DeviceEnd(r_cd, vel[-1], a_tip)
            else:
                from .statics import device_pull_ecef_N, equilibrium_for, equilibrium_plane
                plane = equilibrium_plane(r_att, v_att, env)
                if equilibrium is None:
                    equilibrium = equilibrium_for(self.params, plane, device_drag_N, device_weight_N)
                # the statics' pull plus the CD's Coriolis force 2 M w x v (the statics has no Earth rotation; the
                # CD moving steadily with the tip needs it from the cable)
                omega = env_arrays(env, pts[-1:])[3]
                pull = device_pull_ecef_N(equilibrium, plane) + 2.0 * self.device_mass_kg * np.cross(omega, vel[-1])
                device = DeviceEnd(pts[-1] - pull / self.k_p_Npm, vel[-1], np.zeros(3))
            ends = CableEnds(ends.aircraft, device)
        self._last_ends = ends
        return device

    # ------------------------------------------------------------------ kinematics and loads
    def _kinematics(self, r_att, v_att, x_c, w_ecef):
        """Points (n, 3) and their velocities on the straight cable."""
        rel = self.s_m[:, None] * x_c
        wx = np.array([w_ecef[1] * x_c[2] - w_ecef[2] * x_c[1], w_ecef[2] * x_c[0] - w_ecef[0] * x_c[2],
                       w_ecef[0] * x_c[1] - w_ecef[1] * x_c[0]])
        return r_att + rel, v_att + self.s_m[:, None] * wx

    def _frame(self, ends, tau=None):
        """(r_att, v_att, x_c, w_ecef) at the step start, or extrapolated by tau (as CableEnds.extrapolate)."""
        ac = ends.aircraft
        if tau is None:
            c = ac.dcm_body_from_ecef
            w_ecef = ac.omega_body_radps @ c
            off = self._off_b
            r_att = ac.r_ecef_m + off @ c
            v_att = ac.v_ecef_mps + self._w_x_off(ac.omega_body_radps) @ c if self._has_offset else ac.v_ecef_mps
            return r_att, v_att, self._x_c_b @ c, w_ecef
        ra, va, _, _ = end_paths(self.params, ends, np.array([tau]))
        x_c = body_vector_path_ecef(ac, [tau], self._x_c_b)[0]
        w_ecef = body_vector_path_ecef(ac, [tau], ac.omega_body_radps)[0]
        return ra[0], va[0], x_c, w_ecef

    def _w_x_off(self, w):
        o = self._off_b
        return np.array([w[1] * o[2] - w[2] * o[1], w[2] * o[0] - w[0] * o[2], w[0] * o[1] - w[1] * o[0]])

    def _point_accel(self, ends, x_c, w_ecef):
        """Accelerations (n, 3) of the load points relative to the AC's centre of mass: w x (w x (o + s x_c))."""
        ac = ends.aircraft
        a_off = np.zeros(3)
        if self._has_offset:
            a_off = _cross3(ac.omega_body_radps, self._w_x_off(ac.omega_body_radps)) @ ac.dcm_body_from_ecef
        wwx = _cross3(w_ecef, _cross3(w_ecef, x_c))
        return a_off + self.s_m[:, None] * wwx

    def _loads(self, pts, vel, acc, x_c, g, rho, wind, omega):
        """Per-point (weight + relative inertia + Coriolis + drag (n, 3), drag (n, 3) or None)."""
        p = self.params
        m = self._m_points_kg[:, None]
        wxv = np.empty_like(vel)             # omega x v per row (np.cross's arithmetic, without its overhead)
        wxv[:, 0] = omega[1] * vel[:, 2] - omega[2] * vel[:, 1]
        wxv[:, 1] = omega[2] * vel[:, 0] - omega[0] * vel[:, 2]
        wxv[:, 2] = omega[0] * vel[:, 1] - omega[1] * vel[:, 0]
        f = m * (g - acc - 2.0 * wxv)
        drag = None
        if (p.cd_normal > 0.0 or p.cd_tangential > 0.0) and np.any(rho > 0.0):
            q = 0.5 * p.diameter_m * rho * self.weights_m
            drag = drag_forces_core(vel - wind, np.broadcast_to(x_c, pts.shape), q * p.cd_normal,
                                    None if p.cd_tangential == 0.0 else q * p.cd_tangential * np.pi)
            f = f + drag
        return f, drag

    def _forces(self, frame, acc, r_cd, v_cd, env_fields, a_ac):
        """(f_ac, m_ac, f_cd, pts, vel, loads, drag) for the frame (r_att, v_att, x_c, w_ecef), the points'
        relative accelerations, the held environment (g, rho, wind, omega) and the AC's acceleration (moment)."""
        r_att, v_att, x_c, w_ecef = frame
        pts, vel = self._kinematics(r_att, v_att, x_c, w_ecef)
        f_cd = -self.k_p_Npm * (r_cd - pts[-1]) - self.c_p_Nspm * (v_cd - vel[-1])
        loads, drag = self._loads(pts, vel, acc, x_c, *env_fields)
        # all points lie on s x_c: sum_i (s_i x_c) x load_i = x_c x sum_i s_i load_i
        f_ac = loads.sum(axis=0) - f_cd
        mom = self.s_m @ (loads - self._m_points_kg[:, None] * a_ac) - self.params.length_m * f_cd
        m_ac = np.array([x_c[1] * mom[2] - x_c[2] * mom[1], x_c[2] * mom[0] - x_c[0] * mom[2],
                         x_c[0] * mom[1] - x_c[1] * mom[0]])
        return f_ac, m_ac, f_cd, pts, vel, loads, drag

    def _env_fields(self, env, ends):
        r_att, v_att, x_c, w = self._frame(ends)
        pts = self._kinematics(r_att, v_att, x_c, w)[0]
        self._held_env = env_arrays(env, pts)
        return self._held_env

    # ------------------------------------------------------------------ contract
    def end_forces(self, ends: CableEnds, env) -> EndForces:
        """EndForces for the given ends (no time advance)."""
        check_ends(ends)
        frame = self._frame(ends)
        fields = env_arrays(env, self._kinematics(*frame)[0])
        f_ac, m_ac, f_cd, *_ = self._forces(frame, self._point_accel(ends, frame[2], frame[3]),
                                            ends.device.r_ecef_m, ends.device.v_ecef_mps, fields,
                                            ends.aircraft.a_ecef_mps2)
        return EndForces(f_ac, m_ac, f_cd)

    def derivative(self, t: float, y: np.ndarray, ends: CableEnds, env) -> tuple:
        self.set_state(y)
        check_ends(ends)
        fields = self._env_fields(env, ends)
        frame = self._frame(ends)
        f_ac, m_ac, f_cd, *_ = self._forces(frame, self._point_accel(ends, frame[2], frame[3]),
                                            ends.device.r_ecef_m, ends.device.v_ecef_mps, fields,
                                            ends.aircraft.a_ecef_mps2)
        return np.zeros(0), EndForces(f_ac, m_ac, f_cd)

    def step(self, t: float, dt: float, ends: CableEnds, env) -> CableStepResult:
        check_ends(ends)
        check_dt(dt)
        fields = self._env_fields(env, ends)
        cd = ends.device
        frame0 = self._frame(ends)
        a_ac = ends.aircraft.a_ecef_mps2
        f_ac0, m_ac0, f_cd0, *_ = self._forces(frame0, self._point_accel(ends, frame0[2], frame0[3]), cd.r_ecef_m,
                                               cd.v_ecef_mps, fields, a_ac)
        # t + dt: the AC frame extrapolated, the CD on its reference path, the environment held
        frame1 = self._frame(ends, dt)
        _, _, rc, vc = end_paths(self.params, ends, np.array([dt]))
        f_ac1, _, f_cd1, pts1, vel1, loads1, drag1 = self._forces(
            frame1, self._point_accel(ends, frame1[2], frame1[3]), rc[0], vc[0], fields, a_ac)
        if not (_finite(f_ac1) and _finite(f_cd1)):
            raise StateError('rigid cable force is not finite')
        self._last_ends = (ends, dt)
        y_c1 = body_vector_path_ecef(ends.aircraft, [dt], (0.0, 1.0, 0.0))[0]
        v_ac1 = ends.aircraft.v_ecef_mps + dt * a_ac
        out = self._outputs_from(pts1, vel1, frame1[2], y_c1, rc[0], vc[0], f_ac1, f_cd1, loads1, drag1, v_ac1)
        return CableStepResult(f_ac0, m_ac0, f_cd0, (f_ac1 - f_ac0) / dt, (f_cd1 - f_cd0) / dt,
                               self._k.copy(), self._c.copy(), out, substeps=1)

    # ------------------------------------------------------------------ outputs
    def _resolve_ends(self, ends):
        return resolve_ends(self, ends)

    def interpolation_points_ecef(self, ends: 'CableEnds | None' = None) -> np.ndarray:
        ends = self._resolve_ends(ends)
        return self._kinematics(*self._frame(ends))[0]

    def outputs(self, ends: 'CableEnds | None') -> CableOutputs:
        """End tensions are the magnitudes of the end forces (with the environment of the last step); strain
        energy is the penalty spring's; the CD's offset from the tip in the cable frame gives the tip
        deflections; energy and validity fields as ``_outputs_from``."""
        ends = self._resolve_ends(ends)
        frame = self._frame(ends)
        n = self.n_points
        fields = self._held_env if self._held_env is not None else (np.zeros((n, 3)), np.zeros(n),
                                                                     np.zeros((n, 3)), np.zeros(3))
        f_ac, _, f_cd, pts, vel, loads, drag = self._forces(frame, self._point_accel(ends, frame[2], frame[3]),
                                                            ends.device.r_ecef_m, ends.device.v_ecef_mps, fields,
                                                            ends.aircraft.a_ecef_mps2)
        y_c = ends.aircraft.dcm_body_from_ecef[1]
        return self._outputs_from(pts, vel, frame[2], y_c, ends.device.r_ecef_m, ends.device.v_ecef_mps, f_ac, f_cd,
                                  loads, drag, ends.aircraft.v_ecef_mps)

    def _outputs_from(self, pts, vel, x_c, y_c, r_cd, v_cd, f_ac, f_cd, loads, drag, v_ac):
        """CableOutputs; energy: T = 1/2 sum mu w_i v_i^2 - 1/2 m |v_ac|^2 (the part of the kinetic energy whose
        inertia the AC's integrator carries is counted with the AC), V = the penalty spring's 1/2 k_p |r_cd - r_tip|^2,
        damping dissipation c_p |v_cd - v_tip|^2 (the penalty damper), drag dissipation -sum D_i . v_i; the
        smallest axial force N(s_i) = -x_c . (f_cd - sum_{s_j > s_i} load_j) (< 0: the line is in compression,
        which a cable cannot carry); max_deflection NaN (a rigid line does not deflect)."""
        z_c = np.array([x_c[1] * y_c[2] - x_c[2] * y_c[1], x_c[2] * y_c[0] - x_c[0] * y_c[2],
                        x_c[0] * y_c[1] - x_c[1] * y_c[0]])
        dev = np.stack((x_c, y_c, z_c)) @ (r_cd - pts[-1])
        kin = 0.5 * float(self._m_points_kg @ np.einsum('ij,ij->i', vel, vel)) - 0.5 * self.params.mass_kg * float(
            v_ac @ v_ac)
        strain = 0.5 * self.k_p_Npm * float(dev @ dev)
        dv = v_cd - vel[-1]
        damp = self.c_p_Nspm * float(dv @ dv)
        drag_w = 0.0 if drag is None else -float(np.einsum('ij,ij->', drag, vel))
        outer = np.concatenate((np.cumsum((loads @ x_c)[::-1])[::-1][1:], [0.0]))   # sum over s_j > s_i
        axial = -(float(f_cd @ x_c) - outer)
        return CableOutputs(pts, float(math.sqrt(f_ac @ f_ac)), float(math.sqrt(f_cd @ f_cd)), strain, kin,
                            np.zeros(0), float(dev[1]), float(dev[2]), float(dev[0]), 0.0,
                            drag_dissipation_W=drag_w, damping_dissipation_W=damp,
                            min_axial_force_N=float(axial.min()), max_deflection_m=math.nan)
