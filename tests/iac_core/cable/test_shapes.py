"""Clamped-free shape functions and their integrals against the closed forms in shared/reference/README.md sec. 3
(cantilever roots/sigmas: Blevins 1979 table 8-1; rod modes sin((2n-1) pi x / 2L))."""
import numpy as np
import pytest

from iac_core.cable import shapes
from iac_core.errors import ConfigError

# The README prints beta_n L and sigma_n to 9 decimals: half a unit of the last digit.
PRINTED_9_DIGITS = 5e-10
# The README prints the geometric-stiffness integrals to 7 significant digits.
PRINTED_GEO = 5e-7
# Gauss quadrature of smooth integrands with 96 nodes: machine precision, allow a few hundred ulps of the O(100) values.
QUAD_TOL = 1e-11


def test_cantilever_roots_and_sigmas_match_reference():
    b = shapes.cantilever_roots(4)
    np.testing.assert_allclose(b, shapes.CANTILEVER_BETA_L_REFERENCE, rtol=0, atol=PRINTED_9_DIGITS)
    np.testing.assert_allclose(shapes.cantilever_sigma(b), shapes.CANTILEVER_SIGMA_REFERENCE, rtol=0,
                               atol=PRINTED_9_DIGITS)
    # higher roots approach (2n - 1) pi / 2 (asymptotic form of cos b cosh b = -1)
    b12 = shapes.cantilever_roots(12)
    assert abs(b12[-1] - 23 * np.pi / 2) < 1e-9
    assert np.all(np.abs(np.cos(b12) * np.cosh(b12) + 1.0) < 1e-9 * np.cosh(b12))


def test_bending_shapes_satisfy_boundary_conditions_and_tip_value():
    n = 8
    # clamped: phi(0) = phi'(0) = 0; free: phi''(1) = phi'''(1) = 0; phi(1) = +-2
    assert np.all(np.abs(shapes.bending_shapes([0.0], n, 0)) < 1e-12)
    assert np.all(np.abs(shapes.bending_shapes([0.0], n, 1)) < 1e-12)
    b = shapes.cantilever_roots(n)
    assert np.all(np.abs(shapes.bending_shapes([1.0], n, 2)) < 1e-9 * b**2)
    assert np.all(np.abs(shapes.bending_shapes([1.0], n, 3)) < 1e-9 * b**3)
    np.testing.assert_allclose(shapes.bending_shapes([1.0], n, 0)[0], 2.0 * (-1.0) ** np.arange(n), atol=1e-9)


def test_bending_shapes_solve_the_beam_equation():
    """phi'''' = b^4 phi (Euler-Bernoulli free vibration), checked against a finite difference of phi''."""
    n, h = 4, 1e-4
    x = np.linspace(0.1, 0.9, 9)
    b = shapes.cantilever_roots(n)
    d4 = shapes.bending_shapes(x, n, 4)
    np.testing.assert_allclose(d4, b**4 * shapes.bending_shapes(x, n, 0), rtol=1e-10, atol=1e-9)
    d2p, d2m = shapes.bending_shapes(x + h, n, 2), shapes.bending_shapes(x - h, n, 2)
    d2 = shapes.bending_shapes(x, n, 2)
    np.testing.assert_allclose((d2p - 2 * d2 + d2m) / h**2, d4, rtol=1e-5, atol=1e-3)


def test_bending_integrals_match_closed_forms():
    si = shapes.ShapeIntegrals(6)
    b = shapes.cantilever_roots(6)
    np.testing.assert_allclose(si.bend_mass, np.eye(6), atol=QUAD_TOL)            # int phi^2 dx = L
    np.testing.assert_allclose(si.bend_stiff, np.diag(b**4), atol=QUAD_TOL * b[-1]**4)  # int phi''^2 = b^4 / L^3
    # README: int phi1'^2 dx = 4.647778 / L, int phi2'^2 dx = 32.417399 / L
    assert abs(si.bend_geo[0, 0] - 4.647778) < PRINTED_GEO * 4.647778
    assert abs(si.bend_geo[1, 1] - 32.417399) < PRINTED_GEO * 32.417399
    # S(1) is the full geometric integral; int S dxi = int (1 - xi) phi' phi' (integration by parts)
    np.testing.assert_allclose(si.s_tip, si.bend_geo, atol=QUAD_TOL)
    x, w = shapes.gauss_unit()
    d = shapes.bending_shapes(x, 6, 1)
    np.testing.assert_allclose(si.s_int, np.einsum('q,qi,qj->ij', w * (1 - x), d, d), atol=1e-9)


def test_rod_integrals_match_closed_forms():
    si = shapes.ShapeIntegrals(5)
    k = shapes.rod_wavenumbers(5)
    np.testing.assert_allclose(si.rod_mass, 0.5 * np.eye(5), atol=QUAD_TOL)
    np.testing.assert_allclose(si.rod_stiff, 0.5 * np.diag(k**2), atol=QUAD_TOL * k[-1]**2)
    np.testing.assert_allclose(si.rod_int, 1.0 / k, atol=QUAD_TOL)                  # int sin(k x) = (1 - cos k)/k
    np.testing.assert_allclose(si.rod_xint, np.sin(k) / k**2, atol=QUAD_TOL)        # int x sin(k x), cos k = 0


def test_bad_inputs_raise_config_error():
    with pytest.raises(ConfigError, match='modes'):
        shapes.cantilever_roots(0)
    with pytest.raises(ConfigError, match='modes'):
        shapes.ShapeIntegrals(2.5)
    with pytest.raises(ConfigError, match='deriv'):
        shapes.rod_shapes([0.5], 1, 3)
