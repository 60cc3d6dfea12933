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
import threading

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
    """Precomputed recursion factors for a (Cbar, Sbar) set of degree N; ``gravitation(r)`` evaluates.

    Implementation: the pair (Vbar_nm, Wbar_nm) is carried as one complex number
    ``Q_nm = Vbar_nm + i Wbar_nm = (a/r)^(n+1) Pbar_nm(sin phi) e^(i m lambda)``. The sectoral recursion is then
    ``Q_mm = s_m (x + i y) a/r^2 Q_m-1,m-1`` (a cumulative product), the column recursion has real factors, and
    each acceleration component is the real part of a fixed linear form in the Q_nm: with
    ``K_nm = Cbar_nm - i Sbar_nm``, ``Re(K Q) = C V + S W`` and ``Im(K Q) = C W - S V``, so M&G eq. (3.33) reads
    ``ax = Re sum(-f1 K Q_n+1,m+1 + f2 K Q_n+1,m-1)``, ``ay = Im sum(-f1 K Q_n+1,m+1 - f2 K Q_n+1,m-1)``,
    ``az = Re sum(-fz K Q_n+1,m)`` (times GM/a^2). The constructor folds f1, f2, fz, K and GM/a^2 into one
    (3, 2 (N+2)^2) real matrix acting on (Re Q, Im Q) (only its non-zero columns are kept), so an evaluation is the
    recursion plus one product-and-sum; that sum runs per point in a fixed order (``einsum``, not a BLAS product whose
    blocking depends on the batch size), so a point's result does not depend on the batch it is evaluated in.
    """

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
        # T_nm (m <= n <= big) in triangular storage: row n (n + 1) / 2 + m of a (ntri, points) array
        self._off = off = [k * (k + 1) // 2 for k in range(big + 2)]
        self._ntri = off[big + 1]
        self._tri_diag = np.array([off[k] + k for k in range(big + 1)])
        # the recursion factors A and -B of degrees 1..big, columns m = 0..k-1 each, stacked (degree k from row
        # k (k - 1) / 2): (2, ntri - big - 1, 1); -B because x - y = x + (-y)
        self._ab_stack = np.stack((np.concatenate([self._a[k, :k] for k in range(1, big + 1)]),
                                   np.concatenate([-self._b[k, :k] for k in range(1, big + 1)])))[:, :, None]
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
        kc = np.where(lower, cbar - 1j * sbar, 0.0)      # K_nm = Cbar - i Sbar
        # linear forms over Q_(n', m') (index n' (big+1) + m'): rows ax, ay (as Re of -i times), az
        size = (big + 1) ** 2
        forms = np.zeros((3, big + 1, big + 1), dtype=complex)
        up = -f1 * kc                                    # terms in Q_n+1,m+1
        dn = f2 * kc                                     # terms in Q_n+1,m-1 (zero at m = 0)
        forms[0, 1:, 1:] += up
        forms[0, 1:, :nmax] += dn[:, 1:]
        forms[1, 1:, 1:] += up
        forms[1, 1:, :nmax] -= dn[:, 1:]
        forms[1] *= -1j                                  # Im(z) = Re(-i z)
        forms[2, 1:, :nmax + 1] += -fz * kc
        forms *= self.gm_m3ps2 / (self.a_m * self.a_m)
        forms = forms.reshape(3, size)
        # Re(F Q) = Re F Re Q - Im F Im Q, as one real form on the interleaved (Re Q, Im Q) of a complex array
        forms = np.stack((forms.real, -forms.imag), axis=-1).reshape(3, 2 * size)
        self._used = np.flatnonzero(np.any(forms != 0.0, axis=0))      # skip the structurally zero entries
        self._forms = np.ascontiguousarray(forms[:, self._used])
        # entry u = 2 (n (big+1) + m) + (0 | 1) of the used list = T_nm (triangular row) times Re | Im Q_mm
        n_u, rem = np.divmod(self._used, 2 * (big + 1))
        m_u, reim_u = np.divmod(rem, 2)
        self._used_t = np.array([off[i] + j for i, j in zip(n_u.tolist(), m_u.tolist())], dtype=np.intp)
        self._used_q = (2 * m_u + reim_u).astype(np.intp)
        self._tls = threading.local()

    #: Largest batch whose scratch arrays are kept between calls (per thread; see ``_scratch``).
    SCRATCH_MAX_POINTS = 1024

    def _scratch(self, npts):
        """Scratch arrays for npts points and the views of them the recursion uses, kept per thread for the last
        few batch sizes: (T, Q_mm, (za, rho2), the factors (A za, -B rho2), the used entries, a second such array,
        per degree k >= 2 (A_k za, T_k-1, -B_k rho2, T_k-2 (extended), a row buffer, T_k)).

        Fresh arrays of this size (~0.1 MB each for the environment node's 175 points) can come from the allocator
        as new pages on every call, depending on its state, and their page faults then cost more than the arithmetic
        (measured: 430 instead of 140 us per call); the values never outlive a call. The precomputed views save the
        slicing (a third of the cost for one point)."""
        cache = getattr(self._tls, 'cache', None)
        if cache is None:
            cache = self._tls.cache = {}
        w = cache.get(npts)
        if w is None:
            big, off = self._big, self._off
            t = np.empty((self._ntri, npts))
            zr = np.empty((2, 1, npts))
            fab = np.empty((2, self._ab_stack.shape[1], npts))
            row = np.empty((big, npts))
            loop = []
            for k in range(2, big + 1):
                p1, p2, o = off[k - 1], off[k - 2], off[k]       # degree k's factors are rows p1.. (as T_k-1's)
                loop.append((fab[0, p1:p1 + k], t[p1:p1 + k], fab[1, p1:p1 + k], t[p2:p2 + k], row[:k], t[o:o + k]))
            k = self._used_t.size
            w = (t, np.empty((big + 1, 2, npts)), zr, fab, np.empty((npts, k)), np.empty((npts, k)), tuple(loop))
            if npts <= self.SCRATCH_MAX_POINTS:
                if len(cache) >= 4:
                    cache.clear()
                cache[npts] = w
        return w

    def gravitation(self, r_ecef_m):
        """Gravitational acceleration [m/s^2] at r_ecef_m (..., 3) (Earth-fixed frame of the coefficients)."""
        r_in = np.asarray(r_ecef_m, dtype=float)
        shape = r_in.shape
        r = r_in.reshape(-1, 3)
        npts = r.shape[0]
        x, y, z = r[:, 0], r[:, 1], r[:, 2]
        r2 = x * x + y * y + z * z
        a = self.a_m
        t, qmm, zr, fab, used, tmp, loop = self._scratch(npts)
        xa, ya = x * a / r2, y * a / r2
        np.divide(z * a, r2, out=zr[0, 0])                # za
        np.divide(a * a, r2, out=zr[1, 0])                # rho2
        # Q_nm = Q_mm T_nm: the column recursion acts on the real factor T (T_mm = 1), points on the last axis;
        # T_nm for m <= n in triangular storage (row off[n] + m), degree k's columns m = 0..k-1:
        # T_km = (A_km za) T_k-1,m + (-B_km rho2) T_k-2,m. The row-(k-2) slice of length k ends on the first entry
        # of row k-1 (T_k-2,k-1 does not exist), where B_k,k-1 = 0: the term is a signed zero, as the zero T_k-2,k-1
        # of a full square array would give.
        np.multiply(self._ab_stack, zr, out=fab)
        t[self._tri_diag] = 1.0
        np.multiply(fab[0, 0], t[0], out=t[1])
        multiply, add = np.multiply, np.add
        for fa, t1, fb, t2, rw, tk in loop:
            multiply(fa, t1, out=tk)
            multiply(fb, t2, out=rw)
            add(tk, rw, out=tk)
        # sectorals Q_mm = prod_{j <= m} (s_j (xa + i ya)) Q_00 as (Re, Im) = (Vbar_mm, Wbar_mm)
        q00 = a / np.sqrt(r2)
        qmm[0, 0], qmm[0, 1] = q00, 0.0
        sect = np.cumprod(self._s[1:, None] * (xa + 1j * ya)[None, :], axis=0) * q00[None, :]
        qmm[1:, 0], qmm[1:, 1] = sect.real, sect.imag
        # the used (Re Q_nm, Im Q_nm) = T_nm (Re | Im Q_mm) as one C-contiguous (point, entry) array, then one
        # product-and-sum per point; einsum over that layout sums each point in the same order whatever the batch size
        np.take(t.T, self._used_t, axis=1, out=used)
        used *= np.take(qmm.reshape(-1, npts).T, self._used_q, axis=1, out=tmp)
        out = np.einsum('pk,ck->pc', used, self._forms)
        return out.reshape(shape)
