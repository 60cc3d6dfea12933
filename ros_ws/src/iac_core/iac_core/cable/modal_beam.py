"""The seed paper's cable: a floating-frame-of-reference Rayleigh-Ritz beam, clamped at the aircraft and free at
the capturing device, with a stiff ball joint (spring-damper) from the beam tip to the CD. See docs/cable.md,
section "Modal beam", for the derivation; the assumptions are listed here.

Kinematics (paper eq. 1, r = r_R + c + u). The reference frame is the clamped attachment frame
``cable_frame(params, ends.aircraft)``: origin r_o at the attachment point, axes x_c (undeformed cable, AC body -x
rotated by phi about body y), y_c = body y, z_c = x_c x y_c. It moves with the AC (position, velocity,
acceleration, attitude and body rate are prescribed by the ends). A point at arc length x in [0, L] sits at

    rho(x) = (x + u_x - f(x)) e1 + v e2 + w e3          (cable-frame components, r = r_o + C^T rho)
    u_x = sum psi_k(x/L) a_k,  v = sum phi_k(x/L) b_k,  w = sum phi_k(x/L) c_k,  theta = sum psi_k(x/L) t_k

with the clamped-free shapes of :mod:`iac_core.cable.shapes` (n_modes of each type, amplitudes in m and rad;
phi_k(1) = +-2, psi_k(1) = +-1) and, in the second-order formulation only, the foreshortening of the bent beam
f(x) = 1/2 int_0^x (v'^2 + w'^2) ds = (b^T S(x/L) b + c^T S(x/L) c) / (2 L), S(xi) = int_0^xi phi' phi'^T.
Torsion does not move the centreline.

Equations of motion (virtual work, q = [a, b, c, t]):

    M q'' + D q' + (K_el + K_geo) q = Q_frame + Q_dist + Q_joint
    M = diag(m L I/2 (axial, sine basis), m L I, m L I, rho J_p L I/2)      (analytic modes: diagonal)
    K_el = diag(EA/L int psi'^2, EI/L^3 int phi''^2 (twice), GJ/L int psi'^2)
    K_geo (bending blocks, second order only) = 1/L int_0^1 N(xi) phi' phi'^T dxi,
          N(x) = F_J,x + int_x^L p_x ds           (axial force from the loads: joint + distributed)

* Q_frame: the inertial load of the moving frame on the undeformed position, -int m Psi^T (C a_o + beta x) dx,
  beta = w x (w x e1) (w = body rate in cable axes). Neglected: the Euler term (dw/dt is not part of the contract)
  and the frame-rotation terms acting on the *elastic* displacement (w x (w x u), 2 w x u'), O(w u), small for
  the slow attitude changes of the AC.
* Q_dist: weight (env gravity at each interpolation point, incl. centrifugal), the Coriolis force -2 W x v of the
  rotating Earth (W from the env, as for the vehicles) and the cross-flow drag (``cable.drag``, each point's own
  airspeed = frame velocity + elastic velocity - wind, own density), lumped at ``n_points`` equally spaced
  interpolation points with Simpson weights, projected on the shapes (delta rho at each point).
* Q_joint: the ball joint, F_J = k (r_CD - r_tip) + c (v_CD - v_tip) on the beam tip; -F_J on the CD. The CD
  sees K = -k I, C = -c I (exact: linear spring-damper). The joint transmits no moment, so torsion is only excited
  by its initial condition (kept as a coordinate, as in the paper).
* Second order: the geometric stiffness follows from the foreshortening by virtual work: every axial force
  (joint, distributed loads, frame inertia -m (C a_o + beta x)_x) does work through -delta f(x). The axial force
  is therefore the equilibrium one (N(L) = F_J,x exactly) and *not* EA u_x': the clamped-free sine basis has zero
  strain at the free end (natural boundary condition), so EA u_x' of one mode gives N(L) = 0 and N(0) = 4 T / pi
  under a tip tension T. The elastic axial acceleration is not fed into N (the dynamic tension along the cable
  is the joint force plus the quasi-static loads); with this choice the equations are Lagrangian with
  T = 1/2 q'^T M q' and the potentials of gravity, joint and K_el (energy conserving, tested). The inertia of the
  foreshortening velocity (O(q^2 q')) is neglected in M, in the drag airspeed and in the kinetic energy.
* D: modal damping ratio ``params.damping_ratio`` on the first-order modes (M, K_el): D = M Phi 2 zeta Omega
  Phi^T M.
* Small-deflection caveat: the model is linear in the elastic coordinates (plus the second-order geometric
  term). A 300 m towed cable deflects far from its clamped direction unless phi is chosen near the equilibrium
  chord angle; the scenarios set phi from ``cable.statics.towed_equilibrium`` so that the floating frame is
  aligned with the chord and the elastic deflections stay small.
* First order: K_geo = 0, no foreshortening. A steel cable has EI = 753 N m^2: without geometric stiffening its
  first lateral frequency is 8.3e-4 rad/s; under towed loads the first-order lateral deflections are
  unbounded for practical purposes (see docs/cable.md for the numbers).

Force on the AC (momentum balance, exact for the discretized motion): the clamp reaction is
F_clamp = int m a dx - sum f_k - F_J, with the absolute (ECEF) acceleration of the material points
a = a_o + C^T (w x (w x rho) + 2 w x rho' + rho''), rho'' from the equations of motion (foreshortening terms
included). The AC gets -F_clamp and the moment -M_clamp about the attachment point
(M_clamp = int rho x m a - sum rho_k x f_k - rho_L x F_J, Gauss quadrature, foreshortening acceleration
neglected in this 6-DOF-only output).

Macro step (``step``): the distributed loads are linearized about the step-start state (value + modal aero
damping dQ/dq' from the drag Jacobian + the change of the frame velocity a_o tau), the geometric stiffness and the
foreshortening of the tip are frozen; elastic, damping and joint forces and the frame/CD paths
(``base.end_paths``, attitude rotated by the body rate) are exact. This gives y' = A y + b(tau), integrated with
RK4 sub-steps h = dt / n with n the smallest integer such that h |lambda|_max <= 2 and |R_RK4(lambda h)| <= 1
for every eigenvalue lambda of A (the highest one is the joint on the tip modal mass:
omega^2 ~ k Psi_L^2 / M, e.g. sqrt(k 4 / (m L)) for the bending modes).

Distributed coupling: the CD integrates the returned K = -k I, C = -c I over the macro step while the beam tip
follows the CD's extrapolated path; the tip's modal mass (m L/2 axially) is comparable to the CD's, so this
exchange is bounded only for sqrt(k / m_CD) dt <~ 0.5 (measured; docs/cable.md "Modal beam / Coupling").
``coupled_joint_stiffness_Npm(m_CD, dt)`` gives that joint stiffness; the default 100 EA/L is for continuous use.
"""
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import ConfigError, StateError
from . import shapes
from .base import (CableEnds, CableModel, CableOutputs, CableStepResult, EndForces, body_vector_path_ecef,
                   cable_frame, end_paths)
