"""Data-driven vehicle models: LV (SpaceLiner booster), AC (747-like towing aircraft), CD (capturing device).

``load_vehicle('lv'|'ac'|'cd'|path_to_yaml, overrides=None) -> VehicleModel``

Each vehicle is a YAML file in ``vehicles/data/``. Every number there is a node
``{value: ..., source: "..."}`` (published) or ``{value: ..., assumption: "..."}`` (chosen, with the
rationale); the loader refuses a number without one of the two (ConfigError naming the field).
``VehicleModel.provenance`` maps each dotted field name to its source/assumption text.

Vehicle types
-------------
* ``glider`` (LV, CD): command ``GliderCommand(alpha_rad, mu_rad, beta_rad)`` -- the aerodynamic
  angles are the inputs (seed paper sec. 3.1, 3.3); no thrust.
* ``aircraft`` (AC): command ``AircraftCommand(throttle, c_a, psi_rad, theta_rad)`` -- semi-3-DOF
  (seed paper sec. 3.2): body attitude heading Psi, pitch Theta, roll Phi = 0; alpha, beta follow from the
  attitude and the air-relative velocity. Thrust along body +x, ``T = c_s T_max``,
  ``T_max = T_ref (rho / rho_ref)^n`` (density lapse, see ac.yaml). Spoilers/speed brakes: the aerodynamic
  scaling factor ``c_a`` (>= 1; 1 = clean) multiplies the drag coefficient only, ``CD_eff = c_a CD``;
  CL is unchanged (the semi-3-DOF aircraft holds its pitch attitude, so any lift loss of the spoilers
  would be re-trimmed by pitch; modelling spoilers as a pure drag increment is the speed-brake use the paper
  describes: "to support the simultaneous descent of the aircraft").

Commands are small frozen dataclasses; a dict with the same keys is accepted anywhere a command is
(``vehicle.make_command``). Limits (ranges, optional rate limits) come from the data:
``validate_command`` raises ``CommandError`` for missing/unknown/non-finite fields;
``saturate_command(cmd) -> (cmd, saturated_fields)`` clamps to the ranges;
``rate_limit_command(prev, cmd, dt) -> (cmd, limited_fields)`` applies the rate limits.
"""
import math
import os
from dataclasses import dataclass, fields, replace

import numpy as np
import yaml

from ..aero import AeroTable, ConstantAero
from ..errors import CommandError, ConfigError

DATA_DIR = os.path.join(os.path.dirname(__file__), 'data')
VEHICLE_TYPES = ('glider', 'aircraft')


@dataclass(frozen=True)
class GliderCommand:
    """Aerodynamic angles of a glider (LV, CD) [rad]."""
    alpha_rad: float = 0.0
    mu_rad: float = 0.0
    beta_rad: float = 0.0


@dataclass(frozen=True)
class AircraftCommand:
    """Semi-3-DOF aircraft inputs: throttle c_s [-], aerodynamic (spoiler) scaling c_a [-], heading, pitch [rad]."""
    throttle: float = 0.0
    c_a: float = 1.0
    psi_rad: float = 0.0
    theta_rad: float = 0.0


COMMAND_TYPES = {'glider': GliderCommand, 'aircraft': AircraftCommand}


@dataclass(frozen=True)
class Propulsion:
    """T_max(rho) = T_ref (rho / rho_ref)^density_exponent; thrust T = throttle * T_max along body +x."""
    T_ref_N: float
    rho_ref_kgpm3: float
    density_exponent: float

    def max_thrust_N(self, density_kgpm3, mach=None):
        return self.T_ref_N * (density_kgpm3 / self.rho_ref_kgpm3) ** self.density_exponent


