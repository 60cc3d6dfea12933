"""iac_runtime.cdr.decoder: the fast CDR -> rclpy message decoder the lock-step framework uses for decoded inputs.

Truth: rclpy's own ``deserialize_message`` (the rosidl C type support, a second and independent implementation of
the CDR layout). For every message type of iac_interfaces (plus rosgraph_msgs/Clock and std_msgs/Header) filled
with random values -- random string lengths and sequence counts, so every alignment case occurs -- the decoded
object must equal rclpy's field by field, and every field must have the same Python type (float / int / bool /
str, array.array with the same typecode, numpy arrays of the same dtype, lists), so node code cannot tell them
apart. No tolerance: the bytes decode to exactly the same values.
"""
import array
import importlib
import random

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser.definition import AbstractSequence, AbstractString, Array, BasicType, NamespacedType

from iac_runtime.cdr import decoder
from iac_analysis.typestore import interface_msg_dir

TYPES = sorted(p.stem for p in interface_msg_dir().glob('*.msg'))
N_SAMPLES = 12      # random fillings per type: enough to hit empty and non-empty sequences and odd string lengths


def _cls(nt):
    return getattr(importlib.import_module('.'.join(nt.namespaces)), nt.name)


def _basic(t, rng):
    n = t.typename
    if n == 'boolean':
        return rng.random() < 0.5
    if n in ('float', 'double'):
        v = rng.uniform(-1e6, 1e6)
        return float(np.float32(v)) if n == 'float' else v
    bits = {'int8': 8, 'uint8': 8, 'int16': 16, 'uint16': 16, 'int32': 32, 'uint32': 32, 'int64': 64, 'uint64': 64}[n]
    return rng.randrange(0, 2**bits) if n.startswith('u') else rng.randrange(-2**(bits - 1), 2**(bits - 1))


def _string(rng):
    return ''.join(rng.choice('abcxyz_/äü') for _ in range(rng.randrange(0, 9)))


def fill(cls, rng):
    msg = cls()
    for name, t in zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES):
        if isinstance(t, BasicType):
            v = _basic(t, rng)
        elif isinstance(t, AbstractString):
            v = _string(rng)
        elif isinstance(t, NamespacedType):
            v = fill(_cls(t), rng)
        elif isinstance(t, Array) and isinstance(t.value_type, BasicType):
            v = np.array([_basic(t.value_type, rng) for _ in range(t.size)])
        elif isinstance(t, AbstractSequence) and isinstance(t.value_type, BasicType):
            v = [_basic(t.value_type, rng) for _ in range(rng.choice((0, 1, 2, 5)))]
        elif isinstance(t, AbstractSequence) and isinstance(t.value_type, AbstractString):
            v = [_string(rng) for _ in range(rng.choice((0, 1, 3)))]
        elif isinstance(t, AbstractSequence) and isinstance(t.value_type, NamespacedType):
            v = [fill(_cls(t.value_type), rng) for _ in range(rng.choice((0, 1, 2)))]
        else:
            raise AssertionError(f'{cls.__name__}.{name}: field type {t!r} not covered by this test')
        setattr(msg, name, v)
    return msg


def assert_same(a, b, path):
    assert type(a) is type(b), f'{path}: {type(a).__name__} != {type(b).__name__}'
    if hasattr(a, 'get_fields_and_field_types'):
        for f in a.get_fields_and_field_types():
            assert_same(getattr(a, f), getattr(b, f), f'{path}.{f}')
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), path
    elif isinstance(a, array.array):
        assert a.typecode == b.typecode and a.tobytes() == b.tobytes(), path
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f'{path}[{i}]')
    else:
        assert a == b, f'{path}: {a!r} != {b!r}'


@pytest.mark.parametrize('name', TYPES + ['Clock', 'Header'])
def test_decoder_equals_rclpy_deserialization(name):
    if name == 'Clock':
        from rosgraph_msgs.msg import Clock as cls
    elif name == 'Header':
        from std_msgs.msg import Header as cls
    else:
        cls = getattr(importlib.import_module('iac_interfaces.msg'), name)
    rng = random.Random(name)
    dec = decoder(cls)
    assert dec.__name__ == 'dec', f'{name}: the generated decoder fell back to rclpy'   # every field handled
    for _ in range(N_SAMPLES):
        buf = serialize_message(fill(cls, rng))
        ref = deserialize_message(buf, cls)
        got = dec(buf)
        assert got == ref
        assert_same(got, ref, name)
        got.header if hasattr(got, 'header') else None   # the properties read the slots the decoder wrote


def test_decoded_message_is_an_independent_writable_object():
    """The decoder must not keep views into the (reused) receive buffer."""
    from iac_interfaces.msg import InterfaceForce
    m = InterfaceForce(name='cable', stiffness_device=np.arange(9.0))
    buf = bytearray(serialize_message(m))
    got = decoder(InterfaceForce)(bytes(buf))
    got.stiffness_device[0] = 42.0               # writable, like rclpy's
    assert list(decoder(InterfaceForce)(bytes(buf)).stiffness_device) == list(np.arange(9.0))