from .drag import drag_forces_core
from .envfields import env_arrays

# Default joint stiffness: JOINT_STIFFNESS_FACTOR x the cable's axial stiffness EA/L, so that the joint adds
# 1 % to the axial compliance (axial frequency ~0.5 % low). Default damping: JOINT_DAMPING_RATIO of critical
# damping of the joint on the axial tip modal mass m L / 2.
JOINT_STIFFNESS_FACTOR = 100.0
JOINT_DAMPING_RATIO = 0.2
# Joint stiffness for the distributed coupling (docs/cable.md, "Modal beam / Coupling"): the CD integrates the
# exact joint impedance K = -k I while the beam tip moves with the CD's extrapolated path, an explicit exchange
# through the joint that stays stable only while the joint's frequency on the CD mass is resolved by the macro
# step, sqrt(k/m_CD) dt <= COUPLING_NUMBER (measured in study 1: 0.47 bounded over 100 s at 10 ms; 0.86 grew
# from 75 s). ``coupled_joint_stiffness_Npm`` gives that k.
COUPLING_NUMBER = 0.5
RK4_IMAG_LIMIT = 2.0           # h |lambda| <= 2 (RK4 is stable up to 2.83 on the imaginary axis)
MAX_SUBSTEPS = 100000


def coupled_joint_stiffness_Npm(device_mass_kg, macro_step_s, coupling_number=COUPLING_NUMBER):
    """Ball-joint stiffness k = m_CD (kappa / dt)^2 for which the distributed exchange (the CD integrating the
    joint impedance over a macro step dt while the beam follows the CD's extrapolated path) is stable:
    the joint's frequency on the CD, sqrt(k / m_CD), times dt equals ``coupling_number`` kappa (default 0.5;
    see docs/cable.md, "Modal beam / Coupling"). Static compliance error: the joint adds T / k to the cable's
    stretch T L / EA under a tension T (the series stiffness is EA/L k / (EA/L + k))."""
    for name, v in (('device_mass_kg', device_mass_kg), ('macro_step_s', macro_step_s),
                    ('coupling_number', coupling_number)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not np.isfinite(v) \
                or v <= 0:
            raise ConfigError(f'modal_beam coupled joint stiffness: {name} must be a finite number > 0, got {v!r}')
    return float(device_mass_kg) * (float(coupling_number) / float(macro_step_s)) ** 2


class _EnvArrays:
    """Environment fields at the interpolation points (what the drag helper and the loads need)."""
    __slots__ = ('gravity_ecef_mps2', 'density_kgpm3', 'wind_ecef_mps', 'omega_ecef_radps')

    def __init__(self, g, rho, wind, omega):
        self.gravity_ecef_mps2, self.density_kgpm3, self.wind_ecef_mps, self.omega_ecef_radps = g, rho, wind, omega


def _cross(a, b):
    """Cross product of two 3-vectors (faster than np.cross for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _cross_rows(a, b):
    """Row-wise cross product of (N, 3) arrays."""
    out = np.empty_like(b)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _drag_jacobian(v_rel, tangents, k_normal, k_tangential):
    """dF/dv (P, 3, 3) of ``drag.drag_forces_core`` at fixed tangents, in the axes of the inputs (the drag law is
    rotation invariant): -k_n (|v_n| P + v_n v_n^T / |v_n|) - 2 k_t |v . t| t t^T, P = I - t t^T (same formula as
    ``drag.cable_drag_jacobian_Nspm``; local because the hot loop works in cable axes without the input checks)."""
    tn = np.sqrt(np.einsum('ij,ij->i', tangents, tangents))
    u = tangents / np.maximum(tn, 1e-300)[:, None]
    vt = np.einsum('ij,ij->i', v_rel, u)
    v_n = v_rel - vt[:, None] * u
    vn = np.sqrt(np.einsum('ij,ij->i', v_n, v_n))
    uu = u[:, :, None] * u[:, None, :]
    nn = v_n[:, :, None] * v_n[:, None, :] / np.maximum(vn, 1e-300)[:, None, None]
    jac = -(k_normal * vn)[:, None, None] * (np.eye(3)[None] - uu) - k_normal[:, None, None] * nn
    return jac - (2.0 * k_tangential * np.abs(vt))[:, None, None] * uu


@dataclass
class _Frame:
    r_o: np.ndarray      # attachment point, ECEF
    v_o: np.ndarray
    a_o: np.ndarray
    c: np.ndarray        # C_cable_from_ecef (rows x_c, y_c, z_c)
    w: np.ndarray        # frame angular velocity w.r.t. ECEF, cable axes
    r_cd: np.ndarray
    v_cd: np.ndarray


class ModalBeamCable(CableModel):
    """Floating-frame Rayleigh-Ritz beam (module docstring). ``n_modes`` per deformation type (axial, bending xy,
    bending xz, torsion), ``order`` 'first' (linear) or 'second' (geometric stiffening), the ball joint's
    ``joint_stiffness_Npm`` (default 100 EA/L) and ``joint_damping_Nspm`` (default 0.2 of critical on m L / 2),
    ``n_points`` odd >= 3 interpolation points (drag, weight, outputs; Simpson weights)."""

    name = 'modal_beam'

    def __init__(self, params, n_modes=1, order='first', joint_stiffness_Npm=None, joint_damping_Nspm=None,
                 n_points=21):
        super().__init__(params)
        if not isinstance(n_modes, (int, np.integer)) or isinstance(n_modes, bool) or \
                not 1 <= n_modes <= shapes.MAX_MODES:
            raise ConfigError(f'modal_beam.n_modes must be an integer in [1, {shapes.MAX_MODES}], got {n_modes!r}')
        if order not in ('first', 'second'):
            raise ConfigError(f"modal_beam.order must be 'first' or 'second', got {order!r}")
        if not isinstance(n_points, (int, np.integer)) or isinstance(n_points, bool) or n_points < 3 \
                or n_points % 2 == 0:
            raise ConfigError(f'modal_beam.n_points must be an odd integer >= 3 (Simpson rule), got {n_points!r}')
        p = params
        self.n_modes, self.order, self.n_points = int(n_modes), order, int(n_points)
        self.second_order = order == 'second'
        L, m = p.length_m, p.mass_per_length_kgpm
        self.length_m, self.mpl_kgpm = L, m
        k_def = JOINT_STIFFNESS_FACTOR * p.ea_N / L
        k = k_def if joint_stiffness_Npm is None else joint_stiffness_Npm
        if not (isinstance(k, (int, float, np.floating, np.integer)) and np.isfinite(k) and k > 0):
            raise ConfigError(f'modal_beam.joint_stiffness_Npm must be a finite number > 0, got {k!r}')
        c_def = 2.0 * JOINT_DAMPING_RATIO * math.sqrt(k * 0.5 * m * L)
        c = c_def if joint_damping_Nspm is None else joint_damping_Nspm
        if not (isinstance(c, (int, float, np.floating, np.integer)) and np.isfinite(c) and c >= 0):
            raise ConfigError(f'modal_beam.joint_damping_Nspm must be a finite number >= 0, got {c!r}')
        self.joint_stiffness_Npm, self.joint_damping_Nspm = float(k), float(c)

        n = self.n_modes
        self.nq = nq = 4 * n
        si = shapes.ShapeIntegrals(n)
        self._si = si
        polar_inertia = p.density_kgpm3 * math.pi * p.diameter_m**4 / 32.0       # rho J_p [kg m]
        self.polar_inertia_kgm = polar_inertia
        blocks_m = [m * L * si.rod_mass, m * L * si.bend_mass, m * L * si.bend_mass, polar_inertia * L * si.rod_mass]
        blocks_k = [p.ea_N / L * si.rod_stiff, p.ei_Nm2 / L**3 * si.bend_stiff, p.ei_Nm2 / L**3 * si.bend_stiff,
                    p.gj_Nm2 / L * si.rod_stiff]
        self.mass_matrix = scipy.linalg.block_diag(*blocks_m)
        self.stiffness_matrix = scipy.linalg.block_diag(*blocks_k)
        self.mass_matrix = 0.5 * (self.mass_matrix + self.mass_matrix.T)
        self.stiffness_matrix = 0.5 * (self.stiffness_matrix + self.stiffness_matrix.T)
        self._minv = np.linalg.inv(self.mass_matrix)
        lam, vec = scipy.linalg.eigh(self.stiffness_matrix, self.mass_matrix)
        om = np.sqrt(np.maximum(lam, 0.0))
        mv = self.mass_matrix @ vec
        self.damping_matrix = mv @ np.diag(2.0 * p.damping_ratio * om) @ mv.T
        self._ia, self._iv, self._iw, self._it = (slice(0, n), slice(n, 2 * n), slice(2 * n, 3 * n),
                                                  slice(3 * n, 4 * n))

        # interpolation points (equally spaced, Simpson weights in metres)
        npt = self.n_points
        xi = np.linspace(0.0, 1.0, npt)
        wts = np.ones(npt)
        wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
        self.point_xi = xi
        self.point_weights_m = wts * L / (npt - 1) / 3.0
        self._x_p = xi * L
        self._pa, self._dpa = shapes.rod_shapes(xi, n, 0), shapes.rod_shapes(xi, n, 1) / L
        self._pb, self._dpb = shapes.bending_shapes(xi, n, 0), shapes.bending_shapes(xi, n, 1) / L
        self._sp = shapes.cumulative_slope_products(xi, n)                      # (P, n, n)
        self._psi_l, self._phi_l = self._pa[-1].copy(), self._pb[-1].copy()
        self._s_l = si.s_tip.copy()
        # point shape matrices (P, 3, nq): d rho_k / d q (first-order part)
        ps = np.zeros((npt, 3, nq))
        ps[:, 0, self._ia], ps[:, 1, self._iv], ps[:, 2, self._iw] = self._pa, self._pb, self._pb
        self._psi_points = ps
        self._psi_tip = ps[-1].copy()                                           # (3, nq)
        self._psi_flat_t = np.ascontiguousarray(ps.reshape(-1, nq).T)            # (nq, 3P)
        self._sp_flat = self._sp.reshape(npt, n * n)
        # Gauss points for the moment and kinetic energy
        xg, wg = shapes.gauss_unit(24)
        self._xg, self._wg = xg * L, wg * L
        self._ga, self._gb = shapes.rod_shapes(xg, n, 0), shapes.bending_shapes(xg, n, 0)
        self._sg_flat = shapes.cumulative_slope_products(xg, n).reshape(xg.size, n * n)
        # frame-load and momentum integrals
        self._frame_int = np.zeros((3, nq))      # int Psi_dir dx  (rows: direction of the load)
        self._frame_xint = np.zeros((3, nq))     # int x Psi_dir dx
        self._frame_int[0, self._ia], self._frame_xint[0, self._ia] = L * si.rod_int, L * L * si.rod_xint
        for r, sl in ((1, self._iv), (2, self._iw)):
            self._frame_int[r, sl], self._frame_xint[r, sl] = L * si.bend_int, L * L * si.bend_xint
        self._mom_int = self._frame_int.copy()                                   # int Psi_dir dx (3, nq)
        c_cb = np.stack(self._cable_axes_body())
        self._c_cb = c_cb
        self._y = np.zeros(2 * nq)
        self._last_env = None
        self._initialized = False

    # ------------------------------------------------------------------ contract basics
    @property
    def state_size(self):
        return 2 * self.nq

    def get_state(self):
        return self._y.copy()

    def set_state(self, y):
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (2 * self.nq,):
            raise StateError(f'modal_beam state must have {2 * self.nq} entries, got {y.shape[0]}')
        if not np.all(np.isfinite(y)):
            raise StateError('modal_beam state is not finite')
        self._y = y.copy()
        self._initialized = True

    def _cable_axes_body(self):
        cp, sp = math.cos(self.params.phi_rad), math.sin(self.params.phi_rad)
        x_b = np.array([-cp, 0.0, sp])
        y_b = np.array([0.0, 1.0, 0.0])
        return x_b, y_b, np.cross(x_b, y_b)

    @staticmethod
    def _check_ends(ends):
        if not isinstance(ends, CableEnds):
            raise ConfigError(f'cable ends must be a CableEnds, got {type(ends).__name__}')

    def _frame(self, ends):
        ac, cd = ends.aircraft, ends.device
        r_o, v_o, c = cable_frame(self.params, ac)
        w_b = ac.omega_body_radps
        off = np.asarray(self.params.attachment_offset_body_m, dtype=float)
        a_o = ac.a_ecef_mps2 + ac.dcm_body_from_ecef.T @ _cross(w_b, _cross(w_b, off))
        return _Frame(r_o, v_o, a_o, c, self._c_cb @ w_b, cd.r_ecef_m, cd.v_ecef_mps)

    def _frames_at(self, ends, taus):
        """Frames at the times taus (vectorized like base.end_paths): (r_o, v_o, C (n,3,3), r_cd, v_cd)."""
        r_o, v_o, r_cd, v_cd = end_paths(self.params, ends, taus)
        rows = [body_vector_path_ecef(ends.aircraft, taus, u) for u in self._c_cb]
        return r_o, v_o, np.stack(rows, axis=1), r_cd, v_cd

    def _env(self, env, points):
        return _EnvArrays(*env_arrays(env, points, who='modal_beam'))

    # ------------------------------------------------------------------ kinematics
    def _foreshortening(self, s_flat, qv, qw):
        """f(x) at the points of s_flat (P, n*n): (b^T S b + c^T S c) / (2 L)."""
        return s_flat @ (np.outer(qv, qv) + np.outer(qw, qw)).ravel() / (2.0 * self.length_m)

    def _displacements(self, q, qd):
        """rho (P,3), rho' (P,3), tangents (P,3) at the interpolation points, cable axes."""
        ia, iv, iw = self._ia, self._iv, self._iw
        qa, qv, qw = q[ia], q[iv], q[iw]
        npt = self.n_points
        rho = np.empty((npt, 3))
        tan = np.empty((npt, 3))
        rhod = np.empty((npt, 3))
        rho[:, 0] = self._x_p + self._pa @ qa
        rho[:, 1], rho[:, 2] = self._pb @ qv, self._pb @ qw
        tan[:, 0] = 1.0 + self._dpa @ qa
        tan[:, 1], tan[:, 2] = self._dpb @ qv, self._dpb @ qw
        if self.second_order:
            rho[:, 0] -= self._foreshortening(self._sp_flat, qv, qw)
            tan[:, 0] -= 0.5 * (tan[:, 1] ** 2 + tan[:, 2] ** 2)
        rhod[:, 0], rhod[:, 1], rhod[:, 2] = self._pa @ qd[ia], self._pb @ qd[iv], self._pb @ qd[iw]
        return rho, rhod, tan

    def _tip(self, q, qd):
        ia, iv, iw = self._ia, self._iv, self._iw
        fs = 0.0
        if self.second_order:
            fs = float(self._s_l.ravel() @ (np.outer(q[iv], q[iv]) + np.outer(q[iw], q[iw])).ravel()) / (
                2.0 * self.length_m)
        rho_l = np.array([self.length_m + self._psi_l @ q[ia] - fs, self._phi_l @ q[iv], self._phi_l @ q[iw]])
        rhod_l = np.array([self._psi_l @ qd[ia], self._phi_l @ qd[iv], self._phi_l @ qd[iw]])
        return rho_l, rhod_l, fs

    # ------------------------------------------------------------------ the full (nonlinear) evaluation
    def _evaluate(self, y, fr, ea, tip_force_ecef_N=None, accel=True, jacobian=False):
        """Generalized loads and end forces for state y, frame fr, env arrays ea.

        Returns a dict: Q (nq, all loads except -K q - D q' - G q), G (n, n) or None, qdd, F_J (ECEF, on the
        beam), f (P,3) distributed forces ECEF, fc (cable axes), rho, rho_l, fs_l, f_jc; with ``jacobian``:
        Jm (nq,nq) = dQ/dq' of the drag, ja (nq,) = dQ/dv_o . a_o."""
        p, nq, L, m = self.params, self.nq, self.length_m, self.mpl_kgpm
        q, qd = y[:nq], y[nq:]
        rho, rhod, tan = self._displacements(q, qd)
        c, w = fr.c, fr.w
        om = _skew(w)
        r_pts = fr.r_o + rho @ c
        v_pts = fr.v_o + (rho @ om.T + rhod) @ c
        t_pts = tan @ c
        wts = self.point_weights_m
        dq = 0.5 * ea.density_kgpm3 * p.diameter_m * wts
        v_rel = v_pts - ea.wind_ecef_mps
        f = drag_forces_core(v_rel, t_pts, dq * p.cd_normal, dq * (p.cd_tangential * math.pi))
        f += (m * wts)[:, None] * (ea.gravity_ecef_mps2 - 2.0 * v_pts @ _skew(ea.omega_ecef_radps).T)
        fc = f @ c.T
        # joint / tip
        rho_l, rhod_l, fs_l = self._tip(q, qd)
        if tip_force_ecef_N is None:
            r_tip = fr.r_o + rho_l @ c
            v_tip = fr.v_o + (om @ rho_l + rhod_l) @ c
            f_j = self.joint_stiffness_Npm * (fr.r_cd - r_tip) + self.joint_damping_Nspm * (fr.v_cd - v_tip)
        else:
            f_j = np.asarray(tip_force_ecef_N, dtype=float)
        f_jc = c @ f_j
        # generalized loads
        alpha = c @ fr.a_o
        beta = om @ (om @ np.array([1.0, 0.0, 0.0]))
        Q = self._psi_flat_t @ fc.ravel() + self._psi_tip.T @ f_jc
        Q -= m * (alpha @ self._frame_int + beta @ self._frame_xint)
        G = None
        if self.second_order:
            G = (f_jc[0] * self._s_l + (fc[:, 0] @ self._sp_flat).reshape(self.n_modes, self.n_modes)
                 - m * L * (alpha[0] * self._si.s_int + beta[0] * L * self._si.s_xint)) / L
        out = dict(Q=Q, G=G, F_J=f_j, f=f, fc=fc, rho=rho, rho_l=rho_l, fs_l=fs_l, f_jc=f_jc, r_pts=r_pts)
        if accel:
            out['qdd'] = self._minv @ (Q - self._internal(q, qd, G))
        if jacobian:
            vr_c = v_rel @ c.T
            jc = _drag_jacobian(vr_c, tan, dq * p.cd_normal, dq * (p.cd_tangential * math.pi))  # (P,3,3)
            jpsi = np.matmul(jc, self._psi_points)                                            # (P,3,nq)
            out['Jm'] = self._psi_flat_t @ jpsi.reshape(-1, nq)
            out['ja'] = self._psi_flat_t @ (jc @ alpha).ravel()
        return out

    def _internal(self, q, qd, G):
        r = self.stiffness_matrix @ q + self.damping_matrix @ qd
        if G is not None:
            r[self._iv] += G @ q[self._iv]
            r[self._iw] += G @ q[self._iw]
        return r

    def _end_forces(self, y, fr, ev, moment=True):
        """Force/moment on the AC (momentum balance) and force on the CD, ECEF."""
        nq, L, m = self.nq, self.length_m, self.mpl_kgpm
        q, qd, qdd = y[:nq], y[nq:], ev['qdd']
        ia, iv, iw = self._ia, self._iv, self._iw
        fi = self._mom_int                     # (3, nq): int Psi_dir dx
        i1 = m * (fi @ q)
        i1[0] += m * L * L / 2.0
        i1d = m * (fi @ qd)
        i1dd = m * (fi @ qdd)
        if self.second_order:
            s = self._si.s_int
            i1[0] -= m * sum(q[j] @ s @ q[j] for j in (iv, iw)) / 2.0
            i1d[0] -= m * sum(q[j] @ s @ qd[j] for j in (iv, iw))
            i1dd[0] -= m * sum(qd[j] @ s @ qd[j] + q[j] @ s @ qdd[j] for j in (iv, iw))
        w = fr.w
        acc_c = _cross(w, _cross(w, i1)) + 2.0 * _cross(w, i1d) + i1dd
        inertia = m * L * fr.a_o + acc_c @ fr.c
        f_total = ev['f'].sum(axis=0) + ev['F_J']
        f_ac = f_total - inertia
        if not moment:
            return f_ac, None, -ev['F_J']
        # moment about the attachment (Gauss points, foreshortening acceleration neglected)
        om = _skew(w)
        rho_g = np.stack((self._xg + self._ga @ q[ia], self._gb @ q[iv], self._gb @ q[iw]), axis=1)
        if self.second_order:
            rho_g[:, 0] -= self._foreshortening(self._sg_flat, q[iv], q[iw])
        rhod_g = np.stack((self._ga @ qd[ia], self._gb @ qd[iv], self._gb @ qd[iw]), axis=1)
        rhodd_g = np.stack((self._ga @ qdd[ia], self._gb @ qdd[iv], self._gb @ qdd[iw]), axis=1)
        a_g = (fr.c @ fr.a_o)[None, :] + rho_g @ (om @ om).T + 2.0 * rhod_g @ om.T + rhodd_g
        m_in = m * (self._wg @ _cross_rows(rho_g, a_g))
        m_ext = _cross_rows(ev['rho'], ev['fc']).sum(axis=0) + _cross(ev['rho_l'], ev['f_jc'])
        m_ac = -(m_in - m_ext) @ fr.c
        return f_ac, m_ac, -ev['F_J']

    # ------------------------------------------------------------------ public API
    def initialize(self, ends, env=None, mode='straight'):
        self._check_ends(ends)
        if mode == 'straight':
            self._y = np.zeros(2 * self.nq)
        elif mode == 'equilibrium':
            self._y = np.concatenate((self.static_equilibrium(ends, env), np.zeros(self.nq)))
        else:
            raise ConfigError(f"modal_beam initialize mode must be 'straight' or 'equilibrium', got {mode!r}")
        self._initialized = True

    def static_equilibrium(self, ends, env, tip_force_ecef_N=None, tol_m=1e-9, max_iter=200, relaxation=1.0):
        """Elastic coordinates q of the static equilibrium in the (moving) frame with q' = q'' = 0: the joint
        holds the tip to ``ends.device`` (displacement controlled) or, with ``tip_force_ecef_N``, a dead force
        replaces the joint (force controlled, e.g. the CD weight). Fixed-point iteration on the load-dependent
        parts (drag at the deformed points, geometric stiffness, foreshortening) with under-relaxation
        ``relaxation`` in (0, 1]; raises StateError if it does not converge."""
        self._check_ends(ends)
        fr = self._frame(ends)
        nq = self.nq
        q = np.zeros(nq)
        k = self.joint_stiffness_Npm
        for _ in range(max_iter):
            y = np.concatenate((q, np.zeros(nq)))
            ea = self._env(env, fr.r_o + self._displacements(q, y[nq:])[0] @ fr.c)
            ev = self._evaluate(y, fr, ea, tip_force_ecef_N=tip_force_ecef_N, accel=False)
            kt = self.stiffness_matrix.copy()
            if ev['G'] is not None:
                kt[self._iv, self._iv] += ev['G']
                kt[self._iw, self._iw] += ev['G']
            rhs = ev['Q']
            if tip_force_ecef_N is None:
                # joint force is k (d - rho_L(q)): move its q-dependence to the left-hand side
                kt = kt + k * self._psi_tip.T @ self._psi_tip
                rhs = rhs + k * self._psi_tip.T @ (self._psi_tip @ q)
            q_new = np.linalg.solve(kt, rhs)
            if not np.all(np.isfinite(q_new)):
                raise StateError('modal_beam static equilibrium diverged (non-finite coordinates)')
            change = float(np.max(np.abs(q_new - q)))
            if change < tol_m:
                return q_new
            q = q + relaxation * (q_new - q)
        raise StateError(f'modal_beam static equilibrium did not converge in {max_iter} iterations '
                         f'(last change {change:.3g} m); first order with lateral loads has '
                         'no useful equilibrium (EI only)')

    def interpolation_points_ecef(self, ends=None):
        if ends is None:
            raise ConfigError('modal_beam.interpolation_points_ecef needs the ends (the frame moves with the AC)')
        self._check_ends(ends)
        fr = self._frame(ends)
        rho = self._displacements(self._y[:self.nq], self._y[self.nq:])[0]
        return fr.r_o + rho @ fr.c

    def _validated_y(self, y):
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (2 * self.nq,):
            raise StateError(f'modal_beam state must have {2 * self.nq} entries, got {y.shape[0]}')
        if not np.all(np.isfinite(y)):
            raise StateError('modal_beam state is not finite')
        return y

    def derivative(self, t, y, ends, env):
        self._check_ends(ends)
        y = self._validated_y(y)
        fr = self._frame(ends)
        rho = self._displacements(y[:self.nq], y[self.nq:])[0]
        ea = self._env(env, fr.r_o + rho @ fr.c)
        self._last_env = ea
        ev = self._evaluate(y, fr, ea)
        f_ac, m_ac, f_cd = self._end_forces(y, fr, ev)
        return np.concatenate((y[self.nq:], ev['qdd'])), EndForces(f_ac, m_ac, f_cd)

    def linear_system(self, y0, fr, ea):
        """(A, pt_eff, b_q0, c_l, ev0) of the step's linear model y' = A y + b(tau) about y0 (module docstring).

        Second order: the tip foreshortening is linearized about y0 in the joint kinematics
        (rho_L,x = L + fs0 + psi_L a - g0 . b, g0 = S_L b0 / L), the generalized joint force uses the same
        Jacobian (virtual work) plus the frozen geometric stiffness F_J,x0 S_L / L on (b - b0); the distributed
        loads are frozen (value, G_dist) and linearized in the elastic velocity (drag Jacobian Jm) and in the
        frame velocity change a_o tau (ja)."""
        nq, L = self.nq, self.length_m
        q0, qd0 = y0[:nq], y0[nq:]
        ev = self._evaluate(y0, fr, ea, jacobian=True)
        k, c = self.joint_stiffness_Npm, self.joint_damping_Nspm
        pt = self._psi_tip.copy()
        bq0 = ev['Q'] - self._psi_tip.T @ ev['f_jc'] - ev['Jm'] @ qd0
        kt = self.stiffness_matrix.copy()
        c_l = np.array([L, 0.0, 0.0])
        if self.second_order:
            gj = ev['f_jc'][0] * self._s_l / L
            g_all = ev['G']
            for sl in (self._iv, self._iw):
                pt[0, sl] = -self._s_l @ q0[sl] / L
                kt[sl, sl] += g_all
                bq0[sl] += gj @ q0[sl]
            c_l[0] += ev['fs_l']
        kt += k * pt.T @ pt + c * pt.T @ _skew(fr.w) @ pt
        dt_ = self.damping_matrix + c * pt.T @ pt - ev['Jm']
        a = np.zeros((2 * nq, 2 * nq))
        a[:nq, nq:] = np.eye(nq)
        a[nq:, :nq] = -self._minv @ kt
        a[nq:, nq:] = -self._minv @ dt_
        return a, pt, bq0, c_l, ev

    @staticmethod
    def rk4_substeps(a, dt):
        """Smallest n with h = dt/n: h |lambda|max <= RK4_IMAG_LIMIT and |R(lambda h)| <= 1 for all eigenvalues."""
        lam = np.linalg.eigvals(a)
        lmax = float(np.max(np.abs(lam))) if lam.size else 0.0
        n = max(1, int(math.ceil(dt * lmax / RK4_IMAG_LIMIT - 1e-12)))
        while n < MAX_SUBSTEPS:
            z = lam * (dt / n)
            r = 1 + z + z * z / 2 + z**3 / 6 + z**4 / 24
            if np.all(np.abs(r) <= 1.0 + 1e-12):
                return n
            n += 1
        raise StateError(f'modal_beam: no stable RK4 sub-step found below {MAX_SUBSTEPS} sub-steps')

    def step(self, t, dt, ends, env):
        self._check_ends(ends)
        if not (isinstance(dt, (int, float, np.floating, np.integer)) and np.isfinite(dt) and dt > 0):
            raise ConfigError(f'modal_beam step dt must be a finite number > 0 s, got {dt!r}')
        nq, L = self.nq, self.length_m
        y0 = self._y
        fr = self._frame(ends)
        rho0 = self._displacements(y0[:nq], y0[nq:])[0]
        ea = self._env(env, fr.r_o + rho0 @ fr.c)
        self._last_env = ea
        a, pt, bq0, c_l, ev0 = self.linear_system(y0, fr, ea)
        f_ac0, m_ac0, f_cd0 = self._end_forces(y0, fr, ev0)
        n_sub = self.rk4_substeps(a, dt)
        h = dt / n_sub
        taus = np.arange(2 * n_sub + 1) * (0.5 * h)
        r_o, v_o, cs, r_cd, v_cd = self._frames_at(ends, taus)
        k, c = self.joint_stiffness_Npm, self.joint_damping_Nspm
        w = fr.w
        d = np.einsum('nij,nj->ni', cs, r_cd - r_o) - c_l
        dv = np.einsum('nij,nj->ni', cs, v_cd - v_o) - _cross(w, c_l)
        fj = k * d + c * dv                                                       # (T, 3), q-independent part
        qb = bq0[None, :] + fj @ pt + taus[:, None] * ev0['ja'][None, :]
        b = np.zeros((taus.size, 2 * nq))
        b[:, nq:] = qb @ self._minv.T
        y = y0.copy()
        for i in range(n_sub):
            j = 2 * i
            k1 = a @ y + b[j]
            k2 = a @ (y + 0.5 * h * k1) + b[j + 1]
            k3 = a @ (y + 0.5 * h * k2) + b[j + 1]
            k4 = a @ (y + h * k3) + b[j + 2]
            y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if not np.all(np.isfinite(y)):
            raise StateError('modal_beam step produced a non-finite state')
        fr1 = _Frame(r_o[-1], v_o[-1], fr.a_o, cs[-1], w, r_cd[-1], v_cd[-1])
        ev1 = self._evaluate(y, fr1, ea)
        f_ac1, _, f_cd1 = self._end_forces(y, fr1, ev1, moment=False)
        self._y = y
        self._initialized = True
        eye = np.eye(3)
        outs = self._outputs_from(y, fr1, ev1, f_ac1)
        return CableStepResult(f_ac0, m_ac0, f_cd0, (f_ac1 - f_ac0) / dt, (f_cd1 - f_cd0) / dt,
                               -k * eye, -c * eye, outs, n_sub)

    def _outputs_from(self, y, fr, ev, f_ac):
        nq, m = self.nq, self.mpl_kgpm
        q, qd = y[:nq], y[nq:]
        ia, iv, iw, it = self._ia, self._iv, self._iw, self._it
        rho_l = ev['rho_l']
        r_tip = fr.r_o + rho_l @ fr.c
        gap = fr.r_cd - r_tip
        strain = 0.5 * q @ self.stiffness_matrix @ q + 0.5 * self.joint_stiffness_Npm * gap @ gap
        rho_g = np.stack((self._xg + self._ga @ q[ia], self._gb @ q[iv], self._gb @ q[iw]), axis=1)
        rhod_g = np.stack((self._ga @ qd[ia], self._gb @ qd[iv], self._gb @ qd[iw]), axis=1)
        v_g = fr.v_o + (rho_g @ _skew(fr.w).T + rhod_g) @ fr.c
        kin = 0.5 * m * float(self._wg @ (v_g * v_g).sum(axis=1))
        kin += 0.5 * self.polar_inertia_kgm * self.length_m * qd[it] @ self._si.rod_mass @ qd[it]
        return CableOutputs(points_ecef_m=ev['r_pts'], tension_aircraft_N=float(fr.c[0] @ f_ac),
                            tension_device_N=float(np.linalg.norm(ev['F_J'])), strain_energy_J=float(strain),
                            kinetic_energy_J=float(kin), elastic_coordinates=q.copy(),
                            tip_deflection_xy_m=float(self._phi_l @ q[iv]),
                            tip_deflection_xz_m=float(self._phi_l @ q[iw]),
                            tip_lengthening_m=float(self._psi_l @ q[ia]),
                            tip_torsion_rad=float(self._psi_l @ q[it]))

    def outputs(self, ends, env=None):
        """Outputs for the current state; ``env`` defaults to the environment of the last step/derivative
        (the AC tension comes from the momentum balance, which needs the loads)."""
        self._check_ends(ends)
        fr = self._frame(ends)
        y = self._y
        if env is not None:
            rho = self._displacements(y[:self.nq], y[self.nq:])[0]
            ea = self._env(env, fr.r_o + rho @ fr.c)
        elif self._last_env is not None:
            ea = self._last_env
        else:
            raise ConfigError('modal_beam.outputs needs env before the first step/derivative')
        ev = self._evaluate(y, fr, ea)
        f_ac, _, _ = self._end_forces(y, fr, ev, moment=False)
        return self._outputs_from(y, fr, ev, f_ac)

    # ------------------------------------------------------------------ analysis helpers (tests, docs)
    def modal_matrices(self, tip_tension_N=0.0, tip_mass_kg=0.0):
        """(M, K) of the beam alone for linear analysis: K_el plus, in second order, the geometric stiffness of
        a dead tip tension along x_c; ``tip_mass_kg`` adds a point mass rigidly at the tip (translations)."""
        mm = self.mass_matrix + tip_mass_kg * self._psi_tip.T @ self._psi_tip
        kk = self.stiffness_matrix.copy()
        if self.second_order and tip_tension_N:
            g = tip_tension_N * self._s_l / self.length_m
            kk[self._iv, self._iv] += g
            kk[self._iw, self._iw] += g
        return mm, kk

    def joint_system_matrices(self, tip_mass_kg):
        """(M, K, D) of beam + joint + a free point mass (3 translations in cable axes, appended to q)."""
        nq, k, c = self.nq, self.joint_stiffness_Npm, self.joint_damping_Nspm
        pt = self._psi_tip
        mm = scipy.linalg.block_diag(self.mass_matrix, tip_mass_kg * np.eye(3))
        kj = np.block([[pt.T @ pt, -pt.T], [-pt, np.eye(3)]])
        kk = scipy.linalg.block_diag(self.stiffness_matrix, np.zeros((3, 3))) + k * kj
        dd = scipy.linalg.block_diag(self.damping_matrix, np.zeros((3, 3))) + c * kj
        return mm, kk, dd
