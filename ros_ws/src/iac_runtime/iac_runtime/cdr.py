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
import sys

import numpy as np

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
            raise TypeError('wstring fields are not supported by iac_runtime.cdr')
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


class _Layout:
    """The padding layout of one (type, byte length, endianness) with the string lengths / sequence counts it was
    found with, and one struct that reads, in a single call, every length field, every padding range, the
    encapsulation options and the trailing bytes: equal to ``expect`` <=> same layout and already canonical."""
    __slots__ = ('lengths', 'pads', 'end', 'check', 'expect', 'n_len', 'identity')

    def __init__(self, lengths, pads, end, size, little):
        self.lengths, self.pads, self.end = lengths, pads, end
        items = [(p, 'I', None) for p, _ in lengths] + [(a, 's', b - a) for a, b in pads if b > a]
        items.append((2, 's', 2))                            # encapsulation options
        if size > end:
            items.append((end, 's', size - end))             # trailing alignment bytes
        items.sort()
        fmt, pos, expect = ['<' if little else '>'], 0, []
        vals = iter(v for _, v in lengths)
        for off, kind, n in items:
            if off > pos:
                fmt.append(f'{off - pos}x')
            if kind == 'I':
                fmt.append('I')
                expect.append(next(vals))
                pos = off + 4
            else:
                fmt.append(f'{n}s')
                expect.append(bytes(n))
                pos = off + n
        self.check = struct.Struct(''.join(fmt)) if end <= size else None
        self.expect = tuple(expect)
        self.n_len = len(lengths)
        self.identity = size % 4 == 0 and 0 <= size - end < 4   # canonical bytes are the input as it is

    def lengths_match(self, buf):
        u32 = _U32 if buf[1] & 1 else _U32BE
        return all(u32.unpack_from(buf, p)[0] == v for p, v in self.lengths)


_LAYOUTS = {}   # (class, length, little) -> _Layout


def _layout(buf, msg_type):
    """(layout, canonical already?) of a serialized message: the cached layout if every length field holds the
    value it was found with (one struct read), else a walk of the type description."""
    little = bool(buf[1] & 1)
    key = (msg_type, len(buf), little)
    hit = _LAYOUTS.get(key)
    if hit is not None and hit.check is not None:
        got = hit.check.unpack_from(buf, 0)
        if got == hit.expect:
            return hit, True
        if hit.lengths_match(buf):         # same layout, padding to be zeroed
            return hit, False
    w = _Walker(buf, little)
    w.message(msg_type)
    lay = _Layout(w.lengths, w.pads, w.pos, len(buf), little)
    if len(_LAYOUTS) < 4096:
        _LAYOUTS[key] = lay
    return lay, False


def padding_ranges(buf, msg_type):
    """([(start, end)] alignment padding byte ranges, end of the data) of a serialized message.

    The layout depends only on the string lengths and sequence counts; it is cached per (type, byte length)
    and reused when every length field holds the same value (one struct read instead of a full walk)."""
    lay, _ = _layout(buf, msg_type)
    return lay.pads, lay.end


def canonical(buf, msg_type):
    """The CDR bytes with zero padding, padded with zeros to a multiple of 4 (see the module docstring).

    ``CanonicalBytes`` (made by this module's encoders) are returned as they are, and so are (as bytes) input
    bytes that are canonical already (what this module's encoders sent over DDS): one struct read checks it."""
    if type(buf) is CanonicalBytes:
        return buf
    lay, clean = _layout(buf, msg_type)
    end = lay.end
    if end > len(buf):
        raise ValueError(f'{msg_type.__name__}: serialized data shorter ({len(buf)} B) than its layout ({end} B)')
    if clean and lay.identity:
        return buf if type(buf) is bytes else bytes(buf)
    out = bytearray(buf[:end])
    for a, b in lay.pads:
        out[a:b] = bytes(b - a)
    out[2:4] = b'\x00\x00'              # encapsulation options (no XCDR padding marker)
    r = len(out) % 4
    if r:
        out += bytes(4 - r)
    return bytes(out)


