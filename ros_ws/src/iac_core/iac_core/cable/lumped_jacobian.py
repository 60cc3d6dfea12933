"""The lumped-mass cable's default macro step, coupling='jacobian' (docs/cable.md, "Lumped mass / Coupling").

The sub-step loop runs as a batch of 7 CD paths, the reference path and the reference plus eps p_k(tau/dt) e_j,
p_3 = s^3, p_4 = s^4 (the CD's deviation from its extrapolated path starts as tau^3: same position, velocity and
acceleration at tau = 0). The returned K, C are the least-squares fit of the CD-force response,
dF(tau) ~ K delta(tau) + C delta'(tau), over the step's sub-steps (the impedance the CD sees over the macro step);
the state responses J = dy(t+dt)/d(coefficients) correct the cable state at the next step for the CD's actual
deviation (matching its position and velocity at t+dt), so the cable follows the CD's true path to first order
instead of jumping to it. The Jacobian (K, C, J) is recomputed every ``jacobian_every`` steps (default 1) and
reused in between, when only the reference path is integrated: a 2-3x speed-up for slowly varying (towed)
configurations; stale Jacobians fail when the cable's direction changes quickly (a swinging cable), hence the
default.

Implementation (speed, docs/cable.md "Performance"): the loop's arrays live in a ``JacobianWork`` allocated once
per (paths, sub-steps, dt), the numpy calls write into them, the perturbed paths run on their light cone only;
the arithmetic is operation for operation that of the plain formulas in the comments (the same floats as the
straightforward batch of 7 full chains, bit for bit; ``test_jacobian_step_matches_the_plain_batch_formula``).
"""
import math
from typing import Any

import numpy as np

from ..errors import StateError
from .base import CableEnds, CableStepResult, end_paths
from .drag import drag_forces_core, drag_piece, drag_velocity_jacobian_one
from .envfields import fast_env_arrays

JACOBIAN_EPS_M = 1e-3      # CD path perturbation of the linear response (the response is linear far beyond)
_ZERO, _INF = np.array(0.0), np.array(np.inf)     # 0-d operands: cheaper ufunc calls than Python floats
_add_reduce, _max_reduce = np.add.reduce, np.maximum.reduce


