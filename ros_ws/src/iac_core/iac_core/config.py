"""The typed, frozen configuration of a run: what a scenario file maps onto (no I/O, no YAML, no ROS).

The config layer (``iac_scenario``) validates a scenario file once, with key-path messages, and produces these
objects; everything downstream (the model assembly ``iac_core.assembly``, the runtime, the participants) takes
them as they are. Every limit the loader checks is defined here, once: the loader and the models' factories
(e.g. ``iac_core.cable.make_cable``) read the same constants.

Times are integer nanoseconds (the clock master's tick, ``constants.NS_PER_S``); angles in the command fields are
degrees (the field names say so: ``alpha_deg``); everything else SI, frames in the names.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Mapping

from .constants import NS_PER_S
from .errors import ScenarioError

__all__ = [
    'VehicleType', 'CableModelKind', 'CableInit', 'GravityModelKind', 'AtmosphereModelKind', 'GuidanceMode',
    'Storage', 'InitialKind', 'ModalBeamOrder', 'SensorType',
    'NumberRange', 'IntRange', 'Choice',
    'EGM96_MAX_DEGREE', 'USSA76_MIN_ALT_M', 'USSA76_MAX_ALT_M', 'MAX_DURATION_S', 'MAX_MACRO_STEP_NS',
    'MAX_SPEED_MPS', 'MODAL_BEAM_MAX_MODES', 'COMMAND_LIMITS', 'CABLE_PARAM_LIMITS', 'CABLE_OPTION_LIMITS',
    'VEHICLE_OVERRIDE_LIMITS', 'AERO_OVERRIDE_LIMITS', 'RESERVED_NAMES',
    'FrozenMap', 'GeodeticPoint', 'GravitySpec', 'AtmosphereSpec', 'EnvironmentSpec', 'InitialState', 'CommandStep',
    'VehicleSpec', 'CableSpec', 'SensorSpec', 'GuidanceSpec', 'RecordingSpec', 'Scenario', 'CONFIG_CLASSES',
]


# ----------------------------------------------------------------------------------------------- enums
class VehicleType(enum.StrEnum):
    """The vehicle kinds a scenario may hold (each has its own data file and node executable)."""
    LV = 'lv'                    # the launch vehicle's booster (glider)
    AC = 'ac'                    # the towing aircraft
    CD = 'cd'                    # the capturing device (glider)
    PRESCRIBED = 'prescribed'    # constant ECEF velocity, no dynamics (verification)


class CableModelKind(enum.StrEnum):
    MODAL_BEAM = 'modal_beam'
    LUMPED_MASS = 'lumped_mass'
    RIGID = 'rigid'


class CableInit(enum.StrEnum):
    STRAIGHT = 'straight'
    EQUILIBRIUM = 'equilibrium'


class GravityModelKind(enum.StrEnum):
    CENTRAL = 'central'
    J2 = 'j2'
    EGM96 = 'egm96'
    UNIFORM = 'uniform'


class AtmosphereModelKind(enum.StrEnum):
    USSA76 = 'ussa76'
    CONSTANT = 'constant'


class GuidanceMode(enum.StrEnum):
    LOCKSTEP = 'lockstep'        # a lock-step participant: deterministic
    FREE = 'free'                # free-running: the vehicles hold the latest command


class Storage(enum.StrEnum):
    MCAP = 'mcap'
    SQLITE3 = 'sqlite3'


class InitialKind(enum.StrEnum):
    GEODETIC = 'geodetic'
    ECEF = 'ecef'
    CABLE = 'cable'              # the capturing device linked by the cable: placed by the assembly


class ModalBeamOrder(enum.StrEnum):
    FIRST = 'first'
    SECOND = 'second'


class SensorType(enum.StrEnum):
    DISTANCE = 'distance'


# ----------------------------------------------------------------------------------------------- limits
@dataclass(frozen=True)
class NumberRange:
    """A real number in [lo, hi] (``lo_incl`` / ``hi_incl`` false: the bound itself is excluded)."""
    lo: float
    hi: float
    unit: str = ''
    lo_incl: bool = True
    hi_incl: bool = True

    def contains(self, x: float) -> bool:
        return ((self.lo < x or (self.lo_incl and x == self.lo)) and (x < self.hi or (self.hi_incl and x == self.hi)))

    def describe(self) -> str:
        rng = f'{"[" if self.lo_incl else "("}{self.lo:g}, {self.hi:g}{"]" if self.hi_incl else ")"}'
        return rng + (f' [{self.unit}]' if self.unit else '')


@dataclass(frozen=True)
class IntRange:
    """An integer in [lo, hi]; ``odd``: odd values only (Simpson rule)."""
    lo: int
    hi: int
    odd: bool = False

    def contains(self, x: int) -> bool:
        return self.lo <= x <= self.hi and (not self.odd or x % 2 == 1)


@dataclass(frozen=True)
class Choice:
    """One of a fixed set of strings (the values of an enum)."""
    values: tuple[str, ...]


EGM96_MAX_DEGREE = 8             # iac_core ships the EGM96 coefficients to degree/order 8
USSA76_MIN_ALT_M = 0.0           # the scenarios' ground: the WGS84 ellipsoid
USSA76_MAX_ALT_M = 1_000_000.0   # USSA76 is defined from -5 km to 1000 km geometric (NOAA-S/T 76-1562)
MAX_DURATION_S = 86400.0         # one day of simulated time
MAX_MACRO_STEP_NS = 10 * NS_PER_S   # a lock-step macro step beyond 10 s is no coupling of these vehicles
MAX_SPEED_MPS = 8000.0           # sub-orbital: nothing in these scenarios flies faster
# The modal beam's offered mode count per deformation type. The shape functions exist to
# ``cable.shapes.MAX_MODES``; the scenario offers what the model is verified for (docs/cable.md); the model's
# ``validate_options`` reads this limit and its other offered ranges from CABLE_OPTION_LIMITS below.
MODAL_BEAM_MAX_MODES = 4
# Names that are topic namespaces or nodes of every run: no vehicle, sensor or guidance may take them.
RESERVED_NAMES = ('cable', 'env', 'sensors', 'clock', 'sim', 'clock_master', 'recorder')

_ANGLE = NumberRange(-180.0, 180.0, 'deg')
# Command fields per vehicle type (iac_core.vehicles' command fields, angles in degrees: alpha_deg ->
# GliderCommand.alpha_rad; mu = aerodynamic bank angle; AC: throttle, spoiler/drag scaling c_a, heading psi,
# pitch theta). The broad physical ranges the loader checks; each vehicle's own limits (its data file) are
# checked by the assembly and saturate at run time.
COMMAND_LIMITS: Mapping[VehicleType, Mapping[str, NumberRange]] = {
    VehicleType.LV: {'alpha_deg': _ANGLE, 'mu_deg': _ANGLE, 'beta_deg': _ANGLE},
    VehicleType.CD: {'alpha_deg': _ANGLE, 'mu_deg': _ANGLE, 'beta_deg': _ANGLE},
    VehicleType.AC: {'throttle': NumberRange(0.0, 1.0, '-'), 'c_a': NumberRange(0.0, 10.0, '-'),
                     'theta_deg': NumberRange(-90.0, 90.0, 'deg'), 'psi_deg': NumberRange(-360.0, 360.0, 'deg')},
    VehicleType.PRESCRIBED: {},
}
# iac_core.cable.CableParams fields a scenario may set
CABLE_PARAM_LIMITS: Mapping[str, NumberRange] = {
    'length_m': NumberRange(0.0, 100_000.0, 'm', lo_incl=False),
    'mass_kg': NumberRange(0.0, 1e6, 'kg', lo_incl=False),
    'youngs_modulus_Pa': NumberRange(0.0, 1e13, 'Pa', lo_incl=False),
    'shear_modulus_Pa': NumberRange(0.0, 1e13, 'Pa', lo_incl=False),
    'density_kgpm3': NumberRange(0.0, 1e5, 'kg/m^3', lo_incl=False),
    'cd_normal': NumberRange(0.0, 10.0, '-'),
    'cd_tangential': NumberRange(0.0, 10.0, '-'),
    'damping_ratio': NumberRange(0.0, 1.0, '-'),
    'tensile_strength_Pa': NumberRange(0.0, 1e11, 'Pa', lo_incl=False),   # the stress monitor's limit
}
# Model options passed to iac_core.cable.make_cable (the rigid cable's device_mass_kg is the CD's: set by the
# assembly, not offered)
CABLE_OPTION_LIMITS: Mapping[CableModelKind, Mapping[str, NumberRange | IntRange | Choice]] = {
    CableModelKind.MODAL_BEAM: {
        'order': Choice(tuple(ModalBeamOrder)), 'n_modes': IntRange(1, MODAL_BEAM_MAX_MODES),
        'n_points': IntRange(3, 201, odd=True),
        'joint_stiffness_Npm': NumberRange(0.0, 1e10, lo_incl=False),
        'joint_damping_Nspm': NumberRange(0.0, 1e8)},          # 0: an undamped joint
    CableModelKind.LUMPED_MASS: {'n_segments': IntRange(1, 200)},
    CableModelKind.RIGID: {
        'n_points': IntRange(2, 201), 'constraint_frequency_radps': NumberRange(0.0, 1e4, lo_incl=False),
        'constraint_damping_ratio': NumberRange(0.0, 10.0)},
}
# Vehicle overrides passed to iac_core.vehicles.load_vehicle (see assembly.vehicle_overrides)
VEHICLE_OVERRIDE_LIMITS: Mapping[str, NumberRange] = {
    'mass_kg': NumberRange(0.0, 1e7, 'kg', lo_incl=False),
    'reference_area_m2': NumberRange(0.0, 1e4, 'm^2', lo_incl=False),
    'max_thrust_N': NumberRange(0.0, 1e8, 'N'),
}
AERO_OVERRIDE_LIMITS: Mapping[str, NumberRange] = {
    'CL': NumberRange(-10.0, 10.0, '-'), 'CD': NumberRange(0.0, 10.0, '-'),
    'CY_beta_per_rad': NumberRange(-10.0, 10.0, '1/rad'),
}


# ----------------------------------------------------------------------------------------------- frozen data
class FrozenMap(dict):
    """A read-only dict (hashable by content, picklable) for the free-form parts of a configuration."""

    def _ro(self, *a: Any, **k: Any) -> Any:
        raise TypeError('FrozenMap is read-only')

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = _ro

    def __hash__(self) -> int:  # type: ignore[override]
        return hash(tuple(sorted(self.items())))

    def __reduce__(self) -> tuple:
        return (FrozenMap, (dict(self),))

    def thaw(self) -> dict:
        """A plain (mutable) dict/list copy."""
        return _thaw(self)


def _thaw(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _thaw(x) for k, x in v.items()}
    if isinstance(v, (tuple, list)):
        return [_thaw(x) for x in v]
    return v


def freeze(v: Any) -> Any:
    """Nested dicts/lists -> FrozenMap/tuples (the free-form parts of a configuration)."""
    if isinstance(v, dict):
        return FrozenMap({k: freeze(x) for k, x in v.items()})
    if isinstance(v, list):
        return tuple(freeze(x) for x in v)
    return v


@dataclass(frozen=True)
class GeodeticPoint:
    lat_deg: float
    lon_deg: float
    alt_m: float


@dataclass(frozen=True)
class GravitySpec:
    model: GravityModelKind = GravityModelKind.EGM96
    degree: int = EGM96_MAX_DEGREE
    g_mps2: float = 9.80665          # uniform only


@dataclass(frozen=True)
class AtmosphereSpec:
    model: AtmosphereModelKind = AtmosphereModelKind.USSA76
    density_kgpm3: float = 1.225     # constant only
    temperature_K: float = 288.15
    pressure_Pa: float = 101325.0


@dataclass(frozen=True)
class EnvironmentSpec:
    gravity: GravitySpec = GravitySpec()
    atmosphere: AtmosphereSpec = AtmosphereSpec()
    earth_rotation: bool = True
    flat_earth: GeodeticPoint | None = None
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # Dryden turbulence and 1-cosine gusts (iac_core.turbulence.TurbulenceConfig, its origin resolved by the
    # scenario layer); None: no turbulence
    turbulence: Any = None


@dataclass(frozen=True)
class InitialState:
    """Either geodetic (lat/lon/alt + speed, flight-path angle gamma, azimuth chi of the ground velocity),
    ECEF (r, v relative to the rotating Earth), or 'cable' (a CD placed by the cable's initialization)."""
    kind: InitialKind
    lat_deg: float | None = None
    lon_deg: float | None = None
    alt_m: float | None = None
    speed_mps: float | None = None
    gamma_deg: float | None = None
    chi_deg: float | None = None
    r_ecef_m: tuple[float, float, float] | None = None
    v_ecef_mps: tuple[float, float, float] | None = None


@dataclass(frozen=True)
class CommandStep:
    t_ns: int
    values: FrozenMap                # command field -> value (units in the field name)

    @property
    def t_s(self) -> float:
        return self.t_ns / NS_PER_S


@dataclass(frozen=True)
class VehicleSpec:
    name: str
    type: VehicleType
    data: str | None = None          # built-in vehicle name or absolute path of a data file (None: the type's own)
    overrides: FrozenMap = field(default_factory=FrozenMap)
    initial: InitialState | None = None
    command: FrozenMap = field(default_factory=FrozenMap)    # initial command (fields of COMMAND_LIMITS[type])
    schedule: tuple[CommandStep, ...] = ()                   # sorted by t_ns

    def command_at(self, t_ns: int) -> dict:
        """The scheduled command at integer time t_ns: the initial command updated by every step with t <= t_ns."""
        out = dict(self.command)
        for s in self.schedule:
            if s.t_ns > t_ns:
                break
            out.update(s.values)
        return out


@dataclass(frozen=True)
class CableSpec:
    model: CableModelKind
    link: tuple[str, str]            # (aircraft name, capturing-device name)
    init: CableInit = CableInit.EQUILIBRIUM
    params: FrozenMap = field(default_factory=FrozenMap)    # CableParams fields (SI)
    options: FrozenMap = field(default_factory=FrozenMap)   # options of this model (CABLE_OPTION_LIMITS)
    attachment_offset_body_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    phi_deg: float | None = None     # only with init=straight (equilibrium computes phi)


@dataclass(frozen=True)
class SensorSpec:
    name: str
    type: SensorType
    between: tuple[str, str]         # (target vehicle, reference vehicle)

    @property
    def topic(self) -> str:
        return f'/sensors/{self.name}'


@dataclass(frozen=True)
class GuidanceSpec:
    name: str
    plugin: str                      # 'package.module:Class' ('' for an external controller)
    mode: GuidanceMode = GuidanceMode.LOCKSTEP
    controls: tuple[str, ...] = ()   # vehicle names whose /<name>/command it publishes
    parameters: FrozenMap = field(default_factory=FrozenMap)
    external: bool = False           # a node started by the user (any rclpy node), not by run_sim


@dataclass(frozen=True)
class RecordingSpec:
    storage: Storage = Storage.MCAP
    topics: tuple[str, ...] | None = None   # None: every topic of the run
    markers: bool = True


@dataclass(frozen=True)
class Scenario:
    name: str
    source: str                      # file path (or '<dict>'/'<text>')
    description: str
    macro_step_ns: int
    duration_ns: int
    environment: EnvironmentSpec
    vehicles: tuple[VehicleSpec, ...]  # in file order
    cable: CableSpec | None = None
    sensors: tuple[SensorSpec, ...] = ()
    guidance: tuple[GuidanceSpec, ...] = ()
    recording: RecordingSpec = RecordingSpec()
    raw: FrozenMap = field(default_factory=FrozenMap, repr=False, compare=False)  # validated mapping (with overrides)

    @property
    def macro_step_s(self) -> float:
        return self.macro_step_ns / NS_PER_S

    @property
    def duration_s(self) -> float:
        return self.duration_ns / NS_PER_S

    @property
    def n_steps(self) -> int:
        return self.duration_ns // self.macro_step_ns

    def vehicle(self, name: str) -> VehicleSpec:
        for v in self.vehicles:
            if v.name == name:
                return v
        raise ScenarioError(f'{self.source}: vehicles.{name}: no such vehicle (have {[v.name for v in self.vehicles]})')

    @property
    def vehicle_names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.vehicles)

    def vehicle_types(self) -> dict[str, VehicleType]:
        """name -> type, in file order."""
        return {v.name: v.type for v in self.vehicles}

    def guidance_of(self, vehicle: str) -> GuidanceSpec | None:
        """The guidance that controls ``vehicle`` (at most one: the loader checks), or None."""
        return next((g for g in self.guidance if vehicle in g.controls), None)


#: Every configuration class of this module (the runtime's lossless JSON form knows them by name).
CONFIG_CLASSES = (GeodeticPoint, GravitySpec, AtmosphereSpec, EnvironmentSpec, InitialState, CommandStep,
                  VehicleSpec, CableSpec, SensorSpec, GuidanceSpec, RecordingSpec, Scenario)
