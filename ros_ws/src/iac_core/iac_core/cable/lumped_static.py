"""The lumped-mass cable's own static equilibrium (``LumpedMassCable.initialize(mode='equilibrium')``).

The continuous towed statics (``statics.towed_equilibrium``) is the start guess; the discrete chain differs from
it by millimetres, and with a segment stiffness EA/l0 (3e6 N/m at N = 20) a millimetre is kilonewtons: placed on
the continuous shape, the last segment of study 1 is slack (0 N against 3,027 N) and interior nodes accelerate at
up to 61 m/s^2. So the chain is relaxed to its own equilibrium: the positions of nodes 1..N (N the CD end) solve

    0 = T_j e_j - T_{j-1} e_{j-1} + m_j (g(r_j) - 2 w x v - a) + D_j          (interior nodes j = 1..N-1)
    F_pull = -T_{N-1} e_{N-1} + m_e (g(r_N) - 2 w x v - a) + D_N                 (the CD end node)

with every node moving with the attachment (v = v_att, acceleration a = the AC's, ``a_common_ecef_mps2``; zero
for the statics' steady, straight flight), T_j = EA (l_j - l0) / l0 (no damping at rest), the model's drag D_j
(its tangents, l0 and l0/2 pieces) and the environment at the nodes; F_pull is the force the cable must exert on
the CD: with ``device_load(r, v, a)`` (the CD's own load in that motion, m (a_own - a): its aerodynamics, weight
and Coriolis force less its inertia; the assembly passes it) F_pull = -device_load at the CD node's position,
re-evaluated at every iterate; else the statics' device-end tension (``statics.device_pull_ecef_N``: drag and
net weight only). Newton's method on these
3N equations (forward-difference Jacobian, the environment re-sampled at every iterate), in coordinates relative
to the attachment (so rounding stays at ~1e-7 N instead of the ~1e-2 N of ECEF magnitudes), to RELAX_TOL_N.
Without ``device_load`` the CD's own Coriolis force and inertia are not in the pull (the statics has neither):
3.3 N out of balance in study 1 (the AC's 0.027 m/s^2 trim acceleration on 135 kg and the Coriolis force).
"""
from typing import Any

import numpy as np

from ..errors import ConfigError, RangeError
from .envfields import env_arrays
from .statics import device_pull_ecef_N, equilibrium_for, equilibrium_plane, equilibrium_points_ecef

# Newton's stopping rule on the largest nodal force imbalance: ~50 x the rounding of the forces in attachment
# coordinates (positions ~300 m carry 6e-14 m, times EA/l0 ~ 3e6 N/m: 2e-7 N)
RELAX_TOL_N = 1e-5
RELAX_MAX_ITERATIONS = 30
_FD_STEP_M = 1e-6          # forward-difference step of the Jacobian (tension change ~3 N: far above rounding)


