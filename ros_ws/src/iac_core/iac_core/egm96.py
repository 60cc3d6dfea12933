"""EGM96 spherical-harmonic gravitation: coefficient file reader and the vectorized evaluator.

Coefficient files hold one coefficient per line, ``n m Cbar_nm Sbar_nm`` (fully normalized, whitespace
separated; Fortran ``D`` exponents accepted; two further columns, the formal errors sigma_C sigma_S of the
original EGM96 distribution, are allowed and ignored). Lines starting with ``#`` and blank lines are skipped.
C00 = 1 and C1m = S1m = 0 are implied unless the file gives them.

Evaluator: Montenbruck & Gill, *Satellite Orbits* (2000), sec. 3.2.4-3.2.5, eqs. (3.28)-(3.33), written
for fully normalized coefficients. With rho = a/r and the normalized functions
``Vbar_nm = (a/r)^(n+1) Pbar_nm(sin phi) cos(m lambda)``, ``Wbar_nm = ... sin(m lambda)``
(``Pbar_nm = N_nm P_nm``, ``N_nm = sqrt((2 - delta_m0)(2n+1)(n-m)!/(n+m)!)``), the recursions are

* ``Vbar_00 = a/r``, ``Wbar_00 = 0``;
* sectoral: ``Vbar_mm = s_m (x a/r^2 Vbar_m-1,m-1 - y a/r^2 Wbar_m-1,m-1)``,
  ``Wbar_mm = s_m (x a/r^2 Wbar_m-1,m-1 + y a/r^2 Vbar_m-1,m-1)``,
  ``s_m = sqrt((2m+1)/(2m))`` (times sqrt(2) for m = 1);
* column: ``Vbar_nm = A_nm z a/r^2 Vbar_n-1,m - B_nm a^2/r^2 Vbar_n-2,m`` with
  ``A_nm = sqrt((2n+1)(2n-1)/((n-m)(n+m)))``,
  ``B_nm = sqrt((2n+1)(n+m-1)(n-m-1)/((2n-3)(n+m)(n-m)))`` (same for W).

M&G eq. (3.33) for the acceleration, with each unnormalized product ``C_nm V_n+1,k`` rewritten as
``Cbar_nm (N_nm / N_n+1,k) Vbar_n+1,k``:

* ``ax = GM/a^2 sum [ f1 (-C V_n+1,m+1 - S W_n+1,m+1) + f2 (C V_n+1,m-1 + S W_n+1,m-1) ]``
* ``ay = GM/a^2 sum [ f1 (-C W_n+1,m+1 + S V_n+1,m+1) + f2 (-C W_n+1,m-1 + S V_n+1,m-1) ]``
* ``az = GM/a^2 sum [ fz (-C V_n+1,m - S W_n+1,m) ]``

with ``f1 = sqrt((2n+1)(n+m+1)(n+m+2)/(2(2n+3)))`` for m = 0, half of
``sqrt((2n+1)(n+m+1)(n+m+2)/(2n+3))`` for m > 0; ``f2 = 0`` for m = 0, half of
``sqrt(2/(2 - delta_m1) (2n+1)(n-m+1)(n-m+2)/(2n+3))`` for m > 0;
``fz = sqrt((2n+1)(n+m+1)(n-m+1)/(2n+3))``. The normalized recursion is stable to high degree (no
factorials are formed); only the cos^m(phi) factor of high-order sectorals underflows near the poles
beyond degree ~1000, which is far outside this project's use.
"""
import math
import re

import numpy as np

from .errors import ConfigError

_D_EXP = re.compile(r'(?<=[0-9.])[dD](?=[+-]?[0-9])')


