"""The one model assembly every runner uses: a validated scenario -> its iac_core objects (no ROS, no YAML).

``assemble(scenario) -> Assembly`` creates, deterministically, from an :class:`iac_core.config.Scenario` (as the
config layer ``iac_scenario`` produces it):

* the :class:`iac_core.environment.Environment` (gravity, atmosphere, wind, rotation, flat Earth);
* per vehicle an :class:`AssembledVehicle`: its ``VehicleModel`` (``None`` for a prescribed vehicle; its command and
  schedule checked against the vehicle data's limits), the initial state ``x0 = [r_ecef_m, v_ecef_mps]`` and a
  :class:`CommandProcessor` holding the scenario's command schedule;
* the cable model (``iac_core.cable.make_cable``) with its ``CableParams``, initialized at t = 0: for
  ``init: equilibrium`` the towed static equilibrium (``iac_core.cable.statics.towed_equilibrium``) gives the
  attachment rotation phi and the shape, and the capturing device starts at the equilibrium end point, moving with
  the aircraft (``equilibrium_start``); for ``init: straight`` the CD starts at the end of the undeformed cable
  (body -x rotated by phi);
* the cable's end forces at t = 0 (the interface forces the vehicles start with).

Every runner takes its objects from here: ``reference_run`` integrates the assembly with
``iac_core.monolithic.MonolithicRunner``; the distributed runtime assembles once (run_sim) and hands each
participant the assembled data, from which the participant rebuilds its objects with the functions of this
module (``build_environment``, ``build_vehicle_model``, ``CommandProcessor``, ``make_cable`` + ``set_state``).
So "the same scenario" means the same equations and the same initial state in every runner.

Commands (the same rule in every runner, so distributed and monolithic runs fly identical command histories):
the command applied over macro step k is ``saturate(rate_limit(previous applied, target_k, dt))`` where
``target_k`` is the scheduled command at t_k (or the latest valid external command). Non-finite external commands
are rejected (the last valid one holds); saturated/rate-limited fields are reported.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import numpy as np

from .cable.base import AircraftEnd, CableEnds, CableModel, CableParams, DeviceEnd, cable_frame
from .config import (CableInit, CableModelKind, CableSpec, EnvironmentSpec, FrozenMap, GravityModelKind,
                     InitialKind, InitialState, Scenario, VehicleSpec, VehicleType)
from .constants import NS_PER_S
from .environment import Environment
from .errors import CommandError, ConfigError, IacError, ScenarioError, StateError

__all__ = ['Assembly', 'AssembledVehicle', 'CommandProcessor', 'CommandResult', 'PrescribedMotion', 'assemble',
           'build_environment', 'build_vehicle_model', 'check_command_limits', 'initial_state',
           'core_command_fields', 'vehicle_overrides', 'aircraft_end', 'device_end', 'device_loads',
           'equilibrium_start', 'beam_chord_point', 'initialize_cable', 'cable_outputs', 'cable_params',
           'initial_end_forces', 'restore_cable', 'reference_run',
           'ReferenceResult', 'command_table', 'vehicle_accel', 'EQUILIBRIUM_ITERATIONS']


def _err(source: str, path: str, msg: str) -> ScenarioError:
    return ScenarioError(f'{source}: {path}: {msg}')


# --------------------------------------------------------------------------------------------- environment
def build_environment(spec: EnvironmentSpec) -> Environment:
    """EnvironmentSpec -> Environment."""
    from .atmosphere import make_atmosphere
    from .earth import dcm_ned_from_ecef
    from .gravity import make_gravity
    a = spec.atmosphere
    atm = make_atmosphere('ussa76') if a.model == 'ussa76' else make_atmosphere(
        'constant', density_kgpm3=a.density_kgpm3, temperature_K=a.temperature_K, pressure_Pa=a.pressure_Pa)
    g = spec.gravity
    origin = None
    if spec.flat_earth is not None:
        f = spec.flat_earth
        origin = (math.radians(f.lat_deg), math.radians(f.lon_deg), f.alt_m)
    if g.model == GravityModelKind.UNIFORM:
        if origin is None:
            raise ConfigError('uniform gravity needs a flat-Earth origin (its down axis)')
        c0 = dcm_ned_from_ecef(origin[0], origin[1])
        grav = make_gravity('uniform', g_ecef_mps2=c0.T @ np.array([0.0, 0.0, g.g_mps2]))
    elif g.model == GravityModelKind.EGM96:
        grav = make_gravity('egm96', degree=g.degree)
    else:
        grav = make_gravity(str(g.model))
    turb = None
    if spec.turbulence is not None:
        from .turbulence import TurbulenceField
        t = spec.turbulence
        if t.origin is None:
            raise ConfigError('environment.turbulence: the tangent-plane origin must be resolved by the scenario layer')
        turb = TurbulenceField(t, math.radians(t.origin[0]), math.radians(t.origin[1]), t.origin[2], spec.wind_ned_mps)
    return Environment(grav, atm, spec.wind_ned_mps, earth_rotation=spec.earth_rotation, flat_earth_origin=origin,
                       turbulence=turb)


# --------------------------------------------------------------------------------------------- vehicles
def core_command_fields(values: Mapping[str, float]) -> dict[str, float]:
    """Scenario command fields (angles in deg: alpha_deg, mu_deg, ...) -> iac_core command fields (alpha_rad...)."""
    out = {}
    for k, v in values.items():
        if k.endswith('_deg'):
            out[k[:-4] + '_rad'] = math.radians(v)
        else:
            out[k] = float(v)
    return out


def vehicle_overrides(ov: Mapping[str, Any]) -> dict[str, Any]:
    """Scenario overrides -> iac_core.vehicles.load_vehicle overrides (dotted data-file fields)."""
    out: dict[str, Any] = {}
    for k, v in ov.items():
        if k == 'max_thrust_N':
            out['propulsion.T_ref_N'] = v
        elif k == 'aero':
            note = 'scenario override (constant aerodynamic coefficients)'
            out['aero'] = {'model': 'constant', 'CL': {'value': v['CL'], 'assumption': note},
                           'CD': {'value': v['CD'], 'assumption': note},
                           'CY_beta_per_rad': {'value': v['CY_beta_per_rad'], 'assumption': note}}
        else:
            out[k] = v
    return out


def build_vehicle_model(vspec: VehicleSpec, source: str = '<scenario>') -> Any:
    """VehicleSpec -> iac_core VehicleModel (None for a prescribed vehicle); data/override problems ->
    ScenarioError naming ``source`` and the key path."""
    if vspec.type == VehicleType.PRESCRIBED:
        return None
    from .vehicles import load_vehicle
    try:
        return load_vehicle(vspec.data or str(vspec.type), vehicle_overrides(vspec.overrides))
    except IacError as e:
        raise _err(source, f'vehicles.{vspec.name}.{"overrides" if vspec.overrides else "data"}', str(e)) from None


def check_command_limits(vspec: VehicleSpec, model: Any, source: str = '<scenario>') -> None:
    """The initial command and every schedule step within the vehicle data's own limits (ScenarioError)."""
    if model is None:
        return
    entries = [('command', vspec.command)] + [(f'schedule[{i}]', s.values) for i, s in enumerate(vspec.schedule)]
    for where, vals in entries:
        for k, val in core_command_fields(vals).items():
            if k not in model.limits:
                raise _err(source, f'vehicles.{vspec.name}.{where}', f'{k} is not a command of {model.name}')
            lo, hi = model.limits[k]
            if not lo <= val <= hi:
                unit, f = ('deg', math.degrees) if k.endswith('_rad') else ('', float)
                key = k[:-4] + '_deg' if k.endswith('_rad') else k
                raise _err(source, f'vehicles.{vspec.name}.{where}.{key}',
                           f'{f(val):g} is outside the {model.name} limits [{f(lo):g}, {f(hi):g}] {unit}'.rstrip())


