"""Campaign figures (matplotlib, Agg): one histogram per reported metric (kept apart from the engine)."""
from __future__ import annotations

import json
from pathlib import Path

from .stats import metric_value

__all__ = ['histograms']


def histograms(out: Path, metrics: tuple[str, ...], indices: list[int]) -> list[Path]:
    """DIR/figures/<metric>.png for every metric: the completed runs' values (read from their metrics.json)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    values: dict[str, list[float]] = {k: [] for k in metrics}
    for i in indices:
        try:
            m = json.loads((Path(out) / 'runs' / f'{i:05d}' / 'metrics.json').read_text())
        except (OSError, ValueError):
            continue
        if m.get('state') != 'done':
            continue
        for k in metrics:
            v = metric_value(m, k)
            if v is not None:
                values[k].append(v)
    figs = Path(out) / 'figures'
    figs.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, xs in values.items():
        fig, ax = plt.subplots(figsize=(6, 4))
        if xs:
            ax.hist(xs, bins=max(5, min(30, len(xs) // 3)), color='tab:blue', edgecolor='white')
        ax.set_xlabel(k)
        ax.set_ylabel('runs')
        ax.set_title(f'{k} ({len(xs)} completed runs)')
        fig.tight_layout()
        p = figs / f'{k.replace("/", "_")}.png'
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths
