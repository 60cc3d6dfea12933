"""Scenario files: YAML -> the validated, frozen :class:`iac_core.config.Scenario` (pure Python, no ROS).

``load_scenario(path_or_name, overrides=None, timing=None)`` reads ``scenarios/<name>.yaml`` of the repository
(or any path), applies ``--set key.path=value`` overrides (values parsed as YAML) to the raw mapping, and
validates the result against the schema documented in ``scenarios/schema.md``. Every problem raises one
:class:`ScenarioError` (an :class:`iac_core.errors.ConfigError`) whose message names the file, the key path and
the allowed range or type, e.g.::

    scenarios/study1_ac_cd.yaml: cable.params.length_m: must be a number in (0, 100000] [m], got 0.0

This is the one place a scenario is checked: the limits are :mod:`iac_core.config`'s, and what comes out is
typed (enums for the model and vehicle kinds) and frozen; nothing downstream validates it again.

Times are held as integer nanoseconds (the clock master's tick): ``macro_step_ns``, ``duration_ns`` and the
schedule's ``t_ns``. A decimal value in the file is converted exactly (through its shortest decimal
representation), so ``macro_step_s: 0.01`` is exactly 10 000 000 ns and ``0.0100000001`` is rejected as not a
whole number of ticks. ``timing`` (a :class:`Timing`: the ``--macro-step`` / ``--duration`` of run_sim, parsed
once to integer ns by :func:`parse_seconds_ns`) replaces the file's values as these integers.

Commands: the command a vehicle flies during macro step k is the vehicle's ``command`` (the initial command)
updated, field by field, by every schedule entry with ``t_ns <= t_k`` (integer comparison: deterministic).
"""
import copy
import math
import os
import re
from dataclasses import dataclass, replace
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any, Iterable

import yaml

from iac_core.config import (AERO_OVERRIDE_LIMITS, CABLE_OPTION_LIMITS, CABLE_PARAM_LIMITS, COMMAND_LIMITS,
                             EGM96_MAX_DEGREE, MAX_DURATION_S, MAX_MACRO_STEP_NS, MAX_SPEED_MPS, RESERVED_NAMES,
                             USSA76_MAX_ALT_M, USSA76_MIN_ALT_M, VEHICLE_OVERRIDE_LIMITS, AtmosphereModelKind,
                             AtmosphereSpec, CableInit, CableModelKind, CableSpec, Choice, CommandStep,
                             EnvironmentSpec, FrozenMap, GeodeticPoint, GravityModelKind, GravitySpec,
                             GuidanceMode, GuidanceSpec, InitialKind, InitialState, NumberRange,
                             RecordingSpec, Scenario, SensorSpec, SensorType, Storage, VehicleSpec, VehicleType,
                             freeze)
from iac_core.constants import NS_PER_S
from iac_core.errors import ScenarioError

__all__ = ['ScenarioError', 'Timing', 'yaml_load', 'load_scenario', 'scenario_from_dict', 'scenario_from_text',
           'scenario_yaml', 'apply_overrides', 'parse_set_option', 'parse_seconds_ns', 'repo_root', 'scenario_dir',
           'resolve_scenario_path']


@dataclass(frozen=True)
class Timing:
    """Timing overrides as integer nanoseconds (run_sim's ``--macro-step`` / ``--duration``); None: the file's."""
    macro_step_ns: int | None = None
    duration_ns: int | None = None


def parse_seconds_ns(text: str, what: str) -> int:
    """A command-line time in seconds -> integer nanoseconds, exactly (the decimal text, not a float), > 0.

    ValueError with ``what`` and the rule otherwise (argparse turns it into a one-line usage error)."""
    try:
        d = Decimal(str(text).strip())
    except InvalidOperation:
        raise ValueError(f'{what} must be a number of seconds, got {text!r}') from None
    if not d.is_finite() or d <= 0:
        raise ValueError(f'{what} must be a finite number > 0 [s], got {text!r}')
    ns = d * NS_PER_S
    if ns != ns.to_integral_value():
        raise ValueError(f'{what} must be a whole number of clock ticks (1 ns), got {text!r} s')
    return int(ns)


def _seconds(ns: int) -> float:
    """The seconds value of an integer ns time written into the scenario mapping (round-trips to ns exactly:
    ns < 2^53, so repr gives its exact decimal)."""
    return ns / NS_PER_S


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads exponent floats without a dot (``1e6``, ``2E-3``) as numbers (YAML 1.2 style);
    PyYAML's YAML 1.1 resolver would read them as strings."""


_Loader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
    |[-+]?\.(?:inf|Inf|INF)
    |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


def yaml_load(text: str) -> Any:
    """Parse YAML text with the scenario loader (safe; exponent floats without a dot are numbers)."""
    return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader


