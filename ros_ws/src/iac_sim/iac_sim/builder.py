"""Scenario -> iac_core objects (pure Python, no rclpy).

``build(scenario) -> BuiltScenario`` creates, deterministically (every node of a distributed run calls it with the
same scenario and gets bit-identical objects):

* the :class:`iac_core.environment.Environment` (gravity, atmosphere, wind, rotation, flat Earth);
* per vehicle a :class:`BuiltVehicle`: its ``VehicleModel`` (``None`` for a prescribed vehicle), the initial state
  ``x0 = [r_ecef_m, v_ecef_mps]`` and a :class:`CommandProcessor` holding the scenario's command schedule;
* the cable model (``iac_core.cable.make_cable``) with its ``CableParams``, initialized at t = 0: for
  ``init: equilibrium`` the towed static equilibrium (``iac_core.cable.statics.towed_equilibrium``) gives the
  attachment rotation phi and the shape, and the capturing device starts at the equilibrium end point, moving with
  the aircraft; for ``init: straight`` the CD starts at the end of the undeformed cable (body -x rotated by phi).

``reference_run(scenario)`` integrates the same objects with ``iac_core.monolithic.MonolithicRunner``.

Commands (the same rule in every runner, so distributed and monolithic runs fly identical command histories):
the command applied over macro step k is ``saturate(rate_limit(previous applied, target_k, dt))`` where
``target_k`` is the scheduled command at t_k (or the latest valid external command). Non-finite external commands
are rejected (the last valid one holds); saturated/rate-limited fields are reported.
"""
import math
from dataclasses import dataclass, field, replace

import numpy as np

from iac_core.environment import Environment
from iac_core.errors import CommandError, ConfigError, IacError, StateError

from .scenario import NS_PER_S, ScenarioError, Scenario, load_scenario

__all__ = ['BuiltScenario', 'BuiltVehicle', 'CommandProcessor', 'CommandResult', 'PrescribedMotion', 'build',
           'build_environment', 'build_vehicle_model', 'initial_state', 'core_command_fields', 'reference_run',
           'ReferenceResult', 'command_table', 'aircraft_end', 'device_end', 'vehicle_accel', 'node_specs']


def _err(scenario, path, msg):
    return ScenarioError(f'{scenario.source}: {path}: {msg}')


# --------------------------------------------------------------------------------------------- environment
def build_environment(spec):
    """EnvironmentSpec -> Environment."""
    from iac_core.atmosphere import make_atmosphere
    from iac_core.earth import dcm_ned_from_ecef
    from iac_core.gravity import make_gravity
    a = spec.atmosphere
    atm = make_atmosphere('ussa76') if a.model == 'ussa76' else make_atmosphere(
        'constant', density_kgpm3=a.density_kgpm3, temperature_K=a.temperature_K, pressure_Pa=a.pressure_Pa)
    g = spec.gravity
    origin = None
    if spec.flat_earth is not None:
        f = spec.flat_earth
        origin = (math.radians(f.lat_deg), math.radians(f.lon_deg), f.alt_m)
    if g.model == 'uniform':
        c0 = dcm_ned_from_ecef(origin[0], origin[1])
        grav = make_gravity('uniform', g_ecef_mps2=c0.T @ np.array([0.0, 0.0, g.g_mps2]))
    elif g.model == 'egm96':
        grav = make_gravity('egm96', degree=g.degree)
    else:
        grav = make_gravity(g.model)
    return Environment(grav, atm, spec.wind_ned_mps, earth_rotation=spec.earth_rotation, flat_earth_origin=origin)


# --------------------------------------------------------------------------------------------- vehicles
def core_command_fields(values):
    """Scenario command fields (angles in deg: alpha_deg, mu_deg, ...) -> iac_core command fields (alpha_rad...)."""
    out = {}
    for k, v in values.items():
        if k.endswith('_deg'):
            out[k[:-4] + '_rad'] = math.radians(v)
        else:
            out[k] = float(v)
    return out


def _vehicle_overrides(ov):
    """Scenario overrides -> iac_core.vehicles.load_vehicle overrides (dotted data-file fields)."""
    out = {}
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


def build_vehicle_model(scenario, vspec):
    """VehicleSpec -> iac_core VehicleModel (None for a prescribed vehicle); data/override problems -> ScenarioError."""
    if vspec.type == 'prescribed':
        return None
    from iac_core.vehicles import load_vehicle
    try:
        return load_vehicle(vspec.data or vspec.type, _vehicle_overrides(vspec.overrides))
    except IacError as e:
        raise _err(scenario, f'vehicles.{vspec.name}.{"overrides" if vspec.overrides else "data"}', str(e)) from None


