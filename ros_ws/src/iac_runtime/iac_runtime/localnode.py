"""batch mode's stand-in for an rclpy ``Node``: the same participants, no DDS, no rclpy context.

In ``batch`` mode every participant of a run (clock master, recorder, environment, vehicles, cable, sensors,
guidance) is built and driven exactly as in ``single`` mode (``iac_runtime.container`` + ``lockstep.Runner``),
but its ``Agent.node`` is a :class:`LocalNode` instead of an ``rclpy.node.Node``: publishers and subscriptions
are endpoints of the one process's in-process delivery (which ``single`` mode already uses between its
participants), parameters are the overrides the run plan gives, and nothing is created in DDS. So the lock-step
state machine, the step functions, the message encoders and the recorder are the same code as in the other
modes, and the recorded payloads are the same bytes (tested: ``tests/scripts/test_batch_mode.py``).

What batch mode cannot do, by construction: talk to anything outside the process. A subscription whose topic no
participant of the run publishes (an undeclared external node) never receives a message; a publication no
participant subscribes goes nowhere (``/clock`` included); a service (the environment node's query service) is
declared but never served. ``rclpy.init`` is never called, so batch runs need no
ROS domain and any number of them can run side by side (the campaign engine's use).

The parameter semantics follow rclpy's (static typing): an override must have the declared default's type
(an int is not a float), an undeclared parameter cannot be read, a parameter declared by type only reads as
unset (``get_parameter(...).value`` raises, like rclpy's ``ParameterUninitializedException``).
"""
from __future__ import annotations

from typing import Any

from rclpy.parameter import Parameter

from iac_core.errors import ConfigError

__all__ = ['LocalContext', 'LocalNode', 'is_local']


class LocalContext:
    """The context of a batch run's agents (instead of an ``rclpy.Context``): marks them as DDS-free."""

    handle = None

    def ok(self) -> bool:
        return True


def is_local(context: Any) -> bool:
    """True if ``context`` is a batch-mode :class:`LocalContext`."""
    return isinstance(context, LocalContext)


class _LocalPublisher:
    """A publisher with no subscriber outside the process (the Runner wires the local ones to its Output)."""
    __slots__ = ('topic',)

    def __init__(self, topic: str):
        self.topic = topic

    def publish(self, _msg: Any) -> None:
        """No subscriber outside the process: nothing to do (local sinks are served by ``Output``)."""

    @staticmethod
    def get_subscription_count() -> int:
        return 0


class _LocalSubscription:
    """A subscription served only by in-process delivery (``Runner._wire_local``)."""
    __slots__ = ('topic',)
    handle = None

    def __init__(self, topic: str):
        self.topic = topic

    @staticmethod
    def get_publisher_count() -> int:
        return 0


class _LocalService:
    """A service nobody can call (nothing outside the process exists in batch mode): never served."""
    __slots__ = ('name', 'srv_type')
    handle = None

    def __init__(self, name: str, srv_type: Any):
        self.name, self.srv_type = name, srv_type


class _Logger:
    def __init__(self, name: str):
        self.name = name

    def _print(self, level: str, message: str) -> None:
        import sys
        print(f'[{level}] [{self.name}]: {message}', file=sys.stderr, flush=True)

    def error(self, message: str) -> None:
        self._print('ERROR', message)

    def warning(self, message: str) -> None:
        self._print('WARN', message)

    def info(self, message: str) -> None:
        self._print('INFO', message)


class _Value:
    """What ``get_parameter`` returns: ``.value`` (rclpy's Parameter has the same attribute)."""
    __slots__ = ('name', '_value', '_set')

    def __init__(self, name: str, value: Any, is_set: bool):
        self.name, self._value, self._set = name, value, is_set

    @property
    def value(self) -> Any:
        if not self._set:
            raise ConfigError(f'parameter {self.name} is not set')
        return self._value


def _type_of(value: Any) -> Parameter.Type:
    return Parameter.Type.from_parameter_value(value)


class LocalNode:
    """The subset of ``rclpy.node.Node`` that ``lockstep.Agent`` uses, without DDS."""

    def __init__(self, name: str, context: LocalContext, parameter_overrides: list[Parameter] | None = None):
        if not name or not all(c.isalnum() or c == '_' for c in name) or name[0].isdigit():
            raise ConfigError(f'invalid node name {name!r} (letters, digits and _, not starting with a digit)')
        self._name = name
        self.context = context
        self._parameter_overrides = {p.name: p for p in (parameter_overrides or [])}
        self._parameters: dict[str, _Value] = {}
        self._logger = _Logger(name)

    def get_name(self) -> str:
        return self._name

    def get_logger(self) -> _Logger:
        return self._logger

    # -- endpoints ------------------------------------------------------------------------------------------
    def create_subscription(self, _msg_type: Any, topic: str, _callback: Any, _qos: Any,
                            raw: bool = False) -> _LocalSubscription:
        return _LocalSubscription(topic)

    def destroy_subscription(self, _sub: Any) -> bool:
        return True

    def create_publisher(self, _msg_type: Any, topic: str, _qos: Any) -> _LocalPublisher:
        return _LocalPublisher(topic)

    def create_service(self, srv_type: Any, name: str, _callback: Any) -> _LocalService:
        return _LocalService(name, srv_type)

    # -- parameters (rclpy's static typing) -----------------------------------------------------------------
    def declare_parameter(self, name: str, value: Any = None, _descriptor: Any = None) -> _Value:
        if name in self._parameters:
            raise ConfigError(f'{self._name}: parameter {name} declared twice')
        by_type = isinstance(value, Parameter.Type)
        given = self._parameter_overrides.get(name)
        if given is None:
            v = _Value(name, None if by_type else value, not by_type)
        else:
            want = value if by_type else _type_of(value)
            if given.type_ != want:
                raise ConfigError(f'{self._name}: parameter {name} = {given.value!r} has type {given.type_.name}, '
                                  f'expected {want.name}')
            v = _Value(name, given.value, True)
        self._parameters[name] = v
        return v

    def get_parameter(self, name: str) -> _Value:
        try:
            return self._parameters[name]
        except KeyError:
            raise ConfigError(f'{self._name}: parameter {name} was not declared') from None

    def destroy_node(self) -> None:
        self._parameters.clear()
