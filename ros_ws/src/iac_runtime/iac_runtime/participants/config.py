"""What each participant of a run is handed: its frozen, resolved configuration (ROS-free).

``run_sim`` validates the scenario once (``iac_scenario``), assembles the model once (``iac_core.assembly``:
environment, vehicles, initial states, the cable with its equilibrium and the CD placement, the initial
interface forces) and writes one of these per participant as ``<out>/config/<name>.json``
(:mod:`iac_runtime.participants.codec`: lossless). A participant builds its objects from it; it neither reads
the scenario file, nor validates it again, nor re-runs the equilibrium. Every configuration carries the macro
step ``dt_ns`` the participant was assembled for: the participant refuses a clock master with another one.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Union

import numpy as np

from iac_core import config as C
from iac_core.cable.base import AircraftEnd, CableEnds, CableParams, DeviceEnd
from iac_core.config import (CableInit, CableModelKind, EnvironmentSpec, FrozenMap, GuidanceMode, GuidanceSpec,
                             SensorSpec, Storage, VehicleSpec, VehicleType)
from iac_core.errors import ConfigError
from iac_core.turbulence import GustConfig, TurbulenceConfig

from . import codec

__all__ = ['ParticipantKind', 'CableEndRole', 'EndsState', 'VehicleConfig', 'CableConfig', 'EnvConfig',
           'SensorConfig', 'GuidanceConfig', 'RecordedTopic', 'RecorderConfig', 'ParticipantConfig',
           'write_config', 'read_config', 'GROUND_ALT_M']

GROUND_ALT_M = 0.0    # height above the ellipsoid (flat Earth: above the origin's plane) that counts as ground impact


class ParticipantKind(enum.StrEnum):
    ENV = 'env'
    VEHICLE = 'vehicle'
    CABLE = 'cable'
    SENSOR = 'sensor'
    GUIDANCE = 'guidance'
    RECORDER = 'recorder'


class CableEndRole(enum.StrEnum):
    """Which end of the cable a vehicle is: it receives the cable's force (the AC a ramp, the CD an impedance)."""
    AIRCRAFT = 'aircraft'
    DEVICE = 'device'


@dataclass(frozen=True)
class EndsState:
    """The cable's ends at t = 0 as numbers (``iac_core.cable.CableEnds``)."""
    aircraft_r_ecef_m: tuple[float, ...]
    aircraft_v_ecef_mps: tuple[float, ...]
    aircraft_dcm_body_from_ecef: tuple[float, ...]     # 9, row-major
    aircraft_omega_body_radps: tuple[float, ...]
    aircraft_a_ecef_mps2: tuple[float, ...]
    device_r_ecef_m: tuple[float, ...]
    device_v_ecef_mps: tuple[float, ...]
    device_a_ecef_mps2: tuple[float, ...]

    @classmethod
    def of(cls, ends: CableEnds) -> EndsState:
        a, d = ends.aircraft, ends.device

        def t(v: np.ndarray) -> tuple[float, ...]:
            return tuple(float(x) for x in np.asarray(v, dtype=float).reshape(-1))
        return cls(t(a.r_ecef_m), t(a.v_ecef_mps), t(a.dcm_body_from_ecef), t(a.omega_body_radps), t(a.a_ecef_mps2),
                   t(d.r_ecef_m), t(d.v_ecef_mps), t(d.a_ecef_mps2))

    def ends(self) -> CableEnds:
        f = np.array
        return CableEnds(AircraftEnd(f(self.aircraft_r_ecef_m), f(self.aircraft_v_ecef_mps),
                                     f(self.aircraft_dcm_body_from_ecef).reshape(3, 3),
                                     f(self.aircraft_omega_body_radps), f(self.aircraft_a_ecef_mps2)),
                         DeviceEnd(f(self.device_r_ecef_m), f(self.device_v_ecef_mps), f(self.device_a_ecef_mps2)))


@dataclass(frozen=True)
class VehicleConfig:
    """One vehicle participant (node name = vehicle name)."""
    kind: ClassVar[ParticipantKind] = ParticipantKind.VEHICLE
    name: str
    dt_ns: int
    vehicle: VehicleSpec
    environment: EnvironmentSpec                    # the full environment: outputs at t = 0, the ground check
    x0: tuple[float, ...]                           # [r_ecef_m, v_ecef_mps] at t = 0 (the CD: placed by the cable)
    initial_force_ecef_N: tuple[float, ...] | None = None   # the cable's end force on it at t = 0
    cable_role: CableEndRole | None = None
    cable: str = 'cable'                            # the cable participant's name (its topics)
    guidance: GuidanceMode | None = None            # the mode of the guidance that controls it (None: schedule)
    ground_alt_m: float = GROUND_ALT_M

    @property
    def type(self) -> VehicleType:
        return self.vehicle.type


