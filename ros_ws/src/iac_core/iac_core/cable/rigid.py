"""Rigid cable: the paper's option with the elastic coordinates removed.

The cable is the straight, undeformed line r(s) = r_att + s x_c, 0 <= s <= L, clamped at the AC attachment
(``cable_frame``: body -x rotated by phi about body y) and moving rigidly with the AC:
v(s) = v_att + w_ecef x (s x_c), w_ecef = C_be^T w_body. It has no state of its own.

The CD (ball joint at the tip) is held at the undeformed tip r_tip = r_att + L x_c by a stiff penalty
spring-damper (a constraint realized by penalty; e.g. Wriggers, *Computational Contact Mechanics* 2006, ch. 6):

    F_cd = -k_p (r_cd - r_tip) - c_p (v_cd - v_tip),   k_p = M_cd w_c^2,   c_p = 2 zeta_c M_cd w_c,

with the CD mass M_cd, the constraint frequency w_c and damping ratio zeta_c (parameters). The force is linear
in the CD state, so the returned impedance K = -k_p I, C = -c_p I is exact; the CD's dynamics integrates it
implicitly over the macro step (``coupling.ImpedanceForce``), so any w_c is stable and the constraint error
|r_cd - r_tip| = |F| / k_p shrinks as 1 / w_c^2. This is how the constraint force reaches the CD.

Distributed loads (cable weight mu g(r) and the cross-flow drag of ``drag.cable_drag_ecef_N`` with each point's
own airspeed and atmosphere) are evaluated at ``n_points`` equally spaced points (ends included, trapezoidal
weights) and carried by the clamp: the force on the AC is minus the force on the CD plus their resultant, and
the moment about the attachment is their first moment plus the tip moment L x_c x (-F_cd).
"""
import math

import numpy as np

from ..errors import ConfigError, StateError
from .base import (CableModel, CableOutputs, CableStepResult, EndForces, body_vector_path_ecef, cable_axis_body,
                   end_paths)
from .drag import drag_forces_core
from .lumped_mass import _check_dt, _check_ends, _finite, env_arrays, resolve_ends


