"""Validity monitors and the cable's running energy balance (pure Python, no ROS, no I/O).

A run that goes wrong must say so (docs/verification.md, "Validity monitors"). Every runner calls the same
classes with the same per-step outputs, so every mode warns the same way:

* :class:`VehicleMonitor` on a vehicle's ``iac_core.dynamics.VehicleOutputs`` at t_k: load factor beyond the
  vehicle's structural limit (``validity.load_factor_max`` of its data file), Mach or angle of attack beyond the
  aerodynamic table's range, angle of attack past stall (the alpha of maximum |CL| of the table at the current
  Mach), the vehicle below the ground;
* :class:`CableMonitor` on the cable's ``iac_core.cable.CableOutputs`` at t_k: compression
  (``min_axial_force_N`` below ``-COMPRESSION_TOL`` x the cable's weight), bending beyond the linear beam's validity
  (``max_deflection_m / L`` above ``modal_beam.MAX_DEFLECTION_RATIO``), stress beyond the material's strength
  (end tension / metallic area above ``CableParams.tensile_strength_Pa``), a cable point below the ground, and the
  running energy balance (:class:`EnergyBalance`) beyond ``ENERGY_RESIDUAL_MAX``.

A warning is reported once, at the first step it occurs (``check`` returns it); the monitor keeps its count of steps
and its worst value, and ``warnings()`` gives the list for the end of the run (``summary.json``'s ``warnings``).
Non-finite or exploding states are errors already (``StateError``), not warnings.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any, Iterable

import numpy as np

from .config import USSA76_MIN_ALT_M
from .constants import EGM96_GM_M3PS2, WGS84_A_M, WGS84_B_M

__all__ = ['MonitorWarning', 'WarningTracker', 'VehicleMonitor', 'CableMonitor', 'EnergyBalance', 'stall_alpha_table',
           'cable_potential_J', 'attachment_velocity', 'GROUND_ALT_M', 'COMPRESSION_TOL', 'ENERGY_RESIDUAL_MAX',
           'ENERGY_MIN_THROUGHPUT_J', 'WARNING_KINDS', 'energy_summary', 'merge_warnings',
           'vehicle_monitor', 'cable_monitor', 'FIRST', 'FINAL', 'status_entries', 'collect_warnings']

GROUND_ALT_M = USSA76_MIN_ALT_M      # the scenarios' ground: the WGS84 ellipsoid (flat Earth: the origin's plane)
# Compression: a cable carries no compression; the models' axial force is load-based (modal beam: joint force plus
# the integrated distributed loads) and dips below zero by round-off and by the ~1e-3 of the weight that the
# trapezoid sum of the loads misses. Beyond 1 % of the cable's weight m g the cable is in compression.
COMPRESSION_TOL = 0.01
# Energy balance: |W_in - dE - W_drag - W_damp| beyond this fraction of the energy throughput (the integral of
# |P_in| + P_drag + P_damp) means the coupling created or lost energy (docs/verification.md: healthy study 1 / 2
# runs stay below 1e-3 of it, the broken ones reach O(1)).
ENERGY_RESIDUAL_MAX = 0.01
# The ratio is not judged before the throughput reaches this (the first step of a run exchanges a few J: its ratio
# is the rounding of a start, not a balance).
ENERGY_MIN_THROUGHPUT_J = 1.0e4

#: kind -> (unit, what it means) of every warning (docs/verification.md, "Validity monitors")
WARNING_KINDS = {
    'load_factor': ('g', '|aerodynamic + thrust + interface force| / (m g0) beyond the structural limit'),
    'mach_range': ('-', 'Mach outside the aerodynamic table (coefficients clamped)'),
    'alpha_range': ('deg', 'angle of attack outside the aerodynamic table (coefficients clamped)'),
    'stall': ('deg', 'angle of attack past the alpha of maximum lift of the table at this Mach'),
    'below_ground': ('m', 'height above the ground below zero'),
    'cable_compression': ('N', 'most compressive axial force beyond the tolerance'),
    'cable_bending': ('-', 'max deflection / length beyond the linear beam\'s validity'),
    'cable_stress': ('Pa', 'end tension / metallic area beyond the tensile strength'),
    'cable_below_ground': ('m', 'lowest cable point below the ground'),
    'energy_residual': ('-', '|W_in - dE - W_drag - W_damp| / energy throughput beyond the threshold'),
}


@dataclass
class MonitorWarning:
    """One kind of warning of one source (vehicle or cable) over a run."""
    kind: str
    source: str
    first_step: int
    first_t_s: float
    first_value: float
    worst: float
    limit: float
    unit: str
    count: int = 1
    message: str = ''

    def as_dict(self) -> dict:
        f = (lambda x: float(x) if math.isfinite(x) else None)
        return {'kind': self.kind, 'source': self.source, 'first_step': int(self.first_step),
                'first_t_s': float(self.first_t_s), 'first_value': f(self.first_value), 'worst': f(self.worst),
                'limit': f(self.limit), 'unit': self.unit, 'count': int(self.count), 'message': self.message}

    @classmethod
    def from_dict(cls, d: dict) -> 'MonitorWarning':
        nan = (lambda x: math.nan if x is None else float(x))
        return cls(str(d['kind']), str(d['source']), int(d['first_step']), float(d['first_t_s']),
                   nan(d.get('first_value')), nan(d.get('worst')), nan(d.get('limit')), str(d.get('unit', '')),
                   int(d.get('count', 1)), str(d.get('message', '')))


class WarningTracker:
    """First occurrence, count and worst value per (kind, source). ``worse``: 'max' (a larger value is worse) or
    'min'."""

    def __init__(self) -> None:
        self._w: dict[tuple[str, str], MonitorWarning] = {}

    def record(self, kind: str, source: str, k: int, t_s: float, value: float, limit: float, worse: str = 'max',
               text: str = '') -> MonitorWarning | None:
        key = (kind, source)
        w = self._w.get(key)
        if w is not None:
            w.count += 1
            if (value > w.worst) if worse == 'max' else (value < w.worst):
                w.worst = value
            return None
        unit = WARNING_KINDS[kind][0]
        msg = (f'{source}: {kind} at step {k} (t = {t_s:.3f} s): {value:.6g} {unit}, limit {limit:.6g} {unit}'
               + (f' ({text})' if text else ''))
        w = MonitorWarning(kind, source, k, t_s, value, value, limit, unit, 1, msg)
        self._w[key] = w
        return w

    def warnings(self) -> list[MonitorWarning]:
        return sorted(self._w.values(), key=lambda w: (w.first_step, w.source, w.kind))


# ----------------------------------------------------------------------------------------------- vehicles
def stall_alpha_table(aero: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(mach nodes, alpha of maximum CL, alpha of minimum CL) [rad] of an ``AeroTable``, per Mach node: the first
    table alpha at which CL reaches its largest (smallest) value over the table's alpha range -- the model's stall
    (its CL is held at CL_max beyond it: ``vehicles.linear_polar_table``). None for constant aerodynamics."""
    cl = getattr(aero, 'CL', None)
    if not isinstance(cl, np.ndarray) or cl.ndim != 2:
        return None
    a = np.asarray(aero.alpha_rad, dtype=float)
    tol = 1e-12 * max(1.0, float(np.max(np.abs(cl))))
    hi = np.array([a[int(np.argmax(cl[:, j] >= cl[:, j].max() - tol))] for j in range(cl.shape[1])])
    lo = np.array([a[cl.shape[0] - 1 - int(np.argmax(cl[::-1, j] <= cl[:, j].min() + tol))]
                   for j in range(cl.shape[1])])
    return np.asarray(aero.mach, dtype=float), hi, lo


