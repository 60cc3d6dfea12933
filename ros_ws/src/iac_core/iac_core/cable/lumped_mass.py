"""Lumped-mass rope (MoorDyn-style; Hall & Goupee 2015, Ocean Eng. 104; shared/reference/README.md sec. 3).

N segments of unstretched length l0 = L/N join N+1 nodes. Node 0 is the AC attachment point
(``cable_frame``), node N the CD position; both are kinematic (driven by the ends). The N-1 interior nodes
are dynamic, state ``[r_ecef_m (N-1,3), v_ecef_mps (N-1,3)]`` relative to the rotating Earth:

    m_i dv_i/dt = T_i e_i - T_{i-1} e_{i-1} + m_i g(r_i) + D_i - 2 m_i w x v_i,
    m_i = mu l0  (half of each adjacent segment),   e_j = (r_{j+1} - r_j) / l_j,
    T_j = max(0, EA (l_j - l0)/l0 + BA (dl_j/dt)/l0)  if l_j > l0,  else 0       (tension only),
    D_i = cross-flow drag of the piece of length l0 at node i (``drag.cable_drag_ecef_N``), tangent r_{i+1} - r_{i-1}.

``g`` is the environment's gravity at the node (gravitation + centrifugal); Coriolis is added here.
Internal damping BA = zeta l0 sqrt(k m) with k = EA/l0, m = mu l0: the highest axial mode of the chain,
omega_max = 2 sqrt(k/m), gets the damping ratio ``params.damping_ratio`` (zeta); the damping is stiffness
proportional, so a lower mode omega_n gets zeta omega_n / omega_max.

End nodes (MoorDyn convention: each end node carries half a segment, m_e = mu l0 / 2): the end node moves with
its body (node 0 with the AC attachment, node N with the CD), so its half segment is carried by that body:

    F_cd = -T_{N-1} e_{N-1} + m_e (g(r_N) - 2 w x v_cd) + D_N         (+ the inertia -m_e a_cd, see below)

and likewise at the AC (F_ac = T_0 e_0 + m_e (g - 2 w x v_att - w_b x (w_b x o)) + D_0, o the attachment offset).
The half segments' inertia -m_e a is not in the returned forces: ``end_masses_kg`` = (m_e, m_e) tells the runners
to integrate each end body with its mass plus m_e (``dynamics.step(..., added_mass_kg=)`` in the distributed
runtime, ``MonolithicRunner`` for the reference). Every distributed load and all of the cable's inertia then reach
a body, and the CD + its half segment move as one (the lumped pendulum has the continuous chain's frequency).
(Carrying the inertia through the force instead, -m_e a with the CD's acceleration at the step start, is an
explicit added mass of m_e / m_CD = 0.09 per step: measured, it drove the 20 ms 'jacobian' loop into growing snap
loads in a swinging test, energy errors 5e-4 ... 3e-2, against 4e-4 ... 5e-4 with the mass on the CD.)

Sub-stepping: semi-implicit (symplectic) Euler, v += h a(r, v); r += h v, with explicit damping. It is
stable for omega h < 2 (sqrt(1 + zeta^2) - zeta) (linear analysis), needs one force evaluation per sub-step
(RK4 needs four for a 1.4x larger step) and, being symplectic, keeps the energy of the undamped chain
bounded (no numerical drift), which the conservation test checks. h = safety * that limit at omega_max.

Impedance at the CD (``step``): K = dF_cd/dr_cd and C = dF_cd/dv_cd at the step start at the frozen cable
state: the tangent stiffness of the last segment, K = -(dT/dl e e^T + T/l (I - e e^T)) (+ the dl/dt term
of the damper, + the drag's dependence on the end tangent), C = -(BA/l0) e e^T + the drag Jacobian of the end
half segment: exact derivatives, checked against finite differences.

Coupling (docs/cable.md, "Coupling"): ``coupling='instantaneous'`` returns the K, C above; with a light CD
that exchange is stable only for omega_node dt <= ~2 (omega_node = sqrt(k/m); measured), so ``step`` refuses
dt > ``max_macro_step_s`` (5.8 ms at N = 20) with a ConfigError. The default ``coupling='jacobian'`` returns the
macro-step interface Jacobian instead (``lumped_jacobian``): stable at 20 ms.

Start: ``initialize(mode='equilibrium')`` relaxes the discrete chain to its own static equilibrium
(``lumped_static``) and returns the ``DeviceEnd`` where the CD then sits.

Outputs (``CableOutputs``): kinetic energy of the interior nodes (the end half segments' is counted with their
bodies, which carry their inertia), strain energy, the power the drag and the internal damping remove, and the
smallest axial force of a segment (k (l - l0) + c dl/dt before the tension-only clip: < 0 marks a slack segment,
whose force the model sets to 0). With these, d(T + V + U)/dt = P_ends - drag - damping for U the potential of
all of the cable's mass (end half segments included: their weight is in the end forces).
"""
import math
from types import SimpleNamespace