class RigidCable(CableModel):
    """Rigid straight cable with a penalty ball joint to the CD (see the module docstring).

    Options: ``device_mass_kg`` (135, the paper's CD), ``constraint_frequency_radps`` (w_c, 50 rad/s),
    ``constraint_damping_ratio`` (zeta_c, 1: critically damped), ``n_points`` (load points, >= 2).
    """

    name = 'rigid'

    def __init__(self, params, device_mass_kg=135.0, constraint_frequency_radps=50.0, constraint_damping_ratio=1.0,
                 n_points=21):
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
        self._x_c_b = cable_axis_body(params)
        self._off_b = np.asarray(params.attachment_offset_body_m, dtype=float)
        self._has_offset = bool(np.any(self._off_b != 0.0))
        self._k = -self.k_p_Npm * np.eye(3)
        self._c = -self.c_p_Nspm * np.eye(3)
        self._last_ends = None
        self._held_env = None

    @property
    def state_size(self):
        return 0

    def get_state(self):
        return np.zeros(0)

    def set_state(self, y):
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.size != 0:
            raise StateError(f'rigid cable has no state, got {y.size} values')

    def initialize(self, ends, env=None, mode='straight'):
        """Nothing to set: the rigid cable is always the straight line of the cable frame ('equilibrium' is
        the same; start near the towed equilibrium by setting ``params.phi_rad`` from
        ``statics.towed_equilibrium(...).phi_chord_rad``)."""
        _check_ends(ends)
        if mode not in ('straight', 'equilibrium'):
            raise ConfigError(f"cable initialize mode must be 'straight' or 'equilibrium', got {mode!r}")
        self._last_ends = ends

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

    def _loads(self, pts, vel, x_c, g, rho, wind):
        """Per-point weight + drag (n, 3)."""
        p = self.params
        f = (p.mass_per_length_kgpm * self.weights_m)[:, None] * g
        if (p.cd_normal > 0.0 or p.cd_tangential > 0.0) and np.any(rho > 0.0):
            q = 0.5 * p.diameter_m * rho * self.weights_m
            f = f + drag_forces_core(vel - wind, np.broadcast_to(x_c, pts.shape), q * p.cd_normal,
                                     None if p.cd_tangential == 0.0 else q * p.cd_tangential * np.pi)
        return f

    def _forces(self, r_att, v_att, x_c, w_ecef, r_cd, v_cd, g, rho, wind):
        pts, vel = self._kinematics(r_att, v_att, x_c, w_ecef)
        f_cd = -self.k_p_Npm * (r_cd - pts[-1]) - self.c_p_Nspm * (v_cd - vel[-1])
        loads = self._loads(pts, vel, x_c, g, rho, wind)
        # all points lie on s x_c: sum_i (s_i x_c) x load_i = x_c x sum_i s_i load_i
        f_ac = loads.sum(axis=0) - f_cd
        mom = self.s_m @ loads - self.params.length_m * f_cd
        m_ac = np.array([x_c[1] * mom[2] - x_c[2] * mom[1], x_c[2] * mom[0] - x_c[0] * mom[2],
                         x_c[0] * mom[1] - x_c[1] * mom[0]])
        return f_ac, m_ac, f_cd, pts, vel

    # ------------------------------------------------------------------ contract
    def end_forces(self, ends, env):
        """EndForces for the given ends (no time advance)."""
        _check_ends(ends)
        r_att, v_att, x_c, w = self._frame(ends)
        pts = self._kinematics(r_att, v_att, x_c, w)[0]
        g, rho, wind, _ = env_arrays(env, pts)
        f_ac, m_ac, f_cd, _, _ = self._forces(r_att, v_att, x_c, w, ends.device.r_ecef_m, ends.device.v_ecef_mps,
                                              g, rho, wind)
        return EndForces(f_ac, m_ac, f_cd)

    def derivative(self, t, y, ends, env):
        self.set_state(y)
        _check_ends(ends)
        r_att, v_att, x_c, w = self._frame(ends)
        pts = self._kinematics(r_att, v_att, x_c, w)[0]
        g, rho, wind, _ = env_arrays(env, pts)
        self._held_env = (g, rho, wind)
        f_ac, m_ac, f_cd, _, _ = self._forces(r_att, v_att, x_c, w, ends.device.r_ecef_m, ends.device.v_ecef_mps,
                                              g, rho, wind)
        return np.zeros(0), EndForces(f_ac, m_ac, f_cd)

    def step(self, t, dt, ends, env):
        _check_ends(ends)
        _check_dt(dt)
        r_att, v_att, x_c, w = self._frame(ends)
        pts = self._kinematics(r_att, v_att, x_c, w)[0]
        g, rho, wind, _ = env_arrays(env, pts)
        self._held_env = (g, rho, wind)
        cd = ends.device
        f_ac0, m_ac0, f_cd0, _, _ = self._forces(r_att, v_att, x_c, w, cd.r_ecef_m, cd.v_ecef_mps, g, rho, wind)
        # t + dt: the AC frame extrapolated, the CD on its reference path, the environment held
        r_att1, v_att1, x_c1, w1 = self._frame(ends, dt)
        _, _, rc, vc = end_paths(self.params, ends, np.array([dt]))
        f_ac1, _, f_cd1, pts1, vel1 = self._forces(r_att1, v_att1, x_c1, w1, rc[0], vc[0], g, rho, wind)
        if not (_finite(f_ac1) and _finite(f_cd1)):
            raise StateError('rigid cable force is not finite')
        self._last_ends = (ends, dt)
        y_c1 = body_vector_path_ecef(ends.aircraft, [dt], (0.0, 1.0, 0.0))[0]
        out = self._outputs_from(pts1, vel1, x_c1, y_c1, rc[0], f_ac1, f_cd1)
        return CableStepResult(f_ac0, m_ac0, f_cd0, (f_ac1 - f_ac0) / dt, (f_cd1 - f_cd0) / dt,
                               self._k.copy(), self._c.copy(), out, substeps=1)

    # ------------------------------------------------------------------ outputs
    def _resolve_ends(self, ends):
        return resolve_ends(self, ends)

    def interpolation_points_ecef(self, ends=None):
        ends = self._resolve_ends(ends)
        r_att, v_att, x_c, w = self._frame(ends)
        return self._kinematics(r_att, v_att, x_c, w)[0]

    def outputs(self, ends):
        """End tensions are the magnitudes of the end forces (with the environment of the last step;
        strain energy is the penalty spring's energy; the CD's offset from the tip in the cable frame gives
        the tip deflections."""
        ends = self._resolve_ends(ends)
        r_att, v_att, x_c, w = self._frame(ends)
        pts, vel = self._kinematics(r_att, v_att, x_c, w)
        n = pts.shape[0]
        g, rho, wind = self._held_env if self._held_env is not None else (np.zeros((n, 3)), np.zeros(n),
                                                                           np.zeros((n, 3)))
        f_ac, _, f_cd, _, _ = self._forces(r_att, v_att, x_c, w, ends.device.r_ecef_m, ends.device.v_ecef_mps,
                                           g, rho, wind)
        y_c = ends.aircraft.dcm_body_from_ecef[1]
        return self._outputs_from(pts, vel, x_c, y_c, ends.device.r_ecef_m, f_ac, f_cd)

    def _outputs_from(self, pts, vel, x_c, y_c, r_cd, f_ac, f_cd):
        z_c = np.array([x_c[1] * y_c[2] - x_c[2] * y_c[1], x_c[2] * y_c[0] - x_c[0] * y_c[2],
                        x_c[0] * y_c[1] - x_c[1] * y_c[0]])
        dev = np.stack((x_c, y_c, z_c)) @ (r_cd - pts[-1])
        kin = 0.5 * self.params.mass_per_length_kgpm * float(np.sum(self.weights_m * np.einsum('ij,ij->i', vel, vel)))
        strain = 0.5 * self.k_p_Npm * float(dev @ dev)
        return CableOutputs(pts, float(math.sqrt(f_ac @ f_ac)), float(math.sqrt(f_cd @ f_cd)), strain, kin,
                            np.zeros(0), float(dev[1]), float(dev[2]), float(dev[0]), 0.0)
