"""Per-run seeds and dispersed values: deterministic in (master seed, run index) alone.

``case_seed(master, i)`` is numpy's ``SeedSequence(master, spawn_key=(i,))`` -- the documented way to derive
independent streams for parallel work (NumPy "Parallel random number generation"): run i's seed does not depend
on how many runs there are, on the order they run in or on the workers. Run i's values are drawn from
``default_rng(case_seed(master, i))`` in the spec's key order: one uniform variate per dispersion, mapped by
the inverse CDF (normal: ``scipy.special.ndtri``; truncated normal: the inverse CDF restricted to [low, high];
choice: the cumulative weights), so every distribution uses exactly one draw and adding a key at the end of the
spec does not change the others' values.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri

from .spec import SEED_MAX, CampaignSpec, Dispersion, Dist

__all__ = ['Case', 'case_seed', 'draw', 'sample_case', 'overrides_of']


@dataclass(frozen=True)
class Case:
    """One run of a campaign: its index, its seed and its dispersed values (key path -> value)."""
    index: int
    seed: int
    values: tuple[tuple[str, Any], ...]

    def as_dict(self) -> dict:
        return {'index': self.index, 'seed': self.seed, 'values': dict(self.values)}


def case_seed(master_seed: int, index: int) -> int:
    """Run ``index``'s 63-bit seed, derived from the master seed (SeedSequence spawn key = the index)."""
    ss = np.random.SeedSequence(int(master_seed), spawn_key=(int(index),))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def draw(d: Dispersion, u: float) -> Any:
    """The value of dispersion d at the uniform variate u in (0, 1) (inverse CDF)."""
    if d.dist is Dist.UNIFORM:
        lo, hi = d.param('low'), d.param('high')
        return lo + (hi - lo) * u
    if d.dist is Dist.NORMAL:
        return d.param('mean') + d.param('std') * float(ndtri(u))
    if d.dist is Dist.TRUNCNORMAL:
        m, s = d.param('mean'), d.param('std')
        a, b = float(ndtr((d.param('low') - m) / s)), float(ndtr((d.param('high') - m) / s))
        x = m + s * float(ndtri(a + (b - a) * u))
        return min(max(x, d.param('low')), d.param('high'))      # round-off at a bound
    if d.dist is Dist.CHOICE:
        c = np.cumsum(d.weights)
        return d.values[min(int(np.searchsorted(c, u, side='right')), len(d.values) - 1)]
    if d.dist is Dist.SEED:
        return int(u * (SEED_MAX + 1)) % (SEED_MAX + 1)
    raise ValueError(f'unknown distribution {d.dist!r}')


def sample_case(spec: CampaignSpec, index: int) -> Case:
    """Run ``index`` of the campaign: its seed and one value per dispersion (deterministic)."""
    seed = case_seed(spec.master_seed, index)
    rng = np.random.default_rng(seed)
    u = rng.random(len(spec.dispersions))
    u = np.where(u > 0.0, u, np.nextafter(0.0, 1.0))       # (0, 1): ndtri(0) is -inf
    return Case(int(index), seed, tuple((d.key, draw(d, float(x))) for d, x in zip(spec.dispersions, u)))


def overrides_of(spec: CampaignSpec, case: Case) -> dict[str, Any]:
    """The scenario overrides of a run: the spec's fixed keys, then the case's dispersed values."""
    out = dict(spec.fixed)
    out.update(dict(case.values))
    return out