def initial_state(init):
    """InitialState (geodetic or ecef) -> x0 = [r_ecef_m, v_ecef_mps] (6,).

    Geodetic: r from (lat, lon, alt) on WGS84; ground velocity in NED V (cos g cos chi, cos g sin chi, -sin g)."""
    from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic
    if init.kind == 'ecef':
        return np.concatenate((np.asarray(init.r_ecef_m, float), np.asarray(init.v_ecef_mps, float)))
    if init.kind != 'geodetic':
        raise ConfigError(f'initial state of kind {init.kind!r} is placed by the cable (builder.build)')
    lat, lon = math.radians(init.lat_deg), math.radians(init.lon_deg)
    g, c = math.radians(init.gamma_deg), math.radians(init.chi_deg)
    v_ned = init.speed_mps * np.array([math.cos(g) * math.cos(c), math.cos(g) * math.sin(c), -math.sin(g)])
    r = ecef_from_geodetic(lat, lon, init.alt_m)
    return np.concatenate((r, dcm_ned_from_ecef(lat, lon).T @ v_ned))


@dataclass(frozen=True)
class PrescribedMotion:
    """Constant velocity relative to the rotating Earth: r(t) = r0 + v0 t, v(t) = v0 (verification vehicle)."""
    x0: np.ndarray

    def state_at(self, t_s):
        return np.concatenate((self.x0[:3] + self.x0[3:] * t_s, self.x0[3:]))


@dataclass
class CommandResult:
    command: object                   # the iac_core command applied over the step
    saturated: tuple = ()             # fields clamped to the vehicle limits
    rate_limited: tuple = ()          # fields limited by the rate limits
    rejected: str = ''                # non-empty: an external command was rejected (reason), the last valid holds
    source: str = 'schedule'


class CommandProcessor:
    """The command a vehicle flies per macro step (deterministic; see the module docstring).

    ``next(k, t_ns, external=None)`` is called once per step k in increasing order. ``external`` is an optional
    dict of iac_core command fields (e.g. from a guidance node): it replaces the schedule's target for the given
    fields from this step on (field-wise, latest wins) if every value is finite; otherwise it is rejected."""

    def __init__(self, vehicle_model, vspec, dt_ns):
        self.model = vehicle_model
        self.spec = vspec
        self.dt_s = dt_ns / NS_PER_S
        self._steps = [(s.t_ns, core_command_fields(s.values)) for s in vspec.schedule]
        self._initial = core_command_fields(vspec.command)
        self._external = {}
        self._ext_source = ''
        self.prev = None
        self.last_k = -1
        if vehicle_model is not None:
            self.prev, _ = vehicle_model.saturate_command(vehicle_model.make_command(self._initial))

    def scheduled(self, t_ns):
        out = dict(self._initial)
        for t, vals in self._steps:
            if t > t_ns:
                break
            out.update(vals)
        return out

    def next(self, k, t_ns, external=None, source=''):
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
class BuiltVehicle:
    name: str
    type: str
    spec: object
    model: object                     # VehicleModel or None (prescribed)
    x0: np.ndarray
    prescribed: PrescribedMotion = None

    def command_processor(self, dt_ns):
        return CommandProcessor(self.model, self.spec, dt_ns)


@dataclass
class BuiltScenario:
    scenario: Scenario
    environment: Environment
    vehicles: dict                    # name -> BuiltVehicle (file order)
    cable: object = None              # initialized CableModel or None
    cable_params: object = None
    cable_link: tuple = None
    equilibrium: object = None        # TowedEquilibrium when cable.init = equilibrium
    ends0: object = None              # CableEnds at t = 0
    initial_forces: dict = field(default_factory=dict)   # vehicle name -> cable force on it at t = 0 [N, ECEF]
    notes: list = field(default_factory=list)

    @property
    def dt_ns(self):
        return self.scenario.macro_step_ns

    @property
    def dt_s(self):
        return self.scenario.macro_step_s

    def initial_commands(self):
        return {n: (b.command_processor(self.dt_ns).prev if b.model is not None else None)
                for n, b in self.vehicles.items()}