class VehicleModel:
    """A 3-DOF point-mass vehicle: mass, reference area, aerodynamics, propulsion, command limits."""

    def __init__(self, name, kind, mass_kg, reference_area_m2, aero, limits, rate_limits=None,
                 propulsion=None, provenance=None, description='', load_factor_max=None):
        if kind not in VEHICLE_TYPES:
            raise ConfigError(f'{name}.type must be one of {VEHICLE_TYPES}, got {kind!r}')
        for key, val in (('mass_kg', mass_kg), ('reference_area_m2', reference_area_m2)):
            if not (isinstance(val, (int, float, np.integer, np.floating)) and np.isfinite(val) and val > 0):
                raise ConfigError(f'{name}.{key} must be a finite number > 0, got {val!r}')
        if not hasattr(aero, 'coefficients'):
            raise ConfigError(f'{name}.aero must provide coefficients(alpha, mach, beta)')
        self.name = str(name)
        self.kind = kind
        self.mass_kg = float(mass_kg)
        self.reference_area_m2 = float(reference_area_m2)
        self.aero = aero
        self.command_type = COMMAND_TYPES[kind]
        self.command_fields = tuple(f.name for f in fields(self.command_type))
        self.limits = {}
        for key in self.command_fields:
            if key not in (limits or {}):
                raise ConfigError(f'{name}.limits.{key} is missing (need [min, max])')
            lo, hi = (float(v) for v in limits[key])
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise ConfigError(f'{name}.limits.{key} must be finite [min, max] with min <= max, got {limits[key]!r}')
            self.limits[key] = (lo, hi)
        self.rate_limits = {}
        for key, val in (rate_limits or {}).items():
            if key not in self.command_fields:
                raise ConfigError(f'{name}.rate_limits.{key} is not a command field of {kind} {self.command_fields}')
            if not (np.isfinite(val) and val > 0):
                raise ConfigError(f'{name}.rate_limits.{key} must be a finite number > 0, got {val!r}')
            self.rate_limits[key] = float(val)
        if kind == 'aircraft' and propulsion is None:
            raise ConfigError(f'{name}.propulsion is required for an aircraft')
        self.propulsion = propulsion
        self.provenance = dict(provenance or {})
        self.description = description
        if load_factor_max is not None and not (isinstance(load_factor_max, (int, float)) and
                                                np.isfinite(load_factor_max) and load_factor_max > 0):
            raise ConfigError(f'{name}.validity.load_factor_max must be a finite number > 0, got {load_factor_max!r}')
        # structural limit load factor |n| (the validity monitor's limit, iac_core.monitors); None: not monitored
        self.load_factor_max = None if load_factor_max is None else float(load_factor_max)

    def __repr__(self):
        return f'VehicleModel({self.name!r}, {self.kind}, m={self.mass_kg:g} kg, S={self.reference_area_m2:g} m^2)'

    def with_mass(self, mass_kg):
        return VehicleModel(self.name, self.kind, mass_kg, self.reference_area_m2, self.aero, self.limits,
                            self.rate_limits, self.propulsion, self.provenance, self.description, self.load_factor_max)

    # -- commands -----------------------------------------------------------------------------------
    def make_command(self, cmd=None, **kw):
        """A command of this vehicle's type from a command, a dict or keywords (missing fields: defaults)."""
        if cmd is None:
            cmd = {}
        if isinstance(cmd, self.command_type):
            return replace(cmd, **kw) if kw else cmd
        if isinstance(cmd, dict):
            d = dict(cmd)
            d.update(kw)
            unknown = sorted(set(d) - set(self.command_fields))
            if unknown:
                raise CommandError(f'{self.name} command: unknown field(s) {unknown}; '
                                   f'allowed {list(self.command_fields)}')
            return self.command_type(**d)
        raise CommandError(f'{self.name} command must be a {self.command_type.__name__} or dict, '
                           f'got {type(cmd).__name__}')

    def validate_command(self, cmd):
        """Convert (dict -> dataclass) and check every field is a finite number; CommandError names the field."""
        cmd = self.make_command(cmd)
        for key in self.command_fields:
            val = getattr(cmd, key)
            try:
                ok = math.isfinite(val)
            except TypeError:
                raise CommandError(f'{self.name} command.{key} must be a number, got {val!r}') from None
            if not ok:
                lo, hi = self.limits[key]
                raise CommandError(f'{self.name} command.{key} must be finite, got {val!r} (allowed [{lo}, {hi}])')
        return cmd

    def saturate_command(self, cmd):
        """(command clamped to the limits, tuple of the names of the saturated fields)."""
        cmd = self.validate_command(cmd)
        changes = {}
        for key in self.command_fields:
            lo, hi = self.limits[key]
            val = getattr(cmd, key)
            if val < lo or val > hi:
                changes[key] = min(max(val, lo), hi)
        if not changes:
            return cmd, ()
        return replace(cmd, **changes), tuple(changes)

    def rate_limit_command(self, prev, cmd, dt_s):
        """Limit the change from ``prev`` to ``cmd`` over dt_s by the rate limits -> (cmd, limited_fields)."""
        prev = self.validate_command(prev)
        cmd = self.validate_command(cmd)
        if not (dt_s > 0):
            raise CommandError(f'{self.name} rate_limit_command dt_s must be > 0, got {dt_s!r}')
        changes = {}
        for key, rate in self.rate_limits.items():
            a, b = getattr(prev, key), getattr(cmd, key)
            dmax = rate * dt_s
            if abs(b - a) > dmax:
                changes[key] = a + math.copysign(dmax, b - a)
        if not changes:
            return cmd, ()
        return replace(cmd, **changes), tuple(changes)