@dataclass(frozen=True)
class CableConfig:
    """The cable participant: the model, its resolved parameters (phi from the equilibrium) and options (the
    rigid cable's device mass), its initial state and ends."""
    kind: ClassVar[ParticipantKind] = ParticipantKind.CABLE
    name: str
    dt_ns: int
    model: CableModelKind
    init: CableInit
    params: CableParams
    options: FrozenMap
    link: tuple[str, str]                           # (aircraft, capturing device)
    state0: tuple[float, ...]                       # CableModel.get_state() after the assembly's initialize
    ends0: EndsState
    environment: EnvironmentSpec                    # the full environment of the assembly's t = 0 evaluation


@dataclass(frozen=True)
class EnvConfig:
    """The environment participant: serves every vehicle and the point requesters (the cable), in this order."""
    kind: ClassVar[ParticipantKind] = ParticipantKind.ENV
    name: str
    dt_ns: int
    environment: EnvironmentSpec
    vehicles: tuple[str, ...]
    point_requesters: tuple[str, ...] = ()
    with_gradients: bool = True                     # the vehicles need them for their LinearizedEnvironment

    @property
    def requesters(self) -> tuple[str, ...]:
        return self.vehicles + self.point_requesters


@dataclass(frozen=True)
class SensorConfig:
    kind: ClassVar[ParticipantKind] = ParticipantKind.SENSOR
    name: str
    dt_ns: int
    sensor: SensorSpec


@dataclass(frozen=True)
class GuidanceConfig:
    kind: ClassVar[ParticipantKind] = ParticipantKind.GUIDANCE
    name: str
    dt_ns: int
    guidance: GuidanceSpec
    vehicles: FrozenMap                             # every vehicle of the run: name -> VehicleType (file order)


@dataclass(frozen=True)
class RecordedTopic:
    """One topic the recorder writes: name, type ('pkg/msg/Name'), and whether it carries one message per step
    (a gated input of the recorder) or arrives on events (written as it comes)."""
    topic: str
    type: str
    per_step: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.topic, str) and self.topic.startswith('/')) or not (
                isinstance(self.type, str) and self.type.count('/') == 2 and all(self.type.split('/'))):
            raise ConfigError(f'recorder topic {self.topic!r} of type {self.type!r}: expected a topic name starting '
                              'with "/" and a type pkg/msg/Name')


@dataclass(frozen=True)
class RecorderConfig:
    kind: ClassVar[ParticipantKind] = ParticipantKind.RECORDER
    name: str
    bag_path: str                                   # must not exist
    storage: Storage = Storage.MCAP
    topics: tuple[RecordedTopic, ...] = ()
    scenario_file: str = ''                         # its text goes into the bag (/sim/scenario)
    scenario_name: str = ''
    software_version: str = ''
    mode: str = ''
    markers_every_n_steps: int = 0                  # /viz/markers every n-th step; 0: none
    record_clock: bool = True                       # /clock as a per-step topic

    def __post_init__(self) -> None:
        names = [t.topic for t in self.topics]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ConfigError(f'{self.name}: topics listed twice: {dup}')
        if self.markers_every_n_steps < 0:
            raise ConfigError(f'{self.name}: markers_every_n_steps must be >= 0, got {self.markers_every_n_steps}')


ParticipantConfig = Union[VehicleConfig, CableConfig, EnvConfig, SensorConfig, GuidanceConfig, RecorderConfig]
_KINDS = (VehicleConfig, CableConfig, EnvConfig, SensorConfig, GuidanceConfig, RecorderConfig)

codec.register(*C.CONFIG_CLASSES, CableParams, EndsState, RecordedTopic, *_KINDS,
               C.VehicleType, C.CableModelKind, C.CableInit, C.GravityModelKind, C.AtmosphereModelKind,
               C.GuidanceMode, C.Storage, C.InitialKind, C.SensorType, ParticipantKind, CableEndRole,
               TurbulenceConfig, GustConfig)


def write_config(cfg: ParticipantConfig, path: str | Path) -> Path:
    """Write a participant's configuration file (lossless JSON); returns the path."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(codec.dumps(cfg), encoding='utf-8')
    return p


def read_config(path: str | Path, expected: type | None = None) -> ParticipantConfig:
    """A participant's configuration from its file; ``expected``: the configuration class the caller runs
    (another one is a ConfigError naming the file and both kinds)."""
    p = Path(path)
    try:
        text = p.read_text(encoding='utf-8')
    except OSError as e:
        raise ConfigError(f'{p}: cannot read the participant configuration: {e}') from None
    cfg = codec.loads(text, str(p))
    if not isinstance(cfg, _KINDS):
        raise ConfigError(f'{p}: not a participant configuration (a {type(cfg).__name__})')
    if expected is not None and not isinstance(cfg, expected):
        raise ConfigError(f'{p}: a {cfg.kind} configuration, this participant runs {expected.kind}')
    return cfg