def _given(v: float | None) -> float:
    """A field the loader sets for this kind of initial state."""
    if v is None:
        raise ConfigError('incomplete geodetic initial state (the scenario loader sets every field)')
    return v


def initial_state(init: InitialState) -> np.ndarray:
    """InitialState (geodetic or ecef) -> x0 = [r_ecef_m, v_ecef_mps] (6,).

    Geodetic: r from (lat, lon, alt) on WGS84; ground velocity in NED V (cos g cos chi, cos g sin chi, -sin g)."""
    from .earth import dcm_ned_from_ecef, ecef_from_geodetic
    if init.kind == InitialKind.ECEF:
        return np.concatenate((np.asarray(init.r_ecef_m, float), np.asarray(init.v_ecef_mps, float)))
    if init.kind != InitialKind.GEODETIC:
        raise ConfigError(f'initial state of kind {init.kind!r} is placed by the cable (assembly.assemble)')
    lat, lon = math.radians(_given(init.lat_deg)), math.radians(_given(init.lon_deg))
    g, c = math.radians(_given(init.gamma_deg)), math.radians(_given(init.chi_deg))
    v_ned = _given(init.speed_mps) * np.array([math.cos(g) * math.cos(c), math.cos(g) * math.sin(c), -math.sin(g)])
    r = ecef_from_geodetic(lat, lon, _given(init.alt_m))
    return np.concatenate((r, dcm_ned_from_ecef(lat, lon).T @ v_ned))