def read_coefficients(path, degree, order=None):
    """Read a normalized coefficient file -> (Cbar, Sbar), each (degree+1, degree+1), zero for m > order.

    Raises ConfigError naming the file and line for a malformed line (wrong field count, non-numeric,
    n < 0, m < 0, m > n, non-finite value, duplicate (n, m)), and naming the file and the missing (n, m)
    when a coefficient needed for the requested degree/order is absent.
    """
    degree = int(degree)
    order = degree if order is None else int(order)
    cbar = np.zeros((degree + 1, degree + 1))
    sbar = np.zeros((degree + 1, degree + 1))
    cbar[0, 0] = 1.0
    seen = set()
    try:
        fh = open(path, 'r', encoding='utf-8')
    except OSError as exc:
        raise ConfigError(f'gravity.coeff_path: cannot read {path!s}: {exc.strerror}') from None
    with fh:
        for lineno, raw in enumerate(fh, start=1):
            line = raw.strip()
            if not line or line.startswith('#'):
                continue
            fields = _D_EXP.sub('e', line).split()
            if len(fields) not in (4, 6):
                raise ConfigError(f'gravity.coeff_path {path!s} line {lineno}: expected 4 fields "n m C S" '
                                  f'(or 6 with sigmas), got {len(fields)}: {line!r}')
            try:
                n, m = int(fields[0]), int(fields[1])
                c, s = float(fields[2]), float(fields[3])
            except ValueError:
                raise ConfigError(f'gravity.coeff_path {path!s} line {lineno}: n, m must be integers and C, S '
                                  f'numbers, got {line!r}') from None
            if n < 0 or m < 0 or m > n:
                raise ConfigError(f'gravity.coeff_path {path!s} line {lineno}: need 0 <= m <= n, got n={n} m={m}')
            if not (math.isfinite(c) and math.isfinite(s)):
                raise ConfigError(f'gravity.coeff_path {path!s} line {lineno}: C, S must be finite, got {line!r}')
            if (n, m) in seen:
                raise ConfigError(f'gravity.coeff_path {path!s} line {lineno}: duplicate coefficient n={n} m={m}')
            seen.add((n, m))
            if n <= degree and m <= order:
                cbar[n, m] = c
                sbar[n, m] = s
    for n in range(2, degree + 1):
        for m in range(0, min(n, order) + 1):
            if (n, m) not in seen:
                raise ConfigError(f'gravity.coeff_path {path!s}: missing coefficient n={n} m={m} needed for '
                                  f'degree={degree} order={order} (file holds {len(seen)} coefficients)')
    return cbar, sbar


