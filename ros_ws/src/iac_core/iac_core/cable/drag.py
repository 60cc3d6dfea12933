"""Distributed aerodynamic drag of a cable (a slender circular cylinder), lumped at N points.

Cross-flow principle (Hoerner, *Fluid-Dynamic Drag* 1965, ch. 3; MoorDyn: Hall & Goupee 2015,
Ocean Eng. 104, eqs. 8-9; shared/reference/README.md sec. 3). With the air-relative velocity of a point
``v_rel = v - wind`` and the unit tangent ``t`` of the cable there, split

    v_t = (v_rel . t) t          (along the cable),      v_n = v_rel - v_t     (normal to it),

and the drag on a cable piece of length l and diameter d is

    F_n = -1/2 rho Cd_n d l      |v_n| v_n      (normal: projected area d l),
    F_t = -1/2 rho Cd_t pi d l   |v_t| v_t      (tangential: skin friction on the wetted perimeter pi d).

The minus sign: drag opposes the motion relative to the air. ``length_m`` is the cable length each point
represents (e.g. half of each adjacent segment at a lumped-mass node, or a quadrature weight).

A zero tangent (degenerate element) is treated as pure normal flow (``v_n = v_rel``).

``drag_piece``, ``drag_velocity_jacobian_one`` and ``drag_tangent_jacobian_one`` are the formula and its
derivatives for a single piece on Python floats (the lumped-mass cable's end pieces, per macro step).
"""
import math

import numpy as np

from ..errors import ConfigError, StateError


def _env_fields(env, n):
    """(density (N,), wind (N,3)) from an EnvSample-like object (fields ``density_kgpm3``, ``wind_ecef_mps``)."""
    rho = np.asarray(env.density_kgpm3, dtype=float).reshape(-1)
    wind = np.asarray(env.wind_ecef_mps, dtype=float).reshape(-1, 3)
    if rho.shape[0] == 1 and n != 1:
        rho = np.broadcast_to(rho, (n,))
    if wind.shape[0] == 1 and n != 1:
        wind = np.broadcast_to(wind, (n, 3))
    if rho.shape != (n,) or wind.shape != (n, 3):
        raise ConfigError(f'cable drag: env has {rho.shape[0]} densities / {wind.shape[0]} winds, '
                          f'expected 1 or {n} (one per point)')
    return rho, wind


def _unit_tangents(tangents):
    tn = np.linalg.norm(tangents, axis=1)
    safe = np.where(tn > 0.0, tn, 1.0)
    return tangents / safe[:, None] * (tn > 0.0)[:, None]


def _check_inputs(v, t, diameter_m, cd_normal, cd_tangential, length_m):
    v = np.atleast_2d(np.asarray(v, dtype=float))
    t = np.atleast_2d(np.asarray(t, dtype=float))
    if v.ndim != 2 or v.shape[1] != 3:
        raise ConfigError(f'cable drag: velocities must have shape (N, 3), got {v.shape}')
    if t.shape != v.shape:
        raise ConfigError(f'cable drag: tangents shape {t.shape} must equal velocities shape {v.shape}')
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(t))):
        raise StateError('cable drag: point velocities or tangents are not finite')
    for name, val in (('diameter_m', diameter_m), ('cd_normal', cd_normal), ('cd_tangential', cd_tangential)):
        if not (np.isfinite(val) and val >= 0.0):
            raise ConfigError(f'cable drag: {name} must be finite and >= 0, got {val!r}')
    n = v.shape[0]
    length = np.broadcast_to(np.asarray(length_m, dtype=float), (n,)) if np.ndim(length_m) == 0 \
        else np.asarray(length_m, dtype=float).reshape(-1)
    if length.shape != (n,) or not np.all(np.isfinite(length)) or np.any(length < 0.0):
        raise ConfigError(f'cable drag: length_m must be a finite number >= 0 or N={n} of them, got {length_m!r}')
    return v, t, length


def cable_drag_ecef_N(v_ecef_mps, tangents_ecef, env, diameter_m, cd_normal, cd_tangential, length_m, *,
                      check=True):
    """Drag forces (N, 3) [N, ECEF] on N cable pieces.

    v_ecef_mps: (N, 3) point velocities relative to the rotating Earth; tangents_ecef: (N, 3) cable tangents
    or segment vectors (normalized here, any length); env: EnvSample (or any object with ``density_kgpm3``
    (N,) and ``wind_ecef_mps`` (N, 3); length 1 is broadcast); diameter_m, cd_normal, cd_tangential: scalars;
    length_m: scalar or (N,) cable length represented by each point [m]. ``check=False`` skips the input
    validation (hot loops that validated once).
    """
    if check:
        v, t, length = _check_inputs(v_ecef_mps, tangents_ecef, diameter_m, cd_normal, cd_tangential, length_m)
        rho, wind = _env_fields(env, v.shape[0])
    else:
        v, t, length = v_ecef_mps, tangents_ecef, length_m
        rho, wind = env.density_kgpm3, env.wind_ecef_mps
    q = (0.5 * diameter_m) * rho * length
    return drag_forces_core(v - wind, t, q * cd_normal, None if cd_tangential == 0.0 else q * (cd_tangential * np.pi))


