"""Analytic clamped-free shape functions of a straight uniform beam and their integrals.

Used by the modal (Rayleigh-Ritz) beam :mod:`iac_core.cable.modal_beam`. The coordinate is the normalized
abscissa ``xi = x / L`` in [0, 1]; derivatives returned by the functions below are with respect to ``xi``
(divide the k-th derivative by L**k for d^k/dx^k).

Bending (Euler-Bernoulli cantilever; e.g. Blevins, *Formulas for Natural Frequency and Mode Shape*, 1979,
table 8-1; shared/reference/README.md sec. 3):

    phi_n(xi) = cosh(b xi) - cos(b xi) - sigma_n (sinh(b xi) - sin(b xi)),   b = beta_n L,
    cos(b) cosh(b) = -1,  sigma_n = (cosh b + cos b) / (sinh b + sin b),
    phi_n(1) = 2 (-1)^(n+1),  int_0^1 phi_n phi_m dxi = delta_nm,  int_0^1 phi_n'' phi_m'' dxi = b^4 delta_nm.

For large b the hyperbolic part is evaluated in the cancellation-free form
cosh(b xi) - sigma sinh(b xi) = (1 - sigma)/2 e^(b xi) + (1 + sigma)/2 e^(-b xi) with
(1 - sigma) = (sin b - cos b - e^-b) / (sinh b + sin b).

Axial and torsion (clamped-free rod, e.g. Blevins table 8-16):

    psi_n(xi) = sin((2n - 1) pi xi / 2),  int psi_n psi_m = delta_nm / 2,
    int psi_n' psi_m' = ((2n - 1) pi / 2)^2 / 2 delta_nm.

Integrals are computed by Gauss-Legendre quadrature (``N_GAUSS`` points on [0, 1], exact to machine precision
for the smooth integrands of the first ~10 modes); the tests compare them with the closed forms above.
"""
from typing import Any, Callable, Optional

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import brentq

from ..errors import ConfigError

# README sec. 3 (printed to 9-10 digits); used to validate the root finder, not in the model.
CANTILEVER_BETA_L_REFERENCE = (1.875104069, 4.694091133, 7.854757438, 10.995540735)
CANTILEVER_SIGMA_REFERENCE = (0.734095514, 1.018467319, 0.999224497, 1.000033553)

MAX_MODES = 12
N_GAUSS = 96


def _check_n(n: Any) -> int:
    if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or not 1 <= n <= MAX_MODES:
        raise ConfigError(f'shapes: number of modes must be an integer in [1, {MAX_MODES}], got {n!r}')
    return int(n)


def cantilever_roots(n: int) -> np.ndarray:
    """First n roots b = beta L of cos(b) cosh(b) + 1 = 0 (written cos b + 1/cosh b = 0, one root in each
    interval [(k-1) pi, k pi])."""
    n = _check_n(n)
    f = lambda b: np.cos(b) + 1.0 / np.cosh(b)  # noqa: E731
    return np.array([brentq(f, (k - 1) * np.pi + 1e-12, k * np.pi, xtol=1e-15, rtol=1e-15, maxiter=200)
                     for k in range(1, n + 1)])


def cantilever_sigma(beta_l: ArrayLike) -> np.ndarray:
    """sigma_n = (cosh b + cos b) / (sinh b + sin b), evaluated as 1 - (1 - sigma) (cancellation free)."""
    b = np.asarray(beta_l, dtype=float)
    return 1.0 - _one_minus_sigma(b)


def _one_minus_sigma(b: np.ndarray) -> np.ndarray:
    # (sinh b + sin b - cosh b - cos b) / (sinh b + sin b) = (sin b - cos b - e^-b) / (sinh b + sin b)
    return (np.sin(b) - np.cos(b) - np.exp(-b)) / (np.sinh(b) + np.sin(b))


def bending_shapes(xi: ArrayLike, n: int, deriv: int = 0) -> np.ndarray:
    """Cantilever shapes phi_1..phi_n and their ``deriv``-th xi-derivative (0..4) at xi: array (len(xi), n)."""
    n = _check_n(n)
    if deriv not in (0, 1, 2, 3, 4):
        raise ConfigError(f'shapes: deriv must be 0..4, got {deriv!r}')
    x = np.atleast_1d(np.asarray(xi, dtype=float))[:, None]
    b = cantilever_roots(n)[None, :]
    sig = cantilever_sigma(b)
    # hyperbolic part h(xi) = cosh(b xi) - sigma sinh(b xi) = A e^{b xi} + B e^{-b xi}
    # A e^{b xi} = (sin b - cos b - e^-b) e^{b (xi - 1)} / (1 - e^{-2b} + 2 sin b e^{-b})
    a_exp = (np.sin(b) - np.cos(b) - np.exp(-b)) * np.exp(b * (x - 1.0)) / (1.0 - np.exp(-2 * b)
                                                                          + 2.0 * np.sin(b) * np.exp(-b))
    b_exp = 0.5 * (1.0 + sig) * np.exp(-b * x)
    hyp = a_exp + (-1.0) ** deriv * b_exp
    # trigonometric part -cos(b xi) + sigma sin(b xi), k-th derivative shifts the phase by k pi / 2
    ph = b * x + 0.5 * np.pi * deriv
    trig = -np.cos(ph) + sig * np.sin(ph)
    return b ** deriv * (hyp + trig)


