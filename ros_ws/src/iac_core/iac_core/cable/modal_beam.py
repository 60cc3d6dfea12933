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
Torsion does not move the centreline. The material velocity is the time derivative of rho, foreshortening rate
f' = (b^T S b' + c^T S c') / L included (``_point_kinematics``): the joint damper, the drag airspeed, the
kinetic energy and the dissipation outputs all see the same velocity.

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
  airspeed = frame velocity + elastic velocity - wind, own density, own deformed tangent), lumped at ``n_points``
  equally spaced interpolation points with Simpson weights, projected on the shapes (delta rho at each point).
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
  foreshortening motion (the O(q q'') and O(q'^2) terms of the axial acceleration in the equations of motion)
  is neglected in M (measured about study 1's towed equilibrium: the consistent mass M(q) changes M by 2.5 % and
  the towed eigenvalues by < 0.1 %).
* D, structural damping: ratio ``params.damping_ratio`` on the *actual* modes of (M, K_el + K_geo), i.e.
  D = M Phi 2 zeta Omega Phi^T M with the current geometric stiffness (second order: recomputed with K_geo, whose
  lateral stiffness is the tension's; with K_el alone the lateral modes of a towed steel cable would get
  zeta x 8e-4 rad/s / omega ~ 0). Aerodynamic damping comes from the drag (no extra term).
* Small-deflection caveat: the model is linear in the elastic coordinates (plus the second-order geometric
  term). A 300 m towed cable deflects far from its clamped direction unless phi is chosen near the equilibrium
  chord angle; the scenarios set phi from ``cable.statics.towed_equilibrium`` so that the floating frame is
  aligned with the chord and the elastic deflections stay small. ``CableOutputs.max_deflection_m`` / L is the
  validity measure (limit ``MAX_DEFLECTION_RATIO``, docs/cable.md).
* First order: K_geo = 0, no foreshortening. A steel cable has EI = 753 N m^2: without geometric stiffening its
  first lateral frequency is 8.3e-4 rad/s; under towed loads its static equilibrium lies far outside the
  small-deflection range, which ``initialize('equilibrium')`` refuses.

Force on the AC (momentum balance, exact for the discretized motion): the clamp reaction is
F_clamp = int m a dx - sum f_k - F_J, with the absolute (ECEF) acceleration of the material points
a = a_o + C^T (w x (w x rho) + 2 w x rho' + rho''), rho'' from the equations of motion (foreshortening terms
included). The AC gets -F_clamp and the moment -M_clamp about the attachment point
(M_clamp = int rho x m a - sum rho_k x f_k - rho_L x F_J, Gauss quadrature, foreshortening acceleration
neglected in this 6-DOF-only output).

Macro step (``step``): the distributed loads are linearized about the step-start state (value + modal aero
damping dQ/dq' from the drag Jacobian + the change of the frame velocity a_o tau), the geometric stiffness, the
structural damping and the foreshortening of the tip are frozen (the tip's foreshortening linearized in the joint
kinematics: position and velocity); elastic, damping and joint forces and the frame/CD paths
(``base.end_paths``, attitude rotated by the body rate) are exact. This gives y' = A y + b(tau), integrated with
RK4 sub-steps h = dt / n with n the smallest integer such that h |lambda|_max <= 2 and |R_RK4(lambda h)| <= 1
for every eigenvalue lambda of A (the highest one is the joint on the tip modal mass:
omega^2 ~ k Psi_L^2 / M, e.g. sqrt(k 4 / (m L)) for the bending modes).

Distributed coupling: the CD integrates the returned K = -k I, C = -c I over the macro step while the beam tip
follows the CD's extrapolated path; the tip's modal mass (m L/2 axially) is comparable to the CD's, so this
exchange is bounded only for sqrt(k / m_CD) dt <~ 0.5 (measured; docs/cable.md "Modal beam / Coupling").
``coupled_joint_stiffness_Npm(m_CD, dt)`` gives that joint stiffness; the default 100 EA/L is for continuous use.

Towed stability of the truncated basis (docs/cable.md, "Modal beam / Towed modes"): the drag's dependence on the
deformed tangent is a circulatory (non-self-adjoint) load; with a heavy CD at the tip, a Galerkin basis of 2-8
cantilever modes gives the highest in-plane mode a spurious flutter once kappa L = (dF_n/dtheta) L / (2 T)
exceeds ~3.5 (study 1: ~5), while the converged cable (lumped mass, finite differences) is stable. The fix, for
n_modes >= 2 in second order under a towed load: a weighted residual. With e(x) = exp(int_0^x p_w'/N ds)
(p_w' = d p_lat / d w', the lateral load's change with the cable's own slope; N the axial force) the lateral
operator (N w')' + p_w' w' = e^-1 (e N w')' is self-adjoint in the weight e, so the bending equations are projected
on the test functions e^alpha phi_i (trial functions, kinematics and loads unchanged; alpha = WEIGHT_EXPONENT = 1/2:
exact for the out-of-plane plane, whose p_w' is half the in-plane one, and half the in-plane circulatory term,
below the basis' flutter threshold, while the CD end keeps e(L) ~ 0.03 of the weight for the statics). That gives
M_b = m L int e phi phi^T, the loads' e(x_k) phi(x_k), the joint's e(L) phi(L) and the foreshortening's virtual work
S_e(x) = int_0^x (e phi)' phi'^T (``shapes.WeightedBendingIntegrals``); its symmetric part S_A = int e phi' phi'^T
is the geometric stiffness of the structural damping and of the macro step's A (the rest, which balances the
drag's slope dependence, is frozen with the drag). ``initialize('equilibrium')`` computes e at its Galerkin
equilibrium, rebuilds and solves the equilibrium again; ``restore_options`` hands the weight (option
``test_weight``) to a rebuilt model. The weighted equations are not Lagrangian (the energy balance holds for e = 1:
vacuum, still air, n_modes = 1). ``initialize('equilibrium', device_mass_kg=...)`` checks the linearized towed
modes of the model's own equilibrium and refuses an unstable combination with the reason.
"""
import math
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dgeev as _dgeev
from scipy.linalg.lapack import dsyev as _dsyev

from ..config import CABLE_OPTION_LIMITS, CableModelKind, IntRange, ModalBeamOrder, NumberRange
from ..errors import ConfigError, StateError
from . import shapes
from .base import (CableEnds, CableModel, CableOutputs, CableParams, CableStepResult, DeviceEnd, EndForces,
                   _cable_axes_rows_body, body_vector_path_ecef, end_paths)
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

# Offered option ranges: one place, ``iac_core.config.CABLE_OPTION_LIMITS`` (the scenario loader checks them);
# ``validate_options`` applies the same limits to a model built directly. n_modes: 1..MODAL_BEAM_MAX_MODES per
# deformation type (each mode adds 4 coordinates to the per-step eigenvalue problem of the hot path); the model
# itself accepts up to shapes.MAX_MODES for convergence studies. n_points: odd (Simpson).
_OFFERED = CABLE_OPTION_LIMITS[CableModelKind.MODAL_BEAM]
ORDERS = tuple(str(o) for o in ModalBeamOrder)


def _int_range(name: str) -> tuple[int, int]:
    lim = _OFFERED[name]
    assert isinstance(lim, IntRange)
    return int(lim.lo), int(lim.hi)


def _number_max(name: str) -> float:
    lim = _OFFERED[name]
    assert isinstance(lim, NumberRange)
    return float(lim.hi)


N_MODES_OFFERED = _int_range('n_modes')
N_POINTS_RANGE = _int_range('n_points')
JOINT_STIFFNESS_MAX_NPM = _number_max('joint_stiffness_Npm')
JOINT_DAMPING_MAX_NSPM = _number_max('joint_damping_Nspm')
# Small-deflection validity: max_deflection_m / L above this is outside the linear (plus foreshortening) beam: at
# 0.15 L the first mode's tip slope is phi_1'(1) 0.075 = 0.21 rad, where the second-order foreshortening
# 1/2 w'^2 misses its next term (w'^4 / 8: 1.1 % of it) and the linearized rotation (sin theta ~ theta) errs by
# 0.7 %: a ~1 % kinematic error (docs/cable.md, "Energy balance and validity").
MAX_DEFLECTION_RATIO = 0.15
# First order (no geometric stiffness) is refused at an equilibrium where the axial force would add more than this
# fraction to the first bending mode's elastic stiffness (its frequency then errs by more than ~5 %): a towed or
# hanging steel cable's lateral stiffness is the tension's (study 1: ~1e5 x EI's).
FIRST_ORDER_GEOMETRIC_RATIO_MAX = 0.1
# Static equilibrium (Newton on the generalized forces at rest): converged when the coordinate update is below
# tol_m; the forward-difference Jacobian steps are STATIC_FD_STEP_M (relative to max(1, |q|)).
STATIC_FD_STEP_M = 1e-6
STATIC_MAX_ITER = 50
# Towed stability check: a linearized mode growing faster than TOWED_GROWTH_TOL_PER_S [1/s] (e-folding in 1000 s,
# far beyond any run; the finite-difference linearization resolves growth rates to ~1e-6 1/s) refuses the model.
TOWED_GROWTH_TOL_PER_S = 1e-3
# CD load iteration in initialize('equilibrium'): the CD's aerodynamic load depends on where the beam puts it;
# converged when the load changes by less than DEVICE_LOAD_TOL_N between passes.
DEVICE_LOAD_TOL_N = 1e-6
DEVICE_LOAD_MAX_PASSES = 20

# Towed test weight (``_towed_test_weight``): the slope step of the drag's central difference [-], the polynomial
# degree of h = p_w' L / N in xi (study 1's h varies smoothly along the cable: N from 5.7 to 3 kN, the inclination
# from ~12 to ~18 deg), and the |h| below which the weight is 1 (Galerkin; e - 1 < 1e-9 over the cable).
WEIGHT_SLOPE_STEP = 1e-6
WEIGHT_POLY_DEGREE = 4
WEIGHT_MIN_H = 1e-9
WEIGHT_EXPONENT = 0.5
# |H| = |int h| bound of an accepted weight: e between e^-50 and e^50 (study 1: |H(1)| = 7.2)
WEIGHT_MAX_H = 50.0

DeviceLoad = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _is_number(v: Any) -> bool:
    return not isinstance(v, bool) and isinstance(v, (int, float, np.floating, np.integer))


def validate_options(n_modes: Any = 1, order: Any = 'first', n_points: Any = 21, joint_stiffness_Npm: Any = None,
                     joint_damping_Nspm: Any = None, n_modes_max: int = N_MODES_OFFERED[1]) -> dict:
    """The modal beam's options, checked once where they enter (ConfigError naming the option and the allowed
    range) and returned normalized: {n_modes, order, n_points, joint_stiffness_Npm, joint_damping_Nspm}
    (None = the model's default rule). ``n_modes_max``: the offered limit (N_MODES_OFFERED) for the scenario
    layer; the constructor passes shapes.MAX_MODES. State-dependent limits (first order under towed loads, the
    towed stability of the truncated basis) are checked by ``ModalBeamCable.initialize``."""
    if not (isinstance(n_modes, (int, np.integer)) and not isinstance(n_modes, bool)
            and N_MODES_OFFERED[0] <= n_modes <= n_modes_max):
        raise ConfigError(f'modal_beam.n_modes must be an integer in [{N_MODES_OFFERED[0]}, {n_modes_max}], '
                          f'got {n_modes!r}')
    if order not in ORDERS:
        raise ConfigError(f"modal_beam.order must be one of {ORDERS}, got {order!r}")
    lo, hi = N_POINTS_RANGE
    if not (isinstance(n_points, (int, np.integer)) and not isinstance(n_points, bool) and lo <= n_points <= hi
            and n_points % 2 == 1):
        raise ConfigError(f'modal_beam.n_points must be an odd integer in [{lo}, {hi}] (Simpson rule), '
                          f'got {n_points!r}')
    for name, v, low_ok, hi_v in (('joint_stiffness_Npm', joint_stiffness_Npm, False, JOINT_STIFFNESS_MAX_NPM),
                                  ('joint_damping_Nspm', joint_damping_Nspm, True, JOINT_DAMPING_MAX_NSPM)):
        if v is None:
            continue
        if not (_is_number(v) and math.isfinite(v) and (v >= 0 if low_ok else v > 0) and v <= hi_v):
            rel = '>=' if low_ok else '>'
            raise ConfigError(f'modal_beam.{name} must be a finite number {rel} 0 and <= {hi_v:g}, got {v!r}')
    return dict(n_modes=int(n_modes), order=order, n_points=int(n_points),
                joint_stiffness_Npm=None if joint_stiffness_Npm is None else float(joint_stiffness_Npm),
                joint_damping_Nspm=None if joint_damping_Nspm is None else float(joint_damping_Nspm))


def _checked_test_weight(coef: Any) -> Optional[shapes.ResidualWeight]:
    """The ``test_weight`` option (the polynomial h(xi) of a ``shapes.ResidualWeight``, lowest coefficient first, as
    ``ModalBeamCable.restore_options`` returns it; set by the assembly, not offered to scenarios) or None."""
    if coef is None:
        return None
    try:
        c = np.asarray(coef, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        c = np.empty(0)
    if not (1 <= c.size <= WEIGHT_POLY_DEGREE + 1 and np.all(np.isfinite(c)) and _weight_range(c) <= WEIGHT_MAX_H):
        raise ConfigError(f'modal_beam.test_weight must be 1..{WEIGHT_POLY_DEGREE + 1} finite polynomial '
                          f'coefficients of h with |int_0^xi h| <= {WEIGHT_MAX_H:g} on [0, 1], got {coef!r}')
    return shapes.ResidualWeight(c)


def _weight_range(coef: Any) -> float:
    """max |H(xi)| = |int_0^xi h| on [0, 1] (201 points) of the polynomial h with coefficients ``coef``."""
    big_h = np.polynomial.Polynomial(np.asarray(coef, dtype=float)).integ(lbnd=0.0)
    return float(np.max(np.abs(big_h(np.linspace(0.0, 1.0, 201)))))


def coupled_joint_stiffness_Npm(device_mass_kg: float, macro_step_s: float,
                                coupling_number: float = COUPLING_NUMBER) -> float:
    """Ball-joint stiffness k = m_CD (kappa / dt)^2 for which the distributed exchange (the CD integrating the
    joint impedance over a macro step dt while the beam follows the CD's extrapolated path) is stable:
    the joint's frequency on the CD, sqrt(k / m_CD), times dt equals ``coupling_number`` kappa (default 0.5;
    see docs/cable.md, "Modal beam / Coupling"). Static compliance error: the joint adds T / k to the cable's
    stretch T L / EA under a tension T (the series stiffness is EA/L k / (EA/L + k))."""
    for name, v in (('device_mass_kg', device_mass_kg), ('macro_step_s', macro_step_s),
                    ('coupling_number', coupling_number)):
        if not (_is_number(v) and np.isfinite(v) and v > 0):
            raise ConfigError(f'modal_beam coupled joint stiffness: {name} must be a finite number > 0, got {v!r}')
    return float(device_mass_kg) * (float(coupling_number) / float(macro_step_s)) ** 2


def _motion_of(device: DeviceEnd) -> tuple:
    return device.r_ecef_m, device.v_ecef_mps, device.a_ecef_mps2


def _statics_device_force(equilibrium: Any, r_att_ecef_m: Any, v_att_ecef_mps: Any, env: Any) -> np.ndarray:
    """The force [N, ECEF] the CD applies to the cable in a ``statics.TowedEquilibrium``: its device tension
    along the device angle below the backward horizontal, in the vertical plane of the attachment's air velocity
    (the plane ``statics.equilibrium_points_ecef`` places the shape in; env sampled at the attachment)."""
    g, _, wind, _ = env_arrays(env, np.asarray(r_att_ecef_m, dtype=float).reshape(1, 3), who='modal_beam')
    gn = float(np.linalg.norm(g[0]))
    if gn <= 0.0:
        raise ConfigError('modal_beam initialize from a TowedEquilibrium needs gravity (its vertical plane)')
    e_down = g[0] / gn
    v_air = np.asarray(v_att_ecef_mps, dtype=float) - wind[0]
    v_h = v_air - (v_air @ e_down) * e_down
    vh = float(np.linalg.norm(v_h))
    if vh <= 0.0:
        raise ConfigError('modal_beam initialize from a TowedEquilibrium needs a horizontal airspeed')
    a = float(equilibrium.angle_device_rad)
    return float(equilibrium.tension_device_N) * (math.cos(a) * (-v_h / vh) + math.sin(a) * e_down)

class _EnvArrays:
    """Environment fields at the interpolation points (what the drag helper and the loads need)."""
    __slots__ = ('gravity_ecef_mps2', 'density_kgpm3', 'wind_ecef_mps', 'omega_ecef_radps')

    def __init__(self, g, rho, wind, omega):
        self.gravity_ecef_mps2, self.density_kgpm3, self.wind_ecef_mps, self.omega_ecef_radps = g, rho, wind, omega


_EYE3 = np.eye(3)
_ZERO3 = np.zeros(3)
_ZERO33 = np.zeros((3, 3))
# p.ravel() @ _NEG_AXIAL = -(p12 - p21, p20 - p02, p01 - p10): minus the axial vector of p - p^T (for p = sum
# a b^T: -sum a x b)
_NEG_AXIAL = np.zeros((9, 3))
_NEG_AXIAL[[7, 2, 3], [0, 1, 2]], _NEG_AXIAL[[5, 6, 1], [0, 1, 2]] = 1.0, -1.0


def _cross(a, b):
    """Cross product of two 3-vectors (faster than np.cross for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _skew(w):
    """The cross-product matrix of w (skew(w) v = w x v)."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _sqrt_psd(a):
    """V sqrt(max(lambda, 0)) V^T of a symmetric matrix a (n, n): the square root of its positive part (a
    compressive, negative direction gets none). n = 1, and n = 2 with both eigenvalues >= 0 (det, trace >= 0), in
    closed form (sqrt(A) = (A + sqrt(det) I) / sqrt(tr + 2 sqrt(det))); else LAPACK dsyev without numpy's
    per-call overhead."""
    n = a.shape[0]
    if n == 1:
        return np.sqrt(np.maximum(a, 0.0))
    if n == 2:
        a00, a01, a11 = float(a[0, 0]), float(a[0, 1]), float(a[1, 1])
        det, tr = a00 * a11 - a01 * a01, a00 + a11
        if det >= 0.0 and tr > 0.0:
            sd = math.sqrt(det)
            t = math.sqrt(tr + 2.0 * sd)
            return np.array(((a00 + sd, a01), (a01, a11 + sd))) / t
    w, v, info = _dsyev(a)
    if info != 0:
        raise StateError(f'modal_beam: the symmetric eigenproblem of the damping did not converge (LAPACK info {info})')
    return (v * np.sqrt(np.maximum(w, 0.0))) @ v.T


def _unit_tangents(tangents):
    """Tangents normalized as in ``drag.drag_forces_core`` (a zero tangent stays zero)."""
    return tangents / np.maximum(np.sqrt(np.vecdot(tangents, tangents)), 1e-300)[:, None]


def _drag_cable(v_rel, u, k_normal, k_tangential, jacobian):
    """(F (P, 3), dF/dv (P, 3, 3) or None) of the cross-flow drag for unit tangents u (``_unit_tangents``): the
    formula of ``drag.drag_forces_core``, F = -k_n |v_n| v_n - k_t |v_t| v_t, and with ``jacobian`` its
    derivative at fixed tangents (as ``drag.cable_drag_jacobian_Nspm``):
    -k_n (|v_n| P + v_n v_n^T / |v_n|) - 2 k_t |v . t| t t^T, P = I - t t^T. Any axes (the drag law is rotation
    invariant); local because the hot loop shares the intermediate products of the two and works in cable axes
    without the input checks."""
    vt = np.vecdot(v_rel, u)
    v_t = vt[:, None] * u
    v_n = v_rel - v_t
    vn = np.sqrt(np.vecdot(v_n, v_n))
    knvn = k_normal * vn
    ktvt = k_tangential * np.abs(vt)
    f = -knvn[:, None] * v_n
    f -= ktvt[:, None] * v_t
    if not jacobian:
        return f, None
    # (k_n |v_n| - 2 k_t |v_t|) t t^T - k_n / |v_n| v_n v_n^T - k_n |v_n| I
    jac = (knvn - 2.0 * ktvt)[:, None, None] * (u[:, :, None] * u[:, None, :])
    jac -= (k_normal / np.maximum(vn, 1e-300))[:, None, None] * (v_n[:, :, None] * v_n[:, None, :])
    jac.reshape(-1, 9)[:, ::4] -= knvn[:, None]
    return f, jac


class _Kinematics:
    """Point kinematics of one state in cable axes: rho, rho_dot (P, 3) at the interpolation points (the last one is
    the tip; rho_dot includes the foreshortening rate), rho_ext (P + 1, 3) = [rho; rho_L], tangents (P, 3) and
    their unit vectors u, the foreshortening f (P + 1,) or None (first order) and tip (2, 3) = [rho_L, rho_L_dot]."""
    __slots__ = ('rho', 'rhod', 'rho_ext', 'tan', 'u', 'fs', 'tip')

    def __init__(self, rho_ext, rhod, tan, fs, tip):
        self.rho_ext, self.rho, self.rhod, self.tan, self.fs, self.tip = rho_ext, rho_ext[:-1], rhod, tan, fs, tip
        self.u = _unit_tangents(tan)


class _Frame:
    """The floating frame at one instant: attachment point r_o, v_o, a_o (ECEF), c = C_cable_from_ecef, body rate w
    (cable axes), the CD's r_cd, v_cd (ECEF), also as pairs rv_o = [r_o, v_o], rv_cd = [r_cd, v_cd] (2, 3);
    derived: om_t = skew(w)^T (so that w x v = v @ om_t for rows v),
    v_oc = c v_o and alpha = c a_o (cable axes), beta = w x (w x e1); ``rotating`` is False for w = 0, where the
    evaluation skips the terms in w (they vanish exactly)."""
    __slots__ = ('r_o', 'v_o', 'a_o', 'c', 'w', 'r_cd', 'v_cd', 'rv_o', 'rv_cd', 'rotating', 'om_t', 'v_oc', 'alpha',
                 'beta')

    def __init__(self, r_o, v_o, a_o, c, w, r_cd, v_cd):
        self.r_o, self.v_o, self.a_o, self.c, self.w, self.r_cd, self.v_cd = r_o, v_o, a_o, c, w, r_cd, v_cd
        self.rv_o, self.rv_cd = np.array((r_o, v_o)), np.array((r_cd, v_cd))
        w0, w1, w2 = w.tolist()
        self.rotating = bool(w0 or w1 or w2)
        if self.rotating:
            self.om_t = np.array(((0.0, w2, -w1), (-w2, 0.0, w0), (w1, -w0, 0.0)))
            self.beta = np.array((-(w2 * w2) - w1 * w1, w0 * w1, w0 * w2))
        else:
            self.om_t, self.beta = _ZERO33, _ZERO3
        self.v_oc = c @ v_o
        self.alpha = c @ a_o

    def moved(self, rv_o, rv_cd):
        """The same attitude, body rate and a_o at new positions/velocities [r, v] (2, 3) of the attachment and
        the CD (the step end without body rate)."""
        fr = object.__new__(_Frame)
        fr.rv_o, fr.rv_cd = rv_o, rv_cd
        (fr.r_o, fr.v_o), (fr.r_cd, fr.v_cd) = rv_o, rv_cd
        fr.a_o, fr.c, fr.w, fr.rotating = self.a_o, self.c, self.w, self.rotating
        fr.om_t, fr.beta, fr.alpha = self.om_t, self.beta, self.alpha
        fr.v_oc = self.c @ fr.v_o
        return fr




class ModalBeamCable(CableModel):
    """Floating-frame Rayleigh-Ritz beam (module docstring). ``n_modes`` per deformation type (axial, bending xy,
    bending xz, torsion), ``order`` 'first' (linear) or 'second' (geometric stiffening), the ball joint's
    ``joint_stiffness_Npm`` (default 100 EA/L) and ``joint_damping_Nspm`` (default 0.2 of critical on m L / 2),
    ``n_points`` odd >= 3 interpolation points (drag, weight, outputs; Simpson weights).

    Implementation: every constant of the evaluation (shape values at the points and Gauss points, the linear
    maps from the loads to the generalized forces, the joint's part of the step matrix) is assembled once here,
    so that a macro step costs a few hundred small numpy operations (the per-call overhead dominates)."""

    name = 'modal_beam'

    def __init__(self, params: CableParams, n_modes: int = 1, order: str = 'first',
                 joint_stiffness_Npm: Optional[float] = None, joint_damping_Nspm: Optional[float] = None,
                 n_points: int = 21, test_weight: Optional[Sequence[float]] = None):
        super().__init__(params)
        opts = validate_options(n_modes, order, n_points, joint_stiffness_Npm, joint_damping_Nspm,
                                n_modes_max=shapes.MAX_MODES)
        self._init_options(opts)
        self._si = shapes.ShapeIntegrals(self.n_modes)
        self.test_weight: Optional[shapes.ResidualWeight] = None
        self._build(_checked_test_weight(test_weight))
        self._y = np.zeros(2 * self.nq)
        self._last_env = None
        self._kin_cache: Optional[tuple] = None      # (state array, its _point_kinematics)
        self._env_c = None          # (env arrays, axes c, their cable-axes fields)
        self._taus: tuple[int, float, Any] = (0, 0.0, None)   # (n_sub, dt, stage times)
        self._initialized = False

    # ------------------------------------------------------------------ construction (one seam each)
    def _build(self, weight: Optional[shapes.ResidualWeight]) -> None:
        """All constant matrices for the bending test weight ``weight`` (None: Galerkin, test = trial functions;
        else the weighted residual with test functions e phi_i, module docstring "Towed stability")."""
        si = self._si
        self.test_weight = weight
        self._tb = si if weight is None else shapes.WeightedBendingIntegrals(self.n_modes, weight)
        self._init_matrices(si)
        self._init_points()
        self._init_loads(si)
        self._init_step_constants()
        self._kin_cache = None

    def _init_options(self, opts):
        """Options (validated by ``validate_options``), the joint's default rules and the coordinate slices."""
        p = self.params
        self.n_modes, self.order, self.n_points = opts['n_modes'], opts['order'], opts['n_points']
        self.second_order = self.order == 'second'
        L, m = p.length_m, p.mass_per_length_kgpm
        self.length_m, self.mpl_kgpm = L, m
        k = opts['joint_stiffness_Npm']
        k = JOINT_STIFFNESS_FACTOR * p.ea_N / L if k is None else k
        c = opts['joint_damping_Nspm']
        c = 2.0 * JOINT_DAMPING_RATIO * math.sqrt(k * 0.5 * m * L) if c is None else c
        self.joint_stiffness_Npm, self.joint_damping_Nspm = float(k), float(c)
        n = self.n_modes
        self.nq = 4 * n
        self._ia, self._iv, self._iw, self._it = (slice(0, n), slice(n, 2 * n), slice(2 * n, 3 * n),
                                                  slice(3 * n, 4 * n))
        self._ib = slice(n, 3 * n)                                               # both bending planes (b, c)

    def _init_matrices(self, si):
        """M, K_el, the structural damping on the (M, K_el) modes and the bending-plane constants of the damping on
        the actual (M, K_el + K_geo) modes (``bending_damping_matrix``)."""
        p, L, m = self.params, self.length_m, self.mpl_kgpm
        polar_inertia = p.density_kgpm3 * math.pi * p.diameter_m**4 / 32.0       # rho J_p [kg m]
        self.polar_inertia_kgm = polar_inertia
        tb = self._tb       # bending: test functions (e phi) against trial functions phi (e = 1: Galerkin)
        blocks_m = [m * L * si.rod_mass, m * L * tb.bend_mass, m * L * tb.bend_mass, polar_inertia * L * si.rod_mass]
        blocks_k = [p.ea_N / L * si.rod_stiff, p.ei_Nm2 / L**3 * tb.bend_stiff, p.ei_Nm2 / L**3 * tb.bend_stiff,
                    p.gj_Nm2 / L * si.rod_stiff]
        mm = scipy.linalg.block_diag(*blocks_m)
        kk = scipy.linalg.block_diag(*blocks_k)
        self.mass_matrix, self.stiffness_matrix = 0.5 * (mm + mm.T), 0.5 * (kk + kk.T)
        self._minv = np.linalg.inv(self.mass_matrix)
        self._two_zeta = 2.0 * p.damping_ratio
        self.damping_matrix = self._modal_damping(self.mass_matrix, self.stiffness_matrix)
        mb = self.mass_matrix[self._iv, self._iv]
        lam, vec = np.linalg.eigh(mb)
        self._mb_half = (vec * np.sqrt(lam)) @ vec.T                             # M_b^(1/2) (symmetric)
        self._mb_half_inv = (vec / np.sqrt(lam)) @ vec.T
        self._k_bend = self.stiffness_matrix[self._iv, self._iv].copy()
        # the analytic cantilever shapes are orthonormal: M_b = m L I, where D_b = 2 zeta sqrt(m L) sqrt(K) (one
        # symmetric square root; the general M_b^(1/2) form otherwise)
        mu = float(mb[0, 0])
        iso = float(np.max(np.abs(mb - mu * np.eye(self.n_modes)))) <= 1e-12 * mu
        self._two_zeta_sqrt_mu = self._two_zeta * math.sqrt(mu) if iso else None

    def _modal_damping(self, mm, kk):
        """D = M Phi 2 zeta Omega Phi^T M on the modes of (M, K)."""
        lam, vec = scipy.linalg.eigh(kk, mm)
        mv = mm @ vec
        return mv @ np.diag(self._two_zeta * np.sqrt(np.maximum(lam, 0.0))) @ mv.T

    def bending_damping_matrix(self, geometric_stiffness: Optional[np.ndarray] = None) -> np.ndarray:
        """Structural damping (n, n) of one bending plane on its actual modes: ratio ``params.damping_ratio`` on
        the modes of (M_b, K_el,b + K_geo), D_b = M_b^(1/2) V 2 zeta Omega V^T M_b^(1/2) with V, Omega^2 the
        eigenvectors and eigenvalues of M_b^(-1/2) (K_el,b + K_geo) M_b^(-1/2) (a compressive, negative
        stiffness direction gets no damping). ``geometric_stiffness`` None: K_el only (first order)."""
        kb = self._k_bend if geometric_stiffness is None else self._k_bend + geometric_stiffness
        if self._two_zeta_sqrt_mu is not None:
            return self._two_zeta_sqrt_mu * _sqrt_psd(kb)
        return self._mb_half @ (self._two_zeta * _sqrt_psd(self._mb_half_inv @ kb @ self._mb_half_inv)) @ self._mb_half

    def _init_points(self):
        """Interpolation points (equally spaced, Simpson weights in metres; the last one is the tip), the stacked
        point map of the kinematics and the Gauss points of the moment and the kinetic energy."""
        n, nq, L, m = self.n_modes, self.nq, self.length_m, self.mpl_kgpm
        npt = self.n_points
        n3 = 3 * npt
        xi = np.linspace(0.0, 1.0, npt)
        wts = np.ones(npt)
        wts[1:-1:2], wts[2:-1:2] = 4.0, 2.0
        self.point_xi = xi
        self.point_weights_m = wts * L / (npt - 1) / 3.0
        self._x_p = xi * L
        self._half_dx = 0.5 * L / (npt - 1)
        pa, dpa = shapes.rod_shapes(xi, n, 0), shapes.rod_shapes(xi, n, 1) / L
        pb, dpb = shapes.bending_shapes(xi, n, 0), shapes.bending_shapes(xi, n, 1) / L
        self._sp = shapes.cumulative_slope_products(xi, n)                      # (P, n, n)
        self._sp_rows = np.ascontiguousarray(self._sp.reshape(npt * n, n))      # S(x_k) b as one product
        self._psi_l, self._phi_l = pa[-1].copy(), pb[-1].copy()
        self._s_l = self._si.s_tip.copy()
        # point shape matrices (P, 3, nq): d rho_k / d q (first-order part), and of the tangents d rho_k' / d q
        ps = np.zeros((npt, 3, nq))
        ps[:, 0, self._ia], ps[:, 1, self._iv], ps[:, 2, self._iw] = pa, pb, pb
        dps = np.zeros((npt, 3, nq))
        dps[:, 0, self._ia], dps[:, 1, self._iv], dps[:, 2, self._iw] = dpa, dpb, dpb
        self._psi_points = ps
        self._psi_tip = ps[-1].copy()                                           # (3, nq)
        self._psi_tip_t = np.ascontiguousarray(self._psi_tip.T)
        self._psi_flat_t = np.ascontiguousarray(ps.reshape(-1, nq).T)            # (nq, 3P)
        self._sp_flat = self._sp.reshape(npt, n * n)
        # [q; q'] @ _pt_map + _pt_offset (row 0) = [rho at the points and once more at the tip (3P + 3), x'-derivative
        # (tangent, 3P); rho_dot (3P + 3), -]: one product for the kinematics of all points
        self._pt_map = np.ascontiguousarray(np.hstack((self._psi_flat_t, self._psi_tip_t, dps.reshape(-1, nq).T)))
        self._pt_offset = np.zeros(2 * n3 + 3)
        self._pt_offset[0:n3 + 3:3], self._pt_offset[n3 + 3::3] = np.append(self._x_p, L), 1.0
        self._sp_ext_flat = np.vstack((self._sp_flat, self._sp_flat[-1:]))         # S(xi) at the points + tip
        # Gauss points for the moment and kinetic energy
        xg, wg = shapes.gauss_unit(24)
        self._xg, self._wg = xg * L, wg * L
        self._sg_flat = shapes.cumulative_slope_products(xg, n).reshape(xg.size, n * n)
        self._xg_pts = np.zeros((xg.size, 3))
        self._xg_pts[:, 0] = self._xg
        self._mwg_col = (m * self._wg)[:, None]
        self._mwp_col = (m * self.point_weights_m)[:, None]
        # [q; q'; q''] @ _gauss_map = [int Psi dx (3), Psi at the Gauss points (G, 3) flattened]
        ga, gb = shapes.rod_shapes(xg, n, 0), shapes.bending_shapes(xg, n, 0)
        psg = np.zeros((xg.size, 3, nq))
        psg[:, 0, self._ia], psg[:, 1, self._iv], psg[:, 2, self._iw] = ga, gb, gb
        self._frame_int = np.zeros((3, nq))      # int Psi_dir dx  (rows: direction of the load)
        self._frame_xint = np.zeros((3, nq))     # int x Psi_dir dx
        si = self._si
        self._frame_int[0, self._ia], self._frame_xint[0, self._ia] = L * si.rod_int, L * L * si.rod_xint
        for r, sl in ((1, self._iv), (2, self._iw)):
            self._frame_int[r, sl], self._frame_xint[r, sl] = L * si.bend_int, L * L * si.bend_xint
        self._gauss_map = np.ascontiguousarray(np.hstack((self._frame_int.T, psg.reshape(-1, nq).T)))
        self._s_int2 = scipy.linalg.block_diag(si.s_int, si.s_int)               # int S for (b, c) together
        self._half_m_l2 = m * L * L / 2.0
        self._tip_map = np.zeros((4, nq))                                        # v_L, w_L, u_L, theta_L
        self._tip_map[0, self._iv], self._tip_map[1, self._iw] = self._phi_l, self._phi_l
        self._tip_map[2, self._ia], self._tip_map[3, self._it] = self._psi_l, self._psi_l
        self._init_test_side(xi)

    def _init_test_side(self, xi):
        """The test-function side of the projection (generalized forces): with a bending test weight e the bending
        columns of the point and tip shape maps carry e(x_k), the frame-inertia integrals int e phi, and the
        foreshortening's virtual work S_e (non-symmetric) with its symmetric part S_A (the geometric stiffness
        whose modes get the structural damping); without one, the kinematic (trial) maps themselves."""
        wt, tb, n, npt, L = self.test_weight, self._tb, self.n_modes, self.n_points, self.length_m
        if wt is None:
            self._psi_points_test, self._psi_tip_test = self._psi_points, self._psi_tip
            self._psi_flat_t_test = self._psi_flat_t
            self._frame_int_test, self._frame_xint_test = self._frame_int, self._frame_xint
            self._sp_rows_test, self._sp_flat_test, self._s_l_test = self._sp_rows, self._sp_flat, self._s_l
            self._spa_flat, self._a_l = None, None
            return
        e = wt.value(xi)
        ps = self._psi_points.copy()
        ps[:, 1:, self._ib] *= e[:, None, None]
        self._psi_points_test, self._psi_tip_test = ps, ps[-1].copy()
        self._psi_flat_t_test = np.ascontiguousarray(ps.reshape(-1, self.nq).T)
        fi, fx = self._frame_int.copy(), self._frame_xint.copy()
        for r, sl in ((1, self._iv), (2, self._iw)):
            fi[r, sl], fx[r, sl] = L * tb.bend_int, L * L * tb.bend_xint
        self._frame_int_test, self._frame_xint_test = fi, fx
        s_e, s_a = shapes.weighted_cumulative_products(xi, n, wt)
        self._sp_rows_test = np.ascontiguousarray(s_e.reshape(npt * n, n))
        self._sp_flat_test, self._s_l_test = s_e.reshape(npt, n * n), tb.s_tip.copy()
        self._spa_flat, self._a_l = s_a.reshape(npt, n * n), tb.a_tip.copy()

    def _init_loads(self, si):
        """The load map: _load_map @ [f_c (P,3) flattened, f_J,c, alpha, beta] =
        [Q (nq), Q without the joint (nq), sum of f_c - m L alpha (3), G flattened (n*n, second order), M^-1 Q (nq)]
          Q = Psi^T f_c + Psi_L^T f_J,c - m (int Psi^T dx alpha + int x Psi^T dx beta)
          G = (f_J,x S_L + sum_k f_c,x,k S(x_k) - m L (alpha_x int S + beta_x L int xi S)) / L
        and the drag-Jacobian work array [P_k | alpha] (P_k = d rho_k'/d q', the point velocity map)."""
        n, nq, L, m = self.n_modes, self.nq, self.length_m, self.mpl_kgpm
        n3 = 3 * self.n_points
        self._i_g = slice(2 * nq + 3, 2 * nq + 3 + (n * n if self.second_order else 0))   # rows of G
        # rows of G_A, the symmetric part of a weighted G (the stiffness of the damped modes), then M^-1 Q
        weighted = self.second_order and self.test_weight is not None
        self._i_ga = slice(self._i_g.stop, self._i_g.stop + (n * n if weighted else 0))
        self._i_minv = self._i_ga.stop
        lm = np.zeros((self._i_minv + nq, n3 + 9))
        for r0 in (0, nq):
            lm[r0:r0 + nq, :n3] = self._psi_flat_t_test
            lm[r0:r0 + nq, n3 + 3:n3 + 6] = -m * self._frame_int_test.T
            lm[r0:r0 + nq, n3 + 6:] = -m * self._frame_xint_test.T
        lm[:nq, n3:n3 + 3] = self._psi_tip_test.T
        for a in range(3):
            lm[2 * nq + a, a:n3:3] = 1.0
            lm[2 * nq + a, n3 + 3 + a] = -m * L
        if self.second_order:
            tb = self._tb
            lm[self._i_g, 0:n3:3] = self._sp_flat_test.T / L
            lm[self._i_g, n3] = self._s_l_test.ravel() / L
            lm[self._i_g, n3 + 3] = -m * tb.s_int.ravel()
            lm[self._i_g, n3 + 6] = -m * L * tb.s_xint.ravel()
        if weighted:
            lm[self._i_ga, 0:n3:3] = self._spa_flat.T / L
            lm[self._i_ga, n3] = self._a_l.ravel() / L
            lm[self._i_ga, n3 + 3] = -m * self._tb.a_int.ravel()
            lm[self._i_ga, n3 + 6] = -m * L * self._tb.a_xint.ravel()
        lm[self._i_minv:] = self._minv @ lm[:nq]
        self._load_map = lm
        self._jac_work = np.zeros((self.n_points, 3, nq + 1))                   # [P_k | alpha] per point
        self._jac_work[:, :, :nq] = self._psi_points
        # the test side of the drag Jacobian (P_k with the test weight; its x rows follow S_e)
        self._jac_test = self._psi_points_test.copy() if self.test_weight is not None else None
        p = self.params
        dl = 0.5 * p.diameter_m * self.point_weights_m
        self._drag_k_n, self._drag_k_t = dl * p.cd_normal, dl * (p.cd_tangential * math.pi)

    def _init_step_constants(self):
        """Constants of the macro step: M^-1 (K q + D q') of the constant part, the joint's part of A (first
        order), the torsion block's constant eigenvalues, the CD-end impedance and the frame axes in body axes."""
        nq, k, c = self.nq, self.joint_stiffness_Npm, self.joint_damping_Nspm
        # second order: the bending blocks of D follow the geometric stiffness (bending_damping_matrix), the rest
        # (axial, torsion) is constant
        d_const = self.damping_matrix.copy()
        if self.second_order:
            d_const[self._iv, self._iv] = 0.0
            d_const[self._iw, self._iw] = 0.0
        self._damping_const = d_const
        self._minv_kd_el = self._minv @ np.hstack((self.stiffness_matrix, d_const))
        pt, pt_t = self._psi_tip, self._psi_tip_test
        kd_joint = np.hstack((self.stiffness_matrix + k * pt_t.T @ pt, self.damping_matrix + c * pt_t.T @ pt))
        # c Psi_L^T skew(w) Psi_L = sum_i w_i (c Psi_L^T skew(e_i) Psi_L): rows i, flattened (nq, nq)
        self._ptw_c = np.array([(c * pt_t.T @ _skew(e) @ pt).ravel() for e in _EYE3])
        self._a_top = np.hstack((np.zeros((nq, nq)), np.eye(nq)))               # upper half of A: q' = q'
        self._nminv = -self._minv
        self._a_joint = np.vstack((self._a_top, self._nminv @ kd_joint))          # [[0, I], -M^-1 [K_t, D_t]]
        # The torsion coordinates (t, t') are decoupled in A (block-diagonal M, K, D; the joint and the drag do not
        # act on torsion: zero shape columns): their eigenvalues are constant and the sub-step rule needs only
        # those of the rest each step (checked here on the constant part; the shapes make the rest exact)
        ps = self._psi_points
        i_t = np.r_[self._it, nq + np.arange(nq)[self._it]]
        i_r = np.setdiff1d(np.arange(2 * nq), i_t)
        decoupled = not (self._a_joint[np.ix_(i_r, i_t)].any() or self._a_joint[np.ix_(i_t, i_r)].any()
                         or ps[:, :, self._it].any() or self._ptw_c.reshape(3, nq, nq)[:, self._it].any()
                         or self._ptw_c.reshape(3, nq, nq)[:, :, self._it].any())
        self._ix_no_torsion = np.ix_(i_r, i_r) if decoupled else None
        self._lam_torsion = self._eigenvalues(self._a_joint[np.ix_(i_t, i_t)])
        self._minv_t = np.ascontiguousarray(self._minv.T)
        self._k_dev, self._c_dev = -k * np.eye(3), -c * np.eye(3)
        self._kc_joint = np.array([k, c])
        self._half_stiffness = 0.5 * self.stiffness_matrix                          # strain energy q^T K q / 2
        self._half_torsion_mass = 0.5 * self.polar_inertia_kgm * self.length_m * self._si.rod_mass
        # cable axes in body axes: rows x_c, y_c, z_c (for the body rate; and those of base.cable_frame for C)
        p = self.params
        self._c_cb = np.stack(self._cable_axes_body())
        self._c_cb_frame = _cable_axes_rows_body(p.phi_rad)
        self._off_b = np.asarray(p.attachment_offset_body_m, dtype=float)
        self._has_offset = bool(np.any(self._off_b != 0.0))

    def damping_matrix_for(self, geometric_stiffness: Optional[np.ndarray] = None) -> np.ndarray:
        """The full structural damping matrix (nq, nq) for a bending-plane geometric stiffness (second order; None
        or first order: the constant (M, K_el) modal damping)."""
        if not self.second_order:
            return self.damping_matrix.copy()
        d = self._damping_const.copy()
        d_b = self.bending_damping_matrix(geometric_stiffness)
        d[self._iv, self._iv] += d_b
        d[self._iw, self._iw] += d_b
        return d

    # ------------------------------------------------------------------ contract basics
    @property
    def state_size(self) -> int:
        return 2 * self.nq

    def get_state(self) -> np.ndarray:
        return self._y.copy()

    def set_state(self, y: np.ndarray) -> None:
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (2 * self.nq,):
            raise StateError(f'modal_beam state must have {2 * self.nq} entries, got {y.shape[0]}')
        if not np.all(np.isfinite(y)):
            raise StateError('modal_beam state is not finite')
        self._y = y.copy()
        self._kin_cache = None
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
        """The frame of ``base.cable_frame`` (same arithmetic) with the attachment's acceleration (centripetal
        part of the offset) and the body rate in cable axes."""
        ac, cd = ends.aircraft, ends.device
        c_be = ac.dcm_body_from_ecef
        w_b = ac.omega_body_radps
        if self._has_offset:
            c_eb, off = c_be.T, self._off_b
            wxo = _cross(w_b, off)
            r_o = ac.r_ecef_m + c_eb @ off
            v_o = ac.v_ecef_mps + c_eb @ wxo
            a_o = ac.a_ecef_mps2 + c_eb @ _cross(w_b, wxo)
        else:
            r_o, v_o, a_o = ac.r_ecef_m, ac.v_ecef_mps, ac.a_ecef_mps2
        return _Frame(r_o, v_o, a_o, self._c_cb_frame @ c_be, self._c_cb @ w_b, cd.r_ecef_m, cd.v_ecef_mps)

    def _relative_paths(self, ends, fr, taus):
        """CD position and velocity relative to the attachment in the frame's axes at the times taus (T,):
        (dd (T, 2, 3) = [d, dv], frame at the last tau). Ends extrapolated as ``base.end_paths`` (same arithmetic
        on the ECEF coordinates, whose difference is the joint's small stretch), attitude by the body rate."""
        ac, cd = ends.aircraft, ends.device
        if fr.rotating:
            r_o, v_o, r_cd, v_cd = end_paths(self.params, ends, taus)
            cs = np.stack([body_vector_path_ecef(ac, taus, u) for u in self._c_cb], axis=1)
            dd = np.einsum('nij,nkj->nki', cs, np.stack((r_cd - r_o, v_cd - v_o), axis=1))
            return dd, _Frame(r_o[-1], v_o[-1], fr.a_o, cs[-1], fr.w, r_cd[-1], v_cd[-1])
        # no body rate: constant axes. Rows (r_AC, r_CD, v_AC, v_CD) at once: x0 + x1 tau + x2 tau^2 with
        # x1 = (v, a) and x2 = (a / 2, 0), the same operations as base.end_paths (adding 0 tau^2 to v is exact)
        e = np.array((ac.r_ecef_m, cd.r_ecef_m, ac.v_ecef_mps, cd.v_ecef_mps, ac.a_ecef_mps2, cd.a_ecef_mps2,
                      _ZERO3, _ZERO3))
        tc = taus[:, None, None]
        x = e[:4] + e[2:6] * tc + 0.5 * e[4:] * tc ** 2           # (T, 4, 3)
        if self._has_offset:   # the body-fixed offset does not rotate and (no body rate) has no velocity
            x[:, 0] += self._off_b @ ac.dcm_body_from_ecef
        return (x[:, 1::2] - x[:, 0::2]) @ fr.c.T, fr.moved(x[-1, 0::2], x[-1, 1::2])

    def _env(self, env, points):
        return _EnvArrays(*env_arrays(env, points, who='modal_beam'))

    def _env_cable(self, ea, c):
        """The environment fields the loads need, in the axes c, cached for the last (ea, c): (gravity (P, 3),
        wind (P, 3), corio_t (3, 3) with -2 W x v = v @ corio_t, k_n (P,), k_t (P,) of the drag)."""
        hit = self._env_c
        if hit is not None and hit[0] is ea and hit[1] is c:
            return hit[2]
        w0, w1, w2 = (c @ ea.omega_ecef_radps).tolist()
        corio_t = np.array(((0.0, -2.0 * w2, 2.0 * w1), (2.0 * w2, 0.0, -2.0 * w0), (-2.0 * w1, 2.0 * w0, 0.0)))
        c_t = c.T
        rho = ea.density_kgpm3           # k_n, k_t = 1/2 rho d l (Cd_n, pi Cd_t) with the Simpson lengths l
        fields = (ea.gravity_ecef_mps2 @ c_t, ea.wind_ecef_mps @ c_t, corio_t, rho * self._drag_k_n,
                  rho * self._drag_k_t)
        self._env_c = (ea, c, fields)
        return fields

    # ------------------------------------------------------------------ kinematics
    def _foreshortening(self, s_flat, y, rate=False):
        """f(x) at the points of s_flat (P, n*n) for the state y: (b^T S b + c^T S c) / (2 L); with ``rate``
        f'(x) = (b^T S b' + c^T S c') / L instead (S symmetric: S : sum over the planes of q q'^T)."""
        n = self.n_modes
        qb = y[self._ib].reshape(2, n)
        if not rate:
            return s_flat @ (qb.T @ qb).ravel() / (2.0 * self.length_m)
        return s_flat @ (qb.T @ y[self.nq:][self._ib].reshape(2, n)).ravel() / self.length_m

    def _point_kinematics(self, y):
        """``_Kinematics`` of the state y = [q, q'] at the interpolation points (one product with the stacked
        point shapes). Second order: positions with the foreshortening f(x), velocities with its rate
        f'(x) = (b^T S b' + c^T S c') / L (the material velocity d rho / dt, also that of the tip in the joint)."""
        nq, n3 = self.nq, 3 * self.n_points
        out = y.reshape(2, nq) @ self._pt_map
        out[0] += self._pt_offset                  # undeformed position x and tangent e1
        rho_ext, tan = out[0, :n3 + 3].reshape(-1, 3), out[0, n3 + 3:].reshape(-1, 3)
        rhod_ext = out[1, :n3 + 3].reshape(-1, 3)
        fs = None
        if self.second_order:
            n = self.n_modes
            qb, qbd = y[self._ib].reshape(2, n), y[nq:][self._ib].reshape(2, n)
            # S(x) : [b b^T + c c^T, b b'^T + c c'^T] at the points and the tip: 2 L f and L f'
            f2 = self._sp_ext_flat @ np.stack(((qb.T @ qb).ravel(), (qb.T @ qbd).ravel()), axis=1)
            fs = f2[:, 0] / (2.0 * self.length_m)
            rho_ext[:, 0] -= fs
            rhod_ext[:, 0] -= f2[:, 1] / self.length_m
            tan[:, 0] -= 0.5 * (tan[:, 1] ** 2 + tan[:, 2] ** 2)
        return _Kinematics(rho_ext, rhod_ext[:-1], tan, fs, out[:, n3:n3 + 3])

    def _state_kinematics(self):
        """``_point_kinematics`` of the model's own state, cached (the step's end evaluation computes it for
        the next step and ``interpolation_points_ecef``)."""
        hit = self._kin_cache
        if hit is None or hit[0] is not self._y:
            hit = self._kin_cache = (self._y, self._point_kinematics(self._y))
        return hit[1]

    # ------------------------------------------------------------------ the full (nonlinear) evaluation
    def _evaluate(self, y, fr, ea, tip_force_ecef_N=None, accel=True, jacobian=False, kin=None):
        """Generalized loads and end forces for state y, frame fr, env arrays ea (``kin``: the state's
        ``_point_kinematics`` if already known). Loads in cable axes (the drag law is rotation invariant).

        Returns a dict: Q (nq, all loads except -K q - D q' - G q), Q_dist (Q without the joint), G (n, n) or
        None, qdd (and D_b, the bending-plane damping on the actual modes, second order), F_J (ECEF, on the beam),
        gap and gap_rate (r_CD - r_tip, v_CD - v_tip, ECEF; None with a tip force), fc (P,3) distributed
        forces in cable axes, f_drag (P,3) their drag part and v_c (P,3) the points' velocities (cable axes),
        f_net_c = sum(fc) - m L C a_o, rho, rho_l, fs_l, f_jc, rho_ext = [rho; rho_l] and
        f_ext = [fc; f_jc] (the loads at their points); with ``jacobian``:
        Jm (nq,nq) = dQ/dq' of the drag (through the exact point velocities, foreshortening rate included: the
        part through -delta f is the q'-dependence of G), ja (nq,) = dQ/dv_o . a_o."""
        nq, n3 = self.nq, 3 * self.n_points
        kin = self._point_kinematics(y) if kin is None else kin
        rho, rhod, fs, tip = kin.rho, kin.rhod, kin.fs, kin.tip
        c = fr.c
        g_c, wind_c, corio_t, k_n, k_t = self._env_cable(ea, c)
        wrel = rho @ fr.om_t + rhod if fr.rotating else rhod    # w x rho + rho': velocity relative to the attachment
        v_c = wrel + fr.v_oc
        f, jc = _drag_cable(v_c - wind_c, kin.u, k_n, k_t, jacobian)
        lw = np.empty(n3 + 9)                          # load vector [f_c (P, 3), f_J,c, alpha, beta]
        fc = lw[:n3].reshape(-1, 3)
        np.add(f, self._mwp_col * (g_c + v_c @ corio_t), out=fc)       # drag + weight + Coriolis -2 m W x v
        rho_l = tip[0]                                 # the last interpolation point is the tip
        f_j, gap, gap_rate = self._joint_force(fr, np.array((rho_l, wrel[-1])) if fr.rotating else tip,
                                               tip_force_ecef_N)
        f_jc = lw[n3:n3 + 3]
        np.matmul(c, f_j, out=f_jc)
        lw[n3 + 3:n3 + 6] = fr.alpha
        lw[n3 + 6:] = fr.beta
        out = self._load_map @ lw
        G = out[self._i_g].reshape(self.n_modes, self.n_modes) if self.second_order else None
        ev = dict(Q=out[:nq], Q_dist=out[nq:2 * nq], G=G, F_J=f_j, gap=gap, gap_rate=gap_rate, fc=fc, f_drag=f,
                  v_c=v_c, f_net_c=out[2 * nq:2 * nq + 3], rho=rho, rho_l=rho_l,
                  fs_l=0.0 if fs is None else float(fs[-1]), f_jc=f_jc, rho_ext=kin.rho_ext,
                  f_ext=lw[:n3 + 3].reshape(-1, 3))
        if self._i_ga.stop > self._i_ga.start:
            ev['G_A'] = out[self._i_ga].reshape(self.n_modes, self.n_modes)
        if accel:
            self._accelerations(y, out[self._i_minv:], G, ev, ev.get('G_A'))
        if jacobian:
            ev['Jm'], ev['ja'] = self._drag_velocity_jacobian(y, fr, jc)
        return ev

    def _joint_force(self, fr, tip, tip_force_ecef_N):
        """(F_J on the beam, gap r_CD - r_tip, gap rate v_CD - v_tip) in ECEF; with a dead ``tip_force_ecef_N``
        that force and no gaps. tip (2, 3): the tip's position and velocity relative to the attachment (cable
        axes, the latter with w x rho_L)."""
        if tip_force_ecef_N is not None:
            return np.asarray(tip_force_ecef_N, dtype=float), None, None
        # [r_CD - r_tip, v_CD - v_tip], ECEF: the end-to-end difference first (exact for the nearby ECEF
        # coordinates of ~6.4e6 m), then the frame's small tip offset
        gaps = (fr.rv_cd - fr.rv_o) - tip @ fr.c
        return self._kc_joint @ gaps, gaps[0], gaps[1]      # k (r_CD - r_tip) + c (v_CD - v_tip)

    def _accelerations(self, y, minv_q, G, ev, g_sym=None):
        """ev['qdd'] = M^-1 (Q - K q - D q' - G q) from M^-1 Q (``minv_q``); second order with the bending damping
        on the actual modes, ev['D_b'] = D_b(G)."""
        qdd = minv_q - self._minv_kd_el @ y
        if G is not None:
            nq = self.nq
            d_b = self.bending_damping_matrix(G if g_sym is None else g_sym)
            gq = y[self._ib].reshape(2, -1) @ G.T + y[nq:][self._ib].reshape(2, -1) @ d_b.T
            qdd -= self._minv[:, self._ib] @ gq.ravel()
            ev['D_b'] = d_b
        ev['qdd'] = qdd

    def _drag_velocity_jacobian(self, y, fr, jc):
        """(Jm = P^T J P, ja = P^T J alpha): the drag's generalized force derivative w.r.t. q' and its change with the
        frame velocity along a_o (J: the per-point drag Jacobians jc; P_k = d rho_k'/d q', the second order's x rows
        with the foreshortening rate's -S(x_k) b / L)."""
        nq, n3 = self.nq, 3 * self.n_points
        work, test = self._jac_work, self._jac_test
        work[:, :, nq] = fr.alpha
        if self.second_order:
            n = self.n_modes
            qb_t = y[self._ib].reshape(2, n).T
            sq = (self._sp_rows @ qb_t).reshape(-1, n, 2)
            work[:, 0, self._ib] = sq.transpose(0, 2, 1).reshape(-1, 2 * n) / (-self.length_m)
            if test is not None:    # the x rows of the test side: -S_e(x_k) b / L (the weighted virtual work)
                sq = (self._sp_rows_test @ qb_t).reshape(-1, n, 2)
                test[:, 0, self._ib] = sq.transpose(0, 2, 1).reshape(-1, 2 * n) / (-self.length_m)
        left = work[:, :, :nq] if test is None else test
        jx = left.reshape(n3, nq).T @ (jc @ work).reshape(n3, nq + 1)   # [P_t^T J P | P_t^T J alpha]
        return jx[:, :nq], jx[:, nq]

    def _end_forces(self, y, fr, ev, moment=True):
        """Force/moment on the AC (momentum balance) and force on the CD, ECEF."""
        nq, m = self.nq, self.mpl_kgpm
        y3 = np.concatenate((y, ev['qdd'])).reshape(3, nq)           # rows q, q', q''
        g = y3 @ self._gauss_map
        i1 = m * g[:, :3]               # rows: int m rho dx and its first and second time derivatives
        i1[0, 0] += self._half_m_l2     # (the undeformed x: int m x dx)
        if self.second_order:           # - m int f dx: [x^T int S y] for the (b, c) rows of q, q', q''
            bc = y3[:, self._ib]
            quad = bc @ self._s_int2 @ bc.T
            i1[0, 0] -= m * quad[0, 0] / 2.0
            i1[1, 0] -= m * quad[0, 1]
            i1[2, 0] -= m * (quad[1, 1] + quad[0, 2])
        ev['gauss'] = g                  # (the kinetic energy in _outputs_from uses the same products)
        om_t = fr.om_t
        acc_c = (i1[0] @ om_t + 2.0 * i1[1]) @ om_t + i1[2] if fr.rotating else i1[2]   # w x (w x i1 + 2 i1') + i1''
        # F_AC = sum f + F_J - m L a_o - C^T acc_c
        f_ac = (ev['f_net_c'] - acc_c) @ fr.c + ev['F_J']
        if not moment:
            return f_ac, None, -ev['F_J']
        # moment about the attachment (Gauss points, foreshortening acceleration neglected)
        rho_g = g[0, 3:].reshape(-1, 3) + self._xg_pts
        if self.second_order:
            rho_g[:, 0] -= self._foreshortening(self._sg_flat, y)
        a_g = g[2, 3:].reshape(-1, 3) + fr.alpha                    # + w x (w x rho + 2 rho')
        if fr.rotating:
            a_g += (rho_g @ om_t + 2.0 * g[1, 3:].reshape(-1, 3)) @ om_t
        # int m rho x a dx - sum rho_k x f_k - rho_L x F_J as the axial vector of the sums of rho a^T, rho f^T
        pm = rho_g.T @ (self._mwg_col * a_g) - ev['rho_ext'].T @ ev['f_ext']
        # M_AC = -(axial vector of pm - pm^T) C
        return f_ac, (pm.ravel() @ _NEG_AXIAL) @ fr.c, -ev['F_J']

    # ------------------------------------------------------------------ initialization and statics
    def initialize(self, ends: CableEnds, env: Any = None, mode: str = 'straight', equilibrium: Any = None,
                   device_load: Union[DeviceLoad, np.ndarray, None] = None,
                   device_mass_kg: Optional[float] = None) -> Optional[DeviceEnd]:
        """Set the state: 'straight' (undeformed, q = q' = 0; returns None) or 'equilibrium': the beam's own
        static equilibrium in the moving frame under its weight, drag, Coriolis and frame inertia and the CD's load
        through the joint, returning the ``DeviceEnd`` where the CD then sits (joint stretched by F/k, moving with
        the frame).

        The CD's load (the force it applies to the cable at the joint, ECEF): ``device_load(r_ecef_m,
        v_ecef_mps, a_ecef_mps2)`` -- its aerodynamic and gravitational forces, its Coriolis force, minus m_CD a --
        iterated with the CD position it gives, or a fixed 3-vector; else from ``equilibrium`` (a
        ``statics.TowedEquilibrium``: the statics' device tension along its device angle, in the plane of the
        attachment's air velocity and gravity; the statics decompose the CD's loads along the flow and the
        vertical, a few-percent approximation on a climbing or descending path). Without either, the CD stays
        at ``ends.device`` (displacement-controlled equilibrium) and None is returned.

        Refused (ConfigError, with the reason): an equilibrium outside the small-deflection range
        (``MAX_DEFLECTION_RATIO``; e.g. first order under towed loads) and, with ``device_mass_kg``, one whose
        linearized towed modes (``towed_modes``) grow: the spurious flutter of the truncated basis (module
        docstring)."""
        self._check_ends(ends)
        if mode == 'straight':
            self._set_elastic(np.zeros(self.nq))
            return None
        if mode != 'equilibrium':
            raise ConfigError(f"modal_beam initialize mode must be 'straight' or 'equilibrium', got {mode!r}")
        if env is None:
            raise ConfigError("modal_beam initialize mode='equilibrium' needs env (gravity, air density, wind)")
        if device_mass_kg is not None and not (_is_number(device_mass_kg) and math.isfinite(device_mass_kg)
                                               and device_mass_kg > 0):
            raise ConfigError(f'modal_beam initialize device_mass_kg must be a finite number > 0, got '
                              f'{device_mass_kg!r}')
        load = self._device_load_fn(ends, env, equilibrium, device_load)
        try:
            if load is None:
                q, dev = self.static_equilibrium(ends, env), None
            else:
                q, dev = self._towed_equilibrium(ends, env, load)
                if self.second_order and self.n_modes >= 2:
                    # the weighted residual adapted to this towed state (module docstring "Towed stability"),
                    # then the equilibrium in it (the same trial functions: q is the Newton start)
                    self._build(self._towed_test_weight(q, ends, env, load(*_motion_of(dev))))
                    q, dev = self._towed_equilibrium(ends, env, load, q0=q)
        except StateError as e:
            raise ConfigError(self._equilibrium_refusal(f'no static equilibrium ({e})')) from None
        self._check_small_deflection(q)
        if not self.second_order:
            self._check_first_order(q, ends, env, None if dev is None else load(*_motion_of(dev)))
        self._set_elastic(q)
        if dev is not None and device_mass_kg is not None:
            self._check_towed_stability(ends, dev, env, load, float(device_mass_kg))
        return dev

    def _set_elastic(self, q):
        self._y = np.concatenate((q, np.zeros(self.nq)))
        self._kin_cache = None
        self._initialized = True

    def _equilibrium_refusal(self, what):
        hint = ("first order has only the bending stiffness EI (first lateral frequency "
                f"{self._first_order_lateral_frequency():.2g} rad/s), a towed cable's lateral stiffness is its "
                "tension's; use order 'second' (geometric stiffening)") if not self.second_order \
            else ('align the floating frame with the cable (phi = the statics chord angle, '
                  'towed_equilibrium(...).phi_chord_rad)')
        return f'modal_beam ({self.order} order, n_modes {self.n_modes}): {what}; {hint}'

    def _first_order_lateral_frequency(self):
        return float(math.sqrt(self._k_bend[0, 0] / self.mass_matrix[self.n_modes, self.n_modes]))

    def _check_small_deflection(self, q):
        kin = self._point_kinematics(np.concatenate((q, np.zeros(self.nq))))
        defl = float(np.sqrt(np.max(kin.rho[:, 1] ** 2 + kin.rho[:, 2] ** 2)))
        limit = MAX_DEFLECTION_RATIO * self.length_m
        if not defl <= limit:
            raise ConfigError(self._equilibrium_refusal(
                f'the static equilibrium deflects the beam {defl:.4g} m from its floating frame, beyond the '
                f'small-deflection limit MAX_DEFLECTION_RATIO L = {limit:.4g} m'))

    def geometric_to_elastic_ratio(self, q: np.ndarray, ends: CableEnds, env: Any,
                                   tip_force_ecef_N: Any = None) -> float:
        """|int N phi_1'^2 dx| / (EI int phi_1''^2 dx) at the static state q: the tension's share of the first
        bending mode's stiffness relative to EI's (N: ``axial_force_at_points``; trapezoid rule). What the first
        order neglects."""
        y = np.concatenate((q, np.zeros(self.nq)))
        fr = self._frame(ends)
        kin = self._point_kinematics(y)
        ev = self._evaluate(y, fr, self._env(env, fr.r_o + kin.rho @ fr.c), tip_force_ecef_N=tip_force_ecef_N,
                            kin=kin, accel=False)
        integrand = self.axial_force_at_points(ev, fr) * (shapes.bending_shapes(self.point_xi, 1, 1)[:, 0]
                                                          / self.length_m) ** 2
        geo = float(np.sum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(self._x_p)))
        return abs(geo) / float(self._k_bend[0, 0])

    def _check_first_order(self, q, ends, env, tip_force):
        ratio = self.geometric_to_elastic_ratio(q, ends, env, tip_force)
        if ratio > FIRST_ORDER_GEOMETRIC_RATIO_MAX:
            raise ConfigError(self._equilibrium_refusal(
                f"the cable's axial force adds {ratio:.3g} x EI's stiffness to its first lateral mode at this "
                f'equilibrium (first order neglects it; limit FIRST_ORDER_GEOMETRIC_RATIO_MAX = '
                f'{FIRST_ORDER_GEOMETRIC_RATIO_MAX:g})'))

    def _device_load_fn(self, ends, env, equilibrium, device_load):
        """The CD's load as a callable (r, v, a) -> force on the cable [N, ECEF], or None (CD held)."""
        if device_load is not None:
            if callable(device_load):
                return device_load
            f = np.asarray(device_load, dtype=float).reshape(-1)
            if f.shape != (3,) or not np.all(np.isfinite(f)):
                raise ConfigError(f'modal_beam initialize device_load must be a callable or 3 finite numbers '
                                  f'[N, ECEF], got {device_load!r}')
            return lambda r, v, a: f
        if equilibrium is None:
            return None
        fr = self._frame(ends)
        f = _statics_device_force(equilibrium, fr.r_o, fr.v_o, env)
        return lambda r, v, a: f

    def _tip_motion(self, q, fr, f_j):
        """(r, v, a) ECEF of the CD held by the joint force f_j (on the beam) at the tip of the static state q:
        r = r_tip + f_j / k, moving rigidly with the frame (v_o + w x rho, a_o + w x (w x rho))."""
        kin = self._point_kinematics(np.concatenate((q, np.zeros(self.nq))))
        rho_cd = kin.tip[0] + fr.c @ np.asarray(f_j, dtype=float) / self.joint_stiffness_Npm
        r = fr.r_o + rho_cd @ fr.c
        w = fr.w
        v = fr.v_o + _cross(w, rho_cd) @ fr.c
        a = fr.a_o + _cross(w, _cross(w, rho_cd)) @ fr.c
        return r, v, a

    def _towed_equilibrium(self, ends, env, load, q0=None):
        """(q, DeviceEnd): the force-controlled static equilibrium under the CD's load, iterated with the CD
        position the load depends on (``DEVICE_LOAD_TOL_N``)."""
        fr = self._frame(ends)
        q = np.zeros(self.nq) if q0 is None else np.asarray(q0, dtype=float)
        motion = self._tip_motion(q, fr, np.zeros(3))
        f_dev = self._checked_load(load, motion)
        for _ in range(DEVICE_LOAD_MAX_PASSES):
            q = self.static_equilibrium(ends, env, tip_force_ecef_N=f_dev, q0=q)
            motion = self._tip_motion(q, fr, f_dev)
            f_new = self._checked_load(load, motion)
            done = float(np.max(np.abs(f_new - f_dev))) < DEVICE_LOAD_TOL_N
            f_dev = f_new
            if done:
                q = self.static_equilibrium(ends, env, tip_force_ecef_N=f_dev, q0=q)
                motion = self._tip_motion(q, fr, f_dev)
                return q, DeviceEnd(*motion)
        raise StateError(f'the CD load did not settle in {DEVICE_LOAD_MAX_PASSES} passes '
                         f'(last change {float(np.max(np.abs(f_new - f_dev))):.3g} N)')

    def _towed_test_weight(self, q: np.ndarray, ends: CableEnds, env: Any,
                           tip_force_ecef_N: np.ndarray) -> Optional[shapes.ResidualWeight]:
        """The bending test weight that makes the towed lateral operator self-adjoint at the static state q: the
        lateral load's change with the cable's own slope, p_w' = d p_lat / d w' (drag on the deformed tangent, per
        metre, at the points), makes (N w')' + p_w' w' non-self-adjoint; with e(x) = exp(int_0^x p_w' / N ds) it is
        e^-1 (e N w')', so the residual weighted by e phi_i has the symmetric stiffness int e N phi_i' phi_j'
        (no spurious flutter of a truncated basis). h = p_w' / N from the plane with the larger int |h| (in-plane
        for a towed cable; the other plane's is about half of it), fitted by a polynomial of degree
        ``WEIGHT_POLY_DEGREE`` in xi. None (Galerkin) without a slope-dependent load (vacuum, still air) or where
        the cable is not in tension."""
        y = np.concatenate((q, np.zeros(self.nq)))
        fr = self._frame(ends)
        kin = self._point_kinematics(y)
        ea = self._env(env, fr.r_o + kin.rho @ fr.c)
        ev = self._evaluate(y, fr, ea, tip_force_ecef_N=tip_force_ecef_N, accel=False, kin=kin)
        axial = self.axial_force_at_points(ev, fr)
        if not (np.all(np.isfinite(axial)) and float(axial.min()) > 0.0):
            return None
        _, wind_c, _, k_n, k_t = self._env_cable(ea, fr.c)
        v_rel = ev['v_c'] - wind_c
        best, best_norm = None, 0.0
        for a in (1, 2):
            d = np.zeros(3)
            d[a] = WEIGHT_SLOPE_STEP
            fp, _ = _drag_cable(v_rel, _unit_tangents(kin.tan + d), k_n, k_t, False)
            fm, _ = _drag_cable(v_rel, _unit_tangents(kin.tan - d), k_n, k_t, False)
            h = (fp[:, a] - fm[:, a]) / (2.0 * WEIGHT_SLOPE_STEP) / self.point_weights_m / axial * self.length_m
            norm = float(np.abs(h).max())
            if norm > best_norm:
                best, best_norm = h, norm
        if best is None or best_norm < WEIGHT_MIN_H or WEIGHT_EXPONENT == 0.0:
            return None
        coef = WEIGHT_EXPONENT * np.polynomial.polynomial.polyfit(self.point_xi, best,
                                                                  min(WEIGHT_POLY_DEGREE, self.n_points - 1))
        if _weight_range(coef) > WEIGHT_MAX_H:
            return None
        return shapes.ResidualWeight(coef)

    def restore_options(self) -> dict:
        """Constructor options beyond the configured ones that ``initialize`` chose and a rebuilt model
        (``make_cable`` + ``set_state``) needs to continue identically: the towed test weight."""
        return {} if self.test_weight is None else {'test_weight': self.test_weight.coefficients}

    @staticmethod
    def _checked_load(load, motion):
        f = np.asarray(load(*motion), dtype=float).reshape(-1)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ConfigError(f'modal_beam initialize: device_load must return 3 finite numbers [N], got {f!r}')
        return f

    def _static_residual(self, q, fr, ea, tip_force_ecef_N):
        """Generalized force balance at rest, M q'' (q' = 0) = Q - (K_el + K_geo) q [N], env arrays ea."""
        y = np.concatenate((q, np.zeros(self.nq)))
        ev = self._evaluate(y, fr, ea, tip_force_ecef_N=tip_force_ecef_N)
        return self.mass_matrix @ ev['qdd']

    def static_equilibrium(self, ends: CableEnds, env: Any, tip_force_ecef_N: Any = None, tol_m: float = 1e-9,
                           max_iter: int = STATIC_MAX_ITER, q0: Optional[np.ndarray] = None) -> np.ndarray:
        """Elastic coordinates q of the static equilibrium in the (moving) frame with q' = q'' = 0: the joint
        holds the tip to ``ends.device`` (displacement controlled) or, with ``tip_force_ecef_N``, that dead force
        replaces the joint (force controlled, e.g. the CD's load). Newton's method on the generalized force
        balance (weight, drag and its dependence on the deformed tangents, Coriolis, frame inertia, geometric
        stiffness, foreshortening) with a forward-difference Jacobian (steps ``STATIC_FD_STEP_M``); converged when
        the update is below ``tol_m``; raises StateError otherwise."""
        self._check_ends(ends)
        fr = self._frame(ends)
        nq = self.nq
        q = np.zeros(nq) if q0 is None else np.array(q0, dtype=float)
        jac = np.empty((nq, nq))
        change = math.inf
        for _ in range(max_iter):
            # the environment at the current points, held for the Jacobian's micrometre perturbations
            ea = self._env(env, fr.r_o + self._point_kinematics(np.concatenate((q, np.zeros(nq)))).rho @ fr.c)
            r = self._static_residual(q, fr, ea, tip_force_ecef_N)
            for j in range(nq):
                h = STATIC_FD_STEP_M * max(1.0, abs(q[j]))
                qh = q.copy()
                qh[j] += h
                jac[:, j] = (self._static_residual(qh, fr, ea, tip_force_ecef_N) - r) / h
            try:
                dq = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                raise StateError('modal_beam static equilibrium: singular stiffness (no equilibrium)') from None
            if not np.all(np.isfinite(dq)):
                raise StateError('modal_beam static equilibrium diverged (non-finite coordinates)')
            q = q + dq
            change = float(np.max(np.abs(dq)))
            if change < tol_m:
                return q
        raise StateError(f'modal_beam static equilibrium did not converge in {max_iter} Newton iterations '
                         f'(last change {change:.3g} m)')

    # ------------------------------------------------------------------ towed stability of the truncated basis
    def towed_modes(self, ends: CableEnds, device: DeviceEnd, env: Any, device_load: Union[DeviceLoad, np.ndarray],
                    device_mass_kg: float, vectors: bool = False) -> Any:
        """Eigenvalues [1/s] (with ``vectors``: and the eigenvectors, columns over [q, q', r_CD, v_CD]) of the
        continuous model (``derivative``) with the CD as a point mass
        ``device_mass_kg`` under its own forces (``device_load`` at zero acceleration, see ``initialize``),
        linearized (central differences) about the current state and the CD state ``device`` in the frame that
        translates with the attachment (the AC as in ``ends``; its slow body rate is ignored in the CD's
        relative motion; the cable's environment sampled once at its points and held, the CD's load callable
        evaluated as given). For a static state (``initialize('equilibrium')``) these are the towed modes."""
        load = self._device_load_fn(ends, env, None, device_load)
        fr = self._frame(ends)
        nq2 = 2 * self.nq
        z0 = np.concatenate((self._y, device.r_ecef_m - fr.r_o, device.v_ecef_mps - fr.v_o))
        env = self._env(env, fr.r_o + self._state_kinematics().rho @ fr.c)   # held (as over a macro step)
        m = float(device_mass_kg)
        zero3 = np.zeros(3)
        load0 = self._checked_load(load, (device.r_ecef_m, device.v_ecef_mps, zero3))

        def rhs(z, cd_moved):
            r, v = fr.r_o + z[nq2:nq2 + 3], fr.v_o + z[nq2 + 3:]
            dy, ef = self.derivative(0.0, z[:nq2], CableEnds(ends.aircraft, DeviceEnd(r, v)), env)
            f_own = self._checked_load(load, (r, v, zero3)) if cd_moved else load0
            return np.concatenate((dy, z[nq2 + 3:], (f_own + ef.force_on_device_ecef_N) / m - fr.a_o))
        a = np.empty((z0.size, z0.size))
        y_saved = self._y
        try:
            for j in range(z0.size):
                h = 1e-6 * max(1.0, abs(z0[j])) if j < nq2 else 1e-4
                e = np.zeros(z0.size)
                e[j] = h
                a[:, j] = (rhs(z0 + e, j >= nq2) - rhs(z0 - e, j >= nq2)) / (2.0 * h)
        finally:
            self._y = y_saved
        return np.linalg.eig(a) if vectors else np.linalg.eigvals(a)

    def _check_towed_stability(self, ends, dev, env, load, device_mass_kg):
        lam = self.towed_modes(ends, dev, env, load, device_mass_kg)
        k = int(np.argmax(lam.real))
        growth = float(lam[k].real)
        if growth > TOWED_GROWTH_TOL_PER_S:
            raise ConfigError(
                f'modal_beam ({self.order} order, n_modes {self.n_modes}): its towed equilibrium is unstable in this '
                f'basis (a mode at {abs(lam[k]):.3f} rad/s grows at {growth:.3g} 1/s): a spurious flutter of the '
                f'truncated {self.n_modes}-mode basis under the drag on the deformed cable, not of the cable '
                f'({"even with" if self.test_weight is not None else "without"} the towed weighted residual; '
                'docs/cable.md, "Modal beam / Towed modes"); use n_modes 1 or the lumped_mass cable here')

    # ------------------------------------------------------------------ public API
    def interpolation_points_ecef(self, ends: Optional[CableEnds] = None) -> np.ndarray:
        if ends is None:
            raise ConfigError('modal_beam.interpolation_points_ecef needs the ends (the frame moves with the AC)')
        self._check_ends(ends)
        fr = self._frame(ends)
        return fr.r_o + self._state_kinematics().rho @ fr.c

    def _validated_y(self, y):
        y = np.asarray(y, dtype=float).reshape(-1)
        if y.shape != (2 * self.nq,):
            raise StateError(f'modal_beam state must have {2 * self.nq} entries, got {y.shape[0]}')
        if not np.all(np.isfinite(y)):
            raise StateError('modal_beam state is not finite')
        return y

    def derivative(self, t: float, y: np.ndarray, ends: CableEnds, env: Any) -> tuple:
        self._check_ends(ends)
        y = self._validated_y(y)
        fr = self._frame(ends)
        kin = self._point_kinematics(y)
        ea = self._env(env, fr.r_o + kin.rho @ fr.c)
        self._last_env = ea
        ev = self._evaluate(y, fr, ea, kin=kin)
        f_ac, m_ac, f_cd = self._end_forces(y, fr, ev)
        return np.concatenate((y[self.nq:], ev['qdd'])), EndForces(f_ac, m_ac, f_cd)

    def linear_system(self, y0: np.ndarray, fr: Any, ea: Any, kin: Any = None) -> tuple:
        """(A, pt_eff, b_q0, c_l, ev0) of the step's linear model y' = A y + b(tau) about y0 (module docstring);
        ``kin``: y0's ``_point_kinematics`` if already known.

        Second order: the tip foreshortening is linearized about y0 in the joint kinematics
        (rho_L,x = L + fs0 + psi_L a - g0 . b, g0 = S_L b0 / L; its rate -g0 . b', the same as ``derivative``'s
        tip velocity to first order about y0), the generalized joint force uses the same Jacobian (virtual
        work) plus the frozen geometric stiffness F_J,x0 S_L / L on (b - b0); the distributed loads are frozen
        (value, G_dist), linearized in the elastic velocity (drag Jacobian Jm) and in the frame velocity change
        a_o tau (ja); the structural damping is that of the actual modes at y0."""
        nq, L = self.nq, self.length_m
        ev = self._evaluate(y0, fr, ea, jacobian=True, kin=kin)
        k, c = self.joint_stiffness_Npm, self.joint_damping_Nspm
        jm = ev['Jm']
        bq0 = ev['Q_dist'] - jm @ y0[nq:]
        if self.second_order:
            q0 = y0[:nq]
            pt = self._psi_tip.copy()                  # the tip's kinematics (trial side)
            pt_t = self._psi_tip_test.copy()           # its virtual displacement (test side; pt without a weight)
            kt = self.stiffness_matrix.copy()
            dmat = self._damping_const.copy()
            c_l = np.array([L, 0.0, 0.0])
            gj = ev['f_jc'][0] * self._s_l_test / L
            g_all, d_b = ev['G'], ev['D_b']
            # weighted: the symmetric part G_A in A, the rest (which balances the drag's dependence on the tangent,
            # frozen with the drag over the step) in b
            g_a = ev.get('G_A', g_all)
            for sl in (self._iv, self._iw):
                pt[0, sl] = -self._s_l @ q0[sl] / L
                pt_t[0, sl] = -self._s_l_test @ q0[sl] / L
                kt[sl, sl] += g_a
                dmat[sl, sl] += d_b
                bq0[sl] += gj @ q0[sl]
                if g_a is not g_all:
                    bq0[sl] -= (g_all - g_a) @ q0[sl]
            c_l[0] += ev['fs_l']
            kt += k * pt_t.T @ pt + c * pt_t.T @ _skew(fr.w) @ pt
            a = np.empty((2 * nq, 2 * nq))
            a[:nq] = self._a_top
            np.matmul(self._nminv, np.hstack((kt, dmat + c * pt_t.T @ pt - jm)), out=a[nq:])
            return a, pt_t, bq0, c_l, ev
        # first order (constant tip shapes): A = A_joint (the joint's part precomputed) + the drag damping
        # M^-1 Jm + the joint damping's rotation term -M^-1 c pt^T skew(w) pt
        a = self._a_joint.copy()
        a[nq:, nq:] += self._minv @ jm
        if fr.rotating:
            a[nq:, :nq] += self._nminv @ (fr.w @ self._ptw_c).reshape(nq, nq)
        return a, self._psi_tip_test.copy(), bq0, np.array([L, 0.0, 0.0]), ev
    @staticmethod
    def rk4_substeps(a: np.ndarray, dt: float) -> int:
        """Smallest n with h = dt/n: h |lambda|max <= RK4_IMAG_LIMIT and |R(lambda h)| <= 1 for all eigenvalues."""
        return ModalBeamCable._substeps_for(ModalBeamCable._eigenvalues(a), dt)

    def _step_substeps(self, a, dt):
        """``rk4_substeps(a, dt)`` with the constant torsion eigenvalues taken from the constructor."""
        if self._ix_no_torsion is None:
            return self.rk4_substeps(a, dt)
        return self._substeps_for(self._eigenvalues(a[self._ix_no_torsion]) + self._lam_torsion, dt)

    @staticmethod
    def _eigenvalues(a):
        """Eigenvalues of a, one of each conjugate pair (|R(conj z)| = |R(z)| in the sub-step rule), as Python
        complex numbers (np.linalg.eigvals by LAPACK without its per-call overhead)."""
        if not np.isfinite(a).all():
            raise StateError('modal_beam: the step matrix is not finite')
        wr, wi, _, _, info = _dgeev(a, 0, 0)
        if info != 0:
            raise StateError(f'modal_beam: eigenvalues of the step matrix did not converge (LAPACK info {info})')
        return [complex(re, im) for re, im in zip(wr.tolist(), wi.tolist()) if im >= 0.0]

    @staticmethod
    def _substeps_for(lam, dt):
        """The sub-step rule for the eigenvalues lam (Python complex numbers: for a few of them cheaper than numpy
        calls, and the same IEEE operations as the array expressions)."""
        lmax = max(map(abs, lam)) if lam else 0.0
        n = max(1, int(math.ceil(dt * lmax / RK4_IMAG_LIMIT - 1e-12)))
        while n < MAX_SUBSTEPS:
            s = dt / n
            for lam_k in lam:
                z = lam_k * s
                if abs(1 + z + z * z / 2 + z**3 / 6 + z**4 / 24) > 1.0 + 1e-12:
                    break
            else:
                return n
            n += 1
        raise StateError(f'modal_beam: no stable RK4 sub-step found below {MAX_SUBSTEPS} sub-steps')

    @staticmethod
    def _rk4(a, b, y, n_sub, h):
        """n_sub classical RK4 steps of y' = A y + b(tau), b at the stage times (2 n_sub + 1, len(y))."""
        h2, h6 = 0.5 * h, h / 6.0
        for i in range(n_sub):
            b0, b1, b2 = b[2 * i], b[2 * i + 1], b[2 * i + 2]
            k1 = a @ y + b0
            k2 = a @ (y + h2 * k1) + b1
            k3 = a @ (y + h2 * k2) + b1
            k4 = a @ (y + h * k3) + b2
            y = y + h6 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return y

    def step(self, t: float, dt: float, ends: CableEnds, env: Any) -> CableStepResult:
        self._check_ends(ends)
        if not (isinstance(dt, (int, float, np.floating, np.integer)) and math.isfinite(dt) and dt > 0):
            raise ConfigError(f'modal_beam step dt must be a finite number > 0 s, got {dt!r}')
        y0 = self._y
        fr = self._frame(ends)
        kin0 = self._state_kinematics()
        ea = self._env(env, fr.r_o + kin0.rho @ fr.c)
        self._last_env = ea
        a, pt, bq0, c_l, ev0 = self.linear_system(y0, fr, ea, kin=kin0)
        f_ac0, m_ac0, f_cd0 = self._end_forces(y0, fr, ev0)
        n_sub = self._step_substeps(a, dt)
        h = dt / n_sub
        if self._taus[:2] != (n_sub, dt):                                       # sub-step stage times
            self._taus = (n_sub, dt, np.arange(2 * n_sub + 1) * (0.5 * h))
        taus = self._taus[2]
        dd, fr1 = self._relative_paths(ends, fr, taus)
        dd[:, 0] -= c_l                                                         # joint stretch and its rate
        if fr.rotating:
            dd[:, 1] -= _cross(fr.w, c_l)
        qb = (self._kc_joint @ dd) @ pt                                         # k d + c d' on the tip, (T, nq)
        qb += bq0
        qb += taus[:, None] * ev0['ja']
        b = np.zeros((taus.size, 2 * self.nq))
        b[:, self.nq:] = qb @ self._minv_t
        y = self._rk4(a, b, y0, n_sub, h)
        if not np.isfinite(y).all():
            raise StateError('modal_beam step produced a non-finite state')
        kin1 = self._point_kinematics(y)
        ev1 = self._evaluate(y, fr1, ea, kin=kin1)
        f_ac1, _, f_cd1 = self._end_forces(y, fr1, ev1, moment=False)
        self._y = y
        self._kin_cache = (y, kin1)
        self._initialized = True
        outs = self._outputs_from(y, fr1, ev1, f_ac1)
        return CableStepResult(f_ac0, m_ac0, f_cd0, (f_ac1 - f_ac0) / dt, (f_cd1 - f_cd0) / dt,
                               self._k_dev.copy(), self._c_dev.copy(), outs, n_sub)


    # ------------------------------------------------------------------ outputs
    def _kinetic_energy(self, y, fr, ev):
        """The model's kinetic energy relative to the rotating Earth (Gauss points): 1/2 int m |v_f + v_1|^2 dx
        - int m f' v_f,x dx + the torsion's 1/2 t'^T J t', with v_f = c v_o + w x rho the frame's velocity at a
        point, v_1 = Psi q' the first-order elastic velocity and f' the foreshortening rate. That is the exact
        1/2 int m |v|^2 without the terms the equations of motion neglect with the foreshortening inertia
        (-f' v_1,x + f'^2 / 2, O(q q'^2)); the cross term with the frame velocity is kept (first order in q',
        it is the frame's share of the momentum balance that gives the AC force)."""
        nq, m = self.nq, self.mpl_kgpm
        g = ev['gauss'][:2, 3:] if 'gauss' in ev else y.reshape(2, nq) @ self._gauss_map[:, 3:]
        v_g = g[1].reshape(-1, 3) + fr.v_oc
        v_fx = fr.v_oc[0]
        if fr.rotating:     # w x rho (the foreshortening's part, O(w q^2), neglected)
            w_rho = (g[0].reshape(-1, 3) + self._xg_pts) @ fr.om_t
            v_g += w_rho
            v_fx = v_fx + w_rho[:, 0]
        e2 = np.vecdot(v_g, v_g)
        if self.second_order:
            e2 -= 2.0 * v_fx * self._foreshortening(self._sg_flat, y, rate=True)
        kin = 0.5 * m * float(self._wg @ e2)
        qd_t = y[nq:][self._it]
        return kin + float(qd_t @ self._half_torsion_mass @ qd_t)

    def axial_force_at_points(self, ev: dict, fr: Any) -> np.ndarray:
        """The model's axial force N(x_k) [N] at the interpolation points (the load-based N of the geometric
        stiffness): F_J,x + int_x^L p_x ds, p_x = the distributed loads' x component per length (drag, weight,
        Coriolis) minus the frame inertia m (C a_o + beta x)_x; trapezoid rule on the equally spaced points."""
        p_x = ev['fc'][:, 0] / self.point_weights_m - self.mpl_kgpm * (fr.alpha[0] + fr.beta[0] * self._x_p)
        seg = self._half_dx * (p_x[1:] + p_x[:-1])
        out = np.empty(self.n_points)
        out[-1] = 0.0
        out[-2::-1] = seg[::-1].cumsum()
        out += float(ev['f_jc'][0])
        return out

    def _outputs_from(self, y, fr, ev, f_ac):
        nq = self.nq
        q, qd = y[:nq], y[nq:]
        gap = ev['gap']
        if gap is None:
            gap = fr.r_cd - (fr.r_o + ev['rho_l'] @ fr.c)
        strain = q @ self._half_stiffness @ q + 0.5 * self.joint_stiffness_Npm * float(gap @ gap)
        # dissipation: structural q'^T D q' (bending blocks on the actual modes), the joint damper c |v_CD - v_tip|^2
        # and minus the drag's power on the points' ground velocities
        damp = float(qd @ self._damping_const @ qd)
        if 'D_b' in ev:
            qb = qd[self._ib].reshape(2, -1)
            damp += float((qb @ ev['D_b']).ravel() @ qb.ravel())
        gap_rate = ev['gap_rate']
        if gap_rate is not None:            # (a dead tip force has no joint damper)
            damp += self.joint_damping_Nspm * float(gap_rate @ gap_rate)
        drag = -float(ev['f_drag'].ravel() @ ev['v_c'].ravel())
        rho = ev['rho']
        f_j = ev['F_J']
        tip_v, tip_w, tip_u, tip_t = (self._tip_map @ q).tolist()
        return CableOutputs(points_ecef_m=fr.r_o + rho @ fr.c, tension_aircraft_N=float(fr.c[0] @ f_ac),
                            tension_device_N=math.sqrt(float(f_j @ f_j)), strain_energy_J=float(strain),
                            kinetic_energy_J=self._kinetic_energy(y, fr, ev), elastic_coordinates=q.copy(),
                            tip_deflection_xy_m=tip_v, tip_deflection_xz_m=tip_w, tip_lengthening_m=tip_u,
                            tip_torsion_rad=tip_t, drag_dissipation_W=drag, damping_dissipation_W=damp,
                            min_axial_force_N=float(self.axial_force_at_points(ev, fr).min()),
                            max_deflection_m=math.sqrt(float((rho[:, 1] ** 2 + rho[:, 2] ** 2).max())))

    def outputs(self, ends: CableEnds, env: Any = None) -> CableOutputs:
        """Outputs for the current state; ``env`` defaults to the environment of the last step/derivative
        (the AC tension comes from the momentum balance, which needs the loads)."""
        self._check_ends(ends)
        fr = self._frame(ends)
        y = self._y
        kin = self._state_kinematics()
        if env is not None:
            ea = self._env(env, fr.r_o + kin.rho @ fr.c)
        elif self._last_env is not None:
            ea = self._last_env
        else:
            raise ConfigError('modal_beam.outputs needs env before the first step/derivative')
        ev = self._evaluate(y, fr, ea, kin=kin)
        f_ac, _, _ = self._end_forces(y, fr, ev, moment=False)
        return self._outputs_from(y, fr, ev, f_ac)

    # ------------------------------------------------------------------ analysis helpers (tests, docs)
    def modal_matrices(self, tip_tension_N: float = 0.0, tip_mass_kg: float = 0.0) -> tuple:
        """(M, K) of the beam alone for linear analysis: K_el plus, in second order, the geometric stiffness of
        a dead tip tension along x_c; ``tip_mass_kg`` adds a point mass rigidly at the tip (translations)."""
        mm = self.mass_matrix + tip_mass_kg * self._psi_tip.T @ self._psi_tip
        kk = self.stiffness_matrix.copy()
        if self.second_order and tip_tension_N:
            g = tip_tension_N * self._s_l / self.length_m
            kk[self._iv, self._iv] += g
            kk[self._iw, self._iw] += g
        return mm, kk

    def joint_system_matrices(self, tip_mass_kg: float) -> tuple:
        """(M, K, D) of beam + joint + a free point mass (3 translations in cable axes, appended to q)."""
        k, c = self.joint_stiffness_Npm, self.joint_damping_Nspm
        pt = self._psi_tip
        mm = scipy.linalg.block_diag(self.mass_matrix, tip_mass_kg * np.eye(3))
        kj = np.block([[pt.T @ pt, -pt.T], [-pt, np.eye(3)]])
        kk = scipy.linalg.block_diag(self.stiffness_matrix, np.zeros((3, 3))) + k * kj
        dd = scipy.linalg.block_diag(self.damping_matrix, np.zeros((3, 3))) + c * kj
        return mm, kk, dd
