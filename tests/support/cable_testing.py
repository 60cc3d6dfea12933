"""Test helpers for the cable models (not a test module): a flat-Earth environment, aircraft ends and a
point-mass capturing device integrated with the cable's step/impedance contract.

The CD integrator is test-local on purpose (independent of vehicles/dynamics): over one macro step it
integrates m dv/dt = F_imp(tau, r, v) + F_ext(r, v) + m g with the impedance force of
``iac_core.coupling.ImpedanceForce`` (f0 + fdot tau + K (r - r_ref) + C (v - v_ref)), using ``n_inner``
trapezoidal sub-steps that are implicit in the linear (stiff) impedance part and explicit in F_ext.
"""
import numpy as np

from iac_core.atmosphere import ConstantAtmosphere
from iac_core.cable.base import AircraftEnd, CableEnds, DeviceEnd
from iac_core.coupling import ImpedanceForce
from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic
from iac_core.environment import Environment

LAT0, LON0, H0 = 0.7, 0.15, 12000.0


def flat_env(density=0.0, g=9.80665, wind_ned=(0.0, 0.0, 0.0)):
    return Environment.flat_earth(LAT0, LON0, H0, ConstantAtmosphere(density, 216.65, 19399.4), g_mps2=g,
                                  wind_ned_mps=wind_ned)


C_NE = dcm_ned_from_ecef(LAT0, LON0)      # NED rows in ECEF
R0 = ecef_from_geodetic(LAT0, LON0, H0)


def ned(v):
    """NED vector -> ECEF components."""
    return C_NE.T @ np.asarray(v, dtype=float)


def to_ned(v):
    return C_NE @ np.asarray(v, dtype=float)


def aircraft(t=0.0, v_ned=(0.0, 0.0, 0.0), r0=R0, c_body_from_ned=np.eye(3), omega_body=(0.0, 0.0, 0.0)):
    """AC at constant velocity; body axes = NED rotated by c_body_from_ned (default: level, heading north)."""
    v = ned(v_ned)
    return AircraftEnd(r0 + v * t, v, np.asarray(c_body_from_ned) @ C_NE, np.asarray(omega_body, float))


class PointMassDevice:
    """A point-mass CD integrated with the cable impedance over each macro step (see module docstring)."""

    def __init__(self, mass_kg, r_ecef_m, v_ecef_mps, g_ecef_mps2, f_ext=None, n_inner=1, scheme='trapezoid'):
        self.scheme = scheme
        self.m = float(mass_kg)
        self.r = np.array(r_ecef_m, dtype=float)
        self.v = np.array(v_ecef_mps, dtype=float)
        self.g = np.asarray(g_ecef_mps2, dtype=float)
        self.f_ext = f_ext or (lambda r, v: np.zeros(3))
        self.a = self.g + self.f_ext(self.r, self.v) / self.m
        self.n_inner = n_inner

    def end(self):
        return DeviceEnd(self.r, self.v, self.a)

    def advance(self, res, dt):
        """Integrate over [t, t+dt] with the cable result ``res`` (CableStepResult from ends with end())."""
        imp = ImpedanceForce(res.force_on_device_ecef_N, res.stiffness_device_Npm, res.damping_device_Nspm,
                             self.r.copy(), self.v.copy(), self.a.copy(), res.force_rate_device_ecef_Nps)
        k, c, m = imp.stiffness_Npm, imp.damping_Nspm, self.m
        h = dt / self.n_inner
        r, v = self.r.copy(), self.v.copy()
        eye = np.eye(3)
        for j in range(self.n_inner):
            tau = j * h
            f0 = imp(tau, np.concatenate((r, v))) + self.f_ext(r, v) + m * self.g
            a1 = imp.affine_part(tau + h) + self.f_ext(r, v) + m * self.g   # explicit F_ext
            if self.scheme == 'trapezoid':
                lhs = m * eye - 0.5 * h * c - 0.25 * h * h * k
                rhs = m * v + 0.5 * h * f0 + 0.5 * h * (a1 + k @ (r + 0.5 * h * v))
                v1 = np.linalg.solve(lhs, rhs)
                r = r + 0.5 * h * (v + v1)
            else:   # backward Euler: m v1 = m v + h (a1 + K (r + h v1) + C v1)
                v1 = np.linalg.solve(m * eye - h * c - h * h * k, m * v + h * (a1 + k @ r))
                r = r + h * v1
            v = v1
        self.r, self.v = r, v
        self.a = (imp(dt, np.concatenate((r, v))) + self.f_ext(r, v)) / m + self.g
        self.last_force = imp(dt, np.concatenate((r, v)))


def run_coupled(cable, device, env, dt, n_steps, ac_fn, callback=None):
    """Macro-step loop: cable.step with the current ends, then the device with the returned impedance.
    ``ac_fn(t)`` gives the AircraftEnd; ``callback(t, res, device)`` after each step."""
    t = 0.0
    res = None
    for _ in range(n_steps):
        ends = CableEnds(ac_fn(t), device.end())
        res = cable.step(t, dt, ends, env)
        device.advance(res, dt)
        t += dt
        if callback is not None:
            callback(t, res, device)
    return res
