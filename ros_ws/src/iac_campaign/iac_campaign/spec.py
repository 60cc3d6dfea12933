"""Campaign specifications: a scenario, its dispersions on scenario keys, a master seed (``campaigns/*.yaml``).

A spec is YAML (format: ``ros_ws/src/iac_campaign/README.md``)::

    name: study2_dispersions
    scenario: study2_formation        # a scenario name or a path (relative paths: relative to the spec file)
    runs: 100                         # default number of runs (scripts/campaign.py --runs overrides)
    master_seed: 20261218             # every run's seed is derived from it (iac_campaign.sampling.case_seed)
    mode: batch                       # batch (default) | single | processes
    set: {duration_s: 10, cable.model: rigid}          # fixed overrides, every run
    dispersions:                      # scenario key path -> distribution
      vehicles.lv.initial.alt_m: {dist: normal, mean: 10150.0, std: 20.0}
      vehicles.lv.initial.speed_mps: {dist: uniform, low: 118.0, high: 122.0}
      vehicles.cd.initial.alt_m: {dist: truncnormal, mean: 9850.0, std: 10.0, low: 9830.0, high: 9870.0}
      cable.model: {dist: choice, values: [rigid, lumped_mass]}
      environment.turbulence.seed: {dist: seed}
    metrics: [lv_cd_distance.min_m, max_tension_N.tension_aircraft.max_abs]   # reported percentiles
    success: {metric: lv_cd_distance.min_m, max: 500.0}   # a run succeeds if the metric is within [min, max]
    bags: [0, 1]                      # run indices that keep their bag (default: none; 'all' keeps every bag)

Every setting is validated here, once, with the key path named in the error; the campaign then travels as the
frozen :class:`CampaignSpec`.
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any

import yaml

from iac_core.errors import ConfigError
from iac_scenario.loader import yaml_load

__all__ = ['Dist', 'Dispersion', 'Success', 'CampaignSpec', 'load_spec', 'spec_from_mapping', 'MAX_RUNS',
           'SEED_MAX']

MAX_RUNS = 1_000_000          # a campaign larger than this is a typo, not a plan
SEED_MAX = 2**31 - 1          # seeds handed to scenario keys (e.g. environment.turbulence.seed): int32 range
MODES = ('batch', 'single', 'processes')


class Dist(str, Enum):
    UNIFORM = 'uniform'
    NORMAL = 'normal'
    TRUNCNORMAL = 'truncnormal'
    CHOICE = 'choice'
    SEED = 'seed'

    def __str__(self) -> str:
        return self.value


# the keys each distribution takes (required, optional)
_DIST_KEYS = {Dist.UNIFORM: (('low', 'high'), ()), Dist.NORMAL: (('mean', 'std'), ()),
              Dist.TRUNCNORMAL: (('mean', 'std', 'low', 'high'), ()), Dist.CHOICE: (('values',), ('weights',)),
              Dist.SEED: ((), ())}


@dataclass(frozen=True)
class Dispersion:
    """One dispersed scenario key. ``params`` holds the distribution's numbers (validated); ``values`` /
    ``weights`` the discrete choice (weights normalized to 1)."""
    key: str
    dist: Dist
    params: tuple[tuple[str, float], ...] = ()
    values: tuple[Any, ...] = ()
    weights: tuple[float, ...] = ()

    def param(self, name: str) -> float:
        return dict(self.params)[name]


@dataclass(frozen=True)
class Success:
    """A run succeeds if ``metric`` (a dotted key of its metrics) lies within [lo, hi] (None: unbounded)."""
    metric: str
    lo: float | None
    hi: float | None

    def holds(self, value: float | None) -> bool:
        if value is None or not math.isfinite(value):
            return False
        return (self.lo is None or value >= self.lo) and (self.hi is None or value <= self.hi)


@dataclass(frozen=True)
class CampaignSpec:
    name: str
    scenario: str                          # a scenario name or an absolute path
    runs: int
    master_seed: int
    mode: str
    fixed: tuple[tuple[str, Any], ...]     # (key path, value): overrides of every run
    dispersions: tuple[Dispersion, ...]
    metrics: tuple[str, ...]
    success: Success | None
    bags: tuple[int, ...] | str            # run indices that keep their bag, or 'all'
    source: str = ''                       # the spec file

    def keeps_bag(self, index: int) -> bool:
        return self.bags == 'all' or index in self.bags

    def digest(self) -> str:
        """A hash of everything that determines the runs (not the run count or bag choice): a resumed campaign
        must have the same digest as the one whose folder it continues."""
        key = {'scenario': self.scenario, 'master_seed': self.master_seed, 'mode': self.mode,
               'fixed': [list(f) for f in self.fixed],
               'dispersions': [[d.key, str(d.dist), list(d.params), list(d.values), list(d.weights)]
                               for d in self.dispersions]}
        return hashlib.sha256(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _num(v: Any, where: str, *, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise ConfigError(f'{where}: must be a finite number, got {v!r}')
    if positive and not float(v) > 0.0:
        raise ConfigError(f'{where}: must be > 0, got {v!r}')
    return float(v)


def _int(v: Any, where: str, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise ConfigError(f'{where}: must be an integer in [{lo}, {hi}], got {v!r}')
    return int(v)


def _key_path(k: Any, where: str) -> str:
    if not isinstance(k, str) or not k or not all(k.split('.')):
        raise ConfigError(f'{where}: {k!r}: a scenario key path is dot-separated names, e.g. cable.model')
    return k


def _dispersion(key: str, d: Any, where: str) -> Dispersion:
    if not isinstance(d, dict) or 'dist' not in d:
        raise ConfigError(f'{where}: must be a mapping with dist: one of {[str(x) for x in Dist]}')
    try:
        dist = Dist(d['dist'])
    except ValueError:
        raise ConfigError(f'{where}.dist: {d["dist"]!r} is not one of {[str(x) for x in Dist]}') from None
    req, opt = _DIST_KEYS[dist]
    unknown = sorted(set(d) - {'dist', *req, *opt})
    missing = [k for k in req if k not in d]
    if unknown or missing:
        raise ConfigError(f'{where}: {dist} takes {list(req) + list(opt)}'
                          + (f'; unknown {unknown}' if unknown else '') + (f'; missing {missing}' if missing else ''))
    if dist is Dist.CHOICE:
        values = d['values']
        if not isinstance(values, list) or not values:
            raise ConfigError(f'{where}.values: must be a non-empty list')
        weights = d.get('weights')
        if weights is None:
            w = [1.0 / len(values)] * len(values)
        else:
            if not isinstance(weights, list) or len(weights) != len(values):
                raise ConfigError(f'{where}.weights: must be a list of {len(values)} numbers (one per value)')
            w = [_num(x, f'{where}.weights[{i}]') for i, x in enumerate(weights)]
            if any(x < 0 for x in w) or not sum(w) > 0:
                raise ConfigError(f'{where}.weights: must be >= 0 with a positive sum, got {weights}')
            w = [x / sum(w) for x in w]
        return Dispersion(key, dist, values=tuple(values), weights=tuple(w))
    params = {k: _num(d[k], f'{where}.{k}', positive=(k == 'std')) for k in req}
    if dist is Dist.UNIFORM and not params['low'] < params['high']:
        raise ConfigError(f'{where}: low must be < high, got low={params["low"]} high={params["high"]}')
    if dist is Dist.TRUNCNORMAL:
        if not params['low'] < params['high']:
            raise ConfigError(f'{where}: low must be < high, got low={params["low"]} high={params["high"]}')
        if not params['low'] <= params['mean'] <= params['high']:
            raise ConfigError(f'{where}: mean {params["mean"]} must lie in [low, high] = '
                              f'[{params["low"]}, {params["high"]}]')
    return Dispersion(key, dist, params=tuple(params.items()))


_TOP = {'name', 'scenario', 'runs', 'master_seed', 'mode', 'set', 'dispersions', 'metrics', 'success', 'bags'}


def spec_from_mapping(raw: Any, source: str = '<spec>', base_dir: Path | None = None) -> CampaignSpec:
    """Validate a spec mapping (the YAML's content) -> CampaignSpec (ConfigError naming the key path)."""
    if not isinstance(raw, dict):
        raise ConfigError(f'{source}: a campaign spec is a mapping (see iac_campaign/README.md)')
    unknown = sorted(set(raw) - _TOP)
    if unknown:
        raise ConfigError(f'{source}: unknown key(s) {unknown}; allowed: {sorted(_TOP)}')
    for k in ('scenario', 'master_seed'):
        if k not in raw:
            raise ConfigError(f'{source}: {k}: required')
    scen = raw['scenario']
    if not isinstance(scen, str) or not scen:
        raise ConfigError(f'{source}: scenario: must be a scenario name or a path, got {scen!r}')
    if ('/' in scen or scen.endswith(('.yaml', '.yml'))) and not Path(scen).is_absolute() and base_dir is not None:
        scen = str((base_dir / scen).resolve())
    name = raw.get('name', Path(source).stem if source != '<spec>' else 'campaign')
    if not isinstance(name, str) or not name:
        raise ConfigError(f'{source}: name: must be a non-empty string')
    runs = _int(raw.get('runs', 10), f'{source}: runs', 1, MAX_RUNS)
    seed = _int(raw['master_seed'], f'{source}: master_seed', 0, 2**63 - 1)
    mode = raw.get('mode', 'batch')
    if mode not in MODES:
        raise ConfigError(f'{source}: mode: {mode!r} is not one of {list(MODES)}')
    fixed_raw = raw.get('set') or {}
    if not isinstance(fixed_raw, dict):
        raise ConfigError(f'{source}: set: must be a mapping of scenario key path -> value')
    fixed = tuple((_key_path(k, f'{source}: set'), v) for k, v in fixed_raw.items())
    disp_raw = raw.get('dispersions') or {}
    if not isinstance(disp_raw, dict):
        raise ConfigError(f'{source}: dispersions: must be a mapping of scenario key path -> distribution')
    disps = tuple(_dispersion(_key_path(k, f'{source}: dispersions'), v, f'{source}: dispersions.{k}')
                  for k, v in disp_raw.items())
    clash = sorted({k for k, _ in fixed} & {d.key for d in disps})
    if clash:
        raise ConfigError(f'{source}: {clash}: a key is either fixed (set) or dispersed, not both')
    metrics = raw.get('metrics') or []
    if not isinstance(metrics, list) or not all(isinstance(m, str) and m for m in metrics):
        raise ConfigError(f'{source}: metrics: must be a list of dotted metric keys (e.g. lv_cd_distance.min_m)')
    success = None
    if raw.get('success') is not None:
        s = raw['success']
        if not isinstance(s, dict) or not isinstance(s.get('metric'), str) or set(s) - {'metric', 'min', 'max'} \
                or ('min' not in s and 'max' not in s):
            raise ConfigError(f'{source}: success: must be {{metric: KEY, min: X and/or max: Y}}, got {s!r}')
        lo = _num(s['min'], f'{source}: success.min') if 'min' in s else None
        hi = _num(s['max'], f'{source}: success.max') if 'max' in s else None
        if lo is not None and hi is not None and lo > hi:
            raise ConfigError(f'{source}: success: min {lo} > max {hi}')
        success = Success(s['metric'], lo, hi)
    bags_raw = raw.get('bags', [])
    if bags_raw == 'all':
        bags: tuple[int, ...] | str = 'all'
    elif isinstance(bags_raw, list):
        bags = tuple(_int(b, f'{source}: bags[{i}]', 0, MAX_RUNS - 1) for i, b in enumerate(bags_raw))
    else:
        raise ConfigError(f'{source}: bags: must be a list of run indices or "all", got {bags_raw!r}')
    return CampaignSpec(name, scen, runs, seed, mode, fixed, disps, tuple(metrics), success, bags, source)


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign spec file (ConfigError with the file and key path on any mistake)."""
    p = Path(path)
    try:
        text = p.read_text(encoding='utf-8')
    except OSError as e:
        raise ConfigError(f'{p}: cannot read the campaign spec: {e.strerror or e}') from None
    try:
        raw = yaml_load(text)      # the scenario loader's YAML rules (numbers like 1e5, duplicate keys)
    except yaml.YAMLError as e:
        raise ConfigError(f'{p}: not valid YAML ({str(e).splitlines()[0]})') from None
    return spec_from_mapping(raw, str(p), p.resolve().parent)