def vehicle_accel(model, x, command, env, f_ext_ecef_N=None):
    """dv/dt [m/s^2] at state x (rotating frame) incl. an external force."""
    from iac_core.dynamics import state_derivative
    return state_derivative(0.0, x, model, command, env, None if f_ext_ecef_N is None else np.asarray(f_ext_ecef_N))[3:]


def aircraft_end(model, x, command, env, f_ext_ecef_N=None):
    """iac_core.cable.AircraftEnd of an aircraft state (attitude from the commanded heading/pitch)."""
    from iac_core.cable import AircraftEnd
    from iac_core.dynamics import vehicle_outputs
    o = vehicle_outputs(0.0, x, model, command, env, f_ext_ecef_N)
    return AircraftEnd(x[:3], x[3:], o.dcm_body_from_ecef, o.omega_body_radps, o.accel_ecef_mps2)


def device_end(x, a_ecef_mps2=(0.0, 0.0, 0.0)):
    from iac_core.cable import DeviceEnd
    return DeviceEnd(x[:3], x[3:], np.asarray(a_ecef_mps2, dtype=float))


def _cable_params(scenario, spec):
    from iac_core.cable import CableParams
    kw = dict(spec.params)
    kw['attachment_offset_body_m'] = tuple(spec.attachment_offset_body_m)
    if spec.phi_deg is not None:
        kw['phi_rad'] = math.radians(spec.phi_deg)
    try:
        return CableParams(**kw)
    except IacError as e:
        raise _err(scenario, 'cable.params', str(e)) from None


def _init_cable(scenario, built, spec, env):
    """Create and initialize the cable; place the CD -> (cable, params, equilibrium, x_cd0, ends0)."""
    from iac_core import cable as cable_pkg
    from iac_core.cable import CableEnds
    from iac_core.cable.base import cable_frame
    ac_name, cd_name = spec.link
    ac, cd = built[ac_name], built[cd_name]
    params = _cable_params(scenario, spec)
    ac_cmd = ac.command_processor(scenario.macro_step_ns).prev
    cd_cmd = cd.command_processor(scenario.macro_step_ns).prev
    ac_end = aircraft_end(ac.model, ac.x0, ac_cmd, env)
    eq = None
    try:
        if spec.init == 'equilibrium':
            eq, params, x_cd = _equilibrium(scenario, params, ac_end, ac, ac_cmd, cd, cd_cmd, env)
        else:
            r_att, v_att, c_ce = cable_frame(params, ac_end)
            r_cd = r_att + params.length_m * c_ce[0]
            w_ecef = ac_end.dcm_body_from_ecef.T @ ac_end.omega_body_radps
            x_cd = np.concatenate((r_cd, v_att + np.cross(w_ecef, r_cd - r_att)))
        options = dict(spec.options)
        if spec.model == 'rigid':
            options.setdefault('device_mass_kg', cd.model.mass_kg)     # the penalty joint's frequency is w.r.t. it
        cab = cable_pkg.make_cable(spec.model, params, **options)
        # the CD starts moving with the attachment: its acceleration is the AC's (the cable then balances its
        # aerodynamic loads); only the positions of ends0 matter downstream (cable request points at k = 0)
        ends = CableEnds(ac_end, device_end(x_cd, ac_end.a_ecef_mps2))
        if spec.init == 'equilibrium' and spec.model in ('modal_beam', 'rigid'):
            x_cd = _beam_chord_point(params, ac_end, eq, x_cd, stretch=spec.model == 'modal_beam')
            ends = CableEnds(ac_end, device_end(x_cd, ac_end.a_ecef_mps2))
        dev = _initialize_cable(cab, ends, env, spec.init, eq)
        if dev is not None:
            # the model placed the CD at its own static solution (CableModel.initialize contract)
            x_cd = np.concatenate((dev.r_ecef_m, dev.v_ecef_mps))
            ends = CableEnds(ac_end, device_end(x_cd, ac_end.a_ecef_mps2))
    except ScenarioError:
        raise
    except (IacError, TypeError) as e:
        raise _err(scenario, 'cable', f'cannot build the {spec.model} cable ({spec.init}): {e}') from None
    return cab, params, eq, x_cd, ends


