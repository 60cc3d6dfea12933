"""Aerodynamic coefficient models: constant coefficients (verification) and tables over
(angle of attack, Mach) with bilinear interpolation.

``coefficients(alpha_rad, mach, beta_rad) -> AeroCoefficients(CL, CD, CY, clamped)``

* Tables hold CL and CD (and optionally CY_beta, the side-force derivative per rad) on a regular
  grid alpha_deg x mach (both strictly increasing). Interpolation is bilinear (= scipy's
  ``RegularGridInterpolator(method='linear')``, which the tests use as the second formulation);
  a scalar lookup here uses ``bisect`` on the axis nodes and four corner values, because a
  ``RegularGridInterpolator`` call costs ~50 us and the integrators call this 4x per step.
* Side force: ``CY = CY_beta(alpha, M) * beta`` (linear in sideslip; zero if not given).
* Out-of-table policy (``out_of_table``):
  ``'clamp'`` (default): alpha and Mach are clamped to the table edges and ``clamped=True`` is
  returned (and reported in the vehicle outputs as ``aero_clamped``);
  ``'error'``: a ``RangeError`` naming the variable, its value and the table range.
"""
import bisect
import math
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError, RangeError

OUT_OF_TABLE_POLICIES = ('clamp', 'error')


@dataclass(frozen=True)
class AeroCoefficients:
    CL: float
    CD: float
    CY: float
    clamped: bool


class ConstantAero:
    """Constant CL, CD; CY = CY_beta * beta (verification)."""

    def __init__(self, CL, CD, CY_beta=0.0, name='constant'):
        for key, val in (('CL', CL), ('CD', CD), ('CY_beta', CY_beta)):
            if not np.isfinite(val):
                raise ConfigError(f'{name}.aero.{key} must be finite, got {val!r}')
        if CD < 0:
            raise ConfigError(f'{name}.aero.CD must be >= 0, got {CD!r}')
        self.CL, self.CD, self.CY_beta = float(CL), float(CD), float(CY_beta)
        self.name = name

    def coefficients(self, alpha_rad, mach, beta_rad=0.0):
        return AeroCoefficients(self.CL, self.CD, self.CY_beta * float(beta_rad), False)


def _axis(name, field, values):
    a = np.asarray(values, dtype=float)
    if a.ndim != 1 or a.size < 2:
        raise ConfigError(f'{name}.aero.{field} must be a 1-D list of >= 2 nodes, got shape {a.shape}')
    if not np.all(np.isfinite(a)):
        raise ConfigError(f'{name}.aero.{field} must be finite, got {a.tolist()}')
    if not np.all(np.diff(a) > 0):
        raise ConfigError(f'{name}.aero.{field} must be strictly increasing, got {a.tolist()}')
    return a


def _grid(name, field, values, shape):
    try:
        g = np.asarray(values, dtype=float)
    except (ValueError, TypeError) as exc:   # ragged nested lists
        raise ConfigError(f'{name}.aero.{field} must be a rectangular {shape[0]}x{shape[1]} table '
                          f'(alpha rows x Mach columns); it is ragged or not numeric ({exc})') from None
    if g.shape != shape:
        raise ConfigError(f'{name}.aero.{field} must have shape {shape} (alpha rows x Mach columns), got {g.shape}')
    if not np.all(np.isfinite(g)):
        bad = np.argwhere(~np.isfinite(g))[0]
        raise ConfigError(f'{name}.aero.{field} must be finite; entry [alpha {bad[0]}, Mach {bad[1]}] is '
                          f'{g[tuple(bad)]}')
    return g


