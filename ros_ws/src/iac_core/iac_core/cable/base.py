"""The coupling contract every cable model implements.

A cable connects
* the aircraft attachment point: AC position/velocity/acceleration, attitude (``dcm_body_from_ecef``) and
  angular rate, the attachment offset in body axes and the initial rotation ``phi`` of the cable attachment
  about the AC body y-axis (``CableParams``);
* the capturing device (CD): position/velocity/acceleration (ball joint: CD orientation is free).

Two ways to use a model:
* continuous (monolithic reference): ``state_size``, ``get_state()``/``set_state(y)`` and
  ``derivative(t, y, ends, env) -> (dy_dt, EndForces)``, integrated together with the vehicles;
* distributed (one macro step): ``step(t, dt, ends, env) -> CableStepResult``, which advances the model's own
  state with internal sub-steps chosen from its highest mode, the ends extrapolated from their values at t
  (``CableEnds.extrapolate``), and returns the end forces at t, their rate over the step and the CD-end
  impedance (K = dF/dx_CD, C = dF/dv_CD) about the extrapolated CD path (see ``iac_core.coupling.ImpedanceForce``).

``env`` is an EnvSample at ``interpolation_points_ecef()`` (taken once per macro step and held), or an object with
``sample(r_ecef_m)``.

Axes of the cable frame ("floating frame", clamped at the AC): x_c along the undeformed cable from the
attachment towards the CD; the undeformed cable is the AC body -x axis rotated by ``phi`` about body y
(phi > 0 lowers the cable below the aircraft), y_c = body y, z_c = x_c x y_c.
"""
import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from ..errors import ConfigError, StateError


def _check_positive(name, value):
    if not (isinstance(value, (int, float, np.floating, np.integer)) and np.isfinite(value) and value > 0):
        raise ConfigError(f'cable.{name} must be a finite number > 0, got {value!r}')


@dataclass(frozen=True)
class CableParams:
    """Material and geometry. Default: 300 m, 500 kg steel cable (seed paper); diameter derived from
    mass, length and density as a solid round section (16.44 mm). A wire rope has a lower effective
    modulus (~100 GPa, shared/reference/README.md sec. 3): set ``youngs_modulus_Pa`` to study it."""
    length_m: float = 300.0
    mass_kg: float = 500.0
    youngs_modulus_Pa: float = 210e9
    shear_modulus_Pa: float = 80.8e9
    density_kgpm3: float = 7850.0
    cd_normal: float = 1.2            # cross-flow drag coefficient of a cylinder (subcritical Re)
    cd_tangential: float = 0.01       # skin-friction coefficient along the cable (MoorDyn-style, on pi d)
    damping_ratio: float = 0.02       # structural damping ratio of the elastic modes / segments
    attachment_offset_body_m: tuple = (0.0, 0.0, 0.0)  # attachment point in AC body axes
    phi_rad: float = 0.0              # rotation of the cable attachment about AC body y
    # Validity limit of the stress, tension / area_m2 (iac_core.monitors 'cable_stress'). Source: EN 12385-4 /
    # ISO 2408 steel wire-rope grade 1770 (minimum tensile strength of the wires 1770 N/mm^2, the common grade;
    # 1960 the high one). The rope's minimum breaking force is ~0.8 of wires x strength (spinning loss): the limit
    # is the material's, not a design load with a safety factor.
    tensile_strength_Pa: float = 1.77e9

    def __post_init__(self):
        for name in ('length_m', 'mass_kg', 'youngs_modulus_Pa', 'shear_modulus_Pa', 'density_kgpm3',
                     'tensile_strength_Pa'):
            _check_positive(name, getattr(self, name))
        for name in ('cd_normal', 'cd_tangential', 'damping_ratio', 'phi_rad'):
            v = getattr(self, name)
            if not np.isfinite(v) or (name != 'phi_rad' and v < 0):
                raise ConfigError(f'cable.{name} must be finite' + ('' if name == 'phi_rad' else ' and >= 0')
                                  + f', got {v!r}')
        off = np.asarray(self.attachment_offset_body_m, dtype=float)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise ConfigError(f'cable.attachment_offset_body_m must be 3 finite numbers, got {self.attachment_offset_body_m!r}')

    @property
    def mass_per_length_kgpm(self):
        return self.mass_kg / self.length_m

    @property
    def area_m2(self):
        return self.mass_per_length_kgpm / self.density_kgpm3

    @property
    def diameter_m(self):
        return float(np.sqrt(4.0 * self.area_m2 / np.pi))

    @property
    def ea_N(self):
        return self.youngs_modulus_Pa * self.area_m2

    @property
    def ei_Nm2(self):
        return self.youngs_modulus_Pa * np.pi * self.diameter_m**4 / 64.0

    @property
    def gj_Nm2(self):
        return self.shear_modulus_Pa * np.pi * self.diameter_m**4 / 32.0

    def with_updates(self, **kw):
        return replace(self, **kw)