# -- YAML loading -------------------------------------------------------------------------------------

def _is_leaf(node):
    return isinstance(node, dict) and 'value' in node


def _value(raw, path, name, required=True):
    """The ``value`` of a sourced/assumed node at dotted ``path`` in ``raw``."""
    node = raw
    for part in path.split('.'):
        if not isinstance(node, dict) or part not in node:
            if required:
                raise ConfigError(f'{name}.{path} is missing')
            return None
        node = node[part]
    if not _is_leaf(node):
        raise ConfigError(f'{name}.{path} must be a {{value: ..., source|assumption: ...}} node, got {node!r}')
    return node['value']


def _collect_provenance(node, prefix, name, out):
    if _is_leaf(node):
        text = node.get('source') or node.get('assumption')
        if not text or not isinstance(text, str):
            raise ConfigError(f'{name}.{prefix} has no source or assumption (every number must be cited or justified)')
        out[prefix] = ('source: ' if 'source' in node else 'assumption: ') + text
        return
    if isinstance(node, dict):
        for k, v in node.items():
            _collect_provenance(v, f'{prefix}.{k}' if prefix else k, name, out)
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        raise ConfigError(f'{name}.{prefix} = {node!r} is a bare number: give {{value:, source:}} or '
                          '{value:, assumption:}')


def _apply_overrides(raw, overrides, name):
    for key, val in (overrides or {}).items():
        parts = key.split('.')
        node = raw
        for part in parts[:-1]:
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f'{name}: override {key!r} names no field of the vehicle data')
            node = node[part]
        last = parts[-1]
        if not isinstance(node, dict) or last not in node:
            raise ConfigError(f'{name}: override {key!r} names no field of the vehicle data')
        if _is_leaf(node[last]):
            node[last] = {'value': val, 'assumption': f'override {key}={val!r}'}
        else:
            node[last] = val


def _float_list(raw, path, name, n=None):
    v = _value(raw, path, name)
    try:
        a = np.asarray(v, dtype=float).reshape(-1)
    except (ValueError, TypeError):
        raise ConfigError(f'{name}.{path} must be a list of numbers, got {v!r}') from None
    if n is not None and a.size != n:
        raise ConfigError(f'{name}.{path} must have {n} entries (one per Mach node), got {a.size}')
    if not np.all(np.isfinite(a)):
        raise ConfigError(f'{name}.{path} must be finite, got {a.tolist()}')
    return a


def winged_body_table(alpha_deg, mach, CN_alpha, CN2, CA0):
    """(CL, CD) tables of a slender winged body from normal/axial force coefficients.

    CN = CN_alpha(M) sin(a) cos(a) + CN2(M) sin^2(a)   (linear lift + nonlinear term: leading-edge vortex
         lift at subsonic speed, Polhamus 1966, NASA TN D-3767; cross-flow / modified-Newtonian
         C_p,max sin^2(a) at hypersonic speed, Anderson, Hypersonic and High-Temperature Gas Dynamics, ch. 3)
    CA = CA0(M)                                          (skin friction + base + wave drag at zero lift)
    CL = CN cos(a) - CA sin(a),  CD = CN sin(a) + CA cos(a)
    """
    a = np.deg2rad(np.asarray(alpha_deg, dtype=float))[:, None]
    s, c = np.sin(a), np.cos(a)
    cn = np.asarray(CN_alpha)[None, :] * s * c + np.asarray(CN2)[None, :] * s * s
    ca = np.asarray(CA0)[None, :] * np.ones_like(a)
    return cn * c - ca * s, cn * s + ca * c