def drag_forces_core(v_rel, tangents, k_normal, k_tangential):
    """The drag formula without checks (hot loops): F = -k_n |v_n| v_n - k_t |v_t| v_t (N, 3) with
    k_n = 1/2 rho Cd_n d l, k_t = 1/2 rho Cd_t pi d l (scalars or (N,)), v_rel = v - wind (N, 3) and any
    non-unit tangents (N, 3) (a zero tangent gives v_n = v_rel); ``k_tangential=None`` means zero."""
    if (type(v_rel) is np.ndarray and type(tangents) is np.ndarray and v_rel.shape == tangents.shape
            and v_rel.ndim == 2 and v_rel.flags.c_contiguous and tangents.flags.c_contiguous
            and v_rel.dtype == np.float64 and tangents.dtype == np.float64):
        return _drag_forces_c(v_rel, tangents, k_normal, k_tangential)
    tn = np.sqrt(np.einsum('ij,ij->i', tangents, tangents))
    u = tangents / np.maximum(tn, 1e-300)[:, None]
    vt_s = np.einsum('ij,ij->i', v_rel, u)
    v_t = vt_s[:, None] * u
    v_n = v_rel - v_t
    vn = np.sqrt(np.einsum('ij,ij->i', v_n, v_n))
    f = -(k_normal * vn)[:, None] * v_n
    if k_tangential is not None:
        f -= (k_tangential * np.abs(vt_s))[:, None] * v_t
    return f


def _rowdot(p):
    """Row sums (N,) of the (N, 3) products p in the order np.einsum('ij,ij->i', a, b) adds them for C-ordered
    float64 (N, 3) operands, (p0 + p2) + p1 (another memory layout can make einsum add in another order)."""
    s = p[:, 0] + p[:, 2]
    s += p[:, 1]
    return s


def _drag_forces_c(v_rel, tangents, k_normal, k_tangential):
    """``drag_forces_core`` for C-ordered float64 inputs: the same operations (and floats) in fewer numpy
    calls (einsum's row sums as ``_rowdot``, in-place updates)."""
    p = tangents * tangents
    tn = _rowdot(p)
    np.sqrt(tn, out=tn)
    np.maximum(tn, 1e-300, out=tn)
    u = tangents / tn[:, None]                  # unit tangents
    np.multiply(v_rel, u, out=p)
    vt_s = _rowdot(p)                           # v . u
    v_t = vt_s[:, None] * u
    v_n = v_rel - v_t
    np.multiply(v_n, v_n, out=p)
    kvn = _rowdot(p)
    np.sqrt(kvn, out=kvn)
    kvn *= k_normal
    np.negative(kvn, out=kvn)                   # -k_n |v_n|
    f = kvn[:, None] * v_n
    if k_tangential is not None:
        np.abs(vt_s, out=vt_s)
        vt_s *= k_tangential                    # k_t |v_t|
        np.multiply(vt_s[:, None], v_t, out=v_t)
        f -= v_t
    return f


def cable_drag_jacobian_Nspm(v_ecef_mps, tangents_ecef, env, diameter_m, cd_normal, cd_tangential, length_m, *,
                             check=True):
    """dF_i/dv_i (N, 3, 3) of :func:`cable_drag_ecef_N` at fixed tangents (the drag's damping matrices).

    With P = I - t t^T: dF_n/dv = -k_n (|v_n| P + v_n v_n^T / |v_n|), dF_t/dv = -2 k_t |v . t| t t^T,
    k_n = 1/2 rho Cd_n d l, k_t = 1/2 rho Cd_t pi d l (v relative to the air).
    """
    v, t, length = _check_inputs(v_ecef_mps, tangents_ecef, diameter_m, cd_normal, cd_tangential, length_m)
    rho, wind = _env_fields(env, v.shape[0])
    u = _unit_tangents(t)
    v_rel = v - wind
    vt_s = np.einsum('ij,ij->i', v_rel, u)
    v_n = v_rel - vt_s[:, None] * u
    vn = np.linalg.norm(v_n, axis=1)
    q = 0.5 * rho * diameter_m * length
    uu = u[:, :, None] * u[:, None, :]
    p = np.eye(3)[None] - uu
    nn = v_n[:, :, None] * v_n[:, None, :] / np.where(vn > 0.0, vn, 1.0)[:, None, None]
    jac_n = -(q * cd_normal)[:, None, None] * (vn[:, None, None] * p + nn)
    jac_t = -(2.0 * q * cd_tangential * np.pi * np.abs(vt_s))[:, None, None] * uu
    return jac_n + jac_t


def drag_piece(v_rel, t, k_n, k_t):
    """``drag_forces_core`` for one piece in float arithmetic (the same operations, with einsum's order of the
    3-term sums): v_rel, t (non-unit tangent) as 3 floats, k_t None for zero; returns the 3 force components."""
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


def drag_velocity_jacobian_one(v_rel, e, k_n, k_t):
    """dF/dv (3, 3) of the drag of one piece (see :func:`cable_drag_jacobian_Nspm`), unit tangent e:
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


def drag_tangent_jacobian_one(v_rel, e, k_n, k_t):
    """dF/de (3, 3) of the drag of one piece at fixed v_rel, unit tangent e (s = v.e, v_n = v - s e):
    dF_n/de = k_n (s v_n v_n^T / |v_n| + |v_n| (e v^T + s I)),  dF_t/de = -k_t |s| (2 e v^T + s I).
    With de/dr_N = (I - e e^T) / l this is the drag's share of K at the CD end node."""
    s = float(e @ v_rel)
    vn_vec = v_rel - s * e
    vn = float(np.sqrt(vn_vec @ vn_vec))
    ev = np.outer(e, v_rel)
    jac = k_n * ((s / vn) * np.outer(vn_vec, vn_vec) if vn > 0.0 else 0.0) + k_n * vn * (ev + s * np.eye(3))
    return jac - k_t * abs(s) * (2.0 * ev + s * np.eye(3))