class VehicleMonitor:
    """The validity monitors of one vehicle (see the module docstring). ``model``: an ``iac_core`` VehicleModel;
    ``tracker``: shared with other monitors of the same participant (optional)."""

    def __init__(self, name: str, model: Any, tracker: WarningTracker | None = None,
                 ground_alt_m: float = GROUND_ALT_M):
        self.name = name
        self.model = model
        self.tracker = tracker if tracker is not None else WarningTracker()
        self.ground_alt_m = float(ground_alt_m)
        self.n_max = getattr(model, 'load_factor_max', None)
        aero = getattr(model, 'aero', None)
        self.alpha_range = None
        self.mach_range = None
        self.stall = None
        if aero is not None and hasattr(aero, 'alpha_rad') and hasattr(aero, 'mach'):
            self.alpha_range = (float(aero.alpha_rad[0]), float(aero.alpha_rad[-1]))
            self.mach_range = (float(aero.mach[0]), float(aero.mach[-1]))
            self.stall = stall_alpha_table(aero)

    def stall_limits_rad(self, mach: float) -> tuple[float, float] | None:
        """(negative, positive) stall alpha at ``mach`` (linear in Mach between the table nodes, held outside)."""
        if self.stall is None:
            return None
        m, hi, lo = self.stall
        return float(np.interp(mach, m, lo)), float(np.interp(mach, m, hi))

    def check(self, k: int, t_s: float, o: Any) -> list[MonitorWarning]:
        """New warnings at step k from the vehicle outputs ``o`` (fields of ``VehicleOutputs``)."""
        new: list[MonitorWarning | None] = []
        rec = self.tracker.record
        n = float(getattr(o, 'load_factor_total', math.nan))
        if self.n_max is not None and n > self.n_max:
            new.append(rec('load_factor', self.name, k, t_s, n, self.n_max))
        mach = float(getattr(o, 'mach', math.nan))
        if self.mach_range is not None and math.isfinite(mach):
            lo, hi = self.mach_range
            if mach > hi:
                new.append(rec('mach_range', self.name, k, t_s, mach, hi, text='above the table'))
            elif mach < lo:
                new.append(rec('mach_range', self.name, k, t_s, mach, lo, 'min', text='below the table'))
        alpha = float(getattr(o, 'alpha_rad', math.nan))
        if self.alpha_range is not None and math.isfinite(alpha):
            lo, hi = self.alpha_range
            if alpha > hi:
                new.append(rec('alpha_range', self.name, k, t_s, math.degrees(alpha), math.degrees(hi),
                               text='above the table'))
            elif alpha < lo:
                new.append(rec('alpha_range', self.name, k, t_s, math.degrees(alpha), math.degrees(lo), 'min',
                               text='below the table'))
            st = self.stall_limits_rad(mach) if math.isfinite(mach) else None
            if st is not None:
                s_lo, s_hi = st
                if s_hi < hi and alpha > s_hi:
                    new.append(rec('stall', self.name, k, t_s, math.degrees(alpha), math.degrees(s_hi),
                                   text=f'at Mach {mach:.3f}'))
                elif s_lo > lo and alpha < s_lo:
                    new.append(rec('stall', self.name, k, t_s, math.degrees(alpha), math.degrees(s_lo), 'min',
                                   text=f'negative stall at Mach {mach:.3f}'))
        alt = float(getattr(o, 'alt_geodetic_m', math.nan))
        if alt < self.ground_alt_m:
            new.append(rec('below_ground', self.name, k, t_s, alt - self.ground_alt_m, 0.0, 'min'))
        return [w for w in new if w is not None]

    def warnings(self) -> list[MonitorWarning]:
        return [w for w in self.tracker.warnings() if w.source == self.name]