class JacobianWork:
    """Arrays of the 'jacobian' sub-step loop (``jacobian_step``) for nb CD paths, n_sub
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




def jacobian_step(cab: Any, t: float, dt: float, ends: CableEnds, env: Any, n_sub: int) -> CableStepResult:
    """One macro step of ``cab`` (a LumpedMassCable) with the interface Jacobian (module docstring)."""
    p = cab.params
    _apply_pending_correction(cab, t, ends)
    reuse = (cab._jac_cache is not None and cab._jac_cache[3] < cab.jacobian_every
             and cab._jac_cache[4] == n_sub)
    n, nb, eps = cab.n_segments, (1 if reuse else 7), JACOBIAN_EPS_M
    w = cab._work.get((nb, n_sub, dt))
    if w is None:
        if len(cab._work) >= 8:
            cab._work.clear()
        w = cab._work[(nb, n_sub, dt)] = JacobianWork(n, nb, n_sub, dt, eps, cab.m_node_kg)
    _fill_end_paths(cab, w, ends)
    pa, pc_ref = w.paths[0], w.paths[1]
    np.add(w.pc_ref, w.dpc, out=w.pc)                 # (n_sub+1, 6, nb): reference + eps p_k e_j
    x0 = np.empty((n + 1, 6))
    x0[0], x0[-1] = pa[0], pc_ref[0]
    x0[1:-1, :3], x0[1:-1, 3:] = cab._r, cab._v
    w.x_ref[...] = x0.T                              # every path starts from the same state
    w.x_pert[...] = x0.T[:, None, n - w.lc:]
    g, rho, wind, omega = fast_env_arrays(env, x0[:, :3], cab._omega_option)
    has_drag = cab._has_drag_coeffs and _max_reduce(rho) > 0.0     # (rho is finite)
    _hold_external_forces(cab, w, x0, g, rho, wind, has_drag)
    _substep_loop(cab, w, omega, n_sub)
    if reuse:
        kmat, cmat, jac, count, _ = cab._jac_cache
        cab._jac_cache = (kmat, cmat, jac, count + 1, n_sub)
    else:
        kmat, cmat, jac = _fit_impedance(w, eps)
        cab._jac_cache = (kmat, cmat, jac, 1, n_sub)
    x = np.ascontiguousarray(w.x_ref.T)                                     # reference path, (N+1, 6)
    f_ac0, f_cd0, f_ac1, f_cd1, rate_ac, rate_cd = end_forces_of(cab, w, x0, x, g, rho, wind, has_drag, dt, omega,
                                                                 ends)
    if has_drag:     # the end half segment's drag on the CD responds instantaneously to v_cd
        q = cab._q_end_drag * rho.item(-1)
        d_cd = x0[-1, :3] - x0[-2, :3]
        e = d_cd / max(math.sqrt(d_cd @ d_cd), 1e-12)
        cmat = cmat + drag_velocity_jacobian_one(pc_ref[0, 3:] - wind[-1], e, q * p.cd_normal,
                                                 q * p.cd_tangential * np.pi)
    if not (math.isfinite(_add_reduce(w.xf)) and math.isfinite(_add_reduce(kmat, None))
            and math.isfinite(_add_reduce(cmat, None))):
        raise StateError('lumped_mass cable state became non-finite (non-finite inputs?)')
    cab._corr = (jac, pc_ref[-1].tolist(), dt, t + dt)
    cab._r, cab._v = x[1:-1, :3].copy(), x[1:-1, 3:].copy()
    cab._held_env = (g, rho, wind, omega)
    cab._last_ends = (ends, dt)
    out = cab._outputs_arrays(x, ends, dt, (math.sqrt(f_ac1 @ f_ac1), math.sqrt(f_cd1 @ f_cd1)),
                              np.sqrt(w.s_sq[:n]))       # |d|^2 of the last evaluation, path 0
    return CableStepResult(f_ac0, np.zeros(3), f_cd0, rate_ac, rate_cd, kmat, cmat, out, substeps=n_sub)


def _apply_pending_correction(cab, t, ends):
    """Correct the state for the CD's actual deviation from the last step's reference path (module docstring)."""
    if cab._corr is not None and abs(cab._corr[3] - t) <= 1e-9 * max(1.0, abs(t)):
        jac, pc_prev, dtp, _ = cab._corr           # pc_prev: the reference CD [r, v] at t (a list)
        x_cd = ends.device.r_ecef_m.tolist() + ends.device.v_ecef_mps.tolist()
        dr, dv = [a - b for a, b in zip(x_cd[:3], pc_prev[:3])], [a - b for a, b in zip(x_cd[3:], pc_prev[3:])]
        # s^3, s^4 coefficients (delta, delta'): a3 = 4 dr - dt dv, a4 = dt dv - 3 dr
        a3 = np.array([4.0 * r - dtp * v for r, v in zip(dr, dv)])
        a4 = np.array([dtp * v - 3.0 * r for r, v in zip(dr, dv)])
        y = np.concatenate((cab._r.ravel(), cab._v.ravel())) + jac[:, :3] @ a3 + jac[:, 3:] @ a4
        k = cab.n_segments - 1
        cab._r, cab._v = y[:3 * k].reshape(k, 3), y[3 * k:].reshape(k, 3)
    cab._corr = None


def _fill_end_paths(cab, w, ends):
    """End paths [r, v] (n_sub+1, 6) at taus = h (0..n_sub) into ``w.paths`` (AC attachment, reference CD), as
    ``base.end_paths``."""
    ac, cd = ends.aircraft, ends.device
    paths = w.paths
    if cab._has_offset:
        ra, va, rc, vc = end_paths(cab.params, ends, w.taus)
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


def _hold_external_forces(cab, w, x0, g, rho, wind, has_drag):
    """Held external forces of the interior nodes (weight, drag as drag_update 'macro'), all paths."""
    p, n = cab.params, cab.n_segments
    ext = cab.m_node_kg * g[1:-1]
    if has_drag:
        q = 0.5 * cab._diam * rho[1:-1] * cab.l0_m
        fd = drag_forces_core(x0[1:-1, 3:] - wind[1:-1], x0[2:, :3] - x0[:-2, :3], q * p.cd_normal,
                              None if p.cd_tangential == 0.0 else q * (p.cd_tangential * np.pi))
        ext += fd
    w.ext_ref[...] = ext.T
    w.ext_pert[...] = ext.T[:, None, n - w.lc:]


def _substep_loop(cab, w, omega, n_sub):
    """Symplectic-Euler sub-steps of all paths in the work arrays (module docstring of lumped_mass)."""
    rot = bool(omega[0] != 0.0 or omega[1] != 0.0 or omega[2] != 0.0)
    rot_z = rot and omega[0] == 0.0 and omega[1] == 0.0
    m2 = -2.0 * cab.m_node_kg
    if rot_z:       # w = (0, 0, w_z): f_cor = -2 m w x v = (v_y (-2 m) (-w_z), v_x (-2 m) w_z, 0)
        cor_z = np.array([[m2 * -omega[2]], [m2 * omega[2]]])
    elif rot:       # f_cor = v @ cor_t (3, 3), as cor_tt @ v in the component-major layout
        wx = np.array([[0.0, -omega[2], omega[1]], [omega[2], 0.0, -omega[0]], [-omega[1], omega[0], 0.0]])
        cor_tt = np.ascontiguousarray((m2 * wx.T).T)
        cor3 = np.empty((3, w.m))
    k_seg, c_seg, l0, hm, h_a, zero, inf = cab._k_seg, cab._c_seg, cab._l0, w.hm, w.h, _ZERO, _INF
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


def _fit_impedance(w, eps):
    """(K, C, J): CD-force response dfs = -(f_cd_seg(path) - f_cd_seg(reference)) / eps, least squares for K, C;
    the state response dy(t+dt)/d(coefficients), y = [r (N-1, 3).ravel(), v.ravel()]: J (6 (N-1), 6)."""
    np.subtract(w.f_cd_ref, w.f_cd_pert, out=w.rhs_v)
    np.divide(w.rhs, eps, out=w.rhs)
    sol = np.matmul(w.design_pinv, w.rhs)                              # (3, 2, 3): lstsq per column
    kmat = np.ascontiguousarray(sol[:, 0].T)
    cmat = np.ascontiguousarray(sol[:, 1].T)
    np.subtract(w.y_pert, w.y_ref, out=w.dy_v)
    return kmat, cmat, (w.dy / eps).T


def end_forces_of(cab, w, x0, x1, g, rho, wind, has_drag, dt, omega, ends):
    """(f_ac0, f_cd0, f_ac1, f_cd1, rate_ac, rate_cd): the end forces (``LumpedMassCable._end_loads``) at the step
    start (nodes x0 (N+1, 6)) and end (x1), from the segment forces of the reference path's end segments in the
    loop's first and last evaluation, and their mean rates over dt; float arithmetic on the 3-vectors. The end
    half segments: weight, drag, Coriolis (their inertia is carried by the end bodies: ``end_masses_kg``)."""
    fs = w.fs_flat[w.i_end_fs].tolist()       # [step start, end] x [AC, CD segment] x 3 components
    m0 = cab._m_end_kg
    g_ac, g_cd = g[0].tolist(), g[-1].tolist()
    fw = [m0 * g_ac[0], m0 * g_ac[1], m0 * g_ac[2], m0 * g_cd[0], m0 * g_cd[1], m0 * g_cd[2]]
    f = [fs[0] + fw[0], fs[1] + fw[1], fs[2] + fw[2], fw[3] - fs[3], fw[4] - fs[4], fw[5] - fs[5],
         fs[6] + fw[0], fs[7] + fw[1], fs[8] + fw[2], fw[3] - fs[9], fw[4] - fs[10], fw[5] - fs[11]]
    n = cab.n_segments
    a_off = cab._offset_accel(ends).tolist()
    wl = [float(c) for c in omega]
    for k, x in ((0, x0), (6, x1)):
        va, vd = x[0, 3:].tolist(), x[n, 3:].tolist()
        for j, (v, a) in enumerate(((va, a_off), (vd, (0.0, 0.0, 0.0)))):
            # -m_e (a_rel + 2 w x v): Coriolis, and at the AC the offset's centripetal acceleration
            cx = wl[1] * v[2] - wl[2] * v[1]
            cy = wl[2] * v[0] - wl[0] * v[2]
            cz = wl[0] * v[1] - wl[1] * v[0]
            i = k + 3 * j
            f[i] -= m0 * (a[0] + 2.0 * cx)
            f[i + 1] -= m0 * (a[1] + 2.0 * cy)
            f[i + 2] -= m0 * (a[2] + 2.0 * cz)
    if has_drag:
        w_ac, w_cd = wind[0].tolist(), wind[-1].tolist()
        q_ac, q_cd = cab._q_end_drag * rho.item(0), cab._q_end_drag * rho.item(-1)
        cd_n, cd_t = cab.params.cd_normal, cab.params.cd_tangential
        kn_ac, kn_cd = q_ac * cd_n, q_cd * cd_n
        kt_ac, kt_cd = (None, None) if cd_t == 0.0 else (q_ac * (cd_t * np.pi), q_cd * (cd_t * np.pi))
        for k, x in ((0, x0), (6, x1)):
            xa, xb, xc, xd = x[0].tolist(), x[1].tolist(), x[n - 1].tolist(), x[n].tolist()
            fd = drag_piece((xa[3] - w_ac[0], xa[4] - w_ac[1], xa[5] - w_ac[2]),
                            (xb[0] - xa[0], xb[1] - xa[1], xb[2] - xa[2]), kn_ac, kt_ac)
            f[k], f[k + 1], f[k + 2] = f[k] + fd[0], f[k + 1] + fd[1], f[k + 2] + fd[2]
            fd = drag_piece((xd[3] - w_cd[0], xd[4] - w_cd[1], xd[5] - w_cd[2]),
                            (xd[0] - xc[0], xd[1] - xc[1], xd[2] - xc[2]), kn_cd, kt_cd)
            f[k + 3], f[k + 4], f[k + 5] = f[k + 3] + fd[0], f[k + 4] + fd[1], f[k + 5] + fd[2]
    rates = np.array([(b - a) / dt for a, b in zip(f[:6], f[6:])])  # (f(t+dt) - f(t)) / dt, AC then CD
    f = np.array(f)
    return f[0:3], f[3:6], f[6:9], f[9:12], rates[:3], rates[3:]