# -- generated codecs ------------------------------------------------------------------------------------------
# rclpy's deserialize_message builds the message through the generated Python __init__ (which first builds a
# default of every nested message) and the property setters: ~45 us for a VehicleState here; building a message
# with __init__ + setters and serialize_message costs about as much again on the publishing side. The codecs
# below are generated per message type (Python source from the rosidl type description, compiled once):
#
# * decoder(cls): CDR bytes -> the same message object rclpy's deserialize_message builds (a real instance of cls,
#   equal field by field and of the same Python types: float / int / bool / str, array.array for numeric
#   sequences, numpy arrays for fixed numeric arrays, lists for string and message sequences), written directly
#   into the instance's slots;
# * encoder(cls): message object -> canonical CDR bytes (== canonical(serialize_message(msg), cls));
# * fields_encoder(cls): field dict (iac_runtime.wire' ``*_fields``: nested dicts for sub-messages, numbers,
#   strings, numpy arrays / lists / array.array for arrays; a missing field has its default value) -> the canonical
#   CDR bytes of the message ``conversions.fill(cls(), fields)`` would build, without building it.
#
# Fixed-size fields between two variable-size ones (strings, sequences) form a "run" (nested messages are
# flattened into it): one struct.unpack_from / pack per run. Where a run starts, only the position modulo 8
# (relative to the end of the 4-byte encapsulation header) decides its alignment padding, so each run has 8
# precompiled struct layouts (pad bytes 'x' pack as zeros: canonical padding). Little-endian CDR only; a type
# with a field they do not handle (char, wstring, boolean/byte sequences, ...) falls back to rclpy.
_FMT = {'boolean': '?', 'uint8': 'B', 'int8': 'b', 'int16': 'h', 'uint16': 'H', 'int32': 'i', 'uint32': 'I',
        'int64': 'q', 'uint64': 'Q', 'float': 'f', 'double': 'd'}
_SEQ_CODES = {'float': 'f', 'double': 'd', 'int8': 'b', 'uint8': 'B', 'int16': 'h', 'uint16': 'H', 'int32': 'i',
              'uint32': 'I', 'int64': 'q', 'uint64': 'Q'}     # (rclpy decodes uint8[] to array.array('B') too)
_NP_DTYPES = {'float': '<f4', 'double': '<f8', 'int8': 'i1', 'uint8': 'u1', 'int16': '<i2', 'uint16': '<u2',
              'int32': '<i4', 'uint32': '<u4', 'int64': '<i8', 'uint64': '<u8', 'boolean': '?'}
_ENC_SEQ_CODES = dict(_SEQ_CODES)
_DECODERS = {}
_ENCODERS = {}
_FIELDS_ENCODERS = {}
_FALLBACK = set()     # types whose encoder falls back to rclpy (a field the generator does not handle)
_PADS = tuple(bytes(n) for n in range(8))
_LITTLE = sys.byteorder == 'little'


class CanonicalBytes(bytes):
    """Canonical CDR bytes of one message (zero padding, length a multiple of 4), as :func:`encoder` and
    :func:`fields_encoder` make them: :func:`canonical` returns them unchanged (no walk, no copy)."""
    __slots__ = ()


class _Unsupported(Exception):
    pass


def _fields(cls):
    """[(field name, rosidl type)] of a message class, in wire order (the slot of field f is '_' + f)."""
    names = list(cls.get_fields_and_field_types())
    types = list(cls.SLOT_TYPES)
    if len(names) != len(types) or any('_' + n not in cls.__slots__ for n in names):
        raise _Unsupported(cls.__name__)
    return list(zip(names, types))


