"""External (interface) forces applied to a vehicle over one macro step [t_k, t_k + dt].

The distributed simulation exchanges forces once per macro step. A force model is a callable
``f(tau, x) -> f_ecef_N`` of the time since the step start ``tau`` [s] and the vehicle state
``x = [r_ecef_m, v_ecef_mps]``. ``dynamics.step`` integrates the stiff linear part of an
``ImpedanceForce`` implicitly (see dynamics), which keeps a stiff cable end stable at 10-20 ms steps.
"""
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ConstantForce:
    """A force that is constant over the step (zero by default)."""
    f_ecef_N: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __call__(self, tau_s, x):
        return np.asarray(self.f_ecef_N, dtype=float)

    stiffness_Npm = None
    damping_Nspm = None


class RampForce:
    """A force ramp over the step: f(tau) = f0 + fdot tau (the aircraft's cable force: the cable gives the force
    at the step start and its mean rate over the step)."""
    __slots__ = ('f0', 'fdot')
    stiffness_Npm = None
    damping_Nspm = None

    def __init__(self, f0_ecef_N, fdot_ecef_Nps):
        self.f0 = np.asarray(f0_ecef_N, dtype=float)
        self.fdot = np.asarray(fdot_ecef_Nps, dtype=float)

    def __call__(self, tau_s, x):
        return self.f0 + self.fdot * tau_s


@dataclass(frozen=True)
class ImpedanceForce:
    """Interface force linearized about a reference path of the loaded end:

        f(tau, x) = f0 + fdot * tau + K (r - r_ref(tau)) + C (v - v_ref(tau)),
        r_ref(tau) = r0 + v0 tau + a0 tau^2 / 2,   v_ref(tau) = v0 + a0 tau

    ``K = df/dr`` [N/m] and ``C = df/dv`` [N s/m] are 3x3 matrices in ECEF (usually negative definite:
    the cable pulls the end back towards where it should be).
    """
    f0_ecef_N: np.ndarray
    stiffness_Npm: np.ndarray
    damping_Nspm: np.ndarray
    r0_ecef_m: np.ndarray
    v0_ecef_mps: np.ndarray
    a0_ecef_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    fdot_ecef_Nps: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def reference(self, tau_s):
        r = self.r0_ecef_m + self.v0_ecef_mps * tau_s + 0.5 * self.a0_ecef_mps2 * tau_s * tau_s
        v = self.v0_ecef_mps + self.a0_ecef_mps2 * tau_s
        return r, v

    def affine_part(self, tau_s):
        """f at the reference path: f0 + fdot tau - K r_ref - C v_ref (so f = affine + K r + C v)."""
        r, v = self.reference(tau_s)
        return self.f0_ecef_N + self.fdot_ecef_Nps * tau_s - self.stiffness_Npm @ r - self.damping_Nspm @ v

    def __call__(self, tau_s, x):
        r_ref, v_ref = self.reference(tau_s)
        return (self.f0_ecef_N + self.fdot_ecef_Nps * tau_s + self.stiffness_Npm @ (x[:3] - r_ref)
                + self.damping_Nspm @ (x[3:] - v_ref))

    def float_function(self):
        """``f(tau, x) -> (fx, fy, fz)`` on Python floats (x: a sequence of 6 floats): the formula of ``__call__``
        with the same operations in the same order, for the RK4 stages of ``dynamics.step`` (numpy calls on
        3-vectors cost more than the arithmetic). Agreement with ``__call__``: tests/iac_core/test_fast_paths.py."""
        f0, fd, r0, v0, a0 = (np.asarray(a, dtype=float).reshape(3).tolist() for a in (
            self.f0_ecef_N, self.fdot_ecef_Nps, self.r0_ecef_m, self.v0_ecef_mps, self.a0_ecef_mps2))
        k = np.asarray(self.stiffness_Npm, dtype=float).reshape(3, 3).tolist()
        c = np.asarray(self.damping_Nspm, dtype=float).reshape(3, 3).tolist()

        (f00, f01, f02), (fd0, fd1, fd2), (r00, r01, r02), (v00, v01, v02), (a00, a01, a02) = f0, fd, r0, v0, a0
        h0, h1, h2 = 0.5 * a00, 0.5 * a01, 0.5 * a02         # 0.5 a0 tau tau = ((0.5 a0) tau) tau
        (k00, k01, k02), (k10, k11, k12), (k20, k21, k22) = k
        (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = c

        def f(tau_s, x):
            dr0 = x[0] - (r00 + v00 * tau_s + h0 * tau_s * tau_s)
            dr1 = x[1] - (r01 + v01 * tau_s + h1 * tau_s * tau_s)
            dr2 = x[2] - (r02 + v02 * tau_s + h2 * tau_s * tau_s)
            dv0 = x[3] - (v00 + a00 * tau_s)
            dv1 = x[4] - (v01 + a01 * tau_s)
            dv2 = x[5] - (v02 + a02 * tau_s)
            return (f00 + fd0 * tau_s + (k00 * dr0 + k01 * dr1 + k02 * dr2) + (c00 * dv0 + c01 * dv1 + c02 * dv2),
                    f01 + fd1 * tau_s + (k10 * dr0 + k11 * dr1 + k12 * dr2) + (c10 * dv0 + c11 * dv1 + c12 * dv2),
                    f02 + fd2 * tau_s + (k20 * dr0 + k21 * dr1 + k22 * dr2) + (c20 * dv0 + c21 * dv1 + c22 * dv2))
        return f
