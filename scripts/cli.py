"""Command-line helpers shared by the scripts: one-line usage errors and JSON-safe summaries (standard library and
numpy only). A script imports it as ``from cli import ...`` (its own directory is on ``sys.path``)."""
import argparse
import math

EXIT_BAD_INPUT = 2      # a user mistake: one line on stderr, this exit code (no traceback, no usage dump)


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr (``<prog>: error: ...``) and exit code 2."""

    def error(self, message):
        self.exit(EXIT_BAD_INPUT, f'{self.prog}: error: {message}\n')


def jsonable(o, arrays=True):
    """A JSON-safe copy: NaN/inf -> None, numpy scalars -> Python numbers; numpy arrays -> lists (``arrays``) or,
    with ``arrays=False``, left out of mappings (per-sample series that do not belong in a summary file)."""
    import numpy as np
    if isinstance(o, dict):
        return {str(k): jsonable(v, arrays) for k, v in o.items() if arrays or not isinstance(v, np.ndarray)}
    if isinstance(o, (list, tuple)):
        return [jsonable(v, arrays) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist(), arrays)
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, (float, np.floating)):
        return float(o) if math.isfinite(float(o)) else None
    if isinstance(o, np.integer):
        return int(o)
    return o