class SphericalHarmonics:
    """Precomputed recursion factors for a (Cbar, Sbar) set of degree N; ``gravitation(r)`` evaluates."""

    def __init__(self, cbar, sbar, gm_m3ps2, a_m):
        cbar = np.asarray(cbar, dtype=float)
        sbar = np.asarray(sbar, dtype=float)
        self.degree = nmax = cbar.shape[0] - 1
        self.gm_m3ps2 = float(gm_m3ps2)
        self.a_m = float(a_m)
        self.cbar, self.sbar = cbar, sbar
        big = nmax + 1                                   # V, W needed to degree nmax + 1
        self._big = big
        n = np.arange(big + 1, dtype=float)[:, None]
        m = np.arange(big + 1, dtype=float)[None, :]
        with np.errstate(divide='ignore', invalid='ignore'):
            a_nm = np.sqrt((2 * n + 1) * (2 * n - 1) / ((n - m) * (n + m)))
            b_nm = np.sqrt((2 * n + 1) * (n + m - 1) * (n - m - 1) / ((2 * n - 3) * (n + m) * (n - m)))
        mask = n > m
        self._a = np.where(mask, a_nm, 0.0)
        self._b = np.where(mask & (n >= m + 2), b_nm, 0.0)
        mm = np.arange(big + 1, dtype=float)
        with np.errstate(divide='ignore', invalid='ignore'):
            s_m = np.sqrt((2 * mm + 1) / (2 * mm))
        s_m[1] *= math.sqrt(2.0)
        self._s = s_m
        # acceleration factors over (n, m), n, m in 0..nmax
        n = np.arange(nmax + 1, dtype=float)[:, None]
        m = np.arange(nmax + 1, dtype=float)[None, :]
        lower = m <= n
        f1 = np.sqrt((2 * n + 1) * (n + m + 1) * (n + m + 2) / (2 * n + 3))
        f1 = np.where(m == 0, f1 / math.sqrt(2.0), 0.5 * f1)
        f2 = 0.5 * np.sqrt(np.where(m == 1, 2.0, 1.0) * np.clip((2 * n + 1) * (n - m + 1) * (n - m + 2), 0, None)
                           / (2 * n + 3))
        f2 = np.where(m == 0, 0.0, f2)
        fz = np.sqrt(np.clip((2 * n + 1) * (n + m + 1) * (n - m + 1), 0, None) / (2 * n + 3))
        self._f1c = np.where(lower, f1 * cbar, 0.0)
        self._f1s = np.where(lower, f1 * sbar, 0.0)
        self._f2c = np.where(lower, f2 * cbar, 0.0)
        self._f2s = np.where(lower, f2 * sbar, 0.0)
        self._fzc = np.where(lower, fz * cbar, 0.0)
        self._fzs = np.where(lower, fz * sbar, 0.0)

    def gravitation(self, r_ecef_m):
        """Gravitational acceleration [m/s^2] at r_ecef_m (..., 3) (Earth-fixed frame of the coefficients)."""
        r_in = np.asarray(r_ecef_m, dtype=float)
        shape = r_in.shape
        r = r_in.reshape(-1, 3)
        big, nmax = self._big, self.degree
        x, y, z = r[:, 0], r[:, 1], r[:, 2]
        r2 = x * x + y * y + z * z
        a = self.a_m
        xa, ya, za, rho2 = x * a / r2, y * a / r2, z * a / r2, a * a / r2
        npts = r.shape[0]
        v = np.zeros((big + 1, big + 1, npts))
        w = np.zeros((big + 1, big + 1, npts))
        v[0, 0] = a / np.sqrt(r2)
        for k in range(1, big + 1):                       # sectorals
            v[k, k] = self._s[k] * (xa * v[k - 1, k - 1] - ya * w[k - 1, k - 1])
            w[k, k] = self._s[k] * (xa * w[k - 1, k - 1] + ya * v[k - 1, k - 1])
        for k in range(1, big + 1):                       # columns m = 0..k-1 at degree k, vectorized over m
            ak = self._a[k, :k, None]
            bk = self._b[k, :k, None]
            if k >= 2:
                v[k, :k] = ak * za * v[k - 1, :k] - bk * rho2 * v[k - 2, :k]
                w[k, :k] = ak * za * w[k - 1, :k] - bk * rho2 * w[k - 2, :k]
            else:
                v[k, :k] = ak * za * v[k - 1, :k]
                w[k, :k] = ak * za * w[k - 1, :k]
        vp = v[1:nmax + 2]                                # degree n+1 rows, shape (nmax+1, big+1, N)
        wp = w[1:nmax + 2]
        vp_up, wp_up = vp[:, 1:nmax + 2], wp[:, 1:nmax + 2]          # m+1
        vp_dn = np.concatenate((np.zeros_like(vp[:, :1]), vp[:, :nmax]), axis=1)   # m-1 (unused at m = 0)
        wp_dn = np.concatenate((np.zeros_like(wp[:, :1]), wp[:, :nmax]), axis=1)
        vp_0, wp_0 = vp[:, :nmax + 1], wp[:, :nmax + 1]              # m
        es = 'nm,nmp->p'
        ax = (-np.einsum(es, self._f1c, vp_up) - np.einsum(es, self._f1s, wp_up)
              + np.einsum(es, self._f2c, vp_dn) + np.einsum(es, self._f2s, wp_dn))
        ay = (-np.einsum(es, self._f1c, wp_up) + np.einsum(es, self._f1s, vp_up)
              - np.einsum(es, self._f2c, wp_dn) + np.einsum(es, self._f2s, vp_dn))
        az = -np.einsum(es, self._fzc, vp_0) - np.einsum(es, self._fzs, wp_0)
        out = (self.gm_m3ps2 / (a * a)) * np.stack((ax, ay, az), axis=-1)
        return out.reshape(shape)
