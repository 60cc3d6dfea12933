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

from ..errors import ConfigError, StateError
from .base import (CableEnds, CableModel, CableOutputs, CableStepResult, EndForces, cable_axis_body, cable_frame,
                   end_paths)
from .drag import cable_drag_ecef_N, drag_forces_core
from .envfields import _finite, env_arrays, omega_from_env  # noqa: F401  (rigid imports them from here)


_I0 = np.array([0, -2])     # first nodes of the two end segments
_I1 = np.array([1, -1])     # second nodes
_IE = np.array([0, -1])     # the two end nodes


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
        self._r = None      # interior node positions (N-1, 3)
        self._v = None
        self._last_ends = None
        self._held_env = None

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
        direction changes quickly (a swinging cable), hence the default."""
        p = self.params
        if self._corr is not None and abs(self._corr[4] - t) <= 1e-9 * max(1.0, abs(t)):
            jac, rc_prev, vc_prev, dtp, _ = self._corr
            dr = ends.device.r_ecef_m - rc_prev
            dv = ends.device.v_ecef_mps - vc_prev
            a3, a4 = 4.0 * dr - dtp * dv, dtp * dv - 3.0 * dr          # s^3, s^4 coefficients: delta, delta'
            y = np.concatenate((self._r.ravel(), self._v.ravel())) + jac[:, :3] @ a3 + jac[:, 3:] @ a4
            k = self.n_segments - 1
            self._r, self._v = y[:3 * k].reshape(k, 3), y[3 * k:].reshape(k, 3)
        self._corr = None
        h = dt / n_sub
        taus = h * np.arange(n_sub + 1)
        ra, va, rc, vc = end_paths(p, ends, taus)
        reuse = (self._jac_cache is not None and self._jac_cache[3] < self.jacobian_every
                 and self._jac_cache[4] == n_sub)
        n, nb, eps = self.n_segments, (1 if reuse else 7), self.JACOBIAN_EPS_M
        x0 = np.empty((n + 1, 6))
        x0[0, :3], x0[0, 3:], x0[-1, :3], x0[-1, 3:] = ra[0], va[0], rc[0], vc[0]
        x0[1:-1, :3], x0[1:-1, 3:] = self._r, self._v
        g, rho, wind, omega = env_arrays(env, x0[:, :3], self._omega_option)
        drag = self._drag_env(rho, wind)
        f_ac0, f_cd0, _, _, _, _ = self._end_loads(x0, g, rho, wind, drag)
        s = taus / dt
        pk = np.stack((s**3, s**4))
        pkd = np.stack((3.0 * s**2, 4.0 * s**3)) / dt
        pc = np.empty((nb, n_sub + 1, 6))
        pc[:] = np.hstack((rc, vc))
        if not reuse:
            for k in range(2):
                for j in range(3):
                    pc[1 + 3 * k + j, :, j] += eps * pk[k]
                    pc[1 + 3 * k + j, :, 3 + j] += eps * pkd[k]
        pa = np.hstack((ra, va))
        ext = self.m_node_kg * g[1:-1]
        if drag is not None:            # held over the step (drag_update 'macro'), the same for the whole batch
            q = 0.5 * self._diam * rho[1:-1] * self.l0_m
            ext = ext + drag_forces_core(x0[1:-1, 3:] - wind[1:-1], x0[2:, :3] - x0[:-2, :3], q * p.cd_normal,
                                         None if p.cd_tangential == 0.0 else q * (p.cd_tangential * np.pi))
        rot = bool(np.any(omega != 0.0))
        wx = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
        cor_t = (-2.0 * self.m_node_kg) * wx.T
        k_seg, c_seg, l0 = self.k_seg_Npm, self.c_seg_Nspm, self.l0_m
        hm = h / self.m_node_kg
        xb = np.broadcast_to(x0, (nb, n + 1, 6)).copy()
        xi = xb[:, 1:-1]
        f_hist = np.empty((nb, n_sub + 1, 3))
        for i in range(n_sub + 1):
            dx = xb[:, 1:] - xb[:, :-1]
            d = dx[..., :3]
            ln = np.maximum(np.sqrt(np.einsum('bij,bij->bi', d, d)), 1e-12)
            ten = k_seg * (ln - l0) + c_seg * np.einsum('bij,bij->bi', d, dx[..., 3:]) / ln
            np.maximum(ten, 0.0, out=ten)
            ten *= ln > l0
            fs = (ten / ln)[..., None] * d
            f_hist[:, i] = fs[:, -1]
            if i == n_sub:
                break
            fi = fs[:, 1:] - fs[:, :-1] + ext
            if rot:
                fi += xi[..., 3:] @ cor_t
            xi[..., 3:] += hm * fi
            xi[..., :3] += h * xi[..., 3:]
            xb[:, 0] = pa[i + 1]
            xb[:, -1] = pc[:, i + 1]
        if reuse:
            kmat, cmat, jac, count, _ = self._jac_cache
            self._jac_cache = (kmat, cmat, jac, count + 1, n_sub)
        else:
            # CD-force response (the pull on the CD is -fs of the last segment; held end loads cancel)
            dfs = -(f_hist[1:] - f_hist[0]) / eps                       # (6, n_sub+1, 3)
            design = np.concatenate((np.stack((pk[0], pkd[0]), axis=1), np.stack((pk[1], pkd[1]), axis=1)))
            kmat, cmat = np.empty((3, 3)), np.empty((3, 3))
            for j in range(3):
                sol = np.linalg.lstsq(design, np.concatenate((dfs[j], dfs[3 + j])), rcond=None)[0]
                kmat[:, j], cmat[:, j] = sol[0], sol[1]
            yb = np.concatenate((xb[:, 1:-1, :3].reshape(nb, -1), xb[:, 1:-1, 3:].reshape(nb, -1)), axis=1)
            jac = ((yb[1:] - yb[0]) / eps).T
            self._jac_cache = (kmat, cmat, jac, 1, n_sub)
        if drag is not None:     # the end half segment's drag on the CD responds instantaneously to v_cd
            q = 0.5 * self._diam * self.drag_length_m[-1] * rho[-1]
            e = (x0[-1, :3] - x0[-2, :3]) / max(float(np.linalg.norm(x0[-1, :3] - x0[-2, :3])), 1e-12)
            cmat = cmat + _drag_jacobian_one(vc[0] - wind[-1], e, q * p.cd_normal, q * p.cd_tangential * np.pi)
        x = xb[0]
        if not (_finite(xb) and _finite(kmat) and _finite(cmat)):
            raise StateError('lumped_mass cable state became non-finite (non-finite inputs?)')
        self._corr = (jac, rc[-1].copy(), vc[-1].copy(), dt, t + dt)
        self._r, self._v = x[1:-1, :3].copy(), x[1:-1, 3:].copy()
        f_ac1, f_cd1, _, _, _, _ = self._end_loads(x, g, rho, wind, drag)
        self._held_env = (g, rho, wind)
        self._last_ends = (ends, dt)
        out = self._outputs_arrays(x[:, :3], x[:, 3:], ends, dt,
                                   (math.sqrt(f_ac1 @ f_ac1), math.sqrt(f_cd1 @ f_cd1)))
        return CableStepResult(f_ac0, np.zeros(3), f_cd0, (f_ac1 - f_ac0) / dt, (f_cd1 - f_cd0) / dt,
                               kmat, cmat, out, substeps=n_sub)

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

    def _outputs_arrays(self, r, v, ends, tau, ten_ends):
        """CableOutputs from all nodes r, v (N+1, 3) with the cable frame of ``ends`` extrapolated by tau."""
        d = r[1:] - r[:-1]
        l = np.sqrt(np.einsum('ij,ij->i', d, d))
        strain = 0.5 * self.k_seg_Npm * float(np.sum(np.maximum(l - self.l0_m, 0.0) ** 2))
        vi = v[1:-1]
        kin = 0.5 * self.m_node_kg * float(np.einsum('ij,ij->', vi, vi))
        ac = ends.aircraft
        if tau == 0.0 or not np.any(ac.omega_body_radps):
            c_be = ac.dcm_body_from_ecef
        else:
            c_be = ends.extrapolate(tau).aircraft.dcm_body_from_ecef
        c_ce = self._c_cb @ c_be
        rel = (r - r[0]) @ c_ce.T
        rel[:, 0] -= self.l0_m * np.arange(self.n_segments + 1)
        return CableOutputs(r.copy(), float(ten_ends[0]), float(ten_ends[-1]), strain, kin, rel[1:-1].ravel(),
                            float(rel[-1, 1]), float(rel[-1, 2]), float(rel[-1, 0]), 0.0)


def _drag_jacobian_one(v_rel, e, k_n, k_t):
    """dF/dv (3, 3) of the drag of one piece (see drag.cable_drag_jacobian_Nspm), unit tangent e."""
    vt = float(e @ v_rel)
    vn_vec = v_rel - vt * e
    vn = float(np.sqrt(vn_vec @ vn_vec))
    ee = np.outer(e, e)
    jac = -k_n * (vn * (np.eye(3) - ee) + (np.outer(vn_vec, vn_vec) / vn if vn > 0.0 else 0.0))
    return jac - 2.0 * k_t * abs(vt) * ee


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
