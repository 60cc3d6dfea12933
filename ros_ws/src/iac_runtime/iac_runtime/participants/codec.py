"""Lossless JSON form of the typed configuration objects (ROS-free).

``dumps(obj)`` / ``loads(text)`` round-trip every frozen configuration dataclass of ``iac_core.config``, the cable
parameters and ends of ``iac_core.cable``, the participant configurations of
:mod:`iac_runtime.participants.config`, their enums, ``FrozenMap``s, tuples and float64 numpy arrays exactly:
floats are written by ``json`` with ``repr`` (the shortest text that reads back to the same double), so
``loads(dumps(x)) == x`` bit for bit (tested). A value of any other type is refused with its path, so nothing
is silently turned into a string.

The form: a dataclass is ``{"__type__": "<ClassName>", <field>: <value>, ...}``, an enum member
``{"__enum__": "<EnumName>", "value": ...}``, a tuple ``{"__tuple__": [...]}``, a FrozenMap
``{"__map__": [[key, value], ...]}``, an array ``{"__array__": [...], "shape": [...]}``; lists, strings, numbers,
booleans and null are themselves. Non-finite floats are written as JSON's NaN / Infinity extension.
"""
from __future__ import annotations

import dataclasses
import enum
import json
from typing import Any

import numpy as np

from iac_core.errors import ConfigError

__all__ = ['register', 'to_jsonable', 'from_jsonable', 'dumps', 'loads']

_CLASSES: dict[str, type] = {}
_ENUMS: dict[str, type] = {}


def register(*classes: type) -> None:
    """Make dataclasses / enums known to the codec by their class name (names must be unique)."""
    for cls in classes:
        table = _ENUMS if isinstance(cls, enum.EnumMeta) else _CLASSES
        if not (isinstance(cls, enum.EnumMeta) or dataclasses.is_dataclass(cls)):
            raise TypeError(f'{cls!r} is neither a dataclass nor an enum')
        known = table.get(cls.__name__)
        if known is not None and known is not cls:
            raise TypeError(f'two configuration classes named {cls.__name__}: {known!r} and {cls!r}')
        table[cls.__name__] = cls


def to_jsonable(obj: Any, path: str = '$') -> Any:
    """obj -> a structure of dicts, lists, str, int, float, bool and None (see the module docstring)."""
    from iac_core.config import FrozenMap
    if isinstance(obj, enum.Enum):
        if type(obj).__name__ not in _ENUMS:
            raise ConfigError(f'{path}: enum {type(obj).__name__} is not a registered configuration type')
        return {'__enum__': type(obj).__name__, 'value': obj.value}
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, float)) and type(obj) in (int, float):
        return obj
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        name = type(obj).__name__
        if _CLASSES.get(name) is not type(obj):
            raise ConfigError(f'{path}: {name} is not a registered configuration type')
        out = {'__type__': name}
        for f in dataclasses.fields(obj):
            out[f.name] = to_jsonable(getattr(obj, f.name), f'{path}.{f.name}')
        return out
    if isinstance(obj, FrozenMap):
        return {'__map__': [[to_jsonable(k, f'{path}[key]'), to_jsonable(v, f'{path}[{k!r}]')] for k, v in obj.items()]}
    if isinstance(obj, tuple):
        return {'__tuple__': [to_jsonable(v, f'{path}[{i}]') for i, v in enumerate(obj)]}
    if isinstance(obj, list):
        return [to_jsonable(v, f'{path}[{i}]') for i, v in enumerate(obj)]
    if isinstance(obj, np.ndarray):
        if obj.dtype != np.float64:
            raise ConfigError(f'{path}: only float64 arrays are written, got {obj.dtype}')
        return {'__array__': obj.reshape(-1).tolist(), 'shape': list(obj.shape)}
    raise ConfigError(f'{path}: a {type(obj).__name__} is not a configuration value')


def from_jsonable(data: Any, path: str = '$') -> Any:
    """The inverse of :func:`to_jsonable`."""
    from iac_core.config import FrozenMap
    if isinstance(data, list):
        return [from_jsonable(v, f'{path}[{i}]') for i, v in enumerate(data)]
    if not isinstance(data, dict):
        return data
    if '__type__' in data:
        name = data['__type__']
        cls = _CLASSES.get(name)
        if cls is None:
            raise ConfigError(f'{path}: unknown configuration type {name!r}')
        kw = {k: from_jsonable(v, f'{path}.{k}') for k, v in data.items() if k != '__type__'}
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        unknown = sorted(set(kw) - names)
        if unknown:
            raise ConfigError(f'{path}: {name} has no field(s) {unknown}')
        return cls(**kw)
    if '__enum__' in data:
        cls = _ENUMS.get(data['__enum__'])
        if cls is None:
            raise ConfigError(f'{path}: unknown enum {data["__enum__"]!r}')
        return cls(data['value'])
    if '__tuple__' in data:
        return tuple(from_jsonable(v, f'{path}[{i}]') for i, v in enumerate(data['__tuple__']))
    if '__map__' in data:
        return FrozenMap({from_jsonable(k, f'{path}[key]'): from_jsonable(v, f'{path}[{k!r}]')
                          for k, v in data['__map__']})
    if '__array__' in data:
        return np.array(data['__array__'], dtype=np.float64).reshape(data['shape'])
    raise ConfigError(f'{path}: a mapping without a type tag ({sorted(data)[:5]})')


def dumps(obj: Any) -> str:
    """The JSON text of a configuration object (lossless; see the module docstring)."""
    return json.dumps(to_jsonable(obj), indent=1)


def loads(text: str, source: str = '<text>') -> Any:
    """The configuration object of a JSON text written by :func:`dumps` (ConfigError naming ``source``)."""
    try:
        data = json.loads(text)
    except ValueError as e:
        raise ConfigError(f'{source}: not a configuration file (invalid JSON: {e})') from None
    try:
        return from_jsonable(data)
    except ConfigError as e:
        raise ConfigError(f'{source}: {e}') from None
    except (TypeError, ValueError) as e:      # a dataclass / enum refused a value
        raise ConfigError(f'{source}: {type(e).__name__}: {e}') from None