@dataclass(frozen=True)
class PrescribedMotion:
    """Constant velocity relative to the rotating Earth: r(t) = r0 + v0 t, v(t) = v0 (verification vehicle)."""
    x0: np.ndarray

    def state_at(self, t_s: float) -> np.ndarray:
        return np.concatenate((self.x0[:3] + self.x0[3:] * t_s, self.x0[3:]))


@dataclass
class CommandResult:
    command: Any                      # the iac_core command applied over the step
    saturated: tuple = ()             # fields clamped to the vehicle limits
    rate_limited: tuple = ()          # fields limited by the rate limits
    rejected: str = ''                # non-empty: an external command was rejected (reason), the last valid holds
    source: str = 'schedule'


class CommandProcessor:
    """The command a vehicle flies per macro step (deterministic; see the module docstring).

    ``next(k, t_ns, external=None)`` is called once per step k in increasing order. ``external`` is an optional
    dict of iac_core command fields (e.g. from a guidance node): it replaces the schedule's target for the given
    fields from this step on (field-wise, latest wins) if every value is finite; otherwise it is rejected."""

    def __init__(self, vehicle_model: Any, vspec: VehicleSpec, dt_ns: int):
        self.model = vehicle_model
        self.spec = vspec
        self.dt_s = dt_ns / NS_PER_S
        self._steps = [(s.t_ns, core_command_fields(s.values)) for s in vspec.schedule]
        self._initial = core_command_fields(vspec.command)
        self._external: dict[str, float] = {}
        self._ext_source = ''
        self.prev = None
        self.last_k = -1
        if vehicle_model is not None:
            self.prev, _ = vehicle_model.saturate_command(vehicle_model.make_command(self._initial))

    def scheduled(self, t_ns: int) -> dict[str, float]:
        out = dict(self._initial)
        for t, vals in self._steps:
            if t > t_ns:
                break
            out.update(vals)
        return out

    def next(self, k: int, t_ns: int, external: Mapping[str, float] | None = None, source: str = '') -> CommandResult:
        if self.model is None:
            return CommandResult(None)
        if k != self.last_k + 1:
            raise CommandError(f'{self.spec.name}: command steps must be consecutive (got {k} after {self.last_k})')
        self.last_k = k
        rejected = ''
        if external:
            bad = [f for f, v in external.items() if not (isinstance(v, (int, float)) and math.isfinite(v))]
            unknown = sorted(set(external) - set(self.model.command_fields))
            if bad or unknown:
                rejected = (f'{self.spec.name} command from {source or "?"} at step {k} rejected: '
                            + (f'non-finite {bad}' if bad else f'unknown fields {unknown}')
                            + '; the last valid command holds')
            else:
                self._external.update({f: float(v) for f, v in external.items()})
                self._ext_source = source
        target = self.scheduled(t_ns)
        target.update(self._external)
        cmd = self.model.make_command(target)
        # rate limits from the previously applied command (at k = 0: the scenario's initial command, so an
        # external command cannot jump the vehicle at the first step either)
        cmd, rate_limited = self.model.rate_limit_command(self.prev, cmd, self.dt_s)
        cmd, saturated = self.model.saturate_command(cmd)
        self.prev = cmd
        return CommandResult(cmd, saturated, rate_limited, rejected, self._ext_source or 'schedule')


