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
import os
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


# -- fast decoding ---------------------------------------------------------------------------------------------
# rclpy's deserialize_message builds the message through the generated Python __init__ (which first builds a
# default of every nested message) and the property setters: ~45 us for a VehicleState here. decoder(cls)
# returns a function bytes -> the same message object (a real instance of cls, equal field by field and of the
# same Python types: float / int / bool / str, array.array for numeric sequences, numpy arrays for fixed
# numeric arrays, lists for string and message sequences), built from generated straight-line code with
# struct.unpack_from and written directly into the instance's slots. Little-endian CDR only; a type with a
# field it does not handle (char, wstring, boolean/byte/uint8 sequences, ...) falls back to rclpy.
_FMT = {'boolean': '?', 'uint8': 'B', 'int8': 'b', 'int16': 'h', 'uint16': 'H', 'int32': 'i', 'uint32': 'I',
        'int64': 'q', 'uint64': 'Q', 'float': 'f', 'double': 'd'}
_SEQ_CODES = {'float': 'f', 'double': 'd', 'int8': 'b', 'int16': 'h', 'uint16': 'H', 'int32': 'i',
              'uint32': 'I', 'int64': 'q', 'uint64': 'Q'}
_NP_DTYPES = {'float': '<f4', 'double': '<f8', 'int8': 'i1', 'uint8': 'u1', 'int16': '<i2', 'uint16': '<u2',
              'int32': '<i4', 'uint32': '<u4', 'int64': '<i8', 'uint64': '<u8', 'boolean': '?'}
_DECODERS = {}


class _Unsupported(Exception):
    pass


def _gen(cls, env, funcs):
    """Source of a function _d_<cls>(buf, pos) -> (obj, pos) (recursively for nested types)."""
    fname = f'_d_{cls.__module__.replace(".", "_")}_{cls.__name__}'
    if fname in funcs:
        return fname
    funcs[fname] = None                     # reserve (recursion guard)
    env[f'C_{fname}'] = cls
    lines = [f'def {fname}(buf, pos):', f'    o = C_{fname}.__new__(C_{fname})', '    o._check_fields = CHECK']
    names = [n for n in cls.__slots__ if n != '_check_fields']
    types = list(cls.SLOT_TYPES)
    if len(names) != len(types):
        raise _Unsupported(cls.__name__)

    def align(n):
        if n > 1:
            lines.append(f'    pos += (-(pos - 4)) % {n}')

    for slot, t in zip(names, types):
        if isinstance(t, BasicType) and t.typename in _FMT:
            size = _SIZES[t.typename]
            align(size)
            lines.append(f"    o.{slot} = UNP['<{_FMT[t.typename]}'](buf, pos)[0]")
            lines.append(f'    pos += {size}')
        elif isinstance(t, AbstractString) and not isinstance(t, AbstractWString):
            align(4)
            lines.append('    n = U32(buf, pos)[0]')
            lines.append(f"    o.{slot} = str(buf[pos + 4:pos + 3 + n], 'utf-8')")
            lines.append('    pos += 4 + n')
        elif isinstance(t, NamespacedType):
            sub = _gen(_msg_class(t), env, funcs)
            lines.append(f'    o.{slot}, pos = {sub}(buf, pos)')
        elif isinstance(t, Array) and isinstance(t.value_type, BasicType) and t.value_type.typename in _NP_DTYPES:
            vt = t.value_type.typename
            size = _SIZES[vt]
            if t.size > 0:
                align(size)
            env[f'DT_{vt}'] = _NP_DTYPES[vt]
            lines.append(f"    o.{slot} = FROMBUF(buf, DT_{vt}, {t.size}, pos).copy()")
            lines.append(f'    pos += {size * t.size}')
        elif (isinstance(t, AbstractSequence) and isinstance(t.value_type, BasicType)
              and t.value_type.typename in _SEQ_CODES):
            vt = t.value_type.typename
            size = _SIZES[vt]
            align(4)
            lines.append('    n = U32(buf, pos)[0]')
            lines.append('    pos += 4')
            if size > 4:
                lines.append(f'    if n: pos += (-(pos - 4)) % {size}')
            lines.append(f"    v = ARRAY('{_SEQ_CODES[vt]}')")
            lines.append(f'    v.frombytes(buf[pos:pos + n * {size}])')
            lines.append(f'    o.{slot} = v')
            lines.append(f'    pos += n * {size}')
        elif (isinstance(t, AbstractSequence) and isinstance(t.value_type, AbstractString)
              and not isinstance(t.value_type, AbstractWString)):
            align(4)
            lines.append('    n = U32(buf, pos)[0]')
            lines.append('    pos += 4')
            lines.append('    v = []')
            lines.append('    for _ in range(n):')
            lines.append('        pos += (-(pos - 4)) % 4')
            lines.append('        m = U32(buf, pos)[0]')
            lines.append("        v.append(str(buf[pos + 4:pos + 3 + m], 'utf-8'))")
            lines.append('        pos += 4 + m')
            lines.append(f'    o.{slot} = v')
        elif isinstance(t, (Array, AbstractSequence)) and isinstance(t.value_type, NamespacedType):
            sub = _gen(_msg_class(t.value_type), env, funcs)
            if isinstance(t, Array):
                lines.append(f'    n = {t.size}')
            else:
                align(4)
                lines.append('    n = U32(buf, pos)[0]')
                lines.append('    pos += 4')
            lines.append('    v = []')
            lines.append('    for _ in range(n):')
            lines.append(f'        e, pos = {sub}(buf, pos)')
            lines.append('        v.append(e)')
            lines.append(f'    o.{slot} = v')
        else:
            raise _Unsupported(f'{cls.__name__}.{slot}: {t!r}')
    lines.append('    return o, pos')
    funcs[fname] = '\n'.join(lines)
    return fname


def decoder(msg_type):
    """A function CDR bytes -> msg_type instance, equal to rclpy's deserialize_message (cached per type)."""
    dec = _DECODERS.get(msg_type)
    if dec is not None:
        return dec
    from rclpy.serialization import deserialize_message

    def slow(buf, _t=msg_type):
        return deserialize_message(buf, _t)
    try:
        import array
        import numpy as np
        env = {'UNP': {f'<{c}': struct.Struct(f'<{c}').unpack_from for c in set(_FMT.values())},
               'U32': _U32.unpack_from, 'ARRAY': array.array, 'FROMBUF': _frombuffer(np),
               'CHECK': os.getenv('ROS_PYTHON_CHECK_FIELDS', default='') == '1'}   # as rclpy's __init__
        funcs = {}
        top = _gen(msg_type, env, funcs)
        exec(compile('\n\n'.join(funcs.values()), f'<cdr decoder {msg_type.__name__}>', 'exec'), env)
        fast = env[top]

        def dec(buf, _fast=fast, _slow=slow):
            if not buf[1] & 1:                 # big-endian CDR: not generated
                return _slow(buf)
            return _fast(memoryview(buf) if not isinstance(buf, memoryview) else buf, 4)[0]
    except _Unsupported:
        dec = slow
    _DECODERS[msg_type] = dec
    return dec


def _frombuffer(np):
    def frombuf(buf, dtype, count, offset):
        return np.frombuffer(buf, dtype=dtype, count=count, offset=offset)
    return frombuf