def rod_shapes(xi: ArrayLike, n: int, deriv: int = 0) -> np.ndarray:
    """Clamped-free rod shapes psi_k = sin((2k-1) pi xi / 2), k = 1..n, ``deriv``-th xi-derivative: (len(xi), n)."""
    n = _check_n(n)
    if deriv not in (0, 1, 2):
        raise ConfigError(f'shapes: deriv must be 0..2, got {deriv!r}')
    x = np.atleast_1d(np.asarray(xi, dtype=float))[:, None]
    k = (2.0 * np.arange(1, n + 1) - 1.0)[None, :] * 0.5 * np.pi
    return k ** deriv * np.sin(k * x + 0.5 * np.pi * deriv)


def rod_wavenumbers(n: int) -> np.ndarray:
    """(2k - 1) pi / 2, k = 1..n: the clamped-free rod's dimensionless frequencies omega_k L / c."""
    n = _check_n(n)
    return (2.0 * np.arange(1, n + 1) - 1.0) * 0.5 * np.pi


def gauss_unit(n: int = N_GAUSS) -> tuple:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def integral(f_a: Callable[[np.ndarray], np.ndarray], f_b: Callable[[np.ndarray], np.ndarray],
             weight: Optional[Callable[[np.ndarray], np.ndarray]] = None, n: int = N_GAUSS) -> np.ndarray:
    """int_0^1 w(xi) f_a(xi)^T f_b(xi) dxi for shape callables f(xi) -> (len(xi), k); (ka, kb) matrix."""
    x, w = gauss_unit(n)
    ww = w if weight is None else w * weight(x)
    return np.einsum('q,qi,qj->ij', ww, f_a(x), f_b(x))


def cumulative_slope_products(xi_points: ArrayLike, n: int, n_gauss: int = N_GAUSS) -> np.ndarray:
    """S(xi) = int_0^xi phi_i'(s) phi_j'(s) ds (xi-derivatives) at the given points: (len(xi), n, n).

    The second-order "foreshortening" of a bent beam: the axial position of a point at xi moves by
    -1/2 L^-1 q^T S(xi) q (with q the bending amplitudes in metres, see modal_beam)."""
    xp = np.atleast_1d(np.asarray(xi_points, dtype=float))
    g, w = gauss_unit(n_gauss)
    nodes = xp[:, None] * g[None, :]                      # (P, G)
    d = bending_shapes(nodes.reshape(-1), n, 1).reshape(xp.size, g.size, n)
    return np.einsum('g,pgi,pgj->pij', w, d, d) * xp[:, None, None]


class ShapeIntegrals:
    """All xi-integrals the modal beam needs, for n modes per type (computed once by Gauss quadrature).

    Attributes (dimensionless, xi in [0, 1]):
      rod_mass (n,n) int psi psi;  rod_stiff (n,n) int psi' psi';  rod_int (n,) int psi;  rod_xint (n,) int xi psi
      bend_mass, bend_stiff (int phi'' phi''), bend_geo (int phi' phi'), bend_int, bend_xint
      rod_bend (n,n) int psi_i phi_j (mass coupling of axial and bending directions under frame rotation)
      s_tip (n,n) = S(1) = bend_geo; s_int (n,n) int S; s_xint (n,n) int xi S; s_rod (n, n, n) int psi_k S
    """

    def __init__(self, n: int, n_gauss: int = N_GAUSS) -> None:
        n = _check_n(n)
        self.n = n
        x, w = gauss_unit(n_gauss)
        p0, p1 = rod_shapes(x, n, 0), rod_shapes(x, n, 1)
        b0, b1, b2 = bending_shapes(x, n, 0), bending_shapes(x, n, 1), bending_shapes(x, n, 2)
        m = lambda a, b: np.einsum('q,qi,qj->ij', w, a, b)  # noqa: E731
        self.rod_mass, self.rod_stiff = m(p0, p0), m(p1, p1)
        self.bend_mass, self.bend_stiff, self.bend_geo = m(b0, b0), m(b2, b2), m(b1, b1)
        self.rod_bend = m(p0, b0)
        self.rod_int, self.rod_xint = w @ p0, (w * x) @ p0
        self.bend_int, self.bend_xint = w @ b0, (w * x) @ b0
        s = cumulative_slope_products(x, n, n_gauss)
        self.s_tip = self.bend_geo.copy()
        self.s_int = np.einsum('q,qij->ij', w, s)
        self.s_xint = np.einsum('q,qij->ij', w * x, s)
        self.s_rod = np.einsum('q,qk,qij->kij', w, p0, s)