@dataclass
class AssembledVehicle:
    name: str
    type: VehicleType
    spec: VehicleSpec
    model: Any                        # VehicleModel or None (prescribed)
    x0: np.ndarray | None
    prescribed: PrescribedMotion | None = None

    def command_processor(self, dt_ns: int) -> CommandProcessor:
        return CommandProcessor(self.model, self.spec, dt_ns)

    def placed(self) -> np.ndarray:
        """x0, once the vehicle is placed (the cable's CD: by the cable's initialization)."""
        if self.x0 is None:
            raise StateError(f'vehicle {self.name} is not placed yet (its initial state comes from the cable)')
        return self.x0


@dataclass
class Assembly:
    scenario: Scenario
    environment: Environment
    vehicles: dict[str, AssembledVehicle]            # file order
    cable: CableModel | None = None                  # initialized at t = 0
    cable_params: CableParams | None = None          # resolved (phi from the equilibrium)
    cable_options: FrozenMap = field(default_factory=FrozenMap)   # make_cable options (rigid: the CD's mass)
    cable_link: tuple[str, str] | None = None
    equilibrium: Any = None                          # TowedEquilibrium when cable.init = equilibrium
    ends0: CableEnds | None = None                   # CableEnds at t = 0
    initial_forces: dict[str, np.ndarray] = field(default_factory=dict)   # vehicle -> cable force at t = 0 [N, ECEF]

    @property
    def dt_ns(self) -> int:
        return self.scenario.macro_step_ns

    @property
    def dt_s(self) -> float:
        return self.scenario.macro_step_s

    def initial_commands(self) -> dict[str, Any]:
        return {n: (b.command_processor(self.dt_ns).prev if b.model is not None else None)
                for n, b in self.vehicles.items()}


def vehicle_accel(model: Any, x: np.ndarray, command: Any, env: Any, f_ext_ecef_N: Any = None) -> np.ndarray:
    """dv/dt [m/s^2] at state x (rotating frame) incl. an external force."""
    from .dynamics import state_derivative
    return state_derivative(0.0, x, model, command, env, None if f_ext_ecef_N is None else np.asarray(f_ext_ecef_N))[3:]


def aircraft_end(model: Any, x: np.ndarray, command: Any, env: Any, f_ext_ecef_N: Any = None) -> AircraftEnd:
    """iac_core.cable.AircraftEnd of an aircraft state (attitude from the commanded heading/pitch)."""
    from .dynamics import vehicle_outputs
    o = vehicle_outputs(0.0, x, model, command, env, f_ext_ecef_N)
    return AircraftEnd(x[:3], x[3:], o.dcm_body_from_ecef, o.omega_body_radps, o.accel_ecef_mps2)


def device_end(x: np.ndarray, a_ecef_mps2: Any = (0.0, 0.0, 0.0)) -> DeviceEnd:
    return DeviceEnd(x[:3], x[3:], np.asarray(a_ecef_mps2, dtype=float))


# --------------------------------------------------------------------------------------------- cable
def cable_params(spec: CableSpec, source: str = '<scenario>') -> CableParams:
    """CableSpec -> CableParams (phi from ``phi_deg``; the equilibrium replaces it)."""
    kw: dict[str, Any] = dict(spec.params)
    kw['attachment_offset_body_m'] = tuple(spec.attachment_offset_body_m)
    if spec.phi_deg is not None:
        kw['phi_rad'] = math.radians(spec.phi_deg)
    try:
        return CableParams(**kw)
    except IacError as e:
        raise _err(source, 'cable.params', str(e)) from None


