"""Node parameters as run_sim hands them over (ROS-free): the one parameter of a scenario participant, and the
``--params-file`` form of a parameter dict."""
from __future__ import annotations

__all__ = ['CONFIG_PARAM', 'flatten_params', 'params_file_dict']

CONFIG_PARAM = 'config_file'    # the one parameter of a scenario participant: its configuration file


def flatten_params(params: dict | None) -> dict:
    """A (nested) parameter dict with nested keys joined as 'a.b' (ROS parameter names)."""
    out: dict = {}
    for k, v in dict(params or {}).items():
        if isinstance(v, dict):
            out.update({f'{k}.{kk}': vv for kk, vv in flatten_params(v).items()})
        else:
            out[str(k)] = v
    return out


def params_file_dict(params: dict | None) -> dict:
    """The --params-file content for a node: {'/**': {'ros__parameters': flattened params without empty lists}}."""
    flat = {k: (list(v) if isinstance(v, tuple) else v) for k, v in flatten_params(params).items()}
    return {'/**': {'ros__parameters': {k: v for k, v in flat.items() if not (isinstance(v, list) and not v)}}}