import numpy as np

from ..errors import ConfigError, StateError
from .base import (CableEnds, CableModel, CableOutputs, CableParams, CableStepResult, DeviceEnd, EndForces,
                   _cross3, cable_axis_body, cable_frame, end_paths)
from .common import check_dt, check_ends, resolve_ends
from .drag import cable_drag_ecef_N, drag_forces_core, drag_tangent_jacobian_one, drag_velocity_jacobian_one
from .envfields import _finite, env_arrays
from .lumped_jacobian import JACOBIAN_EPS_M, _apply_pending_correction, jacobian_step

_I0 = np.array([0, -2])     # first nodes of the two end segments
_I1 = np.array([1, -1])     # second nodes
_IE = np.array([0, -1])     # the two end nodes
_add_reduce = np.add.reduce


class LumpedMassCable(CableModel):
    """MoorDyn-style lumped-mass rope with ``n_segments`` segments (see the module docstring).

    Options: ``substep_safety`` (fraction of the symplectic-Euler stability limit, (0, 1]),
    ``omega_ecef_radps`` (Earth rate for Coriolis if the env cannot tell), ``max_substeps`` per macro step,
    ``drag_update`` ('macro': drag evaluated at the step start and held; 'substep'), ``coupling``
    ('jacobian' | 'instantaneous'), ``jacobian_every`` (macro steps between Jacobian updates),
    ``max_coupling_number`` (2.0, the 'instantaneous' limit; None: no check).
    """

    name = 'lumped_mass'
    JACOBIAN_EPS_M = JACOBIAN_EPS_M

    def __init__(self, params: CableParams, n_segments: int = 20, substep_safety: float = 0.9,
                 omega_ecef_radps=None, max_substeps: int = 200000, drag_update: str = 'macro',
                 max_coupling_number: 'float | None' = 2.0, coupling: str = 'jacobian', jacobian_every: int = 1):
        super().__init__(params)
        self._check_options(n_segments, substep_safety, max_substeps, drag_update, max_coupling_number, coupling,
                            jacobian_every)
        self.coupling = coupling
        self.jacobian_every = int(jacobian_every)
        self.max_coupling_number = max_coupling_number
        self.drag_update = drag_update
        self._corr = None
        self._jac_cache = None
        self._work = {}     # lumped_jacobian.JacobianWork per (paths, sub-steps, dt)
        p = params
        self.n_segments = n = int(n_segments)
        self.l0_m = p.length_m / n
        self.mu_kgpm = p.mass_per_length_kgpm
        self.m_node_kg = self.mu_kgpm * self.l0_m
        self.k_seg_Npm = p.ea_N / self.l0_m
        zeta = p.damping_ratio
        self.omega_max_radps = 2.0 * math.sqrt(self.k_seg_Npm / self.m_node_kg)
        self.ba_N = zeta * self.l0_m * math.sqrt(self.k_seg_Npm * self.m_node_kg)   # BA [N s]
        self.c_seg_Nspm = self.ba_N / self.l0_m
        self.dt_max_s = substep_safety * 2.0 * (math.sqrt(1.0 + zeta**2) - zeta) / self.omega_max_radps
        self.max_substeps = int(max_substeps)
        self._omega_option = omega_ecef_radps
        m = np.full(n + 1, self.m_node_kg)
        m[0] = m[-1] = 0.5 * self.m_node_kg
        self.node_mass_kg = m
        self.drag_length_m = m / self.mu_kgpm
        self._diam = p.diameter_m
        self._has_drag_coeffs = (p.cd_normal > 0.0 or p.cd_tangential > 0.0)
        x_c_b = cable_axis_body(p)
        self._off_b = np.asarray(p.attachment_offset_body_m, dtype=float)
        self._has_offset = bool(np.any(self._off_b != 0.0))
        self._c_cb = np.stack((x_c_b, (0.0, 1.0, 0.0), np.cross(x_c_b, (0.0, 1.0, 0.0))))
        self._m_end_kg = float(self.node_mass_kg[0])            # the end nodes' half segments
        self._q_end_drag = float(0.5 * self._diam * self.drag_length_m[0])   # their drag factor / rho
        self._k_seg, self._c_seg, self._l0 = np.array(self.k_seg_Npm), np.array(self.c_seg_Nspm), np.array(self.l0_m)
        self._s_nodes_m = self.l0_m * np.arange(n + 1)     # unstretched arc length of the nodes
        self._r = None      # interior node positions (N-1, 3)
        self._v = None
        self._last_ends = None
        self._held_env = None     # (g, rho, wind, omega) of the last step / derivative call

    @staticmethod
    def _check_options(n_segments, substep_safety, max_substeps, drag_update, max_coupling_number, coupling,
                       jacobian_every):
        if coupling not in ('jacobian', 'instantaneous'):
            raise ConfigError(f"cable.coupling must be 'jacobian' or 'instantaneous', got {coupling!r}")
        if isinstance(jacobian_every, bool) or not isinstance(jacobian_every, (int, np.integer)) or jacobian_every < 1:
            raise ConfigError(f'cable.jacobian_every must be an integer >= 1, got {jacobian_every!r}')
        if max_coupling_number is not None and not (np.isfinite(max_coupling_number) and max_coupling_number > 0):
            raise ConfigError(f'cable.max_coupling_number must be a finite number > 0 or None, '
                              f'got {max_coupling_number!r}')
        if drag_update not in ('macro', 'substep'):
            raise ConfigError(f"cable.drag_update must be 'macro' or 'substep', got {drag_update!r}")
        if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)) or n_segments < 1:
            raise ConfigError(f'cable.n_segments must be an integer >= 1, got {n_segments!r}')
        if not (np.isfinite(substep_safety) and 0.0 < substep_safety <= 1.0):
            raise ConfigError(f'cable.substep_safety must be in (0, 1], got {substep_safety!r}')
        if not (isinstance(max_substeps, (int, np.integer)) and max_substeps >= 1):
            raise ConfigError(f'cable.max_substeps must be an integer >= 1, got {max_substeps!r}')

    def __getstate__(self):
        """Copies and pickles leave the 'jacobian' work arrays behind (views of each other, which a copy would
        turn into separate arrays; the next step rebuilds them)."""
        state = self.__dict__.copy()
        state['_work'] = {}
        return state

    # ------------------------------------------------------------------ state
    @property
    def state_size(self) -> int:
        return 6 * (self.n_segments - 1)

    @property
    def end_masses_kg(self) -> tuple:
        """(AC end, CD end): the half segments that move with the end bodies, whose inertia the bodies' integrators
        carry (module docstring)."""
        return (self._m_end_kg, self._m_end_kg)

    def get_state(self) -> np.ndarray:
        self._require_state()
        return np.concatenate((self._r.ravel(), self._v.ravel()))

    def set_state(self, y: np.ndarray) -> None:
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (self.state_size,):
            raise StateError(f'lumped_mass state must have {self.state_size} values, got {y.shape[0]}')
        if not np.all(np.isfinite(y)):
            raise StateError('lumped_mass state is not finite')
        k = self.n_segments - 1
        self._r = y[:3 * k].reshape(k, 3).copy()
        self._v = y[3 * k:].reshape(k, 3).copy()
        self._corr = None
        self._jac_cache = None

    def _require_state(self):
        if self._r is None:
            raise StateError('lumped_mass cable is not initialized: call initialize(ends, env, mode) first')

    def initialize(self, ends: CableEnds, env=None, mode: str = 'straight', equilibrium=None,
                   device_drag_N: 'float | None' = None, device_weight_N: 'float | None' = None,
                   device_load=None) -> 'DeviceEnd | None':
        """'straight': nodes on the undeformed line r_att + s x_c moving rigidly with the AC (returns None: the CD
        stays where ``ends`` put it).
        'equilibrium': the discrete chain relaxed to its own static equilibrium (``lumped_static``) under its
        weight, drag and Coriolis force and the CD's pull, in the vertical plane of the attachment's air velocity,
        every node moving with the attachment (and with the AC's acceleration ``ends.aircraft.a_ecef_mps2``); the
        start guess is the towed statics (``equilibrium``, a TowedEquilibrium, or ``device_drag_N`` and
        ``device_weight_N``; env needed). The CD's pull: ``device_load(r, v, a)`` -> the CD's own load in that
        motion, m (a_own(r, v) - a) [N, ECEF] (the cable balances its negative), if given; else the statics'
        device-end tension. Returns the ``DeviceEnd`` where the chain's end node, and so the CD, then sits
        (moving with the attachment)."""
        check_ends(ends)
        r_att, v_att, c_ce = cable_frame(self.params, ends.aircraft)
        n = self.n_segments
        if mode == 'straight':
            s = self.l0_m * np.arange(1, n)
            r = r_att + s[:, None] * c_ce[0]
            w_ecef = ends.aircraft.dcm_body_from_ecef.T @ ends.aircraft.omega_body_radps
            v = v_att + np.cross(w_ecef, r - r_att)
            device = None
        elif mode == 'equilibrium':
            from .lumped_static import relaxed_equilibrium
            a_common = np.asarray(ends.aircraft.a_ecef_mps2, dtype=float)
            r_all, v_att = relaxed_equilibrium(self, r_att, v_att, env, equilibrium, device_drag_N, device_weight_N,
                                               device_load=device_load, a_common_ecef_mps2=a_common)
            r, v = r_all[:-1], np.broadcast_to(v_att, (n - 1, 3))
            device = DeviceEnd(r_all[-1], v_att, a_common)
            ends = CableEnds(ends.aircraft, device)
        else:
            raise ConfigError(f"cable initialize mode must be 'straight' or 'equilibrium', got {mode!r}")
        self._r = np.array(r, dtype=float).reshape(n - 1, 3)
        self._v = np.array(v, dtype=float).reshape(n - 1, 3)
        self._last_ends = ends
        self._corr = None
        self._jac_cache = None
        return device

    # ------------------------------------------------------------------ physics
    def _all_nodes(self, r_int, v_int, r0, v0, rn, vn):
        return np.vstack((r0, r_int, rn)), np.vstack((v0, v_int, vn))

    def _loads(self, r, v, g, rho, wind, drag):
        """Segment tensions and nodal loads for all N+1 nodes: (F (N+1,3) incl. weight and drag, T (N,),
        e (N,3), l (N,), ldot (N,)); the end nodes' Coriolis and inertia are added by ``_end_mass_forces``."""
        d = r[1:] - r[:-1]
        l = np.sqrt(np.einsum('ij,ij->i', d, d))
        e = d / np.where(l > 0.0, l, 1.0)[:, None]
        ldot = np.einsum('ij,ij->i', e, v[1:] - v[:-1])
        taut = l > self.l0_m
        t = np.where(taut, np.maximum(self.k_seg_Npm * (l - self.l0_m) + self.c_seg_Nspm * ldot, 0.0), 0.0)
        fs = t[:, None] * e
        f = self.node_mass_kg[:, None] * g
        f[:-1] += fs
        f[1:] -= fs
        if drag is not None:
            f += self._drag_forces(r, v, drag)
        return f, t, e, l, ldot

    def _drag_forces(self, r, v, drag):
        """Drag (N+1, 3) of every node's piece (l0, l0/2 at the ends), tangent r_{i+1} - r_{i-1} (ends: their
        segment)."""
        q = np.empty_like(r)
        q[0] = r[1] - r[0]
        q[-1] = r[-1] - r[-2]
        q[1:-1] = r[2:] - r[:-2]
        return cable_drag_ecef_N(v, q, drag, self._diam, self.params.cd_normal, self.params.cd_tangential,
                                 self.drag_length_m, check=False)

    def _drag_env(self, rho, wind):
        if not self._has_drag_coeffs or not np.any(rho > 0.0):
            return None
        return SimpleNamespace(density_kgpm3=rho, wind_ecef_mps=wind)

    def _interior_accel(self, f, v_int, omega):
        a = f[1:-1] / self.node_mass_kg[1:-1, None]
        if omega[2] != 0.0 or omega[0] != 0.0 or omega[1] != 0.0:
            wx = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
            a -= 2.0 * v_int @ wx.T
        return a

    def _end_kinematics(self, ends):
        """(r_att, v_att, r_cd, v_cd): ``cable_frame``'s attachment point, without its cross products."""
        ac = ends.aircraft
        if self._has_offset:
            w = ac.omega_body_radps
            o = self._off_b
            wxo = np.array([w[1] * o[2] - w[2] * o[1], w[2] * o[0] - w[0] * o[2], w[0] * o[1] - w[1] * o[0]])
            r_att = ac.r_ecef_m + o @ ac.dcm_body_from_ecef
            v_att = ac.v_ecef_mps + wxo @ ac.dcm_body_from_ecef
        else:
            r_att, v_att = ac.r_ecef_m, ac.v_ecef_mps
        return r_att, v_att, ends.device.r_ecef_m, ends.device.v_ecef_mps

    def _offset_accel(self, ends):
        """Acceleration of the attachment point relative to the AC's centre of mass: w x (w x o) (the body's
        angular acceleration is not in the contract)."""
        if not self._has_offset:
            return np.zeros(3)
        ac = ends.aircraft
        w = ac.omega_body_radps
        return _cross3(w, _cross3(w, self._off_b)) @ ac.dcm_body_from_ecef

    def _end_mass_forces(self, v_att, v_cd, ends, omega):
        """(on the AC, on the CD): Coriolis of the end half segments, -2 m_e w x v, and at the AC the offset's
        centripetal term -m_e w_b x (w_b x o) (their inertia -m_e a_body: the bodies' integrators)."""
        m = self._m_end_kg
        if not (omega[0] != 0.0 or omega[1] != 0.0 or omega[2] != 0.0):
            return (-m * self._offset_accel(ends), np.zeros(3))
        return (-m * (self._offset_accel(ends) + 2.0 * _cross3(omega, v_att)), (-2.0 * m) * _cross3(omega, v_cd))

    def end_forces(self, ends: CableEnds, env) -> EndForces:
        """EndForces at the current state for the given ends (no time advance)."""
        check_ends(ends)
        self._require_state()
        r0, v0, rn, vn = self._end_kinematics(ends)
        r, v = self._all_nodes(self._r, self._v, r0, v0, rn, vn)
        g, rho, wind, omega = env_arrays(env, r, self._omega_option)
        f, *_ = self._loads(r, v, g, rho, wind, self._drag_env(rho, wind))
        e_ac, e_cd = self._end_mass_forces(v0, vn, ends, omega)
        return EndForces(f[0] + e_ac, np.zeros(3), f[-1] + e_cd)

    def derivative(self, t: float, y: np.ndarray, ends: CableEnds, env) -> tuple:
        check_ends(ends)
        k = self.n_segments - 1
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (self.state_size,):
            raise StateError(f'lumped_mass state must have {self.state_size} values, got {y.shape[0]}')
        r_int, v_int = y[:3 * k].reshape(k, 3), y[3 * k:].reshape(k, 3)
        r0, v0, rn, vn = self._end_kinematics(ends)
        r, v = self._all_nodes(r_int, v_int, r0, v0, rn, vn)
        g, rho, wind, omega = env_arrays(env, r, self._omega_option)
        self._held_env = (g, rho, wind, omega)
        f, *_ = self._loads(r, v, g, rho, wind, self._drag_env(rho, wind))
        a = self._interior_accel(f, v_int, omega)
        e_ac, e_cd = self._end_mass_forces(v0, vn, ends, omega)
        return np.concatenate((v_int.ravel(), a.ravel())), EndForces(f[0] + e_ac, np.zeros(3), f[-1] + e_cd)

    @property
    def omega_node_radps(self) -> float:
        """sqrt(k_seg / m_node): a node against its segment, the frequency that limits the macro step."""
        return math.sqrt(self.k_seg_Npm / self.m_node_kg)

    @property
    def max_macro_step_s(self) -> float:
        """Largest macro step for a stable exchange with a light end body: unlimited with the 'jacobian'
        coupling; max_coupling_number / omega_node with the 'instantaneous' one."""
        if self.max_coupling_number is None or self.coupling == 'jacobian' or self.n_segments == 1:
            return math.inf
        return self.max_coupling_number / self.omega_node_radps

    def substeps_for(self, dt: float) -> int:
        """Number of internal sub-steps for a macro step dt."""
        if self.n_segments == 1:
            return 1
        return max(1, int(math.ceil(dt / self.dt_max_s - 1e-9)))

    def _end_loads(self, x, g, rho, wind, drag, ends, omega):
        """(f_ac, f_cd, T (2,) of the end segments, d, l, dl/dt vector of the CD segment) from the two end
        segments of the nodes x = [r, v] (N+1, 6) only (cheap; the same forces as ``_loads`` at nodes 0, N with
        ``_end_mass_forces``)."""
        dx = x[_I1] - x[_I0]
        d = dx[:, :3]
        ln = np.sqrt(np.einsum('ij,ij->i', d, d))
        lsafe = np.maximum(ln, 1e-12)
        ten = self.k_seg_Npm * (ln - self.l0_m) + self.c_seg_Nspm * np.einsum('ij,ij->i', d, dx[:, 3:]) / lsafe
        ten = np.maximum(ten, 0.0) * (ln > self.l0_m)
        fs = (ten / lsafe)[:, None] * d
        fw = self.node_mass_kg[0] * g[_IE]
        e_ac, e_cd = self._end_mass_forces(x[0, 3:], x[-1, 3:], ends, omega)
        f_ac = fs[0] + fw[0] + e_ac
        f_cd = fw[1] - fs[1] + e_cd
        if drag is not None:
            q = (0.5 * self._diam * self.drag_length_m[0]) * rho[_IE]
            fd = drag_forces_core(x[_IE, 3:] - wind[_IE], d, q * self.params.cd_normal,
                                  None if self.params.cd_tangential == 0.0
                                  else q * (self.params.cd_tangential * np.pi))
            f_ac += fd[0]
            f_cd += fd[1]
        return f_ac, f_cd, ten, d[1], float(ln[1]), dx[1, 3:]

    def _impedance_end(self, ten_cd, d, l, dv, v_cd, rho_cd, wind_cd, drag):
        """(K, C) = dF_cd/dr_cd, dF_cd/dv_cd of the CD-end force at the current cable state:
        F_cd = -T e + drag(v_cd) + weight, T = k (l - l0) + c dl/dt (taut), e = d/l, dl/dt = e . dv."""
        e = d / max(l, 1e-12)
        ee = np.outer(e, e)
        if ten_cd > 0.0:
            ldot = e @ dv
            dt_dr = self.k_seg_Npm * e + self.c_seg_Nspm * (dv - ldot * e) / l
            k = -(np.outer(e, dt_dr) + (ten_cd / l) * (np.eye(3) - ee))
            c = -self.c_seg_Nspm * ee
        else:
            k = np.zeros((3, 3))
            c = np.zeros((3, 3))
        if drag is not None:
            q = 0.5 * self._diam * self.drag_length_m[-1] * rho_cd
            kn, kt = q * self.params.cd_normal, q * self.params.cd_tangential * np.pi
            c = c + drag_velocity_jacobian_one(v_cd - wind_cd, e, kn, kt)
            k = k + drag_tangent_jacobian_one(v_cd - wind_cd, e, kn, kt) @ (np.eye(3) - ee) / max(l, 1e-12)
        return k, c

    def step(self, t: float, dt: float, ends: CableEnds, env) -> CableStepResult:
        check_ends(ends)
        check_dt(dt)
        self._require_state()
        n_sub = self.substeps_for(dt)
        if n_sub > self.max_substeps:
            raise ConfigError(f'lumped_mass needs {n_sub} sub-steps for dt = {dt} s, more than max_substeps = '
                              f'{self.max_substeps}')
        if self.coupling == 'jacobian' and self.n_segments > 1:
            return jacobian_step(self, t, dt, ends, env, n_sub)
        if dt > self.max_macro_step_s:
            raise ConfigError(f'lumped_mass macro step dt = {dt} s exceeds the stable coupling limit '
                              f'{self.max_macro_step_s:.4g} s for n_segments = {self.n_segments} (omega_node dt <= '
                              f'max_coupling_number = {self.max_coupling_number}; see docs/cable.md): use a smaller '
                              'macro step or fewer segments')
        return self._step_instantaneous(dt, ends, env, n_sub)

    def _step_instantaneous(self, dt, ends, env, n_sub):
        """Sub-steps with the CD on its extrapolated path; K, C the exact derivatives at the step start."""
        h = dt / n_sub
        ra, va, rc, vc = end_paths(self.params, ends, h * np.arange(n_sub + 1))
        x = np.empty((self.n_segments + 1, 6))             # nodes [r, v]
        x[0, :3], x[0, 3:], x[-1, :3], x[-1, 3:] = ra[0], va[0], rc[0], vc[0]
        x[1:-1, :3], x[1:-1, 3:] = self._r, self._v
        g, rho, wind, omega = env_arrays(env, x[:, :3], self._omega_option)
        drag = self._drag_env(rho, wind)
        f_ac0, f_cd0, ten0, d_cd, l_cd, dv_cd = self._end_loads(x, g, rho, wind, drag, ends, omega)
        kmat, cmat = self._impedance_end(ten0[1], d_cd, l_cd, dv_cd, x[-1, 3:], rho[-1], wind[-1], drag)
        if self.n_segments > 1:
            self._substeps(x, np.hstack((ra, va)), np.hstack((rc, vc)), g, rho, wind, omega, drag, h, n_sub)
        else:
            x[0, :3], x[0, 3:], x[-1, :3], x[-1, 3:] = ra[-1], va[-1], rc[-1], vc[-1]
        f_ac1, f_cd1, _, _, _, _ = self._end_loads(x, g, rho, wind, drag, ends, omega)
        ten_end = (math.sqrt(f_ac1 @ f_ac1), math.sqrt(f_cd1 @ f_cd1))
        self._held_env = (g, rho, wind, omega)
        if not (_finite(x) and _finite(f_cd1)):
            raise StateError('lumped_mass cable state became non-finite (non-finite inputs or a step too large '
                             'for the cable stiffness)')
        self._r, self._v = x[1:-1, :3].copy(), x[1:-1, 3:].copy()
        self._last_ends = (ends, dt)
        out = self._outputs_arrays(x, ends, dt, ten_end)
        return CableStepResult(f_ac0, np.zeros(3), f_cd0, (f_ac1 - f_ac0) / dt, (f_cd1 - f_cd0) / dt,
                               kmat, cmat, out, substeps=n_sub)

    def _substeps(self, x, pa, pc, g, rho, wind, omega, drag, h, n_sub):
        """Symplectic-Euler sub-steps of the interior nodes of x (N+1, 6) in place, the ends on pa, pc."""
        w_int = self.m_node_kg * g[1:-1]
        hold = None
        if drag is not None:
            q = 0.5 * self._diam * rho[1:-1] * self.l0_m
            kn = q * self.params.cd_normal
            kt = None if self.params.cd_tangential == 0.0 else q * (self.params.cd_tangential * np.pi)
            wind_int = wind[1:-1]
            if self.drag_update == 'macro':
                hold = w_int + drag_forces_core(x[1:-1, 3:] - wind_int, x[2:, :3] - x[:-2, :3], kn, kt)
        wx = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
        cor_t = (-2.0 * self.m_node_kg) * wx.T        # f_cor = -2 m w x v = v @ cor_t
        rot = bool(np.any(omega != 0.0))
        k_seg, c_seg, l0 = self.k_seg_Npm, self.c_seg_Nspm, self.l0_m
        hm = h / self.m_node_kg
        xi = x[1:-1]
        per_sub = drag is not None and hold is None
        ext = w_int if hold is None else hold
        for i in range(n_sub):
            dx = x[1:] - x[:-1]
            d = dx[:, :3]
            ln = np.maximum(np.sqrt(np.einsum('ij,ij->i', d, d)), 1e-12)
            ten = k_seg * (ln - l0) + c_seg * np.einsum('ij,ij->i', d, dx[:, 3:]) / ln
            np.maximum(ten, 0.0, out=ten)
            ten *= ln > l0
            fs = (ten / ln)[:, None] * d
            fi = fs[1:] - fs[:-1] + ext
            if per_sub:
                fi += drag_forces_core(xi[:, 3:] - wind_int, x[2:, :3] - x[:-2, :3], kn, kt)
            if rot:
                fi += xi[:, 3:] @ cor_t
            xi[:, 3:] += hm * fi
            xi[:, :3] += h * xi[:, 3:]
            x[0] = pa[i + 1]
            x[-1] = pc[i + 1]

    def instantaneous_impedance(self, ends: CableEnds, env) -> tuple:
        """(K, C): the exact derivatives of the CD-end force at the current cable state (what the
        'instantaneous' coupling returns; for a perturbation that the cable has no time to answer)."""
        check_ends(ends)
        self._require_state()
        r0, v0, rn, vn = self._end_kinematics(ends)
        x = np.hstack(self._all_nodes(self._r, self._v, r0, v0, rn, vn))
        g, rho, wind, omega = env_arrays(env, x[:, :3], self._omega_option)
        drag = self._drag_env(rho, wind)
        _, _, ten, d, l, dv = self._end_loads(x, g, rho, wind, drag, ends, omega)
        return self._impedance_end(ten[1], d, l, dv, x[-1, 3:], rho[-1], wind[-1], drag)

    # ------------------------------------------------------------------ outputs
    def _resolve_ends(self, ends):
        return resolve_ends(self, ends)

    def interpolation_points_ecef(self, ends: 'CableEnds | None' = None) -> np.ndarray:
        """Nodes 0..N (N+1, 3): the attachment, the interior nodes, the CD (from ``ends`` or the last
        ends seen, extrapolated to the end of the last step)."""
        self._require_state()
        ends = self._resolve_ends(ends)
        r0, _, rn, _ = self._end_kinematics(ends)
        return np.vstack((r0, self._r, rn))

    def sync(self, t: float, ends: CableEnds) -> None:
        """The state at t for the ends received for t: the 'jacobian' coupling's pending correction for the CD's
        actual deviation from the path the last step assumed (what ``step`` applies first; ``outputs`` at t
        before ``step`` need it: 1 mm of CD deviation is ~3 kN in the end segment). Idempotent; a no-op when no
        correction is pending or it belongs to another time."""
        _apply_pending_correction(self, t, ends)

    def outputs(self, ends: 'CableEnds | None') -> CableOutputs:
        """CableOutputs for the current state and ``ends``; the end tensions are the magnitudes of the end
        forces (the continuous cable's tension at its ends, to O(l0^2)), with the environment of the last
        step / derivative call (weight and drag of the end half segments; none before the first call)."""
        self._require_state()
        ends = self._resolve_ends(ends)
        r0, v0, rn, vn = self._end_kinematics(ends)
        x = np.hstack(self._all_nodes(self._r, self._v, r0, v0, rn, vn))
        g, rho, wind, omega = self._held()
        f_ac, f_cd, *_ = self._end_loads(x, g, rho, wind, self._drag_env(rho, wind), ends, omega)
        return self._outputs_arrays(x, ends, 0.0, (math.sqrt(f_ac @ f_ac), math.sqrt(f_cd @ f_cd)))

    def _held(self):
        if self._held_env is None:
            n = self.n_segments + 1
            return np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3)), np.zeros(3)
        return self._held_env

    def _outputs_arrays(self, x, ends, tau, ten_ends, l_seg=None):
        """CableOutputs from all nodes x = [r, v] (N+1, 6) with the cable frame of ``ends`` extrapolated by tau
        and the held environment (``l_seg``: the segment lengths |r_{j+1} - r_j| if the caller has them)."""
        r, v = x[:, :3], x[:, 3:]
        d = r[1:] - r[:-1]
        if l_seg is None:
            l_seg = np.sqrt(np.einsum('ij,ij->i', d, d))
        g, rho, wind, _ = self._held()
        kin, strain, damp, drag_w, min_axial = self._energy_fields(x, d, l_seg, rho, wind)
        ac = ends.aircraft
        if tau == 0.0 or not ac.omega_body_radps.any():
            c_be = ac.dcm_body_from_ecef
        else:
            c_be = ends.extrapolate(tau).aircraft.dcm_body_from_ecef
        c_ce = self._c_cb @ c_be
        rel = (r - r[0]) @ c_ce.T
        rel[:, 0] -= self._s_nodes_m
        return CableOutputs(r.copy(), float(ten_ends[0]), float(ten_ends[-1]), strain, kin, rel[1:-1].ravel(),
                            float(rel[-1, 1]), float(rel[-1, 2]), float(rel[-1, 0]), 0.0,
                            drag_dissipation_W=drag_w, damping_dissipation_W=damp, min_axial_force_N=min_axial,
                            max_deflection_m=math.nan)

    def _energy_fields(self, x, d, l_seg, rho, wind):
        """(kinetic, strain, damping dissipation, drag dissipation, min axial force) of the nodes x (N+1, 6):
        T = 1/2 sum m_i v_i^2 of the interior nodes (the end half segments ride on their bodies), V = 1/2 k sum
        max(l - l0, 0)^2;
        the internal forces do -T_j dl_j/dt on the nodes, of which dV_j/dt = k max(l_j - l0, 0) dl_j/dt is
        stored: damping dissipation sum (T_j - k max(l_j - l0, 0)) dl_j/dt (= c (dl/dt)^2 where not clipped);
        drag dissipation -sum D_i . v_i (the air's power on the cable, negated)."""
        v = x[:, 3:]
        k, c, l0 = self.k_seg_Npm, self.c_seg_Nspm, self.l0_m
        ls = np.maximum(l_seg, 1e-12)
        ldot = np.einsum('ij,ij->i', d, v[1:] - v[:-1]) / ls
        stretch = l_seg - l0
        axial = k * stretch + c * ldot                       # before the tension-only clip
        taut = stretch > 0.0
        ten = np.where(taut, np.maximum(axial, 0.0), 0.0)
        st = np.where(taut, stretch, 0.0)
        strain = 0.5 * k * float(st @ st)
        damp = float((ten - k * st) @ ldot)
        vi = v[1:-1]
        kin = 0.5 * self.m_node_kg * float(np.einsum('ij,ij->', vi, vi))
        drag = self._drag_env(rho, wind)
        drag_w = 0.0 if drag is None else -float(np.einsum('ij,ij->', self._drag_forces(x[:, :3], v, drag), v))
        return kin, strain, damp, drag_w, float(axial.min())