def device_loads(cd_model: Any, cd_cmd: Any, x: np.ndarray, env: Any) -> tuple[float, float]:
    """(drag along the flow [N], net downward load = weight - lift [N]) of the CD at state x.

    The aerodynamic force plus the weight is split into its (oblique) components along the relative flow (drag)
    and the local down axis (weight - lift), the two loads of ``cable.statics.towed_equilibrium``
    (``statics.device_loads_in_plane``: exact also when the flow is not horizontal, where orthogonal projections
    are off by the flight-path angle times the other load)."""
    from .cable.statics import device_loads_in_plane, equilibrium_plane
    from .dynamics import vehicle_outputs
    o = vehicle_outputs(0.0, x, cd_model, cd_cmd, env)
    g = np.asarray(env.sample(x[:3]).gravity_ecef_mps2[0], dtype=float)
    f = np.asarray(o.f_aero_thrust_ecef_N, dtype=float)
    drag, weight = device_loads_in_plane(f + cd_model.mass_kg * g, equilibrium_plane(x[:3], x[3:], env))
    return float(drag), float(weight)


EQUILIBRIUM_ITERATIONS = 4


def equilibrium_start(params: CableParams, ac_end: AircraftEnd, ac: AssembledVehicle, ac_cmd: Any,
                      cd: AssembledVehicle, cd_cmd: Any, env: Any) -> tuple[Any, CableParams, np.ndarray]:
    """Towed static equilibrium (``iac_core.cable.statics``) with the CD's own aerodynamic loads ->
    (TowedEquilibrium, params with its phi, the CD state at its end point).

    The CD's drag and lift depend on where it flies, which depends on the equilibrium: a fixed-point iteration
    (EQUILIBRIUM_ITERATIONS passes from a start 300 m straight behind; the CD's air data change by ~1e-5 relative
    over the ~10-50 m height differences involved, so the end point converges to well below a millimetre).
    phi = the chord angle minus the AC body pitch (``TowedEquilibrium.phi_chord_rad``): the modal beam's floating
    frame is aligned with the chord so its elastic coordinates start small."""
    from .cable import statics
    from .dynamics import vehicle_outputs
    o_ac = vehicle_outputs(0.0, ac.placed(), ac.model, ac_cmd, env)
    r_att, v_att, _ = cable_frame(params, ac_end)
    es = env.sample(r_att)
    g = np.asarray(es.gravity_ecef_mps2[0], dtype=float)
    gn = float(np.linalg.norm(g))
    v_air = v_att - es.wind_ecef_mps[0]
    x_cd = np.concatenate((r_att - params.length_m * v_air / np.linalg.norm(v_air), v_att))
    eq: Any = None
    for _ in range(EQUILIBRIUM_ITERATIONS):
        drag, w_eff = device_loads(cd.model, cd_cmd, x_cd, env)
        eq = statics.towed_equilibrium(float(np.linalg.norm(v_air)), float(es.density_kgpm3[0]), max(drag, 0.0),
                                       w_eff, params, gravity_mps2=gn, flight_path_angle_rad=float(o_ac.gamma_rad),
                                       body_pitch_rad=float(o_ac.theta_rad))
        pts, vel = statics.equilibrium_points_ecef(params, r_att, v_att, env, [params.length_m], equilibrium=eq)
        x_cd = np.concatenate((pts[-1], vel[-1]))
    params = replace(params, phi_rad=float(eq.phi_chord_rad))
    return eq, params, x_cd


def beam_chord_point(params: CableParams, ac_end: AircraftEnd, eq: Any, x_cd: np.ndarray,
                     stretch: bool = True) -> np.ndarray:
    """CD start point for the rigid cable: on the statics chord (phi = chord angle - pitch) at the unstretched
    length plus (``stretch``) the static stretch of the mean tension (T L / EA). (The modal beam places the CD at
    its own static equilibrium: ``ModalBeamCable.initialize`` returns the DeviceEnd.)"""
    r_att, v_att, c_ce = cable_frame(params, ac_end)
    t_mean = 0.5 * (eq.tension_aircraft_N + eq.tension_device_N)
    length = params.length_m * (1.0 + (t_mean / params.ea_N if stretch else 0.0))   # rigid: exactly L
    return np.concatenate((r_att + length * c_ce[0], x_cd[3:]))


