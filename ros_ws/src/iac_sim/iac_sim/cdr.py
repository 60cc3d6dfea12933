"""Canonical CDR bytes: zero the alignment padding of a serialized ROS 2 message.

rclpy's ``serialize_message`` writes into a heap buffer and skips the alignment padding (fastcdr does not write
padding bytes), so the padding holds whatever the allocator left there; DDS delivers its own buffer (zeroed in
practice) and, between processes, pads the payload to a multiple of 4. For byte-identical bags in every process
layout the recorder writes ``canonical(bytes, type)``: the same bytes with every padding byte zero and the length
padded to a multiple of 4 -- exactly what a DDS reader in another process receives (tested against it).

The walk follows the CDR (XCDR1, as ROS 2 Jazzy / Fast DDS uses) layout from the message class's rosidl type
description (``SLOT_TYPES``): primitives aligned to their size (8 at most) relative to the end of the 4-byte
encapsulation header; strings and sequences: uint32 length aligned to 4, then the elements (the element
alignment is applied only when there is at least one element); fixed arrays: the elements without a length.
"""
import struct

from rosidl_parser.definition import (AbstractNestedType, AbstractSequence, AbstractString, AbstractWString,
                                      Array, BasicType, NamespacedType)

_SIZES = {'boolean': 1, 'octet': 1, 'uint8': 1, 'int8': 1, 'char': 1, 'wchar': 2, 'int16': 2, 'uint16': 2,
          'int32': 4, 'uint32': 4, 'float': 4, 'int64': 8, 'uint64': 8, 'double': 8, 'long double': 8}
_U32 = struct.Struct('<I')
_U32BE = struct.Struct('>I')
_CLASS_CACHE = {}
_PLAN_CACHE = {}


def _msg_class(nt):
    key = tuple(nt.namespaces) + (nt.name,)
    cls = _CLASS_CACHE.get(key)
    if cls is None:
        import importlib
        mod = importlib.import_module('.'.join(nt.namespaces))
        cls = _CLASS_CACHE[key] = getattr(mod, nt.name)
    return cls


def _plan(cls):
    """A flat list of field descriptors of a message class (cached)."""
    p = _PLAN_CACHE.get(cls)
    if p is None:
        p = _PLAN_CACHE[cls] = list(cls.SLOT_TYPES)
    return p


class _Walker:
    __slots__ = ('buf', 'pos', 'pads', 'u32', 'lengths')

    def __init__(self, buf, little):
        self.buf, self.pos, self.pads, self.lengths = buf, 4, [], []
        self.u32 = _U32 if little else _U32BE

    def align(self, n):
        r = (self.pos - 4) % n
        if r:
            self.pads.append((self.pos, self.pos + n - r))
            self.pos += n - r

    def length(self):
        self.align(4)
        (n,) = self.u32.unpack_from(self.buf, self.pos)
        self.lengths.append((self.pos, n))
        self.pos += 4
        return n

    def basic(self, t, count=1):
        if count <= 0:
            return
        size = _SIZES[t.typename]
        self.align(size)
        self.pos += size * count

    def string(self):
        n = self.length()                    # the length includes the terminating NUL (CDR)
        self.pos += n

    def element(self, t, count):
        if isinstance(t, BasicType):
            self.basic(t, count)
        elif isinstance(t, AbstractWString):
            raise TypeError('wstring fields are not supported by iac_sim.cdr')
        elif isinstance(t, AbstractString):
            for _ in range(count):
                self.string()
        elif isinstance(t, NamespacedType):
            cls = _msg_class(t)
            for _ in range(count):
                self.message(cls)
        else:
            raise TypeError(f'unsupported CDR element type {t!r}')

    def field(self, t):
        if isinstance(t, Array):
            self.element(t.value_type, t.size)
        elif isinstance(t, AbstractSequence):
            self.element(t.value_type, self.length())
        elif isinstance(t, AbstractNestedType):
            raise TypeError(f'unsupported CDR type {t!r}')
        else:
            self.element(t, 1)

    def message(self, cls):
        for t in _plan(cls):
            self.field(t)


_LAYOUTS = {}   # (class, length, little) -> (length fields [(pos, value)], pads, end)


def padding_ranges(buf, msg_type):
    """([(start, end)] alignment padding byte ranges, end of the data) of a serialized message.

    The layout depends only on the string lengths and sequence counts; it is cached per (type, byte length)
    and reused when every length field holds the same value (a few struct reads instead of a full walk)."""
    little = bool(buf[1] & 1)
    key = (msg_type, len(buf), little)
    hit = _LAYOUTS.get(key)
    if hit is not None:
        u32 = _U32 if little else _U32BE
        if all(u32.unpack_from(buf, p)[0] == v for p, v in hit[0]):
            return hit[1], hit[2]
    w = _Walker(buf, little)
    w.message(msg_type)
    if len(_LAYOUTS) < 4096:
        _LAYOUTS[key] = (w.lengths, w.pads, w.pos)
    return w.pads, w.pos


def canonical(buf, msg_type):
    """The CDR bytes with zero padding, padded with zeros to a multiple of 4 (see the module docstring)."""
    pads, end = padding_ranges(buf, msg_type)
    if end > len(buf):
        raise ValueError(f'{msg_type.__name__}: serialized data shorter ({len(buf)} B) than its layout ({end} B)')
    out = bytearray(buf[:end])
    for a, b in pads:
        out[a:b] = bytes(b - a)
    out[2:4] = b'\x00\x00'              # encapsulation options (no XCDR padding marker)
    r = len(out) % 4
    if r:
        out += bytes(4 - r)
    return bytes(out)