def _device_loads(cd_model, cd_cmd, x, env):
    """(drag along the flow [N], net downward load = weight - lift [N], airspeed, density) of the CD at state x.

    The aerodynamic force plus the weight is split into its (oblique) components along the relative flow (drag)
    and the local down axis (weight - lift), the two loads of ``cable.statics.towed_equilibrium``
    (``statics.device_loads_in_plane``: exact also when the flow is not horizontal)."""
    from iac_core.cable.statics import device_loads_in_plane, equilibrium_plane
    from iac_core.dynamics import vehicle_outputs
    o = vehicle_outputs(0.0, x, cd_model, cd_cmd, env)
    g = np.asarray(env.sample(x[:3]).gravity_ecef_mps2[0], dtype=float)
    f = np.asarray(o.f_aero_thrust_ecef_N, dtype=float)
    return device_loads_in_plane(f + cd_model.mass_kg * g, equilibrium_plane(x[:3], x[3:], env))


EQUILIBRIUM_ITERATIONS = 4


def _equilibrium(scenario, params, ac_end, ac, ac_cmd, cd, cd_cmd, env):
    """Towed static equilibrium (``iac_core.cable.statics``) with the CD's own aerodynamic loads.

    The CD's drag and lift depend on where it flies, which depends on the equilibrium: a fixed-point iteration
    (EQUILIBRIUM_ITERATIONS passes from a start 300 m straight behind; the CD's air data change by ~1e-5 relative
    over the ~10-50 m height differences involved, so the end point converges to well below a millimetre).
    phi = the chord angle minus the AC body pitch (``TowedEquilibrium.phi_chord_rad``): the modal beam's floating
    frame is aligned with the chord so its elastic coordinates start small."""
    from iac_core.cable import statics
    from iac_core.cable.base import cable_frame
    from iac_core.dynamics import vehicle_outputs
    o_ac = vehicle_outputs(0.0, ac.x0, ac.model, ac_cmd, env)
    r_att, v_att, _ = cable_frame(params, ac_end)
    es = env.sample(r_att)
    g = np.asarray(es.gravity_ecef_mps2[0], dtype=float)
    gn = float(np.linalg.norm(g))
    v_air = v_att - es.wind_ecef_mps[0]
    x_cd = np.concatenate((r_att - params.length_m * v_air / np.linalg.norm(v_air), v_att))
    eq = None
    for _ in range(EQUILIBRIUM_ITERATIONS):
        drag, w_eff = _device_loads(cd.model, cd_cmd, x_cd, env)
        eq = statics.towed_equilibrium(float(np.linalg.norm(v_air)), float(es.density_kgpm3[0]), max(drag, 0.0),
                                       w_eff, params, gravity_mps2=gn, flight_path_angle_rad=float(o_ac.gamma_rad),
                                       body_pitch_rad=float(o_ac.theta_rad))
        pts, vel = statics.equilibrium_points_ecef(params, r_att, v_att, env, [params.length_m], equilibrium=eq)
        x_cd = np.concatenate((pts[-1], vel[-1]))
    params = replace(params, phi_rad=float(eq.phi_chord_rad))
    return eq, params, x_cd


def _beam_chord_point(params, ac_end, eq, x_cd, stretch=True):
    """CD start point for the modal beam and the rigid cable: on the statics chord (the beam's floating-frame x axis, phi = chord angle
    - pitch) at the unstretched length plus the static stretch of the mean tension (T L / EA).

    The one-mode-per-type beam cannot take the statics' curved shape; holding its tip at the curved shape's end
    point (the chord, L - chord = 0.06-3 m shorter than L) would compress it axially by that amount (0.1-1 MN
    forces). The difference to the statics end point is L - chord + stretch (documented in scenarios/schema.md).
    (A force-controlled beam equilibrium under the CD's loads, ``ModalBeamCable.static_equilibrium(...,
    tip_force_ecef_N)``, did not converge for these loads.)"""
    from iac_core.cable.base import cable_frame
    r_att, v_att, c_ce = cable_frame(params, ac_end)
    t_mean = 0.5 * (eq.tension_aircraft_N + eq.tension_device_N)
    length = params.length_m * (1.0 + (t_mean / params.ea_N if stretch else 0.0))   # rigid: exactly L
    return np.concatenate((r_att + length * c_ce[0], x_cd[3:]))


def _initialize_cable(cab, ends, env, mode, eq):
    import inspect
    kw = {}
    if mode == 'equilibrium' and 'equilibrium' in inspect.signature(cab.initialize).parameters:
        kw['equilibrium'] = eq
    return cab.initialize(ends, env, mode=mode, **kw)