def initialize_cable(cab: CableModel, ends: CableEnds, env: Any, mode: CableInit, eq: Any,
                     cd: AssembledVehicle, cd_cmd: Any) -> DeviceEnd | None:
    """``cab.initialize`` with what its signature takes (the CableModel contract): the statics ``equilibrium``,
    the CD's own load on the cable in steady motion ``device_load(r, v, a) = m (a_own(r, v) - a)`` (its
    aerodynamics, gravity and Coriolis force: the vehicle's own acceleration without the cable) and
    ``device_mass_kg``."""
    import inspect
    kw: dict[str, Any] = {}
    accepted = inspect.signature(cab.initialize).parameters
    if mode == CableInit.EQUILIBRIUM:
        m = cd.model.mass_kg

        def device_load(r: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
            return m * (vehicle_accel(cd.model, np.concatenate((r, v)), cd_cmd, env) - a)
        for name, value in (('equilibrium', eq), ('device_mass_kg', m), ('device_load', device_load)):
            if name in accepted:
                kw[name] = value
    return cab.initialize(ends, env, mode=str(mode), **kw)


def cable_outputs(cab: CableModel, ends: CableEnds, env: Any) -> Any:
    """``cab.outputs`` with the environment where the model takes it (the CableModel contract)."""
    import inspect
    outputs: Any = cab.outputs
    if 'env' in inspect.signature(outputs).parameters:
        return outputs(ends, env)
    return outputs(ends)


def initial_end_forces(cab: CableModel, ends: CableEnds, env: Any) -> Any:
    """The cable's end forces at t = 0 (EndForces): the interface forces the vehicles start with. It is the model's
    last evaluation in the assembly: a model that keeps the environment of its last evaluation (the rigid and
    lumped-mass cables' ``outputs(ends)``) holds this one at t = 0 (see :func:`restore_cable`)."""
    return cab.derivative(0.0, cab.get_state(), ends, env)[1]


def restore_cable(model: CableModelKind, params: CableParams, options: Mapping[str, Any], state0: Any,
                  ends0: CableEnds, env: Any) -> CableModel:
    """The assembled cable rebuilt from its data (a participant's configuration): ``make_cable`` with the resolved
    parameters and options, ``set_state`` with the initial state, and the assembly's last evaluation
    (:func:`initial_end_forces`) replayed, so the model is in the state the assembly left it in (no second
    initialization or equilibrium). Tested: the same steps and outputs bit for bit."""
    from .cable import make_cable
    cab = make_cable(str(model), params, **options)
    cab.set_state(np.asarray(state0, dtype=float))
    initial_end_forces(cab, ends0, env)
    return cab


def _assemble_cable(scenario: Scenario, spec: CableSpec, vehicles: Mapping[str, AssembledVehicle],
                    env: Any) -> dict[str, Any]:
    """Create and initialize the cable; place the CD -> the Assembly's cable fields and the CD's x0."""
    from . import cable as cable_pkg
    src = scenario.source
    ac_name, cd_name = spec.link
    ac, cd = vehicles[ac_name], vehicles[cd_name]
    params = cable_params(spec, src)
    ac_cmd = ac.command_processor(scenario.macro_step_ns).prev
    cd_cmd = cd.command_processor(scenario.macro_step_ns).prev
    ac_end = aircraft_end(ac.model, ac.placed(), ac_cmd, env)
    eq = None
    try:
        if spec.init == CableInit.EQUILIBRIUM:
            eq, params, x_cd = equilibrium_start(params, ac_end, ac, ac_cmd, cd, cd_cmd, env)
        else:
            r_att, v_att, c_ce = cable_frame(params, ac_end)
            r_cd = r_att + params.length_m * c_ce[0]
            w_ecef = ac_end.dcm_body_from_ecef.T @ ac_end.omega_body_radps
            x_cd = np.concatenate((r_cd, v_att + np.cross(w_ecef, r_cd - r_att)))
        options = dict(spec.options)
        if spec.model == CableModelKind.RIGID:
            options.setdefault('device_mass_kg', cd.model.mass_kg)     # the penalty joint's frequency is w.r.t. it
        cab = cable_pkg.make_cable(str(spec.model), params, **options)
        # the CD starts moving with the attachment: its acceleration is the AC's (the cable then balances its
        # aerodynamic loads); only the positions of ends0 matter downstream (cable request points at k = 0)
        if spec.init == CableInit.EQUILIBRIUM and spec.model == CableModelKind.RIGID:
            x_cd = beam_chord_point(params, ac_end, eq, x_cd, stretch=False)
        ends = CableEnds(ac_end, device_end(x_cd, ac_end.a_ecef_mps2))
        dev = initialize_cable(cab, ends, env, spec.init, eq, cd, cd_cmd)
        if dev is not None:
            # the model placed the CD at its own static solution (CableModel.initialize contract); once more with
            # the AC's acceleration including that cable's pull (the frame inertia of the cable and the CD)
            x_cd = np.concatenate((dev.r_ecef_m, dev.v_ecef_mps))
            f_ac = cab.derivative(0.0, cab.get_state(), CableEnds(ac_end, device_end(x_cd)), env)[1]
            ac_end = aircraft_end(ac.model, ac.placed(), ac_cmd, env, f_ac.force_on_aircraft_ecef_N)
            dev = initialize_cable(cab, CableEnds(ac_end, device_end(x_cd, ac_end.a_ecef_mps2)), env, spec.init,
                                   eq, cd, cd_cmd)
            assert dev is not None      # the same model returned a DeviceEnd a moment ago
            x_cd = np.concatenate((dev.r_ecef_m, dev.v_ecef_mps))
            ends = CableEnds(ac_end, device_end(x_cd, ac_end.a_ecef_mps2))
        # what the initialization chose that a rebuilt model needs (the modal beam's towed test weight)
        options.update(getattr(cab, 'restore_options', dict)())
    except ScenarioError:
        raise
    except (IacError, TypeError) as e:
        raise _err(src, 'cable', f'cannot build the {spec.model} cable ({spec.init}): {e}') from None
    try:
        ef = initial_end_forces(cab, ends, env)
    except IacError as e:
        raise _err(src, 'cable', f'initial end forces of the {spec.model} cable: {e}') from None
    return {'cable': cab, 'cable_params': params, 'cable_options': FrozenMap(options), 'cable_link': tuple(spec.link),
            'equilibrium': eq, 'ends0': ends, 'x_cd': x_cd,
            'initial_forces': {ac_name: np.asarray(ef.force_on_aircraft_ecef_N, dtype=float),
                               cd_name: np.asarray(ef.force_on_device_ecef_N, dtype=float)}}


def assemble(scenario: Scenario, check_stability: bool = True) -> Assembly:
    """Scenario -> Assembly (every problem -> ScenarioError naming the file and the key path).

    The scenario comes validated from the config layer; what is checked here is what only the models know: the
    vehicle data files and their command limits, the cable model's options and its initialization, and, before
    step 0 (``iac_core.stability``), that no vehicle or cable point starts below the ground and (unless
    ``check_stability`` is false: for measuring the limits, scripts/stability_sweep.py) that the macro step is
    within every stability limit of the coupled system."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f'assemble() takes an iac_core.config.Scenario (iac_scenario.load_scenario), got '
                        f'{type(scenario).__name__}')
    # the start (initial states, the cable's equilibrium, the initial interface forces) is the steady state in the
    # mean wind: turbulence is a disturbance served from step 0 on (a frozen turbulent field has no steady towed
    # equilibrium -- the cable moves through it); the assembly's environment is the environment without it
    env = build_environment(scenario.environment).mean()
    vehicles: dict[str, AssembledVehicle] = {}
    for v in scenario.vehicles:
        model = build_vehicle_model(v, scenario.source)
        check_command_limits(v, model, scenario.source)
        if v.initial is None:     # pragma: no cover - the loader guarantees an initial state or a cable placement
            raise _err(scenario.source, f'vehicles.{v.name}.initial', 'missing')
        x0 = initial_state(v.initial) if v.initial.kind != InitialKind.CABLE else None
        prescribed = PrescribedMotion(x0) if x0 is not None and v.type == VehicleType.PRESCRIBED else None
        vehicles[v.name] = AssembledVehicle(v.name, v.type, v, model, x0, prescribed)
    out = Assembly(scenario, env, vehicles)
    if scenario.cable is not None:
        c = _assemble_cable(scenario, scenario.cable, vehicles, env)
        vehicles[scenario.cable.link[1]].x0 = c.pop('x_cd')
        for k, v in c.items():
            setattr(out, k, v)
    for b in vehicles.values():
        if b.x0 is None:     # pragma: no cover - the loader guarantees a placement
            raise _err(scenario.source, f'vehicles.{b.name}.initial', 'missing')
    from .stability import check_ground, check_macro_step
    check_ground(out)
    if check_stability:
        check_macro_step(out)
    return out


# --------------------------------------------------------------------------------------------- reference
@dataclass
class ReferenceResult:
    """The monolithic reference at every macro step t_k = k dt (k = 0..K)."""
    assembly: Assembly
    times_ns: np.ndarray
    states: dict                      # name -> (K+1, 6)
    outputs: dict                     # name -> {VehicleOutputs field: array}; prescribed: {}
    commands: dict                    # name -> list of the applied iac_core commands per step (K entries)
    cable_outputs: dict = field(default_factory=dict)
    result: Any = None                # iac_core.monolithic.MonolithicResult


def command_table(b: Assembly) -> dict[str, list]:
    """Per vehicle the applied commands of steps 0..K-1 (``CommandProcessor`` on the schedule alone)."""
    s = b.scenario
    out = {}
    for n, v in b.vehicles.items():
        if v.model is None:
            continue
        cp = v.command_processor(s.macro_step_ns)
        out[n] = [cp.next(k, k * s.macro_step_ns).command for k in range(s.n_steps)]
    return out


def _switches(cmds: list, dt_s: float) -> list:
    """[(t_k, command)] at the steps where the command changes (MonolithicRunner's schedule form)."""
    out: list = []
    for k, c in enumerate(cmds):
        if not out or c != out[-1][1]:
            out.append((k * dt_s, c))
    return out


def reference_run(assembly: Assembly | Scenario, rtol: float | None = None, **runner_kw: Any) -> ReferenceResult:
    """Integrate the assembly with ``iac_core.monolithic.MonolithicRunner`` (solve_ivp with error control; ``rtol``
    None: ``iac_core.monolithic.REFERENCE_RTOL``, atol scaled with it).

    The vehicles fly exactly the distributed runtime's command history (the per-step ``CommandProcessor`` output,
    rate limits included, as a piecewise-constant schedule switching at the macro-step boundaries); prescribed
    vehicles move analytically. Outputs at every macro step. A Scenario is assembled first (the assembly's cable
    is integrated in place: assemble again for a second run)."""
    from .monolithic import REFERENCE_RTOL, MonolithicRunner
    b = assembly if isinstance(assembly, Assembly) else assemble(assembly)
    s = b.scenario
    if s.environment.turbulence is not None:
        raise ConfigError('environment.turbulence: the monolithic reference does not model turbulence yet (it samples '
                          'the environment continuously in time; the distributed modes serve it at every macro step); '
                          'remove environment.turbulence to compare with the reference')
    table = command_table(b)
    veh = {n: (v.model, v.x0, _switches(table[n], s.macro_step_s)) for n, v in b.vehicles.items()
           if v.model is not None}
    k_all = np.arange(s.n_steps + 1)
    times_ns = k_all * s.macro_step_ns
    states, outputs, res, cable_out = {}, {}, None, {}
    if veh:
        runner = MonolithicRunner(b.environment, veh, cable=b.cable, cable_link=b.cable_link or ('ac', 'cd'),
                                  rtol=REFERENCE_RTOL if rtol is None else rtol, **runner_kw)
        res = runner.run(s.duration_s, s.macro_step_s)
        if res.times_s.shape[0] != k_all.shape[0]:
            raise StateError(f'reference run returned {res.times_s.shape[0]} output times, expected {k_all.shape[0]}')
        states.update(res.states)
        outputs.update(res.outputs)
        cable_out = res.cable_outputs
    for n, v in b.vehicles.items():
        if v.model is None:
            motion = PrescribedMotion(v.placed())
            states[n] = np.stack([motion.state_at(k * s.macro_step_s) for k in k_all])
            outputs[n] = {}
    return ReferenceResult(b, times_ns, states, outputs, table, cable_out, res)