def _flat(cls, path, out, seq_codes):
    """Flatten a message layout into items: ('prim', path, typename), ('farr', path, typename, n),
    ('begin'|'end', path, cls) around a nested message, ('str', path), ('seq', path, typename), ('strseq', path),
    ('mseq', path, cls, n or None)."""
    for name, t in _fields(cls):
        p = path + (name,)
        if isinstance(t, BasicType) and t.typename in _FMT:
            out.append(('prim', p, t.typename))
        elif isinstance(t, NamespacedType):
            sub = _msg_class(t)
            out.append(('begin', p, sub))
            _flat(sub, p, out, seq_codes)
            out.append(('end', p, sub))
        elif isinstance(t, Array) and isinstance(t.value_type, BasicType) and t.value_type.typename in _NP_DTYPES:
            out.append(('farr', p, t.value_type.typename, t.size))
        elif isinstance(t, AbstractWString):
            raise _Unsupported(f'{cls.__name__}.{name}: {t!r}')
        elif isinstance(t, AbstractString):
            out.append(('str', p))
        elif (isinstance(t, AbstractSequence) and isinstance(t.value_type, BasicType)
              and t.value_type.typename in seq_codes):
            out.append(('seq', p, t.value_type.typename))
        elif (isinstance(t, AbstractSequence) and isinstance(t.value_type, AbstractString)
              and not isinstance(t.value_type, AbstractWString)):
            out.append(('strseq', p))
        elif isinstance(t, (Array, AbstractSequence)) and isinstance(t.value_type, NamespacedType):
            out.append(('mseq', p, _msg_class(t.value_type), t.size if isinstance(t, Array) else None))
        else:
            raise _Unsupported(f'{cls.__name__}.{name}: {t!r}')
    return out


def _segments(items):
    """Group flat items: ('run', [items]) of fixed-size fields (with begin/end markers), or a single dynamic item."""
    segs, run = [], []
    for it in items:
        if it[0] in ('prim', 'farr', 'begin', 'end'):
            run.append(it)
        else:
            if run:
                segs.append(('run', run))
                run = []
            segs.append(('dyn', it))
    if run:
        segs.append(('run', run))
    return segs


def _run_structs(run):
    """The 8 struct layouts of a run (one per start position modulo 8): prims as their codes, fixed arrays as
    'Ns' byte strings, alignment pads as 'x'."""
    out = []
    for r in range(8):
        fmt, pos = ['<'], r
        for it in run:
            if it[0] == 'prim':
                size = _SIZES[it[2]]
                pad = -pos % size
                fmt.append('x' * pad + _FMT[it[2]])
                pos += pad + size
            elif it[0] == 'farr' and it[3] > 0:
                size = _SIZES[it[2]]
                pad = -pos % size
                fmt.append('x' * pad + f'{size * it[3]}s')
                pos += pad + size * it[3]
        out.append(struct.Struct(''.join(fmt)))
    return tuple(out)


def _values(run):
    return [it for it in run if it[0] == 'prim' or (it[0] == 'farr' and it[3] > 0)]


class _Gen:
    """Source generator shared by the codecs: unique names for constants and helper functions."""

    def __init__(self, env):
        self.env, self.funcs, self.n = env, {}, 0

    def const(self, value, prefix='K'):
        self.n += 1
        name = f'{prefix}{self.n}'
        self.env[name] = value
        return name

    def fname(self, kind, cls):
        return f'_{kind}_{cls.__module__.replace(".", "_")}_{cls.__name__}'