def linear_polar_table(alpha_deg, CL_alpha_per_rad, alpha0_deg, CD0, k_induced, CL_max):
    """(CL, CD) tables: CL = clip(CL_alpha (a - a0), -CL_max, CL_max), CD = CD0 + k CL^2 (parabolic polar)."""
    a = np.deg2rad(np.asarray(alpha_deg, dtype=float))[:, None]
    cl_lin = np.asarray(CL_alpha_per_rad)[None, :] * (a - np.deg2rad(alpha0_deg))
    clmax = np.asarray(CL_max)[None, :]
    cl = np.clip(cl_lin, -clmax, clmax)
    return cl, np.asarray(CD0)[None, :] + np.asarray(k_induced)[None, :] * cl * cl


def fit_drag_polar(points, mach_nodes):
    """Drag-polar parameters (CL_alpha, CD0, k) at ``mach_nodes`` from flight-test points.

    points: rows (altitude_ft, Mach, CL, CD, CL_alpha_per_rad) (747: Heffley & Jewell 1972).
    Rules (documented in docs/vehicles.md):
    * a Mach with >= 2 points: CD0, k by least squares on CD = CD0 + k CL^2; CL_alpha = mean of the points;
    * a Mach with 1 point *below* the lowest multi-point Mach: CD0 equal to that Mach's CD0 (no wave drag in
      the subsonic range), k from the point;
    * a Mach with 1 point *above* it: k equal to that Mach's k (the induced-drag factor changes little), CD0
      from the point (CD0 then holds the wave-drag increment);
    * a Mach node below every point: CD0 and k of the lowest point's Mach, CL_alpha scaled by Prandtl-Glauert
      sqrt(1 - M1^2) / sqrt(1 - M^2) from the lowest point Mach M1.
    Returns dict of arrays over mach_nodes: CL_alpha_per_rad, CD0, k_induced.
    """
    pts = np.asarray(points, dtype=float)
    machs = np.unique(pts[:, 1])
    multi = [m for m in machs if np.sum(pts[:, 1] == m) >= 2]
    if not multi:
        raise ConfigError('aero.fit_points need at least one Mach with >= 2 points to fit CD0 and k')
    res = {}
    for m in multi:
        sel = pts[pts[:, 1] == m]
        amat = np.stack((np.ones(len(sel)), sel[:, 2] ** 2), axis=1)
        (cd0, k), *_ = np.linalg.lstsq(amat, sel[:, 3], rcond=None)
        res[m] = (float(np.mean(sel[:, 4])), float(cd0), float(k))
    for m in machs:
        if m in res:
            continue
        sel = pts[pts[:, 1] == m][0]
        near = min(multi, key=lambda mm: abs(mm - m))
        cla_n, cd0_n, k_n = res[near]
        if m < near:
            res[m] = (float(sel[4]), cd0_n, float((sel[3] - cd0_n) / sel[2] ** 2))
        else:
            res[m] = (float(sel[4]), float(sel[3] - k_n * sel[2] ** 2), k_n)
    m_low = machs[0]
    out = {'CL_alpha_per_rad': [], 'CD0': [], 'k_induced': []}
    for m in mach_nodes:
        if m in res:
            cla, cd0, k = res[m]
        elif m < m_low:
            cla, cd0, k = res[m_low]
            cla = cla * math.sqrt(1 - m_low ** 2) / math.sqrt(1 - m ** 2)
        else:
            raise ConfigError(f'aero.mach node {m} is neither a fit-point Mach nor below the lowest one ({m_low})')
        out['CL_alpha_per_rad'].append(cla)
        out['CD0'].append(cd0)
        out['k_induced'].append(k)
    return {k: np.array(v) for k, v in out.items()}