def relaxed_equilibrium(cab: Any, r_att_ecef_m: Any, v_att_ecef_mps: Any, env: Any, equilibrium: Any = None,
                        device_drag_N: 'float | None' = None, device_weight_N: 'float | None' = None,
                        device_load: Any = None, a_common_ecef_mps2: Any = None) -> tuple:
    """(positions (N, 3) of nodes 1..N in ECEF, node velocity (3,)) of ``cab``'s static equilibrium (module
    docstring); ``equilibrium`` (TowedEquilibrium) or the device loads give the start (and, without
    ``device_load``, the CD's pull); ``a_common_ecef_mps2``: the common acceleration (default 0)."""
    if env is None:
        raise ConfigError("cable initialize mode='equilibrium' needs env (air density, wind, gravity)")
    r_att = np.asarray(r_att_ecef_m, dtype=float).reshape(3)
    v_att = np.asarray(v_att_ecef_mps, dtype=float).reshape(3)
    plane = equilibrium_plane(r_att, v_att, env)
    s_nodes = cab._s_nodes_m[1:]
    if equilibrium is None:
        equilibrium = equilibrium_for(cab.params, plane, device_drag_N, device_weight_N)
    guess, _ = equilibrium_points_ecef(cab.params, r_att, v_att, env, s_nodes, equilibrium=equilibrium)
    a_common = np.zeros(3) if a_common_ecef_mps2 is None else np.asarray(a_common_ecef_mps2, dtype=float).reshape(3)
    pull = device_pull_ecef_N(equilibrium, plane)
    x = guess - r_att
    n = cab.n_segments
    for _ in range(RELAX_MAX_ITERATIONS):
        g, rho, wind, omega = env_arrays(env, np.vstack((r_att, r_att + x)), cab._omega_option)
        if device_load is not None:      # at the CD node's current position (its aerodynamics move with it)
            pull = -np.asarray(device_load(r_att + x[-1], v_att, a_common), dtype=float).reshape(3)
        fixed = _fixed_loads(cab, v_att, g, omega, pull, a_common)
        res = _residual(cab, x, v_att, rho, wind, fixed)
        if np.abs(res).max() < RELAX_TOL_N:
            break
        jac = np.empty((3 * n, 3 * n))
        xf = x.reshape(-1)
        for j in range(3 * n):
            xp = xf.copy()
            xp[j] += _FD_STEP_M
            jac[:, j] = (_residual(cab, xp.reshape(n, 3), v_att, rho, wind, fixed) - res).reshape(-1) / _FD_STEP_M
        try:
            dx = np.linalg.solve(jac, -res.reshape(-1))
        except np.linalg.LinAlgError:
            raise RangeError('lumped_mass equilibrium: singular chain (no tension?): '
                             'no static equilibrium for these loads') from None
        x = _damped_update(cab, x, dx.reshape(n, 3), res, v_att, rho, wind, fixed)
    else:
        raise RangeError(f'lumped_mass equilibrium: Newton did not converge in {RELAX_MAX_ITERATIONS} iterations '
                         f'(largest force imbalance {np.abs(res).max():.3g} N)')
    d = np.diff(np.vstack((np.zeros(3), x)), axis=0)
    if np.any(np.sqrt(np.einsum('ij,ij->i', d, d)) <= cab.l0_m):
        raise RangeError('lumped_mass equilibrium: a segment is slack at equilibrium (no tension there): '
                         'the chain has no taut static shape for these loads')
    return r_att + x, v_att


def _fixed_loads(cab, v_att, g, omega, pull, a_common):
    """Per node (N+1, 3): weight, Coriolis force and inertia (all nodes at v_att, a_common), and -F_pull at the CD
    node."""
    f = cab.node_mass_kg[:, None] * (g - 2.0 * np.cross(omega, v_att) - a_common)
    f[-1] -= pull
    return f


def _residual(cab, x, v_att, rho, wind, fixed):
    """Force imbalance (N, 3) of nodes 1..N for positions x relative to the attachment (bilateral segments)."""
    r = np.vstack((np.zeros(3), x))
    d = r[1:] - r[:-1]
    ln = np.sqrt(np.einsum('ij,ij->i', d, d))
    fs = (cab.k_seg_Npm * (ln - cab.l0_m) / ln)[:, None] * d
    f = fixed.copy()
    f[:-1] += fs
    f[1:] -= fs
    drag = cab._drag_env(rho, wind)
    if drag is not None:
        f += cab._drag_forces(r, np.broadcast_to(v_att, r.shape), drag)
    return f[1:]


def _damped_update(cab, x, dx, res, v_att, rho, wind, fixed):
    """x + lambda dx with lambda halved until the imbalance drops (a full step nearly always)."""
    r0 = np.abs(res).max()
    lam = 1.0
    for _ in range(20):
        xn = x + lam * dx
        if np.abs(_residual(cab, xn, v_att, rho, wind, fixed)).max() < r0:
            return xn
        lam *= 0.5
    return x + dx