# ------------------------------------------------------------------------------------------------- decoding
def _gen_decoder(cls, g):
    """Source of _d_<cls>(buf, pos) -> (obj, pos) (recursively for message sequences)."""
    fname = g.fname('d', cls)
    if fname in g.funcs:
        return fname
    g.funcs[fname] = None                     # reserve (recursion guard)
    c = g.const(cls, 'C')
    lines = [f'def {fname}(buf, pos):', f'    o = {c}.__new__({c})', '    o._check_fields = CHECK']
    var = {(): 'o'}

    def target(p):
        return f'{var[p[:-1]]}._{p[-1]}'

    for kind, seg in _segments(_flat(cls, (), [], _SEQ_CODES)):
        if kind == 'run':
            vals = _values(seg)
            if vals:
                s = g.const(_run_structs(seg), 'S')
                lines.append(f'    s = {s}[(pos - 4) & 7]')
                lines.append('    t = s.unpack_from(buf, pos)')
                lines.append('    pos += s.size')
            idx = 0
            for it in seg:
                if it[0] == 'begin':
                    v = var[it[1]] = f'o{len(var)}'
                    sc = g.const(it[2], 'C')
                    lines.append(f'    {v} = {sc}.__new__({sc})')
                    lines.append(f'    {v}._check_fields = CHECK')
                    lines.append(f'    {target(it[1])} = {v}')
                elif it[0] == 'prim':
                    lines.append(f'    {target(it[1])} = t[{idx}]')
                    idx += 1
                elif it[0] == 'farr':
                    dt = g.const(_NP_DTYPES[it[2]], 'DT')
                    if it[3] > 0:
                        lines.append(f'    {target(it[1])} = FROMBYTES(t[{idx}], {dt})')
                        idx += 1
                    else:
                        lines.append(f'    {target(it[1])} = EMPTYARR({dt})')
            continue
        it = seg
        tg = target(it[1])
        if it[0] == 'str':
            lines += ['    pos += -pos & 3', '    n = U32(buf, pos)[0]',
                      f"    {tg} = str(buf[pos + 4:pos + 3 + n], 'utf-8')", '    pos += 4 + n']
        elif it[0] == 'seq':
            size = _SIZES[it[2]]
            lines += ['    pos += -pos & 3', '    n = U32(buf, pos)[0]', '    pos += 4']
            if size > 4:
                lines.append(f'    if n: pos += (4 - pos) & {size - 1}')
            lines += [f"    v = ARRAY('{_SEQ_CODES[it[2]]}')", f'    v.frombytes(buf[pos:pos + n * {size}])',
                      f'    {tg} = v', f'    pos += n * {size}']
        elif it[0] == 'strseq':
            lines += ['    pos += -pos & 3', '    n = U32(buf, pos)[0]', '    pos += 4', '    v = []',
                      '    for _ in range(n):', '        pos += -pos & 3', '        m = U32(buf, pos)[0]',
                      "        v.append(str(buf[pos + 4:pos + 3 + m], 'utf-8'))", '        pos += 4 + m',
                      f'    {tg} = v']
        elif it[0] == 'mseq':
            sub = _gen_decoder(it[2], g)
            if it[3] is not None:
                lines.append(f'    n = {it[3]}')
            else:
                lines += ['    pos += -pos & 3', '    n = U32(buf, pos)[0]', '    pos += 4']
            lines += ['    v = []', '    for _ in range(n):', f'        e, pos = {sub}(buf, pos)',
                      '        v.append(e)', f'    {tg} = v']
    lines.append('    return o, pos')
    g.funcs[fname] = '\n'.join(lines)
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
        if not _LITTLE:
            raise _Unsupported('big-endian host')
        import array
        import numpy as np

        def frombytes(b, dt, _fb=np.frombuffer):
            return _fb(b, dtype=dt).copy()         # writable and independent of the receive buffer, like rclpy's

        def emptyarr(dt, _e=np.empty):
            return _e(0, dtype=dt)
        env = {'U32': _U32.unpack_from, 'ARRAY': array.array, 'FROMBYTES': frombytes, 'EMPTYARR': emptyarr,
               'CHECK': os.getenv('ROS_PYTHON_CHECK_FIELDS', default='') == '1'}   # as rclpy's __init__
        g = _Gen(env)
        top = _gen_decoder(msg_type, g)
        exec(compile('\n\n'.join(g.funcs.values()), f'<cdr decoder {msg_type.__name__}>', 'exec'), env)
        fast = env[top]

        def dec(buf, _fast=fast, _slow=slow):
            if not buf[1] & 1:                 # big-endian CDR: not generated
                return _slow(buf)
            return _fast(memoryview(buf) if not isinstance(buf, memoryview) else buf, 4)[0]
    except _Unsupported:
        dec = slow
    _DECODERS[msg_type] = dec
    return dec


# ------------------------------------------------------------------------------------------------- encoding
def _default_value(cls, path):
    v = cls()
    for name in path:
        v = getattr(v, name)
    return v