# ----------------------------------------------------------------------------------------------- cable
def cable_potential_J(points_ecef_m: Any, mass_kg: float, omega_radps: float) -> np.ndarray:
    """Gravitational + centrifugal potential energy [J] of the cable's mass, distributed uniformly over its points
    with trapezoid weights (half a segment at each end): U = sum w_i m (-GM/|r_i| - omega^2 (x^2+y^2)/2).
    Points: (3N,) for one time (-> float) or (K, 3N) for K times (-> (K,)). Central gravity (EGM96 GM): the J2
    part changes the potential difference over the cable's few hundred metres of motion by ~1e-3 relative, below the
    other terms."""
    P = np.asarray(points_ecef_m, dtype=float)
    single = P.ndim == 1
    if single:
        P = P.reshape(1, -1)
    n = P.shape[1] // 3
    if n < 1:
        out = np.zeros(P.shape[0])
        return out[0] if single else out
    P = P.reshape(P.shape[0], n, 3)
    w = np.full(n, 1.0 / max(n - 1, 1))
    if n > 1:
        w[0] = w[-1] = 0.5 / (n - 1)
    else:
        w[:] = 1.0
    r = np.linalg.norm(P, axis=2)
    u = -EGM96_GM_M3PS2 / r - 0.5 * omega_radps ** 2 * (P[..., 0] ** 2 + P[..., 1] ** 2)
    out = mass_kg * (u @ w)
    return out[0] if single else out