# ----------------------------------------------------------------------------------------------- validation
class _V:
    """Validation helpers bound to one source file name."""

    def __init__(self, source: str):
        self.source = source

    def err(self, path: str, msg: str) -> ScenarioError:
        return ScenarioError(f'{self.source}: {path or "<top level>"}: {msg}')

    def mapping(self, v: Any, path: str, allowed: Iterable[str], required: Iterable[str] = ()) -> dict:
        if not isinstance(v, dict):
            raise self.err(path, f'must be a mapping with keys {sorted(allowed)}, got {_show(v)}')
        for k in v:
            if not isinstance(k, str):
                raise self.err(path, f'keys must be strings, got {_show(k)}')
            if k not in allowed:
                raise self.err(_join(path, k), f'unknown key; allowed keys here: {sorted(allowed)}')
        for k in required:
            if k not in v:
                raise self.err(_join(path, k), 'missing required field')
        return v

    def number(self, v: Any, path: str, lo: float = -math.inf, hi: float = math.inf, lo_incl: bool = True,
               hi_incl: bool = True, unit: str = '') -> float:
        return self.in_range(v, path, NumberRange(lo, hi, unit, lo_incl, hi_incl))

    def in_range(self, v: Any, path: str, r: NumberRange) -> float:
        rng = r.describe()
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(path, f'must be a number in {rng}, got {_show(v)}')
        try:
            x = float(v)
        except OverflowError:
            raise self.err(path, f'must be a number in {rng}, got a too large integer') from None
        if not math.isfinite(x):
            raise self.err(path, f'must be a finite number in {rng}, got {x!r}')
        if not r.contains(x):
            raise self.err(path, f'must be a number in {rng}, got {x!r}')
        return x

    def integer(self, v: Any, path: str, lo: int, hi: int) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise self.err(path, f'must be an integer in [{lo}, {hi}], got {_show(v)}')
        return int(v)

    def boolean(self, v: Any, path: str) -> bool:
        if not isinstance(v, bool):
            raise self.err(path, f'must be true or false, got {_show(v)}')
        return v

    def choice(self, v: Any, path: str, choices: Iterable[str]) -> str:
        choices = [str(c) for c in choices]
        if not isinstance(v, str) or v not in choices:
            raise self.err(path, f'must be one of {choices}, got {_show(v)}')
        return v

    def string(self, v: Any, path: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.err(path, f'must be a non-empty string, got {_show(v)}')
        return v

    def name(self, v: Any, path: str) -> str:
        if not isinstance(v, str) or not v or not (v[0].isalpha() and v.isascii()
                                                  and all(c.isalnum() or c == '_' for c in v)):
            raise self.err(path, f'must be a ROS name: letters, digits, "_", starting with a letter, got {_show(v)}')
        return v

    def vec3(self, v: Any, path: str, unit: str, lo: float = -math.inf, hi: float = math.inf) -> tuple:
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            raise self.err(path, f'must be a list of 3 numbers [{unit}], got {_show(v)}')
        return tuple(self.number(x, f'{path}[{i}]', lo, hi, unit=unit) for i, x in enumerate(v))

    def ticks(self, v: Any, path: str, allow_zero: bool = False) -> int:
        """A time in seconds -> integer nanoseconds, exactly; must be a whole number of 1 ns ticks."""
        x = self.number(v, path, 0.0, MAX_DURATION_S, lo_incl=allow_zero, unit='s')
        try:
            d = Decimal(repr(float(x))) if isinstance(v, float) else Decimal(int(v))
        except InvalidOperation:   # pragma: no cover - repr of a finite float is always a decimal
            raise self.err(path, f'must be a decimal number of seconds, got {_show(v)}') from None
        ns = d * NS_PER_S
        if ns != ns.to_integral_value():
            raise self.err(path, f'must be a whole number of clock ticks (1 ns), got {x!r} s')
        return int(ns)


def _join(path: str, key: Any) -> str:
    return f'{path}.{key}' if path else str(key)


def _show(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + '...'


def _altitude(V: _V, v: Any, path: str, atm_model: str) -> float:
    hi = USSA76_MAX_ALT_M if atm_model == AtmosphereModelKind.USSA76 else 1e8
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise V.err(path, f'must be a number in [0, {hi:g}] [m] (height above the WGS84 ellipsoid), got {_show(v)}')
    if isinstance(v, float) and not math.isfinite(v):     # name the model's range, not [-inf, inf]
        raise V.err(path, f'must be a finite number in [0, {hi:g}] [m] (height above the WGS84 ellipsoid), got {v!r}')
    alt = V.number(v, path, unit='m')
    _check_altitude(V, alt, path, atm_model)
    return alt


def _check_altitude(V: _V, alt: float, path: str, atm_model: str, ground: float = USSA76_MIN_ALT_M) -> None:
    if alt < ground:
        raise V.err(path, f'altitude {alt!r} m is below the ground (0 m above the WGS84 ellipsoid)')
    if atm_model == AtmosphereModelKind.USSA76 and alt > USSA76_MAX_ALT_M:
        raise V.err(path, f'altitude {alt!r} m is outside the ussa76 atmosphere model [0, {USSA76_MAX_ALT_M:g}] m')


def _gravity(V: _V, g: Any, path: str) -> GravitySpec:
    if isinstance(g, str):
        g = {'model': g}
    V.mapping(g, path, {'model', 'degree', 'g_mps2'}, required=('model',))
    gmodel = GravityModelKind(V.choice(g['model'], _join(path, 'model'), GravityModelKind))
    if 'degree' in g and gmodel != GravityModelKind.EGM96:
        raise V.err(_join(path, 'degree'), f'only allowed with model egm96 (model is {gmodel})')
    if 'g_mps2' in g and gmodel != GravityModelKind.UNIFORM:
        raise V.err(_join(path, 'g_mps2'), f'only allowed with model uniform (model is {gmodel})')
    degree = V.integer(g.get('degree', EGM96_MAX_DEGREE), _join(path, 'degree'), 0, EGM96_MAX_DEGREE)
    g_mps2 = V.number(g.get('g_mps2', 9.80665), _join(path, 'g_mps2'), 0.0, 100.0, unit='m/s^2')
    return GravitySpec(gmodel, degree, g_mps2)


def _atmosphere(V: _V, a: Any, path: str) -> AtmosphereSpec:
    if isinstance(a, str):
        a = {'model': a}
    V.mapping(a, path, {'model', 'density_kgpm3', 'temperature_K', 'pressure_Pa'}, required=('model',))
    amodel = AtmosphereModelKind(V.choice(a['model'], _join(path, 'model'), AtmosphereModelKind))
    if amodel == AtmosphereModelKind.USSA76:
        for k in ('density_kgpm3', 'temperature_K', 'pressure_Pa'):
            if k in a:
                raise V.err(_join(path, k), 'only allowed with model constant (model is ussa76)')
    return AtmosphereSpec(
        amodel,
        V.number(a.get('density_kgpm3', 1.225), _join(path, 'density_kgpm3'), 0.0, 100.0, unit='kg/m^3'),
        V.number(a.get('temperature_K', 288.15), _join(path, 'temperature_K'), 0.0, 5000.0, lo_incl=False, unit='K'),
        V.number(a.get('pressure_Pa', 101325.0), _join(path, 'pressure_Pa'), 0.0, 1e7, unit='Pa'))


def _environment(V: _V, d: Any, path: str) -> EnvironmentSpec:
    d = {} if d is None else d
    V.mapping(d, path, {'gravity', 'atmosphere', 'earth_rotation', 'flat_earth', 'wind_ned_mps', 'turbulence'})
    grav = _gravity(V, d.get('gravity', {'model': 'egm96'}), _join(path, 'gravity'))
    atm = _atmosphere(V, d.get('atmosphere', {'model': 'ussa76'}), _join(path, 'atmosphere'))
    flat = None
    if d.get('flat_earth') is not None:
        f = V.mapping(d['flat_earth'], _join(path, 'flat_earth'), {'lat_deg', 'lon_deg', 'alt_m'},
                      required=('lat_deg', 'lon_deg', 'alt_m'))
        flat = GeodeticPoint(V.number(f['lat_deg'], _join(path, 'flat_earth.lat_deg'), -89.0, 89.0, unit='deg'),
                             V.number(f['lon_deg'], _join(path, 'flat_earth.lon_deg'), -180.0, 360.0, unit='deg'),
                             V.number(f['alt_m'], _join(path, 'flat_earth.alt_m'), 0.0, USSA76_MAX_ALT_M, unit='m'))
    if 'earth_rotation' in d:
        rot = V.boolean(d['earth_rotation'], _join(path, 'earth_rotation'))
        if rot and flat is not None:
            raise V.err(_join(path, 'earth_rotation'), 'must be false with flat_earth (a flat Earth does not rotate)')
    else:
        rot = flat is None
    if grav.model == GravityModelKind.UNIFORM and flat is None:
        raise V.err(_join(path, 'gravity.model'), 'uniform gravity needs environment.flat_earth (its down axis)')
    wind = V.vec3(d.get('wind_ned_mps', [0.0, 0.0, 0.0]), _join(path, 'wind_ned_mps'), 'm/s', -200.0, 200.0)
    turb = None
    if d.get('turbulence') is not None:
        from iac_core.errors import ConfigError
        from iac_core.turbulence import turbulence_config_from_mapping
        try:
            turb = turbulence_config_from_mapping(d['turbulence'])
        except ConfigError as e:      # its messages name the key under environment.turbulence
            raise ScenarioError(f'{V.source}: {e}') from None
        if turb.model == 'none' and not turb.gusts:
            turb = None
    return EnvironmentSpec(grav, atm, rot, flat, wind, turb)


def _turbulence_origin(V: _V, env: EnvironmentSpec, vehicles: tuple) -> EnvironmentSpec:
    """The turbulence's tangent-plane origin when the scenario gives none: the flat-Earth origin, else the first
    vehicle's initial position (its geodetic point; an ECEF start converted). Written into the typed config, so
    every process builds the same field."""
    t = env.turbulence
    if t is None or t.origin is not None:
        return env
    if env.flat_earth is not None:
        o = (env.flat_earth.lat_deg, env.flat_earth.lon_deg, env.flat_earth.alt_m)
    else:
        first = next((v for v in vehicles if v.initial.kind != InitialKind.CABLE), None)
        if first is None:
            raise V.err('environment.turbulence.origin', 'required (no vehicle has an initial position to default to)')
        ini = first.initial
        if ini.kind == InitialKind.ECEF:
            from iac_core.earth import geodetic_from_ecef
            lat, lon, alt = geodetic_from_ecef(tuple(ini.r_ecef_m))
            o = (math.degrees(float(lat)), math.degrees(float(lon)), float(alt))
        else:
            o = (ini.lat_deg, ini.lon_deg, ini.alt_m)
    from iac_core.errors import ConfigError
    try:
        return replace(env, turbulence=replace(t, origin=o))
    except ConfigError as e:
        raise ScenarioError(f'{V.source}: {e} (the default origin: {o})') from None


def _initial(V: _V, d: Any, path: str, vtype: VehicleType, atm_model: str, cable_placed: bool) -> InitialState:
    if d is None or d == 'cable':
        if cable_placed:
            return InitialState(InitialKind.CABLE)
        raise V.err(path, 'missing required field (only a capturing device linked by the cable may omit it)')
    if isinstance(d, dict) and ('r_ecef_m' in d or 'v_ecef_mps' in d):
        V.mapping(d, path, {'r_ecef_m', 'v_ecef_mps'}, required=('r_ecef_m', 'v_ecef_mps'))
        r = V.vec3(d['r_ecef_m'], _join(path, 'r_ecef_m'), 'm', -1e8, 1e8)
        v = V.vec3(d['v_ecef_mps'], _join(path, 'v_ecef_mps'), 'm/s', -MAX_SPEED_MPS, MAX_SPEED_MPS)
        if math.sqrt(sum(x * x for x in r)) < 1e6:
            raise V.err(_join(path, 'r_ecef_m'), f'is {r!r}: inside the Earth (|r| < 1000 km)')
        from iac_core.earth import geodetic_from_ecef   # noqa: PLC0415 (pure numpy, no I/O)
        alt = float(geodetic_from_ecef(r)[2])
        _check_altitude(V, alt, _join(path, 'r_ecef_m'), atm_model)
        speed = math.sqrt(sum(x * x for x in v))
        if vtype != VehicleType.PRESCRIBED and speed < 1.0:
            raise V.err(_join(path, 'v_ecef_mps'), f'speed must be >= 1 m/s for an aerodynamic vehicle, got {speed!r}')
        return InitialState(InitialKind.ECEF, r_ecef_m=r, v_ecef_mps=v)
    keys = ('lat_deg', 'lon_deg', 'alt_m', 'speed_mps', 'gamma_deg', 'chi_deg')
    V.mapping(d, path, set(keys) | {'r_ecef_m', 'v_ecef_mps'}, required=keys)
    alt = _altitude(V, d['alt_m'], _join(path, 'alt_m'), atm_model)
    lo_speed = 0.0 if vtype == VehicleType.PRESCRIBED else 1.0
    return InitialState(
        InitialKind.GEODETIC,
        lat_deg=V.number(d['lat_deg'], _join(path, 'lat_deg'), -89.0, 89.0, unit='deg'),
        lon_deg=V.number(d['lon_deg'], _join(path, 'lon_deg'), -180.0, 360.0, unit='deg'),
        alt_m=alt,
        speed_mps=V.number(d['speed_mps'], _join(path, 'speed_mps'), lo_speed, MAX_SPEED_MPS, unit='m/s'),
        gamma_deg=V.number(d['gamma_deg'], _join(path, 'gamma_deg'), -90.0, 90.0, unit='deg'),
        chi_deg=V.number(d['chi_deg'], _join(path, 'chi_deg'), -360.0, 360.0, unit='deg'))


def _command(V: _V, d: Any, path: str, vtype: VehicleType) -> dict:
    limits = COMMAND_LIMITS[vtype]
    V.mapping(d, path, set(limits))
    return {k: V.in_range(x, _join(path, k), limits[k]) for k, x in d.items()}


def _schedule(V: _V, d: Any, path: str, vtype: VehicleType) -> tuple:
    if d is None:
        return ()
    if not isinstance(d, list):
        raise V.err(path, f'must be a list of {{t_s: <s>, <command field>: <value>}} steps, got {_show(d)}')
    steps: list[CommandStep] = []
    for i, s in enumerate(d):
        p = f'{path}[{i}]'
        if not isinstance(s, dict):
            raise V.err(p, f'must be a mapping {{t_s: <s>, <command field>: <value>}}, got {_show(s)}')
        V.mapping(s, p, set(COMMAND_LIMITS[vtype]) | {'t_s'}, required=('t_s',))
        t_ns = V.ticks(s['t_s'], _join(p, 't_s'), allow_zero=True)
        # a step after the end of the run is allowed (never reached): runs shortened with --duration keep the file
        if steps and t_ns < steps[-1].t_ns:
            raise V.err(_join(p, 't_s'), f'steps must be in increasing time order ({t_ns / NS_PER_S:g} s '
                                         f'after {steps[-1].t_ns / NS_PER_S:g} s)')
        values = _command(V, {k: x for k, x in s.items() if k != 't_s'}, p, vtype)
        if not values:
            raise V.err(p, f'a step must set at least one command field of {sorted(COMMAND_LIMITS[vtype])}')
        steps.append(CommandStep(t_ns, FrozenMap(values)))
    return tuple(steps)


def _overrides(V: _V, d: Any, path: str, vtype: VehicleType) -> FrozenMap:
    if d is None:
        return FrozenMap()
    V.mapping(d, path, set(VEHICLE_OVERRIDE_LIMITS) | {'aero'})
    out: dict[str, Any] = {}
    for k, x in d.items():
        if k == 'aero':
            a = V.mapping(x, _join(path, 'aero'), set(AERO_OVERRIDE_LIMITS) | {'model'}, required=('model',))
            V.choice(a['model'], _join(path, 'aero.model'), ('constant',))
            aero: dict[str, Any] = {'model': 'constant'}
            for ak, r in AERO_OVERRIDE_LIMITS.items():
                aero[ak] = V.in_range(a.get(ak, 0.0), _join(path, f'aero.{ak}'), r)
            out['aero'] = FrozenMap(aero)
        else:
            if k == 'max_thrust_N' and vtype != VehicleType.AC:
                raise V.err(_join(path, k), f'only the aircraft (type ac) has thrust (type is {vtype})')
            out[k] = V.in_range(x, _join(path, k), VEHICLE_OVERRIDE_LIMITS[k])
    return FrozenMap(out)


def _vehicle_data(V: _V, d: dict, path: str, base_dir: str) -> str | None:
    """The vehicle's data: None (its type's), a built-in name, or the absolute path of an existing data file."""
    if d.get('data') is None:
        return None
    data = V.string(d['data'], _join(path, 'data'))
    if data in ('lv', 'ac', 'cd'):
        return data
    p = Path(data)
    p = p if p.is_absolute() else Path(base_dir) / p
    if not p.is_file():
        raise V.err(_join(path, 'data'), f'must be a built-in vehicle (lv, ac, cd) or an existing data file, '
                                         f'{str(p)!r} does not exist')
    return str(p.resolve())


def _vehicle(V: _V, name: str, d: Any, path: str, atm_model: str, cable_cd: str | None,
             base_dir: str) -> VehicleSpec:
    V.mapping(d, path, {'type', 'data', 'overrides', 'initial', 'command', 'schedule'}, required=('type',))
    vtype = VehicleType(V.choice(d['type'], _join(path, 'type'), VehicleType))
    if vtype == VehicleType.PRESCRIBED:
        for k in ('data', 'overrides', 'command', 'schedule'):
            if d.get(k):
                raise V.err(_join(path, k), 'not allowed for a prescribed vehicle (it moves at constant velocity)')
    data = None if vtype == VehicleType.PRESCRIBED else _vehicle_data(V, d, path, base_dir)
    if name == cable_cd and d.get('initial') not in (None, 'cable'):
        raise V.err(_join(path, 'initial'), 'the capturing device linked by the cable is placed by the cable '
                                            '(cable.init); omit its initial state')
    initial = _initial(V, d.get('initial'), _join(path, 'initial'), vtype, atm_model,
                       cable_placed=(name == cable_cd))
    command = _command(V, d.get('command') or {}, _join(path, 'command'), vtype)
    schedule = _schedule(V, d.get('schedule'), _join(path, 'schedule'), vtype)
    return VehicleSpec(name, vtype, data, _overrides(V, d.get('overrides'), _join(path, 'overrides'), vtype),
                       initial, FrozenMap(command), schedule)


def _cable_link(V: _V, link: Any, path: str, vehicles_raw: dict) -> tuple:
    if not isinstance(link, list) or len(link) != 2 or not all(isinstance(x, str) for x in link):
        raise V.err(path, f'must be [<aircraft name>, <capturing-device name>], got {_show(link)}')
    for i, (n, want) in enumerate(zip(link, (VehicleType.AC, VehicleType.CD))):
        veh = vehicles_raw.get(n)
        if not isinstance(veh, dict):
            raise V.err(f'{path}[{i}]', f'{n!r} is not a vehicle of this scenario '
                                        f'(have {sorted(map(str, vehicles_raw))})')
        if veh.get('type') != want:
            raise V.err(f'{path}[{i}]', f'{n!r} must be of type {want}, is {veh.get("type")!r}')
    return tuple(link)


def _cable_options(V: _V, opts: Any, path: str, model: CableModelKind) -> dict:
    """One model's options against CABLE_OPTION_LIMITS (iac_core.config: the model factory reads the same)."""
    allowed = CABLE_OPTION_LIMITS[model]
    V.mapping(opts if opts is not None else {}, path, set(allowed))
    out: dict[str, Any] = {}
    for k, x in (opts or {}).items():
        lim = allowed[k]
        if isinstance(lim, Choice):
            out[k] = V.choice(x, _join(path, k), lim.values)
        elif isinstance(lim, NumberRange):
            out[k] = V.in_range(x, _join(path, k), lim)
        else:
            out[k] = V.integer(x, _join(path, k), lim.lo, lim.hi)
            if lim.odd and out[k] % 2 == 0:
                raise V.err(_join(path, k), f'must be an odd integer in [{lim.lo}, {lim.hi}] (Simpson rule), got {x!r}')
    return out


def _cable(V: _V, d: Any, path: str, vehicles_raw: dict) -> CableSpec:
    V.mapping(d, path, {'model', 'link', 'init', 'params', 'options', 'attachment_offset_body_m', 'phi_deg'},
              required=('model', 'link'))
    model = CableModelKind(V.choice(d['model'], _join(path, 'model'), CableModelKind))
    link = _cable_link(V, d['link'], _join(path, 'link'), vehicles_raw)
    init = CableInit(V.choice(d.get('init', 'equilibrium'), _join(path, 'init'), CableInit))
    params = V.mapping(d.get('params') or {}, _join(path, 'params'), set(CABLE_PARAM_LIMITS))
    p_out = {k: V.in_range(x, _join(path, f'params.{k}'), CABLE_PARAM_LIMITS[k]) for k, x in params.items()}
    # options per model name, so that --set cable.model=... switches models without editing the options
    all_opts = V.mapping(d.get('options') or {}, _join(path, 'options'), set(CableModelKind))
    o_out: dict[str, Any] = {}
    for mname, opts in all_opts.items():
        out = _cable_options(V, opts, _join(path, f'options.{mname}'), CableModelKind(mname))
        if mname == model:
            o_out = out
    off = V.vec3(d.get('attachment_offset_body_m', [0.0, 0.0, 0.0]), _join(path, 'attachment_offset_body_m'), 'm',
                 -100.0, 100.0)
    phi = None
    if d.get('phi_deg') is not None:
        if init == CableInit.EQUILIBRIUM:
            raise V.err(_join(path, 'phi_deg'), 'only allowed with init: straight (equilibrium computes phi)')
        phi = V.number(d['phi_deg'], _join(path, 'phi_deg'), -90.0, 90.0, unit='deg')
    return CableSpec(model, link, init, FrozenMap(p_out), FrozenMap(o_out), off, phi)


def _check_identifier(V: _V, path: str, v: Any) -> str:
    if not isinstance(v, str) or ':' not in v or not all(
            part and all(p.isidentifier() for p in part.split('.')) for part in v.split(':', 1)):
        raise V.err(path, f'must be "package.module:Class", got {_show(v)}')
    return v


def _timing(V: _V, raw: dict) -> tuple:
    """(macro_step_ns, duration_ns) of the top level."""
    dt_ns = V.ticks(raw['macro_step_s'], 'macro_step_s')
    if dt_ns > MAX_MACRO_STEP_NS:
        raise V.err('macro_step_s', f'must be in (0, {MAX_MACRO_STEP_NS / NS_PER_S:g}] s, got {dt_ns / NS_PER_S:g}')
    dur_ns = V.ticks(raw['duration_s'], 'duration_s')
    if dur_ns % dt_ns:
        raise V.err('duration_s', f'must be a whole number of macro steps ({dt_ns / NS_PER_S:g} s), '
                                  f'got {dur_ns / NS_PER_S:g} s = {dur_ns / dt_ns:g} steps')
    return dt_ns, dur_ns


def _vehicle_names(V: _V, vraw: Any) -> dict:
    """The vehicles mapping: non-empty, every key a node name that is not reserved."""
    if not isinstance(vraw, dict) or not vraw:
        raise V.err('vehicles', f'must be a non-empty mapping <name>: {{type: lv|ac|cd|prescribed, ...}}, '
                                f'got {_show(vraw)}')
    for k in vraw:
        V.name(k, f'vehicles.{k!s}')
        if k in RESERVED_NAMES:
            raise V.err(f'vehicles.{k}', f'{k!r} is a reserved name (a topic namespace of the simulation)')
    return vraw


def _vehicles(V: _V, vraw: dict, env: EnvironmentSpec, cable: CableSpec | None, base_dir: str) -> tuple:
    cable_cd = cable.link[1] if cable else None
    return tuple(_vehicle(V, k, vraw[k], f'vehicles.{k}', env.atmosphere.model, cable_cd, base_dir) for k in vraw)


def _sensors(V: _V, sraw: Any, vraw: dict) -> tuple:
    sraw = sraw or {}
    V.mapping(sraw, 'sensors', set(sraw) if isinstance(sraw, dict) else set())
    sensors = []
    for k, s in sraw.items():
        p = f'sensors.{k}'
        V.name(k, p)
        V.mapping(s, p, {'type', 'between'}, required=('type', 'between'))
        stype = SensorType(V.choice(s['type'], _join(p, 'type'), SensorType))
        b = s['between']
        if (not isinstance(b, list) or len(b) != 2 or not all(isinstance(x, str) and x in vraw for x in b)
                or b[0] == b[1]):
            raise V.err(_join(p, 'between'), f'must be two different vehicle names of {sorted(vraw)}, got {_show(b)}')
        sensors.append(SensorSpec(k, stype, tuple(b)))
    return tuple(sensors)


def _guidance_parameters(V: _V, g: dict, p: str) -> FrozenMap:
    raw = g.get('parameters') or {}
    params = V.mapping(raw, _join(p, 'parameters'), set(raw) if isinstance(raw, dict) else set())
    for pk, pv in params.items():
        if isinstance(pv, bool) or isinstance(pv, str):
            continue
        if isinstance(pv, (int, float)):
            V.number(pv, _join(p, f'parameters.{pk}'))
        else:
            raise V.err(_join(p, f'parameters.{pk}'), f'must be a number, string or bool, got {_show(pv)}')
    return FrozenMap(dict(params))


def _guidance(V: _V, graw: Any, vraw: dict) -> tuple:
    graw = graw or {}
    V.mapping(graw, 'guidance', set(graw) if isinstance(graw, dict) else set())
    controlled: dict[str, str] = {}
    guidance = []
    for k, g in graw.items():
        p = f'guidance.{k}'
        V.name(k, p)
        V.mapping(g, p, {'plugin', 'external', 'mode', 'controls', 'parameters'}, required=('controls',))
        external = V.boolean(g['external'], _join(p, 'external')) if 'external' in g else False
        if external:
            for bad in ('plugin', 'parameters'):
                if bad in g:
                    raise V.err(_join(p, bad), 'an external controller (external: true) is a node you start '
                                               'yourself: it takes no plugin or parameters here')
            plugin = ''
        else:
            if 'plugin' not in g:
                raise V.err(_join(p, 'plugin'), "missing required field (or external: true for a node you start "
                                                "yourself)")
            plugin = _check_identifier(V, _join(p, 'plugin'), g['plugin'])
        mode = GuidanceMode(V.choice(g.get('mode', 'lockstep'), _join(p, 'mode'), GuidanceMode))
        c = g['controls']
        if not isinstance(c, list) or not c or not all(isinstance(x, str) and x in vraw for x in c):
            raise V.err(_join(p, 'controls'), f'must be a non-empty list of vehicle names of {sorted(vraw)}, '
                                              f'got {_show(c)}')
        for x in c:
            if x in controlled:
                raise V.err(_join(p, 'controls'), f'vehicle {x!r} is already controlled by guidance {controlled[x]!r}')
            if vraw[x].get('type') == VehicleType.PRESCRIBED:
                raise V.err(_join(p, 'controls'), f'vehicle {x!r} is prescribed and takes no commands')
            controlled[x] = k
        params = FrozenMap({}) if external else _guidance_parameters(V, g, p)
        guidance.append(GuidanceSpec(k, plugin, mode, tuple(c), params, external))
    return tuple(guidance)


def _check_node_names(V: _V, vehicles: tuple, sensors: tuple, guidance: tuple) -> None:
    """Every vehicle, sensor and guidance is a node of the run: the names must differ from each other and from
    the runtime's own nodes."""
    names = {'env': 'reserved', 'cable': 'reserved', 'clock_master': 'reserved', 'recorder': 'reserved'}
    for kind, items in (('vehicles', [v.name for v in vehicles]), ('sensors', [s.name for s in sensors]),
                        ('guidance', [g.name for g in guidance])):
        for n in items:
            if n in names:
                raise V.err(f'{kind}.{n}', f'name {n!r} is already used by {names[n]} (every vehicle, sensor and '
                                           'guidance is a node of the run and needs its own name)')
            names[n] = kind


def _recording(V: _V, rraw: Any) -> RecordingSpec:
    rraw = rraw or {}
    V.mapping(rraw, 'recording', {'storage', 'topics', 'markers'})
    topics = rraw.get('topics', 'all')
    if topics == 'all':
        topics = None
    elif not isinstance(topics, list) or not all(isinstance(t, str) and t.startswith('/') for t in topics):
        raise V.err('recording.topics', f'must be "all" or a list of topic names starting with "/", '
                                        f'got {_show(topics)}')
    else:
        topics = tuple(topics)
    return RecordingSpec(Storage(V.choice(rraw.get('storage', 'mcap'), 'recording.storage', Storage)), topics,
                         V.boolean(rraw.get('markers', True), 'recording.markers'))


_TOP_LEVEL = {'name', 'description', 'macro_step_s', 'duration_s', 'environment', 'vehicles', 'cable', 'sensors',
              'guidance', 'recording'}


def _validate(raw: Any, source: str, base_dir: str) -> Scenario:
    V = _V(source)
    V.mapping(raw, '', _TOP_LEVEL, required=('macro_step_s', 'duration_s', 'vehicles'))
    name = V.string(raw.get('name', Path(source).stem if source and not source.startswith('<') else 'scenario'),
                    'name')
    desc = raw.get('description', '')
    if not isinstance(desc, str):
        raise V.err('description', f'must be a string, got {_show(desc)}')
    dt_ns, dur_ns = _timing(V, raw)
    env = _environment(V, raw.get('environment'), 'environment')
    vraw = _vehicle_names(V, raw['vehicles'])
    cable = _cable(V, raw['cable'], 'cable', vraw) if raw.get('cable') is not None else None
    vehicles = _vehicles(V, vraw, env, cable, base_dir)
    env = _turbulence_origin(V, env, vehicles)
    sensors = _sensors(V, raw.get('sensors'), vraw)
    guidance = _guidance(V, raw.get('guidance'), vraw)
    _check_node_names(V, vehicles, sensors, guidance)
    rec = _recording(V, raw.get('recording'))
    return Scenario(name, source, desc, dt_ns, dur_ns, env, vehicles, cable, sensors, guidance, rec, freeze(raw))


def scenario_yaml(scenario: Scenario) -> str:
    """The validated scenario (overrides applied) as YAML text: written next to every run and into its bag."""
    return yaml.safe_dump(scenario.raw.thaw(), sort_keys=False)


# ----------------------------------------------------------------------------------------------- overrides
def parse_set_option(text: str, source: str = '--set') -> tuple:
    """'key.path=value' -> (['key', 'path'], value parsed as YAML)."""
    if not isinstance(text, str) or '=' not in text:
        raise ScenarioError(f'{source}: {text!r}: must be key.path=value')
    key, _, val = text.partition('=')
    key = key.strip()
    parts = key.split('.')
    if not key or not all(parts):
        raise ScenarioError(f'{source}: {text!r}: the key path must be dot-separated names, e.g. cable.model')
    try:
        value = yaml_load(val) if val.strip() else None
    except yaml.YAMLError as e:
        raise ScenarioError(f'{source}: {key}: the value {val!r} is not valid YAML '
                            f'({str(e).splitlines()[0]})') from None
    return parts, value


def apply_overrides(raw: Any, overrides: Any, source: str = '--set') -> Any:
    """Apply overrides (a list of 'a.b.c=value' strings, or a mapping {'a.b.c': value}) to a copy of raw.

    Intermediate mappings are created as needed; a numeric path element indexes a list."""
    out = copy.deepcopy(raw)
    if not overrides:
        return out
    if isinstance(overrides, dict):
        items = []
        for k, v in overrides.items():
            if not isinstance(k, str) or not k or not all(k.split('.')):
                raise ScenarioError(f'{source}: {k!r}: the key path must be dot-separated names')
            items.append((k.split('.'), v))
    elif isinstance(overrides, (list, tuple)):
        items = [parse_set_option(s, source) for s in overrides]
    else:
        raise ScenarioError(f'{source}: overrides must be a list of "key=value" strings or a mapping')
    for parts, value in items:
        node = out
        for i, p in enumerate(parts):
            last = i == len(parts) - 1
            here = '.'.join(parts[:i + 1])
            if isinstance(node, list):
                if not p.isdigit() or int(p) >= len(node):
                    raise ScenarioError(f'{source}: {here}: {p!r} is not an index of a list of {len(node)} items')
                if last:
                    node[int(p)] = value
                else:
                    node = node[int(p)]
            elif isinstance(node, dict):
                if last:
                    node[p] = value
                else:
                    if node.get(p) is None:
                        node[p] = {}
                    node = node[p]
            else:
                raise ScenarioError(f'{source}: {here}: cannot set a key inside {_show(node)}')
    return out


# ----------------------------------------------------------------------------------------------- entry points
def repo_root() -> Path:
    """The repository root (four levels up from this file in ros_ws/src/iac_scenario/iac_scenario/), or
    $IAC_REPO_ROOT."""
    env = os.environ.get('IAC_REPO_ROOT')
    return Path(env) if env else Path(__file__).resolve().parents[4]


def scenario_dir() -> Path:
    return repo_root() / 'scenarios'


def resolve_scenario_path(path_or_name: str | Path) -> Path:
    s = str(path_or_name)
    p = Path(s)
    if p.suffix in ('.yaml', '.yml') or os.sep in s or p.is_file():
        return p
    return scenario_dir() / f'{s}.yaml'


def scenario_from_dict(raw: Any, source: str = '<dict>', overrides: Any = None, base_dir: str = '.',
                       timing: Timing | None = None) -> Scenario:
    """Validate a raw mapping (as read from YAML) -> Scenario; any problem -> ScenarioError."""
    try:
        raw = apply_overrides(raw, overrides)
        if timing is not None and isinstance(raw, dict):
            # the integers replace the file's values; the mapping (stored with the run) records them in seconds
            if timing.macro_step_ns is not None:
                raw['macro_step_s'] = _seconds(timing.macro_step_ns)
            if timing.duration_ns is not None:
                raw['duration_s'] = _seconds(timing.duration_ns)
        return _validate(raw, source, base_dir)
    except ScenarioError:
        raise
    except RecursionError:
        raise ScenarioError(f'{source}: <top level>: nesting too deep') from None


def scenario_from_text(text: str, source: str = '<text>', overrides: Any = None, base_dir: str = '.',
                       timing: Timing | None = None) -> Scenario:
    try:
        raw = yaml_load(text)
    except yaml.YAMLError as e:
        raise ScenarioError(f'{source}: <top level>: not valid YAML: {" ".join(str(e).split())}') from None
    except (ValueError, OverflowError, RecursionError) as e:   # e.g. absurd timestamps / exponents in YAML scalars
        raise ScenarioError(f'{source}: <top level>: not valid YAML: {e}') from None
    return scenario_from_dict(raw, source, overrides, base_dir, timing)


def load_scenario(path_or_name: str | Path, overrides: Any = None, timing: Timing | None = None) -> Scenario:
    """Load scenarios/<name>.yaml (or a path), apply overrides and timing, validate -> Scenario (or ScenarioError)."""
    p = resolve_scenario_path(path_or_name)
    try:
        text = p.read_text(encoding='utf-8')
    except FileNotFoundError:
        have = sorted(x.stem for x in scenario_dir().glob('*.yaml')) if scenario_dir().is_dir() else []
        raise ScenarioError(f'{p}: <file>: no such scenario file (built-in scenarios: {have})') from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f'{p}: <file>: cannot read: {e}') from None
    return scenario_from_text(text, str(p), overrides, base_dir=str(p.parent), timing=timing)