def _gen_encoder(cls, g, from_fields):
    """Source of _e_<cls>(parts, pos, v) -> pos: appends the CDR bytes of v (a message object, or with
    from_fields a field dict) to parts; pos = the position after them (relative to the buffer start)."""
    fname = g.fname('f' if from_fields else 'e', cls)
    if fname in g.funcs:
        return fname
    g.funcs[fname] = None
    lines = [f'def {fname}(parts, pos, v0):']
    var = {(): 'v0'}
    if from_fields:
        keys = g.const(frozenset(cls.get_fields_and_field_types()), 'KEYS')
        lines += [f'    if not {keys}.issuperset(v0):', f'        unknown_fields(v0, {keys}, {cls.__name__!r})']

    def access(p, default_name=None):
        parent = var[p[:-1]]
        if from_fields:
            return f"{parent}.get({p[-1]!r}, {default_name})"
        return f'{parent}._{p[-1]}'

    for kind, seg in _segments(_flat(cls, (), [], _ENC_SEQ_CODES)):
        if kind == 'run':
            args = []
            for it in seg:
                if it[0] == 'begin':
                    v = var[it[1]] = f'v{len(var)}'
                    if from_fields:
                        lines.append(f'    {v} = {access(it[1], "EMPTY")}')
                        keys = g.const(frozenset(it[2].get_fields_and_field_types()), 'KEYS')
                        lines += [f'    if not {keys}.issuperset({v}):',
                                  f'        unknown_fields({v}, {keys}, {".".join(it[1])!r})']
                    else:
                        lines.append(f'    {v} = {access(it[1])}')
                elif it[0] == 'prim':
                    d = g.const(_default_value(cls, it[1]), 'D') if from_fields else None
                    args.append(access(it[1], d))
                elif it[0] == 'farr' and it[3] > 0:
                    dflt = np.ascontiguousarray(_default_value(cls, it[1]), dtype=_NP_DTYPES[it[2]]).tobytes()
                    d = g.const(None, 'D')
                    dt = g.const(_NP_DTYPES[it[2]], 'DT')
                    db = g.const(dflt, 'DB')
                    args.append(f'farr({access(it[1], d)}, {dt}, {it[3]}, {db}, {".".join(it[1])!r})')
            if args:
                s = g.const(_run_structs(seg), 'S')
                lines += [f'    s = {s}[(pos - 4) & 7]', f'    parts.append(s.pack({", ".join(args)}))',
                          '    pos += s.size']
            continue
        it = seg
        if from_fields:
            d = g.const(_default_value(cls, it[1]), 'D')
            val = access(it[1], d)
        else:
            val = access(it[1])
        if it[0] == 'str':
            lines.append(f'    pos = put_str(parts, pos, {val})')
        elif it[0] == 'seq':
            code = _ENC_SEQ_CODES[it[2]]
            dt = g.const(np.dtype(_NP_DTYPES[it[2]]), 'DT')
            lines.append(f"    pos = put_seq(parts, pos, {val}, {code!r}, {dt}, "
                         f"{_SIZES[it[2]]}, {'.'.join(it[1])!r})")
        elif it[0] == 'strseq':
            lines += [f'    v = {val}', '    pos = put_len(parts, pos, len(v))', '    for e in v:',
                      '        pos = put_str(parts, pos, e)']
        elif it[0] == 'mseq':
            sub = _gen_encoder(it[2], g, from_fields)
            lines.append(f'    v = {val}')
            if it[3] is not None:
                lines += [f'    if len(v) != {it[3]}:',
                          f"        raise ValueError('{'.'.join(it[1])}: expected {it[3]} elements, got ' "
                          "+ str(len(v)))"]
            else:
                lines.append('    pos = put_len(parts, pos, len(v))')
            lines += ['    for e in v:', f'        pos = {sub}(parts, pos, e)']
    lines.append('    return pos')
    g.funcs[fname] = '\n'.join(lines)
    return fname


def _put_len(parts, pos, n):
    pad = -pos & 3
    parts.append(_PADS[pad] + _U32.pack(n))
    return pos + pad + 4


_STR_CACHE = {}        # str -> its CDR bytes (length, UTF-8, NUL): the same names and frame ids every step


def _put_str(parts, pos, s, _cache=_STR_CACHE):
    c = _cache.get(s)
    if c is None:
        b = s.encode()
        c = _U32.pack(len(b) + 1) + b + b'\x00'
        if len(c) <= 68 and len(_cache) < 4096:
            _cache[s] = c
    pad = -pos & 3
    if pad:
        parts.append(_PADS[pad])
    parts.append(c)
    return pos + pad + len(c)