def attachment_velocity(v_ac_ecef_mps: Any, dcm_body_from_ecef: Any, omega_body_radps: Any,
                        offset_body_m: Any) -> np.ndarray:
    """Velocity of the AC attachment point: v_ac + C_be^T (omega_b x r_att_b)."""
    off = np.asarray(offset_body_m, dtype=float)
    v = np.asarray(v_ac_ecef_mps, dtype=float)
    if not np.any(off != 0.0):
        return v
    c = np.asarray(dcm_body_from_ecef, dtype=float).reshape(3, 3)
    return v + c.T @ np.cross(np.asarray(omega_body_radps, dtype=float), off)


@dataclass
class EnergyBalance:
    """The cable's running energy balance (trapezoid in time over the macro steps):

    ``residual(t) = W_in(t) - dE(t) - W_drag(t) - W_damp(t)``, W_in = int P_in, P_in = -(F_ac . v_att + F_cd . v_cd)
    the power the vehicles put into the cable (F the cable's forces on them), E = T + V + U (kinetic, strain incl.
    the joint spring, gravitational + centrifugal potential), W_drag, W_damp the integrated drag and damping
    dissipation the model reports. Scale: the throughput ``S(t) = int (|P_in| + P_drag + P_damp) dt`` -- the energy
    that flowed through the cable; a residual of 1 % of it is 1 % of what the balance moves (W_in alone can be ~0
    over a steady tow while drag and input are each ~0.4 MW, and max |W_in| would then hide nothing or everything)."""
    t_s: list = field(default_factory=list)
    w_in_J: list = field(default_factory=list)
    delta_e_J: list = field(default_factory=list)
    w_drag_J: list = field(default_factory=list)
    w_damp_J: list = field(default_factory=list)
    throughput_J: list = field(default_factory=list)
    _last: tuple | None = None
    _e0: float = math.nan
    complete: bool = True           # every step reported its drag and damping dissipation (else: not judged)

    def add(self, t_s: float, p_in_W: float, energy_J: float, drag_W: float, damp_W: float) -> float:
        """Append the values at t_s; returns the current relative residual |residual| / throughput (NaN while the
        throughput is below ENERGY_MIN_THROUGHPUT_J)."""
        if not (math.isfinite(drag_W) and math.isfinite(damp_W)):
            # NaN: the model does not report its dissipation; the balance cannot close and is not judged (reading
            # NaN as 0 would call the drag power a coupling error); the integrals go on without it
            self.complete = False
        drag_W = float(drag_W) if math.isfinite(drag_W) else 0.0
        damp_W = float(damp_W) if math.isfinite(damp_W) else 0.0
        if self._last is None:
            self._e0 = float(energy_J)
            vals = (0.0, 0.0, 0.0, 0.0)
        else:
            t0, p0, d0, c0 = self._last
            h = t_s - t0
            vals = (self.w_in_J[-1] + 0.5 * h * (p0 + p_in_W), self.w_drag_J[-1] + 0.5 * h * (d0 + drag_W),
                    self.w_damp_J[-1] + 0.5 * h * (c0 + damp_W),
                    self.throughput_J[-1] + 0.5 * h * (abs(p0) + abs(p_in_W) + d0 + drag_W + c0 + damp_W))
        self._last = (t_s, p_in_W, drag_W, damp_W)
        self.t_s.append(float(t_s))
        self.w_in_J.append(vals[0])
        self.w_drag_J.append(vals[1])
        self.w_damp_J.append(vals[2])
        self.throughput_J.append(vals[3])
        self.delta_e_J.append(float(energy_J) - self._e0)
        return self.relative()

    @property
    def residual_J(self) -> float:
        return self.w_in_J[-1] - self.delta_e_J[-1] - self.w_drag_J[-1] - self.w_damp_J[-1] if self.t_s else 0.0

    def relative(self) -> float:
        if not self.complete or not self.t_s or self.throughput_J[-1] < ENERGY_MIN_THROUGHPUT_J:
            return math.nan
        return abs(self.residual_J) / self.throughput_J[-1]

    def series(self) -> dict:
        a: dict[str, Any] = {k: np.asarray(getattr(self, k), dtype=float)
                             for k in ('t_s', 'w_in_J', 'delta_e_J', 'w_drag_J', 'w_damp_J', 'throughput_J')}
        a['residual_J'] = a['w_in_J'] - a['delta_e_J'] - a['w_drag_J'] - a['w_damp_J']
        a['complete'] = self.complete       # False: some step had no dissipation (the ratio is not judged)
        return a


