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

End loads: the two end nodes are massless and kinematic. The force on the CD is the last segment's
tension on it, -T_{N-1} e_{N-1}, plus the weight and the drag of the half segment at the CD end
(mu l0/2 g and the drag of l0/2 at the CD's velocity): every distributed load is carried to a body, so the
forces on AC + CD + cable balance. The inertia of the two end half-segments (mu l0/2 each) is not
carried: an O(1/N) model error. The force on the AC is likewise T_0 e_0 + its half segment's weight and drag.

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
macro-step interface Jacobian instead (a batch of perturbed CD paths in the same vectorized sub-step loop,
least-squares K, C over the step) and corrects the cable state at the next step for the CD's actual deviation
(``_step_jacobian``): stable at 20 ms. Option ``device_mass_kg``: integrate the CD mass as a dynamic end node
inside the sub-steps (its other forces from the CD's a0), an experimental alternative (not robust in the moving
loop; not the default).
"""
import math
from types import SimpleNamespace

import numpy as np

from ..constants import OMEGA_EARTH_RADPS
from ..errors import ConfigError, StateError
from .base import (CableEnds, CableModel, CableOutputs, CableStepResult, EndForces, cable_axis_body, cable_frame,
                   end_paths)
from .drag import cable_drag_ecef_N, drag_forces_core
from .envfields import _finite, env_arrays, omega_from_env  # noqa: F401  (rigid imports them from here)


_I0 = np.array([0, -2])     # first nodes of the two end segments
_I1 = np.array([1, -1])     # second nodes
_IE = np.array([0, -1])     # the two end nodes
_ZERO, _INF = np.array(0.0), np.array(np.inf)     # 0-d operands: cheaper ufunc calls than Python floats
_add_reduce, _max_reduce, _or_reduce = np.add.reduce, np.maximum.reduce, np.logical_or.reduce
_OMEGA_ROTATING, _OMEGA_ZERO = np.array([0.0, 0.0, OMEGA_EARTH_RADPS]), np.zeros(3)
_OMEGA_ROTATING.setflags(write=False)
_OMEGA_ZERO.setflags(write=False)

def _check_ends(ends):
    if not isinstance(ends, CableEnds):
        raise ConfigError(f'cable ends must be a CableEnds, got {type(ends).__name__}')


def resolve_ends(model, ends):
    """``ends``, or (None) the model's last ends: those of the last step, extrapolated to its end (cached)."""
    if ends is None:
        ends = model._last_ends
        if ends is None:
            raise StateError(f'{model.name} cable: no ends yet; call initialize(ends) first')
        if isinstance(ends, tuple):
            ends = ends[0].extrapolate(ends[1])
            model._last_ends = ends
    _check_ends(ends)
    return ends


def _check_dt(dt):
    if not (isinstance(dt, (int, float, np.floating, np.integer)) and np.isfinite(dt) and dt > 0):
        raise ConfigError(f'cable step dt must be a finite number > 0 s, got {dt!r}')


class _JacobianWork:
    """Arrays of the 'jacobian' sub-step loop (``LumpedMassCable._step_jacobian``) for nb CD paths, n_sub
    sub-steps and macro step dt, allocated once and reused by every step.

    Light cone: a sub-step moves a disturbance by one node (node j's update reads nodes j-1..j+1), so the CD
    path perturbations, zero at tau = 0, reach the nodes N - n_sub + 1 .. N within the step and leave nodes
    0 .. N - n_sub exactly (bitwise) as on the reference path. The perturbed paths are therefore integrated
    on nodes N - L .. N only (L = min(n_sub, N)), their first node copied from the reference path after each
    sub-step: the same floats as the full chains at a fraction of the work.

    Layout (component-major and flat, so that every numpy call is one long contiguous loop): the chains lie end
    to end in the columns of ``x`` (6, m) = [r; v], stored flat (``xf``, 6 m): the reference path's N+1 nodes
    in columns 0 .. N, then the nb - 1 perturbed chains of L+1 nodes. Segment j (nodes j, j+1) is column j of
    ``dx`` = xf[1:] - xf[:-1]; the columns that join two chains (and the last one, which joins two components)
    are no segments: their values only reach chain end nodes, which are set after every sub-step. The node
    forces fs_j - fs_{j-1} are likewise flat differences, ``fi[k]`` for node k + 1."""

    def __init__(self, n, nb, n_sub, dt, eps, m_node_kg):
        nn = n + 1
        self.lc = lc = min(n_sub, n)                   # the perturbed chains: nodes n - lc .. n
        self.m = m = nn + (nb - 1) * (lc + 1)
        self.xf = np.zeros(6 * m)
        self.x = self.xf.reshape(6, m)
        self.x_ref = self.x[:, :nn]                     # the reference path (6, N+1)
        self.x_pert = self.x[:, nn:].reshape(6, nb - 1, lc + 1)
        self.x1, self.x0 = self.xf[1:], self.xf[:-1]
        self.r, self.v = self.xf[:3 * m], self.xf[3 * m:]
        self.v_next = self.xf[3 * m + 1:]               # v of node k + 1 for the flat node force fi[k]
        self.v_yx = self.x[4:2:-1, 1:]                  # (v_y, v_x) of the nodes 1 .. m-1
        self.x_ac = self.x[:, :1]                       # the AC attachment node
        self.x_cd = self.x[:, n::lc + 1]                # the CD node of each path
        self.x_bnd = self.x[:, nn::lc + 1]              # the first node of each perturbed chain ...
        self.x_bnd_ref = self.x[:, n - lc:n - lc + 1]   # ... and its reference
        self.dxf = np.zeros(6 * m)
        self.dx_f = self.dxf[:-1]
        self.dx = self.dxf.reshape(6, m)
        self.d = self.dx[:3]
        self.dx_k = self.dx.reshape(2, 3, m).transpose(1, 0, 2)      # (component k, [d, dv], m)
        self.d_k = self.d[:, None, :]
        self.pr = np.empty((3, 2, m))                   # [d_k d_k, dv_k d_k] for k = 0, 1, 2
        self.sp = np.empty((2, m))                      # [|d|^2; d . dv]
        self.s_sq, self.p_dot = self.sp[0], self.sp[1]
        self.ln, self.ten, self.tmp = np.empty(m), np.empty(m), np.empty(m)
        self.slack = np.empty(m, dtype=bool)
        self.fs = np.empty((n_sub + 1, 3 * m))          # segment forces T/l d (3, m) at every sub-step, flat
        self.fs3, self.fs_flat = self.fs.reshape(n_sub + 1, 3, m), self.fs.reshape(-1)
        # per sub-step i: fs (3, m) to write, fs[1:] and fs[:-1] (flat) for the node forces
        self.fs_steps = [(self.fs3[i], self.fs[i, 1:], self.fs[i, :-1]) for i in range(n_sub + 1)]
        if nb == 7:
            # CD-force response -(f_cd_seg(path) - f_cd_seg(reference)) (the pull on the CD is -fs of the last
            # segment; held end loads cancel), as rhs[j] = [that of path 1+j (s^3); of path 4+j (s^4)]
            # (3, 2 (n_sub+1), 3) for the least squares design [K e_j, C e_j]^T = rhs[j]
            f_cd_seg = self.fs3[:, :, n - 1::lc + 1]    # (n_sub+1, 3, 7): the CD-end segment of each path
            self.f_cd_ref = f_cd_seg[:, :, :1, None]
            self.f_cd_pert = f_cd_seg[:, :, 1:].reshape(n_sub + 1, 3, 2, 3)        # (..., k, j): path 1 + 3 k + j
            self.rhs = np.empty((3, 2 * (n_sub + 1), 3))
            self.rhs_v = self.rhs.reshape(3, 2, n_sub + 1, 3).transpose(2, 3, 1, 0)
            # state differences (path - reference) at t + dt as jac.T (6 paths, 6 (N-1)), the columns of y =
            # [r (N-1, 3).ravel(), v.ravel()]; only the nodes N-L+1 .. N-1 differ (the rest stays zero)
            self.dy = np.zeros((6, 6 * (n - 1)))
            self.dy_v = self.dy.reshape(6, 2, n - 1, 3)[:, :, n - lc:].transpose(1, 3, 0, 2)   # (2, 3, 6, L-1)
            self.y_pert = self.x_pert[:, :, 1:lc].reshape(2, 3, 6, lc - 1)
            self.y_ref = self.x_ref[:, n - lc + 1:n].reshape(2, 3, 1, lc - 1)
        self.fi = np.empty(3 * m - 1)
        self.fi_xy = self.fi[:2 * m].reshape(2, m)[:, :m - 1]
        self.cor = np.zeros((2, m - 1))
        self.ext = np.zeros((3, m))                     # held external nodal forces (weight, drag)
        self.ext_ref = self.ext[:, 1:n]
        self.ext_pert = self.ext[:, nn:].reshape(3, nb - 1, lc + 1)[:, :, 1:lc]
        self.ext_next = self.ext.reshape(-1)[1:]
        self.hv = np.empty(3 * m)
        # flat indices in fs of the reference path's end segments (columns 0, N-1) at the first and last
        # evaluation, 3 components each
        self.i_end_fs = np.array([i * 3 * m + c * m + j for i in (0, n_sub) for j in (0, n - 1) for c in range(3)])
        h = dt / n_sub
        self.taus = h * np.arange(n_sub + 1)
        self.tau = self.taus[:, None]
        self.tau2 = self.tau**2
        self.paths = np.empty((2, n_sub + 1, 6))        # AC attachment and reference CD paths [r, v]
        self.path_q0, self.path_q1 = np.empty((2, 1, 6)), np.empty((2, 1, 6))   # [r, v], [v, a] of the ends
        self.path_q2, self.path_tmp = np.empty((2, 1, 3)), np.empty((2, n_sub + 1, 3))
        self.pa, self.pc_ref = self.paths[0, :, :, None], self.paths[1, :, :, None]   # (n_sub+1, 6, 1)
        self.pc = np.empty((n_sub + 1, 6, nb))          # the batch's CD paths
        self.dpc = np.zeros((n_sub + 1, 6, nb))         # their perturbations eps p_k(s) e_j
        s = self.taus / dt
        pk = np.stack((s**3, s**4))
        pkd = np.stack((3.0 * s**2, 4.0 * s**3)) / dt
        if nb > 1:
            for k in range(2):
                for j in range(3):
                    self.dpc[:, j, 1 + 3 * k + j] = eps * pk[k]
                    self.dpc[:, 3 + j, 1 + 3 * k + j] = eps * pkd[k]
        self.design = np.concatenate((np.stack((pk[0], pkd[0]), axis=1), np.stack((pk[1], pkd[1]), axis=1)))
        # least-squares solution operator of the (constant, well-conditioned) design: K, C = pinv @ response
        self.design_pinv = np.linalg.pinv(self.design)
        self.hm, self.h = np.array(h / m_node_kg), np.array(h)     # 0-d sub-step constants
        self.ends_steps = [(self.pa[i], self.pc[i]) for i in range(n_sub + 1)]    # end states after sub-step i-1


class LumpedMassCable(CableModel):
    """MoorDyn-style lumped-mass rope with ``n_segments`` segments (see the module docstring).

    Options: ``substep_safety`` (fraction of the symplectic-Euler stability limit, (0, 1]),
    ``omega_ecef_radps`` (Earth rate for Coriolis if the env cannot tell), ``max_substeps`` per macro step,
    ``drag_update`` ('macro': drag evaluated at the step start and held; 'substep'), ``coupling``
    ('jacobian' | 'instantaneous'), ``jacobian_every`` (macro steps between Jacobian updates),
    ``device_mass_kg`` (None: kinematic CD node; a mass: predictive dynamic CD
    node, experimental), ``max_coupling_number`` (2.0, the 'instantaneous' limit; None: no check).
    """

    name = 'lumped_mass'

    def __init__(self, params, n_segments=20, substep_safety=0.9, omega_ecef_radps=None, max_substeps=200000,
                 drag_update='macro', device_mass_kg=None, max_coupling_number=2.0, coupling='jacobian',
                 jacobian_every=1):
        super().__init__(params)
        if coupling not in ('jacobian', 'instantaneous'):
            raise ConfigError(f"cable.coupling must be 'jacobian' or 'instantaneous', got {coupling!r}")
        self.coupling = coupling
        self._corr = None
        self._jac_cache = None
        self._work = {}     # _JacobianWork per (paths, sub-steps, dt)
        if isinstance(jacobian_every, bool) or not isinstance(jacobian_every, (int, np.integer)) or jacobian_every < 1:
            raise ConfigError(f'cable.jacobian_every must be an integer >= 1, got {jacobian_every!r}')
        self.jacobian_every = int(jacobian_every)
        if max_coupling_number is not None and not (np.isfinite(max_coupling_number) and max_coupling_number > 0):
            raise ConfigError(f'cable.max_coupling_number must be a finite number > 0 or None, '
                              f'got {max_coupling_number!r}')
        self.max_coupling_number = max_coupling_number
        if device_mass_kg is not None and not (np.isfinite(device_mass_kg) and device_mass_kg > 0.0):
            raise ConfigError(f'cable.device_mass_kg must be a finite number > 0 or None, got {device_mass_kg!r}')
        self.device_mass_kg = None if device_mass_kg is None else float(device_mass_kg)
        if drag_update not in ('macro', 'substep'):
            raise ConfigError(f"cable.drag_update must be 'macro' or 'substep', got {drag_update!r}")
        self.drag_update = drag_update
        if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)) or n_segments < 1:
            raise ConfigError(f'cable.n_segments must be an integer >= 1, got {n_segments!r}')
        if not (np.isfinite(substep_safety) and 0.0 < substep_safety <= 1.0):
            raise ConfigError(f'cable.substep_safety must be in (0, 1], got {substep_safety!r}')
        if not (isinstance(max_substeps, (int, np.integer)) and max_substeps >= 1):
            raise ConfigError(f'cable.max_substeps must be an integer >= 1, got {max_substeps!r}')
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
        if n == 1 and self.device_mass_kg is not None:   # the single segment against the CD mass
            self.omega_max_radps = math.sqrt(self.k_seg_Npm / self.device_mass_kg)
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
        self._held_env = None

    def __getstate__(self):
        """Copies and pickles leave the 'jacobian' work arrays behind (views of each other, which a copy would
        turn into separate arrays; the next step rebuilds them)."""
        state = self.__dict__.copy()
        state['_work'] = {}
        return state

    # ------------------------------------------------------------------ state
    @property
    def state_size(self):
        return 6 * (self.n_segments - 1)

    def get_state(self):
        self._require_state()
        return np.concatenate((self._r.ravel(), self._v.ravel()))

    def set_state(self, y):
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

    def initialize(self, ends, env=None, mode='straight', equilibrium=None, device_drag_N=None,
                   device_weight_N=None):
        """'straight': nodes on the undeformed line r_att + s x_c moving rigidly with the AC.
        'equilibrium': nodes on the towed static shape (``statics.towed_equilibrium``) in the vertical plane
        of the attachment's air velocity, moving with the attachment; give ``equilibrium`` (a
        TowedEquilibrium) or ``device_drag_N`` and ``device_weight_N`` (env needed for air and gravity)."""
        _check_ends(ends)
        r_att, v_att, c_ce = cable_frame(self.params, ends.aircraft)
        n = self.n_segments
        s = self.l0_m * np.arange(1, n)
        if mode == 'straight':
            r = r_att + s[:, None] * c_ce[0]
            w_ecef = ends.aircraft.dcm_body_from_ecef.T @ ends.aircraft.omega_body_radps
            v = v_att + np.cross(w_ecef, r - r_att)
        elif mode == 'equilibrium':
            from .statics import equilibrium_points_ecef
            r, v = equilibrium_points_ecef(self.params, r_att, v_att, env, s, equilibrium=equilibrium,
                                           device_drag_N=device_drag_N, device_weight_N=device_weight_N)
        else:
            raise ConfigError(f"cable initialize mode must be 'straight' or 'equilibrium', got {mode!r}")
        self._r = np.array(r, dtype=float).reshape(n - 1, 3)
        self._v = np.array(v, dtype=float).reshape(n - 1, 3)
        self._last_ends = ends
        self._corr = None
        self._jac_cache = None

    # ------------------------------------------------------------------ physics
    def _all_nodes(self, r_int, v_int, r0, v0, rn, vn):
        return np.vstack((r0, r_int, rn)), np.vstack((v0, v_int, vn))

    def _loads(self, r, v, g, rho, wind, drag):
        """Segment tensions and nodal loads for all N+1 nodes: (F (N+1,3) incl. weight and drag, T (N,),
        e (N,3), l (N,), ldot (N,))."""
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
            q = np.empty_like(r)
            q[0] = d[0]
            q[-1] = d[-1]
            q[1:-1] = r[2:] - r[:-2]
            f += cable_drag_ecef_N(v, q, drag, self._diam, self.params.cd_normal, self.params.cd_tangential,
                                   self.drag_length_m, check=False)
        return f, t, e, l, ldot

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

    def end_forces(self, ends, env):
        """EndForces at the current state for the given ends (no time advance)."""
        _check_ends(ends)
        self._require_state()
        r0, v0, rn, vn = self._end_kinematics(ends)
        r, v = self._all_nodes(self._r, self._v, r0, v0, rn, vn)
        g, rho, wind, _ = env_arrays(env, r, self._omega_option)
        f, *_ = self._loads(r, v, g, rho, wind, self._drag_env(rho, wind))
        return EndForces(f[0].copy(), np.zeros(3), f[-1].copy())

    def derivative(self, t, y, ends, env):
        _check_ends(ends)
        k = self.n_segments - 1
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (self.state_size,):
            raise StateError(f'lumped_mass state must have {self.state_size} values, got {y.shape[0]}')
        r_int, v_int = y[:3 * k].reshape(k, 3), y[3 * k:].reshape(k, 3)
        r0, v0, rn, vn = self._end_kinematics(ends)
        r, v = self._all_nodes(r_int, v_int, r0, v0, rn, vn)
        g, rho, wind, omega = env_arrays(env, r, self._omega_option)
        self._held_env = (g, rho, wind)
        f, *_ = self._loads(r, v, g, rho, wind, self._drag_env(rho, wind))
        a = self._interior_accel(f, v_int, omega)
        return np.concatenate((v_int.ravel(), a.ravel())), EndForces(f[0].copy(), np.zeros(3), f[-1].copy())

    @property
    def omega_node_radps(self):
        """sqrt(k_seg / m_node): a node against its segment, the frequency that limits the macro step."""
        return math.sqrt(self.k_seg_Npm / self.m_node_kg)

    @property
    def max_macro_step_s(self):
        """Largest macro step for a stable exchange with a light end body: unlimited with the 'jacobian'
        coupling; max_coupling_number / omega_node with the 'instantaneous' one."""
        if self.max_coupling_number is None or self.coupling == 'jacobian' or self.n_segments == 1:
            return math.inf
        return self.max_coupling_number / self.omega_node_radps

    def substeps_for(self, dt):
        """Number of internal sub-steps for a macro step dt."""
        if self.n_segments == 1 and self.device_mass_kg is None:
            return 1
        return max(1, int(math.ceil(dt / self.dt_max_s - 1e-9)))

    def _end_loads(self, x, g, rho, wind, drag):
        """(f_ac, f_cd, T (2,) of the end segments, d, l, dl/dt vector of the CD segment) from the two end
        segments of the nodes x = [r, v] (N+1, 6) only (cheap; the same loads as ``_loads`` at nodes 0, N)."""
        dx = x[_I1] - x[_I0]
        d = dx[:, :3]
        ln = np.sqrt(np.einsum('ij,ij->i', d, d))
        lsafe = np.maximum(ln, 1e-12)
        ten = self.k_seg_Npm * (ln - self.l0_m) + self.c_seg_Nspm * np.einsum('ij,ij->i', d, dx[:, 3:]) / lsafe
        ten = np.maximum(ten, 0.0) * (ln > self.l0_m)
        fs = (ten / lsafe)[:, None] * d
        fw = self.node_mass_kg[0] * g[_IE]
        f_ac = fs[0] + fw[0]
        f_cd = fw[1] - fs[1]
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
            c = c + _drag_jacobian_one(v_cd - wind_cd, e, kn, kt)
            k = k + _drag_tangent_jacobian_one(v_cd - wind_cd, e, kn, kt) @ (np.eye(3) - ee) / max(l, 1e-12)
        return k, c

    def step(self, t, dt, ends, env):
        _check_ends(ends)
        _check_dt(dt)
        self._require_state()
        n_sub = self.substeps_for(dt)
        if n_sub > self.max_substeps:
            raise ConfigError(f'lumped_mass needs {n_sub} sub-steps for dt = {dt} s, more than max_substeps = '
                              f'{self.max_substeps}')
        if self.coupling == 'jacobian' and self.n_segments > 1 and self.device_mass_kg is None:
            return self._step_jacobian(t, dt, ends, env, n_sub)
        if dt > self.max_macro_step_s:
            raise ConfigError(f'lumped_mass macro step dt = {dt} s exceeds the stable coupling limit '
                              f'{self.max_macro_step_s:.4g} s for n_segments = {self.n_segments} (omega_node dt <= '
                              f'max_coupling_number = {self.max_coupling_number}; see docs/cable.md): use a smaller '
                              'macro step or fewer segments')
        h = dt / n_sub
        ra, va, rc, vc = end_paths(self.params, ends, h * np.arange(n_sub + 1))
        x = np.empty((self.n_segments + 1, 6))             # nodes [r, v]
        x[0, :3], x[0, 3:], x[-1, :3], x[-1, 3:] = ra[0], va[0], rc[0], vc[0]
        x[1:-1, :3], x[1:-1, 3:] = self._r, self._v
        r, v = x[:, :3], x[:, 3:]
        g, rho, wind, omega = env_arrays(env, r, self._omega_option)
        drag = self._drag_env(rho, wind)
        f_ac0, f_cd0, ten0, d_cd, l_cd, dv_cd = self._end_loads(x, g, rho, wind, drag)
        kmat, cmat = self._impedance_end(ten0[1], d_cd, l_cd, dv_cd, v[-1], rho[-1], wind[-1], drag)
        pred = self.device_mass_kg is not None
        if self.n_segments > 1 or pred:
            pa, pc = np.hstack((ra, va)), np.hstack((rc, vc))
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
            if pred:
                # CD end node integrated inside the sub-steps (see class docstring): its acceleration is the
                # CD's known acceleration plus the change of the last segment's pull over the CD mass.
                h_m_cd = h / self.device_mass_kg
                xn = x[-1]
                fs_last0 = (ten0[1] / max(l_cd, 1e-12)) * d_cd
                dv_n0 = h * ends.device.a_ecef_mps2 + h_m_cd * fs_last0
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
                if pred:
                    xn[3:] += dv_n0 - h_m_cd * fs[-1]
                    xn[:3] += h * xn[3:]
                else:
                    x[-1] = pc[i + 1]
        else:
            x[0, :3], x[0, 3:], x[-1, :3], x[-1, 3:] = ra[-1], va[-1], rc[-1], vc[-1]
        f_ac1, f_cd1, _, _, _, _ = self._end_loads(x, g, rho, wind, drag)
        ten_end = (math.sqrt(f_ac1 @ f_ac1), math.sqrt(f_cd1 @ f_cd1))
        self._held_env = (g, rho, wind)
        if pred:   # carry the predicted force over to the reference (extrapolated) CD path, linearly
            f_cd1 = f_cd1 + kmat @ (rc[-1] - x[-1, :3]) + cmat @ (vc[-1] - x[-1, 3:])
        if not (_finite(x) and _finite(f_cd1)):
            raise StateError('lumped_mass cable state became non-finite (non-finite inputs or a step too large '
                             'for the cable stiffness)')
        self._r, self._v = x[1:-1, :3].copy(), x[1:-1, 3:].copy()
        self._last_ends = (ends, dt)
        out = self._outputs_arrays(r, v, ends, dt, ten_end)
        return CableStepResult(f_ac0, np.zeros(3), f_cd0, (f_ac1 - f_ac0) / dt, (f_cd1 - f_cd0) / dt,
                               kmat, cmat, out, substeps=n_sub)

    # ------------------------------------------------------------------ 'jacobian' coupling
    JACOBIAN_EPS_M = 1e-3      # CD path perturbation of the linear response (the response is linear far beyond)

    def sync(self, t, ends):
        """The state at t for the ends received for t: the 'jacobian' coupling's pending correction for the CD's
        actual deviation from the path the last step assumed (what ``step`` applies first; ``outputs`` at t
        before ``step`` need it: 1 mm of CD deviation is ~3 kN in the end segment). Idempotent; a no-op when no
        correction is pending or it belongs to another time."""
        if self._corr is not None and abs(self._corr[3] - t) <= 1e-9 * max(1.0, abs(t)):
            jac, pc_prev, dtp, _ = self._corr           # pc_prev: the reference CD [r, v] at t (a list)
            x_cd = ends.device.r_ecef_m.tolist() + ends.device.v_ecef_mps.tolist()
            dr, dv = [a - b for a, b in zip(x_cd[:3], pc_prev[:3])], [a - b for a, b in zip(x_cd[3:], pc_prev[3:])]
            # s^3, s^4 coefficients (delta, delta'): a3 = 4 dr - dt dv, a4 = dt dv - 3 dr
            a3 = np.array([4.0 * r - dtp * v for r, v in zip(dr, dv)])
            a4 = np.array([dtp * v - 3.0 * r for r, v in zip(dr, dv)])
            y = np.concatenate((self._r.ravel(), self._v.ravel())) + jac[:, :3] @ a3 + jac[:, 3:] @ a4
            k = self.n_segments - 1
            self._r, self._v = y[:3 * k].reshape(k, 3), y[3 * k:].reshape(k, 3)
        self._corr = None

    def _step_jacobian(self, t, dt, ends, env, n_sub):
        """Macro step with the interface Jacobian (docs/cable.md, "Coupling"): the sub-step loop runs as a batch
        of 7 CD paths, the reference path and the reference plus eps p_k(tau/dt) e_j, p_3 = s^3, p_4 = s^4
        (the CD's deviation from its extrapolated path starts as tau^3: same position, velocity and
        acceleration at tau = 0). The returned K, C are the least-squares fit of the CD-force response,
        dF(tau) ~ K delta(tau) + C delta'(tau), over the step's sub-steps (the impedance the CD sees over the
        macro step); the state responses J = dy(t+dt)/d(coefficients) correct the cable state at the next step
        for the CD's actual deviation (matching its position and velocity at t+dt), so the cable follows the
        CD's true path to first order instead of jumping to it. The Jacobian (K, C, J) is recomputed every
        ``jacobian_every`` steps (default 1) and reused in between, when only the reference path is integrated:
        a 2-3x speed-up for slowly varying (towed) configurations; stale Jacobians fail when the cable's
        direction changes quickly (a swinging cable), hence the default.

        Implementation (speed, docs/cable.md "Performance"): the loop's arrays live in a ``_JacobianWork``
        allocated once per (paths, sub-steps, dt), the numpy calls write into them, the perturbed paths run on
        their light cone only; the arithmetic is operation for operation that of the plain formulas in the
        comments (the same floats as the straightforward batch of 7 full chains, bit for bit)."""
        p = self.params
        self.sync(t, ends)
        h = dt / n_sub
        reuse = (self._jac_cache is not None and self._jac_cache[3] < self.jacobian_every
                 and self._jac_cache[4] == n_sub)
        n, nb, eps = self.n_segments, (1 if reuse else 7), self.JACOBIAN_EPS_M
        w = self._work.get((nb, n_sub, dt))
        if w is None:
            if len(self._work) >= 8:
                self._work.clear()
            w = self._work[(nb, n_sub, dt)] = _JacobianWork(n, nb, n_sub, dt, eps, self.m_node_kg)
        # end paths [r, v] (n_sub+1, 6) at taus = h (0..n_sub), as base.end_paths; the CD paths of the batch
        ac, cd = ends.aircraft, ends.device
        paths = w.paths                                   # (2, n_sub+1, 6): AC attachment, reference CD
        if self._has_offset:
            ra, va, rc, vc = end_paths(p, ends, w.taus)
            paths[0, :, :3], paths[0, :, 3:], paths[1, :, :3], paths[1, :, 3:] = ra, va, rc, vc
        else:   # r + v tau + (a/2) tau^2, v + a tau for both ends at once
            q0, q1 = w.path_q0[:, 0], w.path_q1[:, 0]     # (2, 6): [r, v] and [v, a] of the AC, CD
            q0[0, :3], q0[0, 3:], q0[1, :3], q0[1, 3:] = ac.r_ecef_m, ac.v_ecef_mps, cd.r_ecef_m, cd.v_ecef_mps
            q1[0, :3], q1[0, 3:], q1[1, :3], q1[1, 3:] = ac.v_ecef_mps, ac.a_ecef_mps2, cd.v_ecef_mps, cd.a_ecef_mps2
            np.multiply(w.path_q1, w.tau, out=paths)
            paths += w.path_q0
            np.multiply(w.path_q1[:, :, 3:], 0.5, out=w.path_q2)
            np.multiply(w.path_q2, w.tau2, out=w.path_tmp)
            paths[:, :, :3] += w.path_tmp
        pa, pc_ref = paths[0], paths[1]
        pc = w.pc
        np.add(w.pc_ref, w.dpc, out=pc)                 # (n_sub+1, 6, nb): reference + eps p_k e_j
        x0 = np.empty((n + 1, 6))
        x0[0], x0[-1] = pa[0], pc_ref[0]
        x0[1:-1, :3], x0[1:-1, 3:] = self._r, self._v
        w.x_ref[...] = x0.T                              # every path starts from the same state
        w.x_pert[...] = x0.T[:, None, n - w.lc:]
        g, rho, wind, omega = self._env_fields(env, x0[:, :3])
        has_drag = self._has_drag_coeffs and _max_reduce(rho) > 0.0     # (rho is finite)
        ext = self.m_node_kg * g[1:-1]      # held external forces (weight, drag: drag_update 'macro'), all paths
        if has_drag:
            q = 0.5 * self._diam * rho[1:-1] * self.l0_m
            fd = drag_forces_core(x0[1:-1, 3:] - wind[1:-1], x0[2:, :3] - x0[:-2, :3], q * p.cd_normal,
                                  None if p.cd_tangential == 0.0 else q * (p.cd_tangential * np.pi))
            ext += fd
        w.ext_ref[...] = ext.T
        w.ext_pert[...] = ext.T[:, None, n - w.lc:]
        rot = bool(omega[0] != 0.0 or omega[1] != 0.0 or omega[2] != 0.0)
        rot_z = rot and omega[0] == 0.0 and omega[1] == 0.0
        m2 = -2.0 * self.m_node_kg
        if rot_z:       # w = (0, 0, w_z): f_cor = -2 m w x v = (v_y (-2 m) (-w_z), v_x (-2 m) w_z, 0)
            cor_z = np.array([[m2 * -omega[2]], [m2 * omega[2]]])
        elif rot:       # f_cor = v @ cor_t (3, 3), as cor_tt @ v in the component-major layout
            wx = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
            cor_tt = np.ascontiguousarray((m2 * wx.T).T)
            cor3 = np.empty((3, w.m))
        k_seg, c_seg, l0, hm, h_a, zero, inf = self._k_seg, self._c_seg, self._l0, w.hm, w.h, _ZERO, _INF
        x1, x0v, dx_f, dx_k, d_k, pr, sp = w.x1, w.x0, w.dx_f, w.dx_k, w.d_k, w.pr, w.sp
        pr0, pr1, pr2, d, s_sq, p_dot, ln, ten, tmp, slack = (pr[0], pr[1], pr[2], w.d, w.s_sq, w.p_dot, w.ln, w.ten,
                                                              w.tmp, w.slack)
        fi, fi_xy, ext_next, fs_steps, ends_steps = w.fi, w.fi_xy, w.ext_next, w.fs_steps, w.ends_steps
        cor, r_all, v_all, v_next, hv, v_yx = w.cor, w.r, w.v, w.v_next, w.hv, w.v_yx
        x_ac, x_cd, x_bnd, x_bnd_ref = w.x_ac, w.x_cd, w.x_bnd, w.x_bnd_ref
        # (the ufuncs' output argument given positionally: a cheaper call than out=...)
        add, sub, mul, div = np.add, np.subtract, np.multiply, np.divide
        for i in range(n_sub + 1):
            fs, fs_hi, fs_lo = fs_steps[i]
            # segments d = r_{j+1} - r_j, |d|^2 and d . (v_{j+1} - v_j), summed in einsum's order (k = 0 + 2) + 1
            sub(x1, x0v, dx_f)
            mul(dx_k, d_k, pr)
            add(pr0, pr2, sp)
            add(sp, pr1, sp)
            # T = max(0, k (l - l0) + c (d . dv) / l) if l > l0 else 0; fs = T / l d (a slack segment gets
            # l = inf: T / l = 0, as the mask of the plain formula)
            np.sqrt(s_sq, ln)
            np.less_equal(ln, l0, slack)
            sub(ln, l0, ten)
            mul(ten, k_seg, ten)
            np.copyto(ln, inf, 'same_kind', slack)
            mul(p_dot, c_seg, tmp)
            div(tmp, ln, tmp)
            add(ten, tmp, ten)
            np.maximum(ten, zero, out=ten)      # (np.maximum: out= only)
            div(ten, ln, ten)
            mul(ten, d, fs)
            if i == n_sub:
                break
            # interior nodes: v += h/m (fs_j - fs_{j-1} + ext + f_cor); r += h v; ends on their paths
            sub(fs_hi, fs_lo, fi)
            add(fi, ext_next, fi)
            if rot_z:
                mul(v_yx, cor_z, cor)
                add(fi_xy, cor, fi_xy)
            elif rot:
                np.matmul(cor_tt, v_all.reshape(3, -1), cor3)
                add(fi, cor3.reshape(-1)[1:], fi)
            mul(fi, hm, fi)
            add(v_next, fi, v_next)
            mul(v_all, h_a, hv)
            add(r_all, hv, r_all)
            x_ac_next, x_cd_next = ends_steps[i + 1]
            np.copyto(x_ac, x_ac_next)
            np.copyto(x_bnd, x_bnd_ref)
            np.copyto(x_cd, x_cd_next)
        if reuse:
            kmat, cmat, jac, count, _ = self._jac_cache
            self._jac_cache = (kmat, cmat, jac, count + 1, n_sub)
        else:
            # CD-force response dfs = -(f_cd_seg(path) - f_cd_seg(reference)) / eps, least squares for K, C
            np.subtract(w.f_cd_ref, w.f_cd_pert, out=w.rhs_v)
            np.divide(w.rhs, eps, out=w.rhs)
            sol = np.matmul(w.design_pinv, w.rhs)                              # (3, 2, 3): lstsq per column
            kmat = np.ascontiguousarray(sol[:, 0].T)
            cmat = np.ascontiguousarray(sol[:, 1].T)
            # state response dy(t+dt)/d(coefficients), y = [r (N-1, 3).ravel(), v.ravel()]: jac (6 (N-1), 6)
            np.subtract(w.y_pert, w.y_ref, out=w.dy_v)
            jac = (w.dy / eps).T
            self._jac_cache = (kmat, cmat, jac, 1, n_sub)
        x = np.ascontiguousarray(w.x_ref.T)                                     # reference path, (N+1, 6)
        f_ac0, f_cd0, f_ac1, f_cd1, rate_ac, rate_cd = self._end_forces_of(w, x0, x, g, rho, wind, has_drag, dt)
        if has_drag:     # the end half segment's drag on the CD responds instantaneously to v_cd
            q = self._q_end_drag * rho.item(-1)
            d_cd = x0[-1, :3] - x0[-2, :3]
            e = d_cd / max(math.sqrt(d_cd @ d_cd), 1e-12)
            cmat = cmat + _drag_jacobian_one(pc_ref[0, 3:] - wind[-1], e, q * p.cd_normal,
                                             q * p.cd_tangential * np.pi)
        if not (math.isfinite(_add_reduce(w.xf)) and math.isfinite(_add_reduce(kmat, None))
                and math.isfinite(_add_reduce(cmat, None))):
            raise StateError('lumped_mass cable state became non-finite (non-finite inputs?)')
        self._corr = (jac, pc_ref[-1].tolist(), dt, t + dt)
        self._r, self._v = x[1:-1, :3].copy(), x[1:-1, 3:].copy()
        self._held_env = (g, rho, wind)
        self._last_ends = (ends, dt)
        out = self._outputs_arrays(x[:, :3], x[:, 3:], ends, dt,
                                   (math.sqrt(f_ac1 @ f_ac1), math.sqrt(f_cd1 @ f_cd1)),
                                   np.sqrt(w.s_sq[:n]))       # |d|^2 of the last evaluation, path 0
        return CableStepResult(f_ac0, np.zeros(3), f_cd0, rate_ac, rate_cd, kmat, cmat, out, substeps=n_sub)

    def _end_forces_of(self, w, x0, x1, g, rho, wind, has_drag, dt):
        """(f_ac0, f_cd0, f_ac1, f_cd1, rate_ac, rate_cd): the ``_end_loads`` forces at the step start (nodes x0
        (N+1, 6)) and end (x1), from the segment forces of the reference path's end segments in the loop's first
        and last evaluation, and their mean rates over dt; float arithmetic on the 3-vectors, the operations of
        ``_end_loads``."""
        fs = w.fs_flat[w.i_end_fs].tolist()       # [step start, end] x [AC, CD segment] x 3 components
        m0 = self._m_end_kg
        g_ac, g_cd = g[0].tolist(), g[-1].tolist()
        fw = [m0 * g_ac[0], m0 * g_ac[1], m0 * g_ac[2], m0 * g_cd[0], m0 * g_cd[1], m0 * g_cd[2]]
        f = [fs[0] + fw[0], fs[1] + fw[1], fs[2] + fw[2], fw[3] - fs[3], fw[4] - fs[4], fw[5] - fs[5],
             fs[6] + fw[0], fs[7] + fw[1], fs[8] + fw[2], fw[3] - fs[9], fw[4] - fs[10], fw[5] - fs[11]]
        if has_drag:
            w_ac, w_cd = wind[0].tolist(), wind[-1].tolist()
            q_ac, q_cd = self._q_end_drag * rho.item(0), self._q_end_drag * rho.item(-1)
            cd_n, cd_t = self.params.cd_normal, self.params.cd_tangential
            kn_ac, kn_cd = q_ac * cd_n, q_cd * cd_n
            kt_ac, kt_cd = (None, None) if cd_t == 0.0 else (q_ac * (cd_t * np.pi), q_cd * (cd_t * np.pi))
            n = self.n_segments
            for k, x in ((0, x0), (6, x1)):
                xa, xb, xc, xd = x[0].tolist(), x[1].tolist(), x[n - 1].tolist(), x[n].tolist()
                fd = _drag_piece((xa[3] - w_ac[0], xa[4] - w_ac[1], xa[5] - w_ac[2]),
                                 (xb[0] - xa[0], xb[1] - xa[1], xb[2] - xa[2]), kn_ac, kt_ac)
                f[k], f[k + 1], f[k + 2] = f[k] + fd[0], f[k + 1] + fd[1], f[k + 2] + fd[2]
                fd = _drag_piece((xd[3] - w_cd[0], xd[4] - w_cd[1], xd[5] - w_cd[2]),
                                 (xd[0] - xc[0], xd[1] - xc[1], xd[2] - xc[2]), kn_cd, kt_cd)
                f[k + 3], f[k + 4], f[k + 5] = f[k + 3] + fd[0], f[k + 4] + fd[1], f[k + 5] + fd[2]
        rates = np.array([(b - a) / dt for a, b in zip(f[:6], f[6:])])  # (f(t+dt) - f(t)) / dt, AC then CD
        f = np.array(f)
        return f[0:3], f[3:6], f[6:9], f[9:12], rates[:3], rates[3:]

    def _env_fields(self, env, points):
        """``env_arrays(env, points, omega option)``, with a fast path (no copies, one finiteness test) for
        float64 arrays of the right shapes; anything else (and any error) goes through ``env_arrays``."""
        if env is not None:
            sample = env.sample(points) if hasattr(env, 'sample') else env
            g = getattr(sample, 'gravity_ecef_mps2', None)
            rho = getattr(sample, 'density_kgpm3', None)
            wind = getattr(sample, 'wind_ecef_mps', None)
            n = points.shape[0]
            if (type(g) is np.ndarray and type(rho) is np.ndarray and type(wind) is np.ndarray
                    and g.shape == (n, 3) and rho.shape == (n,) and wind.shape == (n, 3)
                    and g.dtype == np.float64 and rho.dtype == np.float64 and wind.dtype == np.float64
                    and g.flags.c_contiguous and wind.flags.c_contiguous and rho.flags.c_contiguous
                    and math.isfinite(_add_reduce(g, None) + _add_reduce(rho, None) + _add_reduce(wind, None))):
                return g, rho, wind, self._omega_of(env, sample, g)
        return env_arrays(env, points, self._omega_option)

    def _omega_of(self, env, sample, g):
        """``omega_from_env(env, sample, omega option)`` (read-only result), its inference from the sample
        (rotating iff gravity != gravitation somewhere) without the conversions for float64 arrays."""
        if self._omega_option is None and getattr(env, 'omega_ecef_radps', None) is None:
            gn = getattr(sample, 'gravitation_ecef_mps2', None)
            if type(gn) is np.ndarray and gn.shape == g.shape and gn.dtype == np.float64:
                return _OMEGA_ROTATING if _or_reduce(np.abs(g - gn) > 0.0, None) else _OMEGA_ZERO
        return omega_from_env(env, sample, self._omega_option)

    def instantaneous_impedance(self, ends, env):
        """(K, C): the exact derivatives of the CD-end force at the current cable state (what the
        'instantaneous' coupling returns; for a perturbation that the cable has no time to answer)."""
        _check_ends(ends)
        self._require_state()
        r0, v0, rn, vn = self._end_kinematics(ends)
        x = np.hstack(self._all_nodes(self._r, self._v, r0, v0, rn, vn))
        g, rho, wind, _ = env_arrays(env, x[:, :3], self._omega_option)
        drag = self._drag_env(rho, wind)
        _, _, ten, d, l, dv = self._end_loads(x, g, rho, wind, drag)
        return self._impedance_end(ten[1], d, l, dv, x[-1, 3:], rho[-1], wind[-1], drag)

    def _resolve_ends(self, ends):
        return resolve_ends(self, ends)

    def interpolation_points_ecef(self, ends=None):
        """Nodes 0..N (N+1, 3): the attachment, the interior nodes, the CD (from ``ends`` or the last
        ends seen, extrapolated to the end of the last step)."""
        self._require_state()
        ends = self._resolve_ends(ends)
        r0, _, rn, _ = self._end_kinematics(ends)
        return np.vstack((r0, self._r, rn))

    def outputs(self, ends):
        """CableOutputs for the current state and ``ends``; the end tensions are the magnitudes of the end
        forces (the continuous cable's tension at its ends, to O(l0^2)), with the environment of the last
        step / derivative call (weight and drag of the end half segments; none before the first call)."""
        self._require_state()
        ends = self._resolve_ends(ends)
        r0, v0, rn, vn = self._end_kinematics(ends)
        x = np.hstack(self._all_nodes(self._r, self._v, r0, v0, rn, vn))
        if self._held_env is None:
            g, rho, wind = np.zeros((x.shape[0], 3)), np.zeros(x.shape[0]), np.zeros((x.shape[0], 3))
        else:
            g, rho, wind = self._held_env
        f_ac, f_cd, *_ = self._end_loads(x, g, rho, wind, self._drag_env(rho, wind))
        return self._outputs_arrays(x[:, :3], x[:, 3:], ends, 0.0,
                                    (math.sqrt(f_ac @ f_ac), math.sqrt(f_cd @ f_cd)))

    def _outputs_arrays(self, r, v, ends, tau, ten_ends, l_seg=None):
        """CableOutputs from all nodes r, v (N+1, 3) with the cable frame of ``ends`` extrapolated by tau
        (``l_seg``: the segment lengths |r_{j+1} - r_j| if the caller has them)."""
        if l_seg is None:
            d = r[1:] - r[:-1]
            l_seg = np.sqrt(np.einsum('ij,ij->i', d, d))
        dl = l_seg - self.l0_m
        np.maximum(dl, 0.0, out=dl)
        strain = 0.5 * self.k_seg_Npm * float(_add_reduce(np.multiply(dl, dl, dl)))     # sum max(l - l0, 0)^2
        vi = v[1:-1]
        kin = 0.5 * self.m_node_kg * float(np.einsum('ij,ij->', vi, vi))
        ac = ends.aircraft
        if tau == 0.0 or not ac.omega_body_radps.any():
            c_be = ac.dcm_body_from_ecef
        else:
            c_be = ends.extrapolate(tau).aircraft.dcm_body_from_ecef
        c_ce = self._c_cb @ c_be
        rel = (r - r[0]) @ c_ce.T
        rel[:, 0] -= self._s_nodes_m
        return CableOutputs(r.copy(), float(ten_ends[0]), float(ten_ends[-1]), strain, kin, rel[1:-1].ravel(),
                            float(rel[-1, 1]), float(rel[-1, 2]), float(rel[-1, 0]), 0.0)