def _build_aero(raw, name):
    model = _value(raw, 'aero.model', name) if _is_leaf(raw.get('aero', {}).get('model')) else raw['aero'].get('model')
    policy = raw['aero'].get('out_of_table', 'clamp')
    if model == 'constant':
        return ConstantAero(_value(raw, 'aero.CL', name), _value(raw, 'aero.CD', name),
                            _value(raw, 'aero.CY_beta_per_rad', name, required=False) or 0.0, name=name)
    alpha = _float_list(raw, 'aero.alpha_deg', name)
    mach = _float_list(raw, 'aero.mach', name)
    nm = mach.size
    cyb = _value(raw, 'aero.CY_beta_per_rad', name, required=False)
    if model == 'table':
        cl, cd = _value(raw, 'aero.CL', name), _value(raw, 'aero.CD', name)
    elif model == 'winged_body':
        cl, cd = winged_body_table(alpha, mach, _float_list(raw, 'aero.CN_alpha_per_rad', name, nm),
                                   _float_list(raw, 'aero.CN2', name, nm), _float_list(raw, 'aero.CA0', name, nm))
    elif model == 'linear_polar':
        cl, cd = linear_polar_table(alpha, _float_list(raw, 'aero.CL_alpha_per_rad', name, nm),
                                    float(_value(raw, 'aero.alpha0_deg', name)), _float_list(raw, 'aero.CD0', name, nm),
                                    _float_list(raw, 'aero.k_induced', name, nm),
                                    _float_list(raw, 'aero.CL_max', name, nm))
    elif model == 'fitted_polar':
        pts = _value(raw, 'aero.fit_points', name)
        try:
            pts = np.asarray(pts, dtype=float)
        except (ValueError, TypeError):
            raise ConfigError(f'{name}.aero.fit_points must be rows (alt_ft, Mach, CL, CD, CL_alpha)') from None
        if pts.ndim != 2 or pts.shape[1] != 5:
            raise ConfigError(f'{name}.aero.fit_points must be rows (alt_ft, Mach, CL, CD, CL_alpha), '
                              f'got shape {pts.shape}')
        fit = fit_drag_polar(pts, mach)
        cl, cd = linear_polar_table(alpha, fit['CL_alpha_per_rad'], float(_value(raw, 'aero.alpha0_deg', name)),
                                    fit['CD0'], fit['k_induced'], _float_list(raw, 'aero.CL_max', name, nm))
    else:
        raise ConfigError(f'{name}.aero.model must be constant|table|winged_body|linear_polar|fitted_polar, '
                          f'got {model!r}')
    return AeroTable(alpha, mach, cl, cd, CY_beta=cyb, out_of_table=policy, name=name)


def vehicle_path(name_or_path):
    if name_or_path in ('lv', 'ac', 'cd'):
        return os.path.join(DATA_DIR, f'{name_or_path}.yaml')
    return str(name_or_path)


def load_vehicle(name_or_path, overrides=None):
    """Load a vehicle ('lv', 'ac', 'cd' or a YAML path); ``overrides``: {dotted field: value}."""
    path = vehicle_path(name_or_path)
    if not os.path.isfile(path):
        raise ConfigError(f'vehicle {name_or_path!r}: no such vehicle data file ({path}); built-in: lv, ac, cd')
    with open(path, encoding='utf-8') as fh:
        raw = yaml.safe_load(fh)
    if not isinstance(raw, dict):
        raise ConfigError(f'vehicle file {path} must hold a mapping')
    name = str(raw.get('name', os.path.splitext(os.path.basename(path))[0]))
    _apply_overrides(raw, overrides, name)
    provenance = {}
    described = {k: v for k, v in raw.items() if k not in ('name', 'type', 'description')}
    _collect_provenance(described, '', name, provenance)
    kind = raw.get('type')
    aero = _build_aero(raw, name)
    limits, rates = {}, {}
    for key, node in (raw.get('limits') or {}).items():
        v = _value(raw, f'limits.{key}', name)
        unit = node.get('unit', '')
        scale = math.pi / 180.0 if unit == 'deg' else 1.0
        limits[key] = [float(x) * scale for x in v]
    for key, node in (raw.get('rate_limits') or {}).items():
        v = _value(raw, f'rate_limits.{key}', name)
        scale = math.pi / 180.0 if node.get('unit', '') == 'deg/s' else 1.0
        rates[key] = float(v) * scale
    propulsion = None
    if 'propulsion' in raw:
        vals = []
        for key in ('T_ref_N', 'rho_ref_kgpm3', 'density_exponent'):
            v = _value(raw, f'propulsion.{key}', name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ConfigError(f'{name}.propulsion.{key} must be a finite number > 0, got {v!r}')
            vals.append(float(v))
        propulsion = Propulsion(*vals)
    n_max = _value(raw, 'validity.load_factor_max', name, required=False) if 'validity' in raw else None
    return VehicleModel(name, kind, _value(raw, 'mass_kg', name), _value(raw, 'reference_area_m2', name), aero,
                        limits, rates, propulsion, provenance, raw.get('description', ''), n_max)


__all__ = ['GliderCommand', 'AircraftCommand', 'Propulsion', 'VehicleModel', 'load_vehicle',
           'winged_body_table', 'linear_polar_table', 'fit_drag_polar', 'DATA_DIR']