def _unknown_fields(d, keys, where):
    raise KeyError(f'{where}: unknown field(s) {sorted(set(d) - keys)} (fields: {sorted(keys)})')


def _make_env():
    import array

    ndarray, asarray, ascontig = np.ndarray, np.asarray, np.ascontiguousarray
    array_t = array.array

    def farr(v, dt, n, default, where):
        if v is None:
            return default
        b = ascontig(v, dtype=dt).tobytes()
        if len(b) != len(default):
            raise ValueError(f'{where}: expected {n} values, got {len(b) // (len(default) // n)}')
        return b

    def put_seq(parts, pos, v, code, dt, size, where):
        if type(v) is array_t and v.typecode == code:
            b = v.tobytes()
        elif type(v) is ndarray and v.dtype == dt and v.ndim == 1:
            b = v.tobytes()
        else:
            a = asarray(v, dtype=dt)
            if a.ndim != 1:
                raise ValueError(f'{where}: a sequence field needs a 1-D array, got shape {a.shape}')
            b = a.tobytes()
        n = len(b) // size
        pad = -pos & 3
        pos += pad + 4
        if size == 8 and n and (pos - 4) & 7:
            pad2 = 4                           # after the length pos - 4 is a multiple of 4: 0 or 4 to go
            parts.append(b''.join((_PADS[pad], _U32.pack(n), _PADS[pad2], b)))
            return pos + pad2 + len(b)
        parts.append(b''.join((_PADS[pad], _U32.pack(n), b)))
        return pos + len(b)
    return {'farr': farr, 'put_seq': put_seq, 'put_str': _put_str, 'put_len': _put_len,
            'unknown_fields': _unknown_fields, 'EMPTY': {}}


def _build_encoder(msg_type, from_fields):
    if not _LITTLE:
        raise _Unsupported('big-endian host')
    env = _make_env()
    g = _Gen(env)
    top = _gen_encoder(msg_type, g, from_fields)
    exec(compile('\n\n'.join(g.funcs.values()), f'<cdr encoder {msg_type.__name__}>', 'exec'), env)
    fast = env[top]

    def enc(value, _fast=fast, _join=b''.join, _head=_CDR_LE_HEAD, _cb=CanonicalBytes):
        parts = [_head]
        pos = _fast(parts, 4, value)
        if pos & 3:
            parts.append(_PADS[-pos & 3])
        return _cb(_join(parts))
    return enc


_CDR_LE_HEAD = b'\x00\x01\x00\x00'


def _cached_encoder(cache, msg_type, from_fields, fallback):
    """The generated encoder of msg_type from ``cache``, built on first use; ``fallback()`` makes the slower
    rclpy-based one where the generator does not apply (recorded in ``_FALLBACK``)."""
    enc = cache.get(msg_type)
    if enc is None:
        try:
            enc = _build_encoder(msg_type, from_fields)
        except _Unsupported:
            _FALLBACK.add(msg_type)
            enc = fallback()
        cache[msg_type] = enc
    return enc


def encoder(msg_type):
    """A function msg_type instance -> its canonical CDR bytes (``CanonicalBytes``, equal to
    ``canonical(serialize_message(msg), msg_type)``; cached per type)."""
    def fallback():
        from rclpy.serialization import serialize_message

        def enc(msg, _t=msg_type, _ser=serialize_message):
            return CanonicalBytes(canonical(_ser(msg), _t))
        return enc
    return _cached_encoder(_ENCODERS, msg_type, False, fallback)


def fields_encoder(msg_type):
    """A function field dict -> the canonical CDR bytes (``CanonicalBytes``) of the msg_type message that
    ``iac_runtime.wire.fill(msg_type(), fields)`` builds (cached per type). Nested messages are dicts, missing
    fields keep their default; an unknown field name raises KeyError, an array of the wrong size ValueError."""
    def fallback():
        from .wire import fill
        obj_enc = encoder(msg_type)

        def enc(fields, _t=msg_type, _e=obj_enc):
            return _e(fill(_t(), fields))
        return enc
    return _cached_encoder(_FIELDS_ENCODERS, msg_type, True, fallback)