def build(scenario, check_guidance=True):
    """Scenario (or a name/path) -> BuiltScenario (every problem -> ScenarioError naming the key path).

    ``check_guidance``: load every guidance plugin with its parameters (a broken plugin is reported before
    anything runs). The vehicle and cable nodes pass False: the guidance node itself loads its law, so a plugin
    that hangs or fails is attributed to that node alone."""
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    env = build_environment(scenario.environment)
    built = {}
    for v in scenario.vehicles:
        model = build_vehicle_model(scenario, v)
        _check_schedule_limits(scenario, v, model)
        x0 = initial_state(v.initial) if v.initial.kind != 'cable' else None
        built[v.name] = BuiltVehicle(v.name, v.type, v, model, x0,
                                     PrescribedMotion(x0) if v.type == 'prescribed' else None)
    out = BuiltScenario(scenario, env, built)
    if scenario.cable is not None:
        cab, params, eq, x_cd, ends = _init_cable(scenario, built, scenario.cable, env)
        built[scenario.cable.link[1]].x0 = x_cd
        out.cable, out.cable_params, out.cable_link, out.equilibrium = cab, params, scenario.cable.link, eq
        out.ends0 = ends
        try:
            _, ef = cab.derivative(0.0, cab.get_state(), ends, env)
        except IacError as e:
            raise _err(scenario, 'cable', f'initial end forces of the {scenario.cable.model} cable: {e}') from None
        out.initial_forces = {scenario.cable.link[0]: np.asarray(ef.force_on_aircraft_ecef_N, dtype=float),
                              scenario.cable.link[1]: np.asarray(ef.force_on_device_ecef_N, dtype=float)}
    for g in (scenario.guidance if check_guidance else ()):   # the plugin must load and accept its parameters
        from .guidance import load_law
        try:
            load_law(g.plugin, g.controls, dict(g.parameters), {v.name: v.type for v in scenario.vehicles})
        except IacError as e:
            raise _err(scenario, f'guidance.{g.name}', str(e)) from None
    for b in built.values():
        if b.x0 is None:     # pragma: no cover - the loader guarantees a placement
            raise _err(scenario, f'vehicles.{b.name}.initial', 'missing')
    return out


def _check_schedule_limits(scenario, v, model):
    if model is None:
        return
    entries = [('command', v.command)] + [(f'schedule[{i}]', s.values) for i, s in enumerate(v.schedule)]
    for where, vals in entries:
        for k, val in core_command_fields(vals).items():
            if k not in model.limits:
                raise _err(scenario, f'vehicles.{v.name}.{where}', f'{k} is not a command of {model.name}')
            lo, hi = model.limits[k]
            if not lo <= val <= hi:
                unit, f = ('deg', math.degrees) if k.endswith('_rad') else ('', float)
                key = k[:-4] + '_deg' if k.endswith('_rad') else k
                raise _err(scenario, f'vehicles.{v.name}.{where}.{key}',
                           f'{f(val):g} is outside the {model.name} limits [{f(lo):g}, {f(hi):g}] {unit}'.rstrip())


# --------------------------------------------------------------------------------------------- reference
@dataclass
class ReferenceResult:
    """The monolithic reference at every macro step t_k = k dt (k = 0..K)."""
    built: BuiltScenario
    times_ns: np.ndarray
    states: dict                      # name -> (K+1, 6)
    outputs: dict                     # name -> {VehicleOutputs field: array}; prescribed: {}
    commands: dict                    # name -> list of the applied iac_core commands per step (K entries)
    cable_outputs: dict = field(default_factory=dict)
    result: object = None             # iac_core.monolithic.MonolithicResult


def command_table(b):
    """Per vehicle the applied commands of steps 0..K-1 (``CommandProcessor`` on the schedule alone)."""
    s = b.scenario
    out = {}
    for n, v in b.vehicles.items():
        if v.model is None:
            continue
        cp = v.command_processor(s.macro_step_ns)
        out[n] = [cp.next(k, k * s.macro_step_ns).command for k in range(s.n_steps)]
    return out


def _switches(cmds, dt_s):
    """[(t_k, command)] at the steps where the command changes (MonolithicRunner's schedule form)."""
    out = []
    for k, c in enumerate(cmds):
        if not out or c != out[-1][1]:
            out.append((k * dt_s, c))
    return out


