"""Run identity: who sent a message (docs/reliability.md, "What a foreign node on the domain can and cannot do").

A run is kept apart from everything else on its ROS domain by two checks on every message a participant takes:

* **run id**: run_sim draws a random 63-bit run id (:func:`new_run_id`) and gives it to every node of the run (the
  ``run_id`` parameter). Every control message (``Register``, ``RegisterAck``, ``StepTick``, ``StepAck``,
  ``RunStatus``) carries it; a control message with another run id is ignored and counted.
* **publisher**: the DDS participant GUID prefix (12 bytes: host, process, participant) of the publisher of each
  message taken. The clock master binds a participant's name to the prefix its ``Register`` came from and accepts
  that participant's acknowledgements only from it; a participant binds the master's prefix from the master's
  first control message of its run and accepts ticks and status only from it, and takes data messages only from
  the run's members (the prefixes the master lists in ``RegisterAck.members``, and the master's own).

Why the prefix and not the publisher's full GID: a node publishes its acknowledgements and its data on different
publishers of one DDS participant (one per process in rmw_fastrtps); the prefix names the process.

rclpy (Jazzy) does not report the publisher of a taken message (its ``take_message`` info holds timestamps and
sequence numbers only), although rmw does (``rmw_message_info_t.publisher_gid``): :class:`Taker` takes the
serialized message with ``rcl_take_serialized_message`` through ctypes (measured: 3.7 us per take against
rclpy's 3.0 us). Where that is not available (another rcl ABI), :func:`make_taker` returns None and the runtime
takes with rclpy: the run-id check stays, the publisher check is off (``publisher_check`` in the stats says so).

What this does not do: a node that copies a run's id and spoofs nothing else is caught by the publisher check,
but DDS does not authenticate GUIDs -- a deliberately forged GUID prefix is only stopped by DDS security (SROS2;
docs/reliability.md).
"""
import ctypes
import os
import secrets
import sys
from collections import Counter
from typing import Dict, Optional, Tuple

__all__ = ['new_run_id', 'Taker', 'make_taker', 'PREFIX_BYTES', 'ForeignCounter', 'OTHER_RUN',
           'UNKNOWN_PUBLISHER', 'split_members']

PREFIX_BYTES = 12          # DDS GUID prefix: the publishing participant (process)
OTHER_RUN = 'other_run'    # a control message carrying another run id
UNKNOWN_PUBLISHER = 'unknown_publisher'   # this run's id (or a data topic) from a publisher not of this run
RET_OK = 0


def new_run_id() -> int:
    """A random run id in 1 .. 2**63 - 1 (a ROS integer parameter is int64; 0 means 'no run identity')."""
    return 1 + secrets.randbelow(2 ** 63 - 1)


def split_members(data) -> frozenset:
    """The set of 12-byte prefixes packed in ``RegisterAck.members``."""
    b = bytes(data)
    return frozenset(b[i:i + PREFIX_BYTES] for i in range(0, len(b) - PREFIX_BYTES + 1, PREFIX_BYTES))


class _Allocator(ctypes.Structure):
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p), ('reallocate', ctypes.c_void_p),
                ('zero_allocate', ctypes.c_void_p), ('state', ctypes.c_void_p)]


class _U8Array(ctypes.Structure):           # rcutils_uint8_array_t == rcl_serialized_message_t
    _fields_ = [('buffer', ctypes.POINTER(ctypes.c_uint8)), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


class _Gid(ctypes.Structure):               # rmw_gid_t (Jazzy: RMW_GID_STORAGE_SIZE = 16)
    _fields_ = [('implementation_identifier', ctypes.c_char_p), ('data', ctypes.c_uint8 * 16)]


class _MessageInfo(ctypes.Structure):       # rmw_message_info_t (Jazzy)
    _fields_ = [('source_timestamp', ctypes.c_int64), ('received_timestamp', ctypes.c_int64),
                ('publication_sequence_number', ctypes.c_uint64), ('reception_sequence_number', ctypes.c_uint64),
                ('publisher_gid', _Gid), ('from_intra_process', ctypes.c_bool)]


_LIBS = {}


def _libs():
    if not _LIBS:
        d = os.path.join(sys.prefix, 'lib')
        rcl = ctypes.CDLL(os.path.join(d, 'librcl.so'))
        rcutils = ctypes.CDLL(os.path.join(d, 'librcutils.so'))
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.argtypes = [ctypes.POINTER(_U8Array), ctypes.c_size_t,
                                                     ctypes.POINTER(_Allocator)]
        rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_U8Array)]
        rcl.rcl_take_serialized_message.argtypes = [ctypes.c_void_p, ctypes.POINTER(_U8Array),
                                                    ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
        rcl.rcl_take_serialized_message.restype = ctypes.c_int
        _LIBS.update(rcl=rcl, rcutils=rcutils)
    return _LIBS


class Taker:
    """Takes the next serialized message of an rclpy subscription with its publisher's GUID prefix.

    ``take(subscription_handle) -> (bytes, prefix) | None``; one buffer per Taker (grown by rcl as needed)."""

    def __init__(self):
        libs = _libs()
        self._take = libs['rcl'].rcl_take_serialized_message
        self._fini = libs['rcutils'].rcutils_uint8_array_fini
        self._alloc = libs['rcutils'].rcutils_get_default_allocator()
        self._msg = _U8Array()
        if libs['rcutils'].rcutils_uint8_array_init(ctypes.byref(self._msg), 4096, ctypes.byref(self._alloc)):
            raise OSError('rcutils_uint8_array_init failed')
        self._info = _MessageInfo()
        self._pmsg, self._pinfo = ctypes.byref(self._msg), ctypes.byref(self._info)
        self._gid_addr = (ctypes.addressof(self._info) + _MessageInfo.publisher_gid.offset + _Gid.data.offset)

    @staticmethod
    def handle_of(subscription_handle) -> ctypes.c_void_p:
        """The rcl subscription pointer of an rclpy subscription handle, in the form :meth:`take` wants."""
        return ctypes.c_void_p(subscription_handle.pointer)

    def take(self, ptr: ctypes.c_void_p) -> Optional[Tuple[bytes, bytes]]:
        """(CDR bytes, publisher GUID prefix) of the next message of the subscription ``ptr``
        (:meth:`handle_of`), or None if there is none."""
        if self._take(ptr, self._pmsg, self._pinfo, None) != RET_OK:
            return None
        msg = self._msg
        return ctypes.string_at(msg.buffer, msg.buffer_length), ctypes.string_at(self._gid_addr, PREFIX_BYTES)

    def close(self):
        if self._msg is not None:
            self._fini(ctypes.byref(self._msg))
            self._msg = None


def make_taker() -> Optional[Taker]:
    """A :class:`Taker`, or None where rcl's serialized take is not reachable through ctypes (then rclpy takes,
    without the publisher check). ``IAC_NO_PUBLISHER_CHECK=1`` turns it off (a developer aid)."""
    if os.environ.get('IAC_NO_PUBLISHER_CHECK') == '1':
        return None
    try:
        return Taker()
    except (OSError, AttributeError):
        return None


class ForeignCounter:
    """Counts of ignored messages by topic and kind (``summary.json`` ``foreign_messages``)."""

    def __init__(self):
        self.counts: Counter = Counter()

    def add(self, topic: str, kind: str):
        self.counts[(topic, kind)] += 1

    def as_dict(self) -> dict:
        out: Dict[str, Dict[str, int]] = {}
        for (topic, kind), n in sorted(self.counts.items()):
            out.setdefault(topic, {})[kind] = n
        return out

    def __bool__(self):
        return bool(self.counts)