def _vec3(name, v):
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise ConfigError(f'{name} must have 3 components, got shape {np.shape(v)}')
    if not np.all(np.isfinite(a)):
        raise StateError(f'{name} is not finite: {a.tolist()}')
    return a


def _cross3(a, b):
    """a x b of two 3-vectors: the arithmetic of np.cross (same results) without its per-call overhead."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _rotation_about(axis_unit, angle):
    """Rodrigues rotation matrix R (active) by angle about unit axis."""
    k = axis_unit
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


@dataclass(frozen=True)
class AircraftEnd:
    r_ecef_m: np.ndarray             # AC centre of mass
    v_ecef_mps: np.ndarray           # relative to the rotating Earth
    dcm_body_from_ecef: np.ndarray   # v_body = C @ v_ecef
    omega_body_radps: np.ndarray = field(default_factory=lambda: np.zeros(3))  # body rate w.r.t. ECEF, body axes
    a_ecef_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        for name in ('r_ecef_m', 'v_ecef_mps', 'omega_body_radps', 'a_ecef_mps2'):
            object.__setattr__(self, name, _vec3(f'aircraft end {name}', getattr(self, name)))
        c = np.asarray(self.dcm_body_from_ecef, dtype=float)
        if c.shape != (3, 3) or not np.all(np.isfinite(c)):
            raise StateError('aircraft end dcm_body_from_ecef must be a finite 3x3 matrix')
        object.__setattr__(self, 'dcm_body_from_ecef', c)


@dataclass(frozen=True)
class DeviceEnd:
    r_ecef_m: np.ndarray
    v_ecef_mps: np.ndarray
    a_ecef_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self):
        for name in ('r_ecef_m', 'v_ecef_mps', 'a_ecef_mps2'):
            object.__setattr__(self, name, _vec3(f'device end {name}', getattr(self, name)))


@dataclass(frozen=True)
class CableEnds:
    aircraft: AircraftEnd
    device: DeviceEnd

    def extrapolate(self, tau_s):
        """Ends at t + tau: positions to 2nd order in tau, attitude rotated by the body rate."""
        ac, cd = self.aircraft, self.device
        w = ac.omega_body_radps
        wn = float(np.linalg.norm(w))
        c = ac.dcm_body_from_ecef
        if wn > 0.0:
            # body rotates by w tau: C(t+tau) = R(-w tau) C(t)
            c = _rotation_about(w / wn, -wn * tau_s) @ c
        ac2 = AircraftEnd(ac.r_ecef_m + ac.v_ecef_mps * tau_s + 0.5 * ac.a_ecef_mps2 * tau_s**2,
                          ac.v_ecef_mps + ac.a_ecef_mps2 * tau_s, c, w, ac.a_ecef_mps2)
        cd2 = DeviceEnd(cd.r_ecef_m + cd.v_ecef_mps * tau_s + 0.5 * cd.a_ecef_mps2 * tau_s**2,
                        cd.v_ecef_mps + cd.a_ecef_mps2 * tau_s, cd.a_ecef_mps2)
        return CableEnds(ac2, cd2)


def cable_frame(params: CableParams, aircraft: AircraftEnd):
    """(attachment point r_ecef_m, its velocity v_ecef_mps, C_cable_from_ecef) of the clamped end.

    Rows of C_cable_from_ecef are x_c, y_c, z_c in ECEF (see module docstring)."""
    c_be = aircraft.dcm_body_from_ecef
    off_b = np.asarray(params.attachment_offset_body_m, dtype=float)
    r_att = aircraft.r_ecef_m + c_be.T @ off_b
    v_att = aircraft.v_ecef_mps + c_be.T @ _cross3(aircraft.omega_body_radps, off_b)
    return r_att, v_att, _cable_axes_rows_body(params.phi_rad) @ c_be


@lru_cache(maxsize=64)
def _cable_axes_rows_body(phi_rad):
    """C_cable_from_body (rows x_c, y_c, z_c in body axes) for the attachment angle phi (cached, read-only)."""
    cp, sp = np.cos(phi_rad), np.sin(phi_rad)
    # body -x rotated by phi about body y: a positive phi tilts the cable downward (+z body)
    x_b = np.array([-cp, 0.0, sp])
    y_b = np.array([0.0, 1.0, 0.0])
    c_cb = np.stack((x_b, y_b, np.cross(x_b, y_b)))
    c_cb.setflags(write=False)
    return c_cb


@dataclass
class EndForces:
    force_on_aircraft_ecef_N: np.ndarray
    moment_on_aircraft_ecef_Nm: np.ndarray   # about the AC attachment point
    force_on_device_ecef_N: np.ndarray


@dataclass
class CableOutputs:
    points_ecef_m: np.ndarray        # (N, 3) interpolation points, attachment first, CD end last
    tension_aircraft_N: float
    tension_device_N: float
    strain_energy_J: float
    kinetic_energy_J: float          # relative to the rotating Earth
    elastic_coordinates: np.ndarray  # model-specific generalized coordinates (modal amplitudes, node offsets...)
    tip_deflection_xy_m: float       # CD-end deflections in the floating (cable) frame, paper Fig. 8
    tip_deflection_xz_m: float
    tip_lengthening_m: float
    tip_torsion_rad: float
    # Energy balance and validity (docs/cable.md, "Energy balance"). NaN = the model does not report it (the
    # energy monitor and the validity monitors refuse NaN rather than read it as zero).
    # d(T + V + U)/dt = P_ends - drag_dissipation_W - damping_dissipation_W, rotating-Earth frame: T kinetic,
    # V strain (incl. any joint spring), U gravitational + centrifugal potential of the cable's mass, P_ends the
    # power of the end forces on the cable (Coriolis forces do no work in the rotating frame).
    drag_dissipation_W: float = math.nan      # minus the power of the aerodynamic forces on the cable [W] (>= 0 in still air)
    damping_dissipation_W: float = math.nan   # power removed by structural damping and the joint damper [W] (>= 0)
    min_axial_force_N: float = math.nan       # most compressive axial force along the cable [N] (< 0: compression)
    max_deflection_m: float = math.nan        # largest elastic deflection from the floating frame's x axis [m]
                                              # (modal beam: small-deflection validity); NaN where not meaningful


@dataclass
class CableStepResult:
    force_on_aircraft_ecef_N: np.ndarray       # at the step start t
    moment_on_aircraft_ecef_Nm: np.ndarray
    force_on_device_ecef_N: np.ndarray         # at the step start t, on the reference (extrapolated) CD path
    force_rate_aircraft_ecef_Nps: np.ndarray   # mean rate over the step (f(t+dt) - f(t)) / dt
    force_rate_device_ecef_Nps: np.ndarray
    stiffness_device_Npm: np.ndarray           # 3x3, dF_on_device / dr_device
    damping_device_Nspm: np.ndarray            # 3x3, dF_on_device / dv_device
    outputs: CableOutputs
    substeps: int = 1


class CableModel(ABC):
    """Base class of the cable models; see the module docstring for the contract."""

    name = 'base'

    def __init__(self, params: CableParams):
        if not isinstance(params, CableParams):
            raise ConfigError('cable params must be a CableParams')
        self.params = params

    @property
    @abstractmethod
    def state_size(self) -> int: ...

    @abstractmethod
    def initialize(self, ends: CableEnds, env=None, mode='straight') -> 'DeviceEnd | None':
        """Set the state for the given ends: 'straight' (undeformed, moving with the attachment) or
        'equilibrium' (towed static equilibrium where the model supports it).

        ``ends.device`` is a guess of where the CD starts (the continuous statics' end point). A model returns
        the ``DeviceEnd`` where its own static solution puts the CD (the assembly then starts the CD there, so
        the cable and the CD start in the model's own equilibrium), or None to keep the guess (transitional:
        every model is to return it)."""

    @property
    def end_masses_kg(self) -> tuple:
        """(AC end, CD end) masses that move with the end bodies and whose inertia the end forces carry through the
        ends' accelerations (``AircraftEnd.a_ecef_mps2``, ``DeviceEnd.a_ecef_mps2``): the force on the body
        contains -m_end a_end. A runner that hands the model accelerations without the cable force solves that
        loop (``monolithic.MonolithicRunner``); the distributed runtime passes the bodies' total accelerations.
        (0, 0) unless the model says otherwise."""
        return (0.0, 0.0)

    @abstractmethod
    def get_state(self) -> np.ndarray: ...

    @abstractmethod
    def set_state(self, y: np.ndarray) -> None: ...

    @abstractmethod
    def interpolation_points_ecef(self, ends: CableEnds = None) -> np.ndarray:
        """(N, 3) points where the environment is needed for the current state."""

    @abstractmethod
    def derivative(self, t: float, y: np.ndarray, ends: CableEnds, env) -> tuple:
        """(dy/dt, EndForces) for the continuous formulation."""

    @abstractmethod
    def step(self, t: float, dt: float, ends: CableEnds, env) -> CableStepResult: ...

    @abstractmethod
    def outputs(self, ends: CableEnds) -> CableOutputs: ...

    def sync(self, t: float, ends: CableEnds) -> None:
        """Bring the state to time t for the ends received for t, before ``outputs`` at t (a model whose ``step``
        corrects its state for the CD's actual path at the start of the next step applies that correction here;
        idempotent). Default: nothing to do."""


def body_vector_path_ecef(aircraft: AircraftEnd, taus_s, u_body):
    """ECEF components (n, 3) of a body-fixed vector ``u_body`` at the times ``taus_s`` (n,) after the
    step start, with the attitude extrapolated as in ``CableEnds.extrapolate`` (C(tau) = R(-w tau) C0,
    so C(tau)^T u = C0^T R(w tau) u; Rodrigues' formula, vectorized over tau)."""
    taus = np.asarray(taus_s, dtype=float).reshape(-1)
    u = np.asarray(u_body, dtype=float).reshape(3)
    w = aircraft.omega_body_radps
    wn = float(np.linalg.norm(w))
    if wn == 0.0:
        rot = np.broadcast_to(u, (taus.size, 3))
    else:
        k = w / wn
        th = wn * taus
        rot = (np.cos(th)[:, None] * u + np.sin(th)[:, None] * _cross3(k, u)
               + (1.0 - np.cos(th))[:, None] * (k @ u) * k)
    return rot @ aircraft.dcm_body_from_ecef


def end_paths(params: CableParams, ends: CableEnds, taus_s):
    """Extrapolated end kinematics at the times ``taus_s`` (n,) after the step start, vectorized:
    (r_att (n,3), v_att (n,3), r_cd (n,3), v_cd (n,3)). Identical to ``cable_frame(params,
    ends.extrapolate(tau).aircraft)[:2]`` and ``ends.extrapolate(tau).device`` for each tau."""
    taus = np.asarray(taus_s, dtype=float).reshape(-1)[:, None]
    ac, cd = ends.aircraft, ends.device
    r_ac = ac.r_ecef_m + ac.v_ecef_mps * taus + 0.5 * ac.a_ecef_mps2 * taus**2
    v_ac = ac.v_ecef_mps + ac.a_ecef_mps2 * taus
    off = np.asarray(params.attachment_offset_body_m, dtype=float)
    if np.any(off != 0.0):
        r_ac = r_ac + body_vector_path_ecef(ac, taus[:, 0], off)
        v_ac = v_ac + body_vector_path_ecef(ac, taus[:, 0], _cross3(ac.omega_body_radps, off))
    r_cd = cd.r_ecef_m + cd.v_ecef_mps * taus + 0.5 * cd.a_ecef_mps2 * taus**2
    v_cd = cd.v_ecef_mps + cd.a_ecef_mps2 * taus
    return r_ac, v_ac, r_cd, v_cd


def cable_axis_body(params: CableParams):
    """Unit x_c of the cable frame in AC body axes: body -x rotated by phi about body y."""
    return np.array([-np.cos(params.phi_rad), 0.0, np.sin(params.phi_rad)])