def reference_run(scenario, rtol=1e-10, **runner_kw):
    """Integrate the scenario with ``iac_core.monolithic.MonolithicRunner`` (solve_ivp, tight tolerances).

    The vehicles fly exactly the distributed runtime's command history (the per-step ``CommandProcessor`` output,
    rate limits included, as a piecewise-constant schedule switching at the macro-step boundaries); prescribed
    vehicles move analytically. Outputs at every macro step."""
    from iac_core.monolithic import MonolithicRunner
    b = scenario if isinstance(scenario, BuiltScenario) else build(scenario)
    s = b.scenario
    table = command_table(b)
    veh = {n: (v.model, v.x0, _switches(table[n], s.macro_step_s)) for n, v in b.vehicles.items()
           if v.model is not None}
    k_all = np.arange(s.n_steps + 1)
    times_ns = k_all * s.macro_step_ns
    states, outputs, res, cable_out = {}, {}, None, {}
    if veh:
        runner = MonolithicRunner(b.environment, veh, cable=b.cable, cable_link=b.cable_link or ('ac', 'cd'),
                                  rtol=rtol, **runner_kw)
        res = runner.run(s.duration_s, s.macro_step_s)
        if res.times_s.shape[0] != k_all.shape[0]:
            raise StateError(f'reference run returned {res.times_s.shape[0]} output times, expected {k_all.shape[0]}')
        states.update(res.states)
        outputs.update(res.outputs)
        cable_out = res.cable_outputs
    for n, v in b.vehicles.items():
        if v.model is None:
            states[n] = np.stack([v.prescribed.state_at(k * s.macro_step_s) for k in k_all])
            outputs[n] = {}
    return ReferenceResult(b, times_ns, states, outputs, table, cable_out, res)


# --------------------------------------------------------------------------------------------- node graph
VEHICLE_MODULES = {'lv': 'iac_vehicle_nodes.lv_node', 'ac': 'iac_vehicle_nodes.ac_node',
                   'cd': 'iac_vehicle_nodes.cd_node', 'prescribed': 'iac_vehicle_nodes.prescribed_node'}
ENV_MODULE = 'iac_env_node.env_node'
CABLE_MODULE = 'iac_cable_node.cable_node'
SENSOR_MODULE = 'iac_vehicle_nodes.distance_sensor'
GUIDANCE_MODULE = 'iac_sim.guidance'


def node_specs(scenario, scenario_path):
    """The participants of a scenario's run as ``iac_sim.lockstep.NodeSpec`` (without clock master and recorder).

    Node names: the vehicle names, ``env``, ``cable``, the sensor names, the guidance names (unique: the loader
    checks). Every node gets ``scenario_file`` = the resolved scenario YAML (run_sim writes it, overrides applied)
    and its selector (``vehicle`` / ``sensor`` / ``guidance``). A free-running guidance has role 'free' (it is not
    awaited by the clock master)."""
    from iac_sim import topics as T
    from iac_sim.lockstep import NodeSpec, TopicSpec
    sf = str(scenario_path)
    specs = [NodeSpec('env', ENV_MODULE, {'scenario_file': sf},
                      [TopicSpec(T.ENV_SAMPLE, 'iac_interfaces/msg/EnvSample')])]
    for v in scenario.vehicles:
        specs.append(NodeSpec(v.name, VEHICLE_MODULES[v.type], {'scenario_file': sf, 'vehicle': v.name},
                              [TopicSpec(T.state_topic(v.name), 'iac_interfaces/msg/VehicleState'),
                               TopicSpec(f'/{v.name}/status', 'diagnostic_msgs/msg/DiagnosticArray', per_step=False)]))
    if scenario.cable is not None:
        specs.append(NodeSpec('cable', CABLE_MODULE, {'scenario_file': sf},
                              [TopicSpec(T.env_request_topic('cable'), 'iac_interfaces/msg/EnvRequest'),
                               TopicSpec(T.cable_force_topic('cable'), 'iac_interfaces/msg/InterfaceForce'),
                               TopicSpec(T.cable_state_topic('cable'), 'iac_interfaces/msg/CableState')]))
    for s in scenario.sensors:
        specs.append(NodeSpec(s.name, SENSOR_MODULE, {'scenario_file': sf, 'sensor': s.name},
                              [TopicSpec(s.topic, 'iac_interfaces/msg/RelativeDistance')]))
    for g in scenario.guidance:
        specs.append(NodeSpec(g.name, GUIDANCE_MODULE, {'scenario_file': sf, 'guidance': g.name},
                              [TopicSpec(T.command_topic(v), 'iac_interfaces/msg/VehicleCommand',
                                         per_step=(g.mode == 'lockstep')) for v in g.controls],
                              role='participant' if g.mode == 'lockstep' else 'free'))
    return specs
