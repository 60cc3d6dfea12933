"""Checks of an assembled scenario before step 0 (pure functions; called by ``iac_core.assembly.assemble``).

* **Ground**: a vehicle or any cable interpolation point below the ground at t = 0 is a scenario error.
* **Macro step against the coupled system's stability limits** (docs/verification.md, "Stability limit of the
  macro step"; each limit is refused with its name and the largest admissible macro step -- the lock-step exchange
  cannot be sub-stepped by one participant alone, so refusing is the honest choice for every exchange limit):

  - modal beam: the ball joint is exchanged explicitly once per macro step (the CD integrates the joint impedance
    while the beam follows the CD's extrapolated path), bounded only while sqrt(k / m_CD) dt <=
    ``modal_beam.COUPLING_NUMBER`` (0.5; measured: 0.47 bounded, 0.86 grew; docs/cable.md "Modal beam / Coupling");
  - lumped mass: the CD's axial frequency on the cable, sqrt(EA / (L m_CD)) dt <= ``LUMPED_COUPLING_NUMBER``
    (measured: independent of the number of segments); with the 'instantaneous' coupling also its own
    ``max_macro_step_s`` (max_coupling_number / omega_node);
  - rigid: the penalty joint's force is linear in the CD state and integrated implicitly by the CD
    (``coupling.ImpedanceForce``), yet the coupled tow diverges once w_c dt exceeds ~2 (measured):
    w_c dt <= ``RIGID_COUPLING_NUMBER``;
  - the cables' own highest modes are resolved by their internal sub-steps (chosen from the highest eigenvalue per
    macro step): not a limit of the macro step;
  - each vehicle's RK4 on the 3-DOF point mass: its aerodynamic damping rate lambda at the initial state
    (:func:`vehicle_rate_radps`: speed and, for the aircraft, flight path; no short period: the attitude is
    commanded), RK4 is stable for dt |lambda| <= ``RK4_LIMIT``. (The rate changes with the flight: a dive into
    dense air raises it; the run's validity monitors flag what the flight reaches.)
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ScenarioError

__all__ = ['RK4_LIMIT', 'STEP_TOL', 'LUMPED_COUPLING_NUMBER', 'RIGID_COUPLING_NUMBER',
           'StabilityLimit', 'stability_limits', 'check_macro_step',
           'check_ground', 'vehicle_rate_radps']

# RK4's stability region reaches 2.785 on the negative real axis and 2.828 on the imaginary axis; 2.0 keeps a
# margin for the complex eigenvalues in between (the same bound as modal_beam.RK4_IMAG_LIMIT).
RK4_LIMIT = 2.0
# A macro step equal to a limit (the scenarios' 10 ms at the modal-beam joint rule) is admissible: relative
# round-off of the limit's arithmetic.
STEP_TOL = 1e-9
# The tow's exchange limits, measured (docs/verification.md, "Stability limit of the macro step"; study 1 40-100 s and
# study 2 30 s, `scripts/stability_sweep.py`): every model's coupled run diverges once the CD's axial oscillation on
# the cable is no longer resolved by the macro step, although each integrates its stiff part implicitly or
# sub-steps it (the reaction of the rest of the system arrives one step late).
# * lumped mass ('jacobian' coupling): bounded at 20 ms, diverged at 27.5 ms (study 1, 10 / 20 segments) and 30 ms
#   (study 2); 40 segments bounded at 20 ms: the limit does not move with the segment stiffness, it is the whole
#   cable's axial stiffness EA/L = 1.49e5 N/m on the 135 kg CD (33 rad/s: omega dt 0.66 bounded, 0.91 diverged).
#   0.5 keeps a 1.3x margin below the last bounded value: 15 ms.
# * rigid (penalty w_c = 50 rad/s): bounded at 30 ms (w_c dt 1.5), growing at 40 ms (2.0), diverged at 100 ms.
#   1.0 keeps a 1.5x margin: 20 ms.
LUMPED_COUPLING_NUMBER = 0.5
RIGID_COUPLING_NUMBER = 1.0
# Finite-difference step of the velocity Jacobian [m/s] (the accelerations are smooth on this scale: table
# interpolation in Mach is linear over 0.1 Mach ~ 30 m/s).
_FD_STEP_MPS = 1e-3
_FD_ALPHA_RAD = 1e-4       # lift slope: within one 1-deg table cell (the polar is linear in alpha there)


class StabilityLimit:
    """One limit of the macro step: ``name`` (what limits it), ``max_dt_s`` (inf: none), ``note`` (the rule)."""

    def __init__(self, name: str, max_dt_s: float, note: str, key: str = ''):
        self.name, self.max_dt_s, self.note, self.key = name, float(max_dt_s), note, key

    def __repr__(self) -> str:
        return f'StabilityLimit({self.name!r}, {self.max_dt_s:.6g} s)'


def vehicle_rate_radps(model: Any, x0: np.ndarray, command: Any, env: Any) -> float:
    """The aerodynamic damping rate [1/s] of a 3-DOF point mass at x0 (the vehicle alone, no cable force):

    * speed: lambda_V = -d(a . e_v)/dV along the air-relative velocity e_v (central difference; drag ~ V^2 gives
      2 D / (m V), at a clamped Mach rho V S CD / m);
    * flight path, for an aircraft (its attitude is commanded, so alpha follows the flight path): lambda_a =
      rho V S dCL/dalpha / (2 m) (the table's lift slope at the current alpha and Mach); a glider's alpha is commanded,
      its lift does not depend on the cross-flow velocity (only the lift's direction turns with the path).
    A Jacobian over all three velocity components is not used: at vertical flight the wind frame's bank reference
    (the vertical plane) is undefined and finite differences across it are not a rate."""
    from .dynamics import state_derivative, vehicle_outputs
    x0 = np.asarray(x0, dtype=float)
    es = env.sample(x0[:3])
    v_air = x0[3:] - np.asarray(es.wind_ecef_mps[0], dtype=float)
    speed = float(np.linalg.norm(v_air))
    if speed <= 0.0:
        return 0.0
    e_v = v_air / speed
    xp, xm = x0.copy(), x0.copy()
    xp[3:] += _FD_STEP_MPS * e_v
    xm[3:] -= _FD_STEP_MPS * e_v
    lam_v = -float((state_derivative(0.0, xp, model, command, env)[3:]
                    - state_derivative(0.0, xm, model, command, env)[3:]) @ e_v) / (2.0 * _FD_STEP_MPS)
    lam = abs(lam_v)
    if model.kind == 'aircraft':
        o = vehicle_outputs(0.0, x0, model, command, env)
        da = _FD_ALPHA_RAD
        cl = [model.aero.coefficients(o.alpha_rad + s * da, o.mach, o.beta_rad).CL for s in (1.0, -1.0)]
        cla = abs(cl[0] - cl[1]) / (2.0 * da)
        lam = max(lam, float(o.density_kgpm3) * speed * model.reference_area_m2 * cla / (2.0 * model.mass_kg))
    return lam


def stability_limits(assembly: Any) -> list[StabilityLimit]:
    """Every macro-step limit of an assembled scenario (see the module docstring)."""
    from .config import CableModelKind
    out: list[StabilityLimit] = []
    cmds = assembly.initial_commands()
    for name, v in assembly.vehicles.items():
        if v.model is None:
            continue
        lam = vehicle_rate_radps(v.model, v.placed(), cmds[name], assembly.environment)
        out.append(StabilityLimit(f'{name} RK4 on its aerodynamic damping rate (|lambda| = {lam:.4g} 1/s, '
                                  f'dt |lambda| <= {RK4_LIMIT:g})', RK4_LIMIT / lam if lam > 0 else math.inf,
                                  'vehicle', f'vehicles.{name}'))
    cab = assembly.cable
    if cab is not None:
        spec = assembly.scenario.cable
        m_cd = assembly.vehicles[assembly.cable_link[1]].model.mass_kg
        if spec.model == CableModelKind.MODAL_BEAM:
            from .cable.modal_beam import COUPLING_NUMBER
            k = float(cab.joint_stiffness_Npm)
            w = math.sqrt(k / m_cd)
            out.append(StabilityLimit(
                f'modal-beam ball-joint exchange sqrt(k/m_CD) dt <= {COUPLING_NUMBER:g} (k = {k:.6g} N/m, m_CD = '
                f'{m_cd:g} kg; or set cable.options.modal_beam.joint_stiffness_Npm to m_CD ({COUPLING_NUMBER:g}/dt)^2 '
                f'= {m_cd * (COUPLING_NUMBER / assembly.dt_s) ** 2:.6g})', COUPLING_NUMBER / w,
                'cable', 'cable.options.modal_beam.joint_stiffness_Npm'))
        elif spec.model == CableModelKind.LUMPED_MASS:
            dt_max = float(getattr(cab, 'max_macro_step_s', math.inf))
            if math.isfinite(dt_max):
                out.append(StabilityLimit(f'lumped-mass {cab.coupling} coupling exchange (max_coupling_number / '
                                          f'omega_node)', dt_max, 'cable', 'cable'))
            k = float(cab.params.ea_N / cab.params.length_m)
            w = math.sqrt(k / m_cd)
            out.append(StabilityLimit(
                f'lumped-mass axial exchange sqrt(EA/(L m_CD)) dt <= {LUMPED_COUPLING_NUMBER:g} (EA/L = {k:.6g} N/m, '
                f'm_CD = {m_cd:g} kg)', LUMPED_COUPLING_NUMBER / w, 'cable', 'cable'))
        elif spec.model == CableModelKind.RIGID:
            w = math.sqrt(float(cab.k_p_Npm) / m_cd)
            out.append(StabilityLimit(
                f'rigid-cable penalty exchange w_c dt <= {RIGID_COUPLING_NUMBER:g} (w_c = {w:.6g} rad/s; lower '
                f'cable.options.rigid.constraint_frequency_radps)', RIGID_COUPLING_NUMBER / w, 'cable',
                'cable.options.rigid.constraint_frequency_radps'))
    return out


def check_macro_step(assembly: Any) -> list[StabilityLimit]:
    """ScenarioError (one line: the limit's name and the largest admissible macro step) if the macro step exceeds
    any limit; returns the limits otherwise."""
    lims = stability_limits(assembly)
    dt = assembly.dt_s
    bad = [lim for lim in lims if dt > lim.max_dt_s * (1.0 + STEP_TOL)]
    if bad:
        worst = min(bad, key=lambda lim: lim.max_dt_s)
        allowed = min(lim.max_dt_s for lim in lims)
        raise ScenarioError(f'{assembly.scenario.source}: macro_step_s: {dt:g} s exceeds the stability limit of the '
                            f'{worst.name}: largest admissible macro step {allowed:.6g} s')
    return lims


def check_ground(assembly: Any, ground_alt_m: float | None = None) -> None:
    """ScenarioError if a vehicle or a cable point is below the ground at t = 0."""
    from .monitors import GROUND_ALT_M
    g0 = GROUND_ALT_M if ground_alt_m is None else float(ground_alt_m)
    env = assembly.environment
    src = assembly.scenario.source
    for name, v in assembly.vehicles.items():
        alt = float(env.local_frame(np.asarray(v.placed()[:3], dtype=float).reshape(1, 3))[2][0])
        if alt < g0:
            where = 'placed by the cable' if v.spec.initial is not None and str(v.spec.initial.kind) == 'cable' \
                else 'initial'
            raise ScenarioError(f'{src}: vehicles.{name}.initial: {name} starts {g0 - alt:.4g} m below the ground '
                                f'(height {alt:.6g} m, {where}); raise the scenario\'s altitudes')
    if assembly.cable is not None and assembly.ends0 is not None:
        pts = np.asarray(assembly.cable.interpolation_points_ecef(assembly.ends0), dtype=float).reshape(-1, 3)
        alts = np.asarray(env.local_frame(pts)[2], dtype=float)
        i = int(np.argmin(alts))
        if alts[i] < g0:
            raise ScenarioError(f'{src}: cable: cable point {i} of {pts.shape[0]} starts {g0 - alts[i]:.4g} m below '
                                f'the ground (height {alts[i]:.6g} m); raise the aircraft')