class ResidualWeight:
    """A positive test-function weight e(xi) = exp(H(xi)), H(0) = 0, for the weighted-residual (Petrov-Galerkin)
    projection of the bending equations (modal_beam: test functions e phi_i, trial functions phi_j). H is the
    polynomial antiderivative of ``h_coef`` (coefficients of h(xi) = H'(xi) in xi, lowest first)."""

    def __init__(self, h_coef: ArrayLike) -> None:
        self.coefficients = tuple(float(c) for c in np.asarray(h_coef, dtype=float).reshape(-1))
        self.h = np.polynomial.Polynomial(self.coefficients)
        self.big_h = self.h.integ(lbnd=0.0)

    def value(self, xi: ArrayLike) -> np.ndarray:
        return np.exp(self.big_h(np.asarray(xi, dtype=float)))

    def derivative(self, xi: ArrayLike) -> np.ndarray:
        x = np.asarray(xi, dtype=float)
        return self.h(x) * np.exp(self.big_h(x))


def weighted_cumulative_products(xi_points: ArrayLike, n: int, weight: ResidualWeight, n_gauss: int = N_GAUSS) -> tuple:
    """(S_e, S_A) at the given points, each (len(xi), n, n): S_e(xi)_ij = int_0^xi (e phi_i)' phi_j' ds and its
    symmetric part S_A(xi)_ij = int_0^xi e phi_i' phi_j' ds (xi-derivatives): the weighted foreshortening virtual
    work (``cumulative_slope_products`` for e = 1)."""
    xp = np.atleast_1d(np.asarray(xi_points, dtype=float))
    g, w = gauss_unit(n_gauss)
    nodes = (xp[:, None] * g[None, :]).reshape(-1)
    p0 = bending_shapes(nodes, n, 0).reshape(xp.size, g.size, n)
    p1 = bending_shapes(nodes, n, 1).reshape(xp.size, g.size, n)
    e = weight.value(nodes).reshape(xp.size, g.size)
    de = weight.derivative(nodes).reshape(xp.size, g.size)
    s_a = np.einsum('pg,pgi,pgj->pij', w[None, :] * e, p1, p1) * xp[:, None, None]
    s_b = np.einsum('pg,pgi,pgj->pij', w[None, :] * de, p0, p1) * xp[:, None, None]
    return s_a + s_b, s_a


class WeightedBendingIntegrals:
    """The bending integrals of the weighted-residual projection (test functions e phi_i, ``ResidualWeight`` e):
      bend_mass = int e phi phi^T, bend_stiff = int e phi'' phi''^T, bend_int = int e phi, bend_xint = int xi e phi,
      s_tip, s_int, s_xint: S_e(1), int S_e, int xi S_e; the same of the symmetric part S_A: a_tip, a_int, a_xint
    (xi in [0, 1]; ``weighted_cumulative_products``). For e = 1 these are ShapeIntegrals' bend_* and s_*."""

    def __init__(self, n: int, weight: ResidualWeight, n_gauss: int = N_GAUSS) -> None:
        n = _check_n(n)
        self.n = n
        x, w = gauss_unit(n_gauss)
        b0, b2 = bending_shapes(x, n, 0), bending_shapes(x, n, 2)
        e = weight.value(x)
        we = w * e
        self.bend_mass = np.einsum('q,qi,qj->ij', we, b0, b0)
        self.bend_stiff = np.einsum('q,qi,qj->ij', we, b2, b2)
        self.bend_int, self.bend_xint = we @ b0, (we * x) @ b0
        s_e, s_a = weighted_cumulative_products(np.append(x, 1.0), n, weight, n_gauss)
        self.s_tip, self.a_tip = s_e[-1].copy(), s_a[-1].copy()
        self.s_int, self.a_int = np.einsum('q,qij->ij', w, s_e[:-1]), np.einsum('q,qij->ij', w, s_a[:-1])
        self.s_xint = np.einsum('q,qij->ij', w * x, s_e[:-1])
        self.a_xint = np.einsum('q,qij->ij', w * x, s_a[:-1])