def energy_summary(s: dict) -> dict:
    """Key figures of an :meth:`EnergyBalance.series` (the ``energy_residual`` block of summary.json)."""
    res, thr = s['residual_J'], s['throughput_J']
    complete = bool(s.get('complete', True))
    ok = (thr >= ENERGY_MIN_THROUGHPUT_J) & complete
    rel = np.where(ok, np.abs(res) / np.where(ok, thr, 1.0), 0.0)
    i = int(np.argmax(rel)) if rel.size else 0
    return {'balance': 'residual = W_in - dE - W_drag - W_damp (dE incl. gravitational + centrifugal potential)',
            'scale': 'throughput = int (|P_in| + P_drag + P_damp) dt',
            'final_residual_J': float(res[-1]), 'max_abs_residual_J': float(np.max(np.abs(res))),
            'final_work_in_J': float(s['w_in_J'][-1]), 'final_delta_energy_J': float(s['delta_e_J'][-1]),
            'final_drag_work_J': float(s['w_drag_J'][-1]), 'final_damping_work_J': float(s['w_damp_J'][-1]),
            'final_throughput_J': float(thr[-1]),
            'final_relative_residual': (float(abs(res[-1]) / thr[-1]) if complete and thr[-1] >= ENERGY_MIN_THROUGHPUT_J
                                        else None),
            'max_relative_residual': float(rel[i]) if rel.size and complete else None,
            'max_relative_residual_t_s': float(s['t_s'][i]) if rel.size and complete else None,
            'dissipation_reported': complete,
            'threshold': ENERGY_RESIDUAL_MAX}