def _drag_piece(v_rel, t, k_n, k_t):
    """``drag.drag_forces_core`` for one piece in float arithmetic (the same operations, with einsum's order of
    the 3-term sums): v_rel, t (non-unit tangent) as 3 floats; returns the 3 force components."""
    vx, vy, vz = v_rel
    tx, ty, tz = t
    tn = max(math.sqrt((tx * tx + tz * tz) + ty * ty), 1e-300)
    ux, uy, uz = tx / tn, ty / tn, tz / tn
    vt = (vx * ux + vz * uz) + vy * uy
    vtx, vty, vtz = vt * ux, vt * uy, vt * uz
    nx, ny, nz = vx - vtx, vy - vty, vz - vtz
    a = -(k_n * math.sqrt((nx * nx + nz * nz) + ny * ny))
    if k_t is None:
        return a * nx, a * ny, a * nz
    b = k_t * abs(vt)
    return a * nx - b * vtx, a * ny - b * vty, a * nz - b * vtz


def _drag_jacobian_one(v_rel, e, k_n, k_t):
    """dF/dv (3, 3) of the drag of one piece (see drag.cable_drag_jacobian_Nspm), unit tangent e:
    -k_n (|v_n| (I - e e^T) + v_n v_n^T / |v_n|) - 2 k_t |v . e| e e^T, entry by entry in floats."""
    vt = float(e @ v_rel)
    vn_vec = v_rel - vt * e
    vn = float(np.sqrt(vn_vec @ vn_vec))
    el, nl = e.tolist(), vn_vec.tolist()
    ct = 2.0 * k_t * abs(vt)
    jac = []
    for i in range(3):
        for j in range(3):
            eij = el[i] * el[j]
            a = vn * ((1.0 if i == j else 0.0) - eij) + (nl[i] * nl[j] / vn if vn > 0.0 else 0.0)
            jac.append(-k_n * a - ct * eij)
    return np.array(jac).reshape(3, 3)


def _drag_tangent_jacobian_one(v_rel, e, k_n, k_t):
    """dF/de (3, 3) of the drag of one piece at fixed v_rel, unit tangent e (s = v.e, v_n = v - s e):
    dF_n/de = k_n (s v_n v_n^T / |v_n| + |v_n| (e v^T + s I)),  dF_t/de = -k_t |s| (2 e v^T + s I).
    With de/dr_N = (I - e e^T) / l this is the drag's share of K at the CD end node."""
    s = float(e @ v_rel)
    vn_vec = v_rel - s * e
    vn = float(np.sqrt(vn_vec @ vn_vec))
    ev = np.outer(e, v_rel)
    jac = k_n * ((s / vn) * np.outer(vn_vec, vn_vec) if vn > 0.0 else 0.0) + k_n * vn * (ev + s * np.eye(3))
    return jac - k_t * abs(s) * (2.0 * ev + s * np.eye(3))