class AeroTable:
    """CL, CD (and CY_beta) tables over alpha_deg (rows) x mach (columns)."""

    def __init__(self, alpha_deg, mach, CL, CD, CY_beta=None, out_of_table='clamp', name='aero'):
        self.name = name
        self.alpha_deg = _axis(name, 'alpha_deg', alpha_deg)
        self.mach = _axis(name, 'mach', mach)
        shape = (self.alpha_deg.size, self.mach.size)
        self.CL = _grid(name, 'CL', CL, shape)
        self.CD = _grid(name, 'CD', CD, shape)
        if np.any(self.CD < 0):
            raise ConfigError(f'{name}.aero.CD must be >= 0, min is {self.CD.min()}')
        if CY_beta is None:
            self.CY_beta = np.zeros(shape)
        elif np.ndim(CY_beta) == 0:
            if not np.isfinite(CY_beta):
                raise ConfigError(f'{name}.aero.CY_beta must be finite, got {CY_beta!r}')
            self.CY_beta = np.full(shape, float(CY_beta))
        else:
            self.CY_beta = _grid(name, 'CY_beta', CY_beta, shape)
        if out_of_table not in OUT_OF_TABLE_POLICIES:
            raise ConfigError(f'{name}.aero.out_of_table must be one of {OUT_OF_TABLE_POLICIES}, got {out_of_table!r}')
        self.out_of_table = out_of_table
        self.alpha_rad = np.deg2rad(self.alpha_deg)
        # fast scalar path: python lists for bisect, stacked (na, nm, 3) table of CL, CD, CY_beta
        self._a = self.alpha_rad.tolist()
        self._m = self.mach.tolist()
        self._t = np.stack((self.CL, self.CD, self.CY_beta), axis=-1).tolist()   # nested lists: fast scalar access

    def _locate(self, nodes, x, label, scale=1.0, unit=''):
        lo, hi = nodes[0], nodes[-1]
        clamped = False
        if not (lo <= x <= hi):
            if x != x:
                raise RangeError(f'{self.name}.aero: {label} is NaN')
            if self.out_of_table == 'error':
                raise RangeError(f'{self.name}.aero: {label}={x * scale:.6g}{unit} outside the table range '
                                 f'[{lo * scale:.6g}, {hi * scale:.6g}]{unit}')
            x = lo if x < lo else hi
            clamped = True
        i = bisect.bisect_right(nodes, x) - 1
        if i >= len(nodes) - 1:
            i = len(nodes) - 2
        w = (x - nodes[i]) / (nodes[i + 1] - nodes[i])
        return i, w, clamped

    def lookup(self, alpha_rad, mach):
        """(CL, CD, CY_beta, clamped) at one point, bilinear."""
        i, wa, ca = self._locate(self._a, float(alpha_rad), 'alpha', 180.0 / math.pi, ' deg')
        j, wm, cm = self._locate(self._m, float(mach), 'mach')
        r0, r1 = self._t[i], self._t[i + 1]
        a, b, c, d = r0[j], r0[j + 1], r1[j], r1[j + 1]
        w00, w01, w10, w11 = (1.0 - wa) * (1.0 - wm), (1.0 - wa) * wm, wa * (1.0 - wm), wa * wm
        return (w00 * a[0] + w01 * b[0] + w10 * c[0] + w11 * d[0],
                w00 * a[1] + w01 * b[1] + w10 * c[1] + w11 * d[1],
                w00 * a[2] + w01 * b[2] + w10 * c[2] + w11 * d[2], (ca or cm))

    def _mach_function(self, alpha_rad, beta_rad=0.0):
        """mach -> (CL, CD, CY, clamped) of ``coefficients(alpha_rad, mach, beta_rad)`` for one alpha and beta (a
        glider's command over a step): the alpha interval located once, the same operations per call (so the same
        numbers and errors)."""
        i, wa, ca = self._locate(self._a, float(alpha_rad), 'alpha', 180.0 / math.pi, ' deg')
        r0, r1 = self._t[i], self._t[i + 1]
        ua = 1.0 - wa
        beta = float(beta_rad)
        nodes, locate, bisect_right = self._m, self._locate, bisect.bisect_right
        lo, hi, last = nodes[0], nodes[-1], len(nodes) - 2

        def at(mach):
            x = float(mach)
            if lo <= x <= hi:                # _locate's in-range branch, inlined
                j = bisect_right(nodes, x) - 1
                if j > last:
                    j = last
                wm = (x - nodes[j]) / (nodes[j + 1] - nodes[j])
                cm = False
            else:
                j, wm, cm = locate(nodes, x, 'mach')
            a, b, c, d = r0[j], r0[j + 1], r1[j], r1[j + 1]
            w00, w01, w10, w11 = ua * (1.0 - wm), ua * wm, wa * (1.0 - wm), wa * wm
            return (w00 * a[0] + w01 * b[0] + w10 * c[0] + w11 * d[0],
                    w00 * a[1] + w01 * b[1] + w10 * c[1] + w11 * d[1],
                    (w00 * a[2] + w01 * b[2] + w10 * c[2] + w11 * d[2]) * beta, (ca or cm))
        return at

    def coefficients(self, alpha_rad, mach, beta_rad=0.0):
        cl, cd, cyb, clamped = self.lookup(alpha_rad, mach)
        return AeroCoefficients(cl, cd, cyb * float(beta_rad), clamped)
