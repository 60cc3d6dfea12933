"""Running a campaign on dask.distributed: one task per run, one folder per run, resume and rerun.

Layout of a campaign folder ``DIR``::

    DIR/campaign.json          the statistics (``summarize_campaign``), rewritten after every run
    DIR/spec.json              the validated spec and its digest (a resumed campaign must match it)
    DIR/runs/00042/case.json   run 42: index, seed, dispersed values, the overrides, the spec digest
    DIR/runs/00042/...         what run_sim writes: scenario.yaml (resolved), summary.json, logs/, bag/ (kept only
                               for the spec's ``bags``), plus metrics.json (run_sim's summary and the analysis'
                               figures of the bag, flattened to dotted keys)

A run is complete when its folder holds case.json of the same digest and values, summary.json with state
``done`` and metrics.json; a resumed campaign (same spec, same DIR) runs only the runs that are not complete
(missing or failed). ``rerun=I`` repeats run I exactly (same seed, same values) into its folder.

Scheduling is dask.distributed's: a ``LocalCluster`` of ``workers`` single-threaded worker processes on this
machine (127.0.0.1 only, no dashboard) unless a scheduler address is given. A run is a ``run_sim.py``
subprocess started by the worker (each run its own process: a crash or hang of one run cannot take the worker or
the other runs with it; in batch mode a run uses no ROS domain, in processes/single mode run_sim picks its own).
Dask reassigns the tasks of a lost worker (``retries``).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from iac_core.errors import ConfigError

from .sampling import Case, overrides_of, sample_case
from .spec import CampaignSpec
from .stats import flatten, metric_value, percentiles, wilson_interval

__all__ = ['RunOutcome', 'CampaignResult', 'case_dir', 'run_argv', 'execute_run', 'plan_runs', 'run_campaign',
           'summarize_campaign', 'validate_cases']

RUN_TIMEOUT_S = 6 * 3600.0     # a run_sim that has not ended after this is killed (its own watchdogs act sooner)
TASK_RETRIES = 1               # a task whose worker died is run once more on another worker


@dataclass
class RunOutcome:
    index: int
    state: str                 # done | failed | stopped | error
    exit_code: int
    message: str
    metrics: dict = field(default_factory=dict)
    wall_s: float = 0.0


@dataclass
class CampaignResult:
    summary: dict
    ran: list[int]             # indices run by this call (resume: only the missing/failed ones)


def case_dir(out: Path, index: int) -> Path:
    return Path(out) / 'runs' / f'{index:05d}'


def _set_value(v: Any) -> str:
    """A --set value as YAML text that parses back to exactly v (JSON is YAML; floats by repr, exact)."""
    return json.dumps(v)


def run_argv(spec: CampaignSpec, case: Case, run_sim: Path, out: Path, python: str | None = None) -> list[str]:
    """The run_sim command line of a run (its overrides as --set key=value, values exact)."""
    argv = [python or sys.executable, str(run_sim), '--scenario', spec.scenario, '--out', str(out), '--mode',
            spec.mode, '--no-progress']
    for k, v in overrides_of(spec, case).items():
        argv += ['--set', f'{k}={_set_value(v)}']
    return argv


def _run_metrics(out: Path) -> dict:
    """run_sim's summary.json and, if the run left a bag, the analysis' figures of it (iac_analysis.metrics.
    summarize), flattened to dotted keys."""
    m: dict = {}
    try:
        summary = json.loads((out / 'summary.json').read_text())
    except (OSError, ValueError):
        return m
    keep = {k: v for k, v in summary.items() if k not in ('exit_codes', 'bag', 'scenario_file')}
    m.update(flatten(keep))
    if (out / 'bag' / 'metadata.yaml').exists():
        try:
            from iac_analysis.bagio import read_bag
            from iac_analysis.metrics import summarize
            figs = summarize(read_bag(out / 'bag'))
            for k in ('max_tension_N', 'max_deflections', 'lv_cd_distance', 'energy_residual', 'final_states'):
                if k in figs:
                    m.update(flatten({k: figs[k]}))
        except Exception as exc:  # noqa: BLE001 -- an unreadable bag is a run's problem, reported in its metrics
            m['analysis_error'] = f'{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ""}'
    return m


def execute_run(argv: list[str], out: str, keep_bag: bool, env: dict | None = None) -> RunOutcome:
    """Run one run_sim command (a dask task; also callable directly) and collect its outcome and metrics."""
    out_p = Path(out)
    index = int(out_p.name)
    t0 = time.monotonic()
    e = dict(os.environ)
    e['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    e.update(env or {})
    try:
        p = subprocess.run(argv, stdin=subprocess.DEVNULL, capture_output=True, text=True, env=e,
                           timeout=RUN_TIMEOUT_S)
        code, err = p.returncode, p.stderr
    except subprocess.TimeoutExpired:
        code, err = -9, f'run_sim did not end within {RUN_TIMEOUT_S:g} s'
    metrics = _run_metrics(out_p)
    last = (err.strip().splitlines() or [''])[-1]
    state = str(metrics.get('state') or ('error' if code else 'done'))
    message = str(metrics.get('message') or last)
    if code and state == 'done':
        state = 'error'
    if code and last:
        message = last
    (out_p / 'metrics.json').write_text(json.dumps(metrics, indent=1, default=str))
    if not keep_bag and (out_p / 'bag').exists():
        shutil.rmtree(out_p / 'bag')
    return RunOutcome(index, state, int(code), message, metrics, time.monotonic() - t0)


def validate_cases(spec: CampaignSpec, cases: list[Case]) -> None:
    """Every run's scenario (the spec's scenario with the run's overrides) passes the scenario validation: checked
    before anything starts, so a bad dispersion range is an error naming the run and the key, not N failed runs.
    The checks against the vehicles' own limits (data files) and the cable equilibrium belong to the model
    assembly, which each run does itself (~0.5 s each): a run refused there is a failed run with that reason."""
    from iac_scenario.loader import ScenarioError, load_scenario
    for c in cases:
        try:
            load_scenario(spec.scenario, overrides_of(spec, c))
        except ScenarioError as e:
            raise ConfigError(f'{spec.source}: run {c.index} (seed {c.seed}, values {dict(c.values)}): {e}') from None


def _complete(out: Path, spec: CampaignSpec, case: Case) -> bool:
    d = case_dir(out, case.index)
    try:
        cj = json.loads((d / 'case.json').read_text())
        summary = json.loads((d / 'summary.json').read_text())
    except (OSError, ValueError):
        return False
    return (cj.get('digest') == spec.digest() and cj.get('seed') == case.seed
            and cj.get('values') == json.loads(json.dumps(dict(case.values))) and summary.get('state') == 'done'
            and (d / 'metrics.json').exists())


def plan_runs(spec: CampaignSpec, out: Path, n_runs: int, rerun: int | None = None) -> tuple[list[Case], list[Case]]:
    """(every case of the campaign, the ones to run now): resume runs what is missing or failed; rerun=I only I."""
    cases = [sample_case(spec, i) for i in range(n_runs)]
    if rerun is not None:
        if not 0 <= rerun < n_runs:
            raise ConfigError(f'--rerun {rerun}: the campaign has runs 0..{n_runs - 1}')
        return cases, [cases[rerun]]
    return cases, [c for c in cases if not _complete(out, spec, c)]


def _check_folder(spec: CampaignSpec, out: Path) -> None:
    sj = out / 'spec.json'
    if sj.exists():
        try:
            old = json.loads(sj.read_text()).get('digest')
        except ValueError:
            old = None
        if old != spec.digest():
            raise ConfigError(f'{out} holds a campaign of another spec (digest {old}, this spec {spec.digest()}); '
                              'choose another --out or the same spec to resume it')
    elif (out / 'runs').exists():
        raise ConfigError(f'{out}/runs exists but {out}/spec.json does not: not a campaign folder; choose another '
                          '--out')


def _outcome_of_folder(d: Path, index: int) -> RunOutcome | None:
    try:
        metrics = json.loads((d / 'metrics.json').read_text())
    except (OSError, ValueError):
        return None
    return RunOutcome(index, str(metrics.get('state') or 'error'), int(metrics.get('exit_status') or 0),
                      str(metrics.get('message') or ''), metrics)


def summarize_campaign(spec: CampaignSpec, out: Path, cases: list[Case],
                       outcomes: dict[int, RunOutcome]) -> dict:
    """campaign.json: counts, success rate (Wilson 95 %), percentiles of the spec's metrics, failures with their
    reasons. Completed = the run ended ``done``; success = completed and the spec's success criterion holds (no
    criterion: every completed run succeeds); success_rate = successes / completed runs."""
    done = {i: o for i, o in outcomes.items() if o.state == 'done'}
    failed = {i: o for i, o in outcomes.items() if o.state != 'done'}
    if spec.success is not None:
        succ = [i for i, o in done.items() if spec.success.holds(metric_value(o.metrics, spec.success.metric))]
    else:
        succ = list(done)
    n_done = len(done)
    lo, hi = wilson_interval(len(succ), n_done)
    metrics = {}
    for key in spec.metrics:
        metrics[key] = percentiles([metric_value(o.metrics, key) for o in done.values()])
    return {'name': spec.name, 'spec': spec.source, 'digest': spec.digest(), 'scenario': spec.scenario,
            'mode': spec.mode, 'master_seed': spec.master_seed, 'n_runs': len(cases),
            'n_completed': n_done, 'n_failed': len(failed), 'n_missing': len(cases) - len(outcomes),
            'failed': [{'index': i, 'seed': cases[i].seed, 'state': o.state, 'reason': o.message}
                       for i, o in sorted(failed.items())],
            'success': (None if spec.success is None else
                        {'metric': spec.success.metric, 'min': spec.success.lo, 'max': spec.success.hi}),
            'n_success': len(succ), 'success_rate': (len(succ) / n_done) if n_done else None,
            'success_rate_ci95': [lo, hi] if n_done else None,
            'metrics': metrics}


def _write_case(out: Path, spec: CampaignSpec, case: Case) -> Path:
    d = case_dir(out, case.index)
    d.mkdir(parents=True, exist_ok=True)
    for f in ('summary.json', 'metrics.json'):
        if (d / f).exists():
            (d / f).unlink()
    (d / 'case.json').write_text(json.dumps(dict(case.as_dict(), digest=spec.digest(),
                                                 overrides=overrides_of(spec, case)), indent=1, default=str))
    return d


def _client(workers: int, scheduler: str | None) -> tuple[Any, Any]:
    from dask.distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler, timeout='30s'), None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host='127.0.0.1',
                           dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


def run_campaign(spec: CampaignSpec, out: Path, *, run_sim: Path, n_runs: int | None = None, workers: int = 2,
                 scheduler: str | None = None, rerun: int | None = None,
                 progress: Callable[[int, int, int, float], None] | None = None,
                 python: str | None = None) -> CampaignResult:
    """Run (or resume) the campaign into ``out``; returns campaign.json's content and the indices run now.

    progress(n_finished, n_to_run, n_failed, elapsed_s) is called after every run."""
    out = Path(out).resolve()
    n = spec.runs if n_runs is None else int(n_runs)
    if n < 1:
        raise ConfigError(f'--runs must be >= 1, got {n}')
    if workers < 1:
        raise ConfigError(f'--workers must be >= 1, got {workers}')
    _check_folder(spec, out)
    cases, todo = plan_runs(spec, out, n, rerun)
    validate_cases(spec, todo)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'spec.json').write_text(json.dumps({'digest': spec.digest(), 'source': spec.source, 'name': spec.name,
                                               'scenario': spec.scenario, 'master_seed': spec.master_seed,
                                               'mode': spec.mode}, indent=1))
    outcomes: dict[int, RunOutcome] = {}
    for c in cases:
        o = _outcome_of_folder(case_dir(out, c.index), c.index)
        if o is not None and c not in todo:
            outcomes[c.index] = o
    t0 = time.monotonic()
    n_failed = 0
    if todo:
        jobs = [(c.index, run_argv(spec, c, run_sim, case_dir(out, c.index), python),
                 str(_write_case(out, spec, c)), spec.keeps_bag(c.index)) for c in todo]
        client, cluster = _client(workers, scheduler)
        try:
            from dask.distributed import as_completed
            futs = [client.submit(execute_run, argv, d, keep, key=f'iac-{spec.digest()}-{i}-{time.time_ns()}',
                                  pure=False, retries=TASK_RETRIES) for i, argv, d, keep in jobs]
            for k, fut in enumerate(as_completed(futs), 1):
                try:
                    o = fut.result()
                except Exception as exc:  # noqa: BLE001 -- a task that could not run is a failed run, with reason
                    i = jobs[futs.index(fut)][0]
                    o = RunOutcome(i, 'error', -1, f'task failed: {type(exc).__name__}: {exc}'.splitlines()[0])
                outcomes[o.index] = o
                n_failed += o.state != 'done'
                (out / 'campaign.json').write_text(json.dumps(summarize_campaign(spec, out, cases, outcomes),
                                                              indent=1, default=str))
                if progress is not None:
                    progress(k, len(todo), n_failed, time.monotonic() - t0)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    summary = summarize_campaign(spec, out, cases, outcomes)
    (out / 'campaign.json').write_text(json.dumps(summary, indent=1, default=str))
    return CampaignResult(summary, [c.index for c in todo])
