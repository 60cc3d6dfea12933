"""Campaign statistics: success rate with its Wilson score interval, percentiles of run metrics."""
from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ['Z95', 'wilson_interval', 'percentiles', 'metric_value', 'flatten']

Z95 = 1.959963984540054     # the standard normal's 97.5 % quantile (two-sided 95 %)
PERCENTILES = (5, 25, 50, 75, 95)


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k/n (Wilson 1927; Newcombe 1998, method 3): the interval
    of p for which |k/n - p| <= z sqrt(p (1 - p) / n). Unlike the normal approximation it stays inside [0, 1] and
    is not degenerate at k = 0 or k = n. n = 0: (0, 1)."""
    if n < 0 or not 0 <= k <= n:
        raise ValueError(f'wilson_interval: need 0 <= k <= n, got k={k}, n={n}')
    if n == 0:
        return 0.0, 1.0
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, centre - half), min(1.0, centre + half)


def flatten(d: Any, prefix: str = '', out: dict | None = None) -> dict:
    """Nested dicts -> {dotted key: leaf} (lists are kept as leaves)."""
    out = {} if out is None else out
    if isinstance(d, dict):
        for k, v in d.items():
            flatten(v, f'{prefix}{k}.' if isinstance(v, dict) else f'{prefix}{k}', out)
    else:
        out[prefix.rstrip('.')] = d
    return out


def metric_value(metrics: dict, key: str) -> float | None:
    """A run's metric by dotted key, as a float (None if missing or not a number)."""
    v = metrics.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v)


def percentiles(values: list[float | None]) -> dict[str, Any]:
    """{n, min, p5, p25, p50, p75, p95, max, mean} of the finite values (n = 0: only n)."""
    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        return {'n': 0}
    out: dict[str, Any] = {'n': int(x.size), 'min': float(x.min())}
    out.update({f'p{q}': float(np.percentile(x, q)) for q in PERCENTILES})
    out.update({'max': float(x.max()), 'mean': float(x.mean())})
    return out