class CableMonitor:
    """The cable's validity monitors and its running energy balance (see the module docstring).

    ``params``: the resolved ``CableParams``; ``deflection_limit``: max_deflection_m / L validity limit of the model
    (``modal_beam.MAX_DEFLECTION_RATIO``; None: the model reports no deflection validity); ``min_height``: a function
    (N, 3) ECEF points -> the lowest height above the ground datum (the environment's geodetic or flat-Earth height;
    it may return any value >= the ground when no point is below it, see :func:`cable_monitor`)."""

    def __init__(self, name: str, params: Any, min_height: Any, deflection_limit: float | None = None,
                 omega_radps: float = 0.0, g0_mps2: float = 9.80665, tracker: WarningTracker | None = None,
                 ground_alt_m: float = GROUND_ALT_M):
        self.name = name
        self.params = params
        self.min_height = min_height
        self.deflection_limit = deflection_limit
        self.omega = float(omega_radps)
        self.tracker = tracker if tracker is not None else WarningTracker()
        self.ground_alt_m = float(ground_alt_m)
        self.compression_tol_N = COMPRESSION_TOL * params.mass_kg * g0_mps2
        self.strength_Pa = float(getattr(params, 'tensile_strength_Pa', math.nan))
        self.energy = EnergyBalance()
        self.potential_J = math.nan     # U of the outputs of the last check with forces (published with the state)

    def check(self, k: int, t_s: float, o: Any, force_on_aircraft_ecef_N: Any = None,
              force_on_device_ecef_N: Any = None, v_att_ecef_mps: Any = None,
              v_cd_ecef_mps: Any = None) -> list[MonitorWarning]:
        """New warnings at step k from the cable outputs ``o`` (fields of ``CableOutputs``) and, for the energy
        balance, the end forces on the vehicles and the end velocities at t_k (omitted: no energy balance)."""
        new: list[MonitorWarning | None] = []
        rec = self.tracker.record
        nmin = float(getattr(o, 'min_axial_force_N', math.nan))
        if nmin < -self.compression_tol_N:
            new.append(rec('cable_compression', self.name, k, t_s, nmin, -self.compression_tol_N, 'min'))
        dmax = float(getattr(o, 'max_deflection_m', math.nan))
        if self.deflection_limit is not None and math.isfinite(dmax):
            ratio = dmax / self.params.length_m
            if ratio > self.deflection_limit:
                new.append(rec('cable_bending', self.name, k, t_s, ratio, self.deflection_limit,
                               text=f'max deflection {dmax:.3g} m of {self.params.length_m:g} m'))
        tmax = max(float(getattr(o, 'tension_aircraft_N', math.nan)), float(getattr(o, 'tension_device_N', math.nan)))
        if math.isfinite(self.strength_Pa) and math.isfinite(tmax):
            stress = tmax / self.params.area_m2
            if stress > self.strength_Pa:
                new.append(rec('cable_stress', self.name, k, t_s, stress, self.strength_Pa,
                               text=f'tension {tmax:.4g} N on {self.params.area_m2:.4g} m^2'))
        pts = np.asarray(getattr(o, 'points_ecef_m', np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        if pts.shape[0]:
            alt = float(self.min_height(pts))
            if alt < self.ground_alt_m:
                new.append(rec('cable_below_ground', self.name, k, t_s, alt - self.ground_alt_m, 0.0, 'min'))
        if force_on_aircraft_ecef_N is not None:
            p_in = -(float(np.dot(force_on_aircraft_ecef_N, v_att_ecef_mps))
                     + float(np.dot(force_on_device_ecef_N, v_cd_ecef_mps)))
            self.potential_J = float(cable_potential_J(pts.reshape(-1), self.params.mass_kg, self.omega))
            e = float(o.kinetic_energy_J) + float(o.strain_energy_J) + self.potential_J
            rel = self.energy.add(t_s, p_in, e, float(getattr(o, 'drag_dissipation_W', math.nan)),
                                  float(getattr(o, 'damping_dissipation_W', math.nan)))
            if rel > ENERGY_RESIDUAL_MAX:
                new.append(rec('energy_residual', self.name, k, t_s, rel, ENERGY_RESIDUAL_MAX,
                               text=f'residual {self.energy.residual_J:.4g} J of {self.energy.throughput_J[-1]:.4g} '
                                    'J throughput'))
        return [w for w in new if w is not None]

    def warnings(self) -> list[MonitorWarning]:
        return [w for w in self.tracker.warnings() if w.source == self.name]


def merge_warnings(groups: Iterable[Iterable[MonitorWarning]]) -> list[MonitorWarning]:
    """One list of every source's warnings, sorted by first step."""
    out = [w for g in groups for w in g]
    return sorted(out, key=lambda w: (w.first_step, w.source, w.kind))


def vehicle_monitor(name: str, model: Any, tracker: WarningTracker | None = None) -> VehicleMonitor | None:
    """The monitor every runner uses for a vehicle (None for a prescribed vehicle: no model)."""
    return None if model is None else VehicleMonitor(name, model, tracker)


def cable_monitor(name: str, kind: str, params: Any, env: Any, tracker: WarningTracker | None = None) -> CableMonitor:
    """The monitor every runner uses for a cable of model ``kind`` in the environment ``env`` (its heights and
    Earth rate)."""
    deflection_limit = None
    if str(kind) == 'modal_beam':
        from .cable.modal_beam import MAX_DEFLECTION_RATIO
        deflection_limit = MAX_DEFLECTION_RATIO

    round_earth = getattr(env, 'flat_earth_origin', None) is None
    inv_a2, inv_b2 = 1.0 / WGS84_A_M ** 2, 1.0 / WGS84_B_M ** 2

    def min_height(pts: np.ndarray) -> float:
        # the ground is the WGS84 ellipsoid: a point is above it exactly when (x^2 + y^2)/a^2 + z^2/b^2 >= 1 (the
        # ray from the centre meets the surface once), a test 30x cheaper than the geodetic height, computed only
        # when some point is inside
        if round_earth and GROUND_ALT_M == 0.0:
            q = (pts[:, 0] ** 2 + pts[:, 1] ** 2) * inv_a2 + pts[:, 2] ** 2 * inv_b2
            if float(np.min(q)) >= 1.0:
                return 0.0
        return float(np.min(np.asarray(env.local_frame(pts)[2], dtype=float)))
    omega = float(env.omega_ecef_radps[2]) if getattr(env, 'earth_rotation', True) else 0.0
    return CableMonitor(name, params, min_height, deflection_limit, omega, tracker=tracker)


# ----------------------------------------------------------------------------------------------- status encoding
# Each warning travels as one diagnostic_msgs/DiagnosticStatus (level WARN, ``name`` the source, ``message`` the
# one-line text) with the KeyValues ``step`` (the step it is published at), ``phase`` (FIRST: the step it first
# occurred; FINAL: the end-of-run count and worst value) and ``warning`` (the warning as JSON: kind, source, first
# step/time, first and worst value, limit, unit, count). The participants publish it on /<vehicle>/status and
# /<cable>/status, the monolithic bag writer writes the same; run_sim / the analysis collect it from the bag.

FIRST = 'first'
FINAL = 'final'


def status_entries(k: int, warnings: Iterable[MonitorWarning], phase: str) -> list[dict]:
    """DiagnosticStatus fields (level 'warn', name, message, values [(key, value)]) of ``warnings`` at step k."""
    out = []
    for w in warnings:
        text = w.message if phase == FIRST else (f'{w.source}: {w.kind}: {w.count} steps from step {w.first_step}, '
                                                 f'worst {w.worst:.6g} {w.unit} (limit {w.limit:.6g} {w.unit})')
        out.append({'level': 'warn', 'name': w.source, 'message': text[:500],
                    'values': [('step', str(int(k))), ('phase', phase), ('warning', json.dumps(w.as_dict()))]})
    return out


def collect_warnings(arrays: Iterable[Any]) -> list[dict]:
    """The warnings of a run from its status messages (DiagnosticArray objects, rclpy or rosbags): per (kind,
    source) the final summary if recorded, else the first occurrence (count then unknown: -1). Sorted by first
    step."""
    got: dict[tuple[str, str], tuple[str, dict]] = {}
    for arr in arrays:
        for st in getattr(arr, 'status', ()):
            kv = {v.key: v.value for v in st.values}
            if 'warning' not in kv:
                continue
            try:
                d = json.loads(kv['warning'])
            except ValueError:
                continue
            phase = kv.get('phase', FIRST)
            key = (str(d.get('kind')), str(d.get('source')))
            if phase == FINAL:
                got[key] = (phase, d)
            elif key not in got:
                got[key] = (phase, dict(d, count=-1, worst=None))
    return sorted((d for _, d in got.values()), key=lambda d: (d['first_step'], d['source'], d['kind']))
