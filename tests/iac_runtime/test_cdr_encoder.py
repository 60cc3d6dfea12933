"""iac_runtime.cdr.encoder / fields_encoder: the generated CDR encoders the runtime publishes and records with.

Truth: rclpy's own ``serialize_message`` (the rosidl C type support, an independent implementation of the CDR
layout) made canonical by ``iac_runtime.cdr.canonical`` (zero padding, length a multiple of 4: what the recorder writes
and what a DDS reader in another process receives, tests/iac_runtime/test_lockstep.py). No tolerance: the bytes
must be equal.

* every message type of the runs (iac_interfaces, rosgraph_msgs/Clock, std_msgs/Header, visualization_msgs/
  MarkerArray, diagnostic_msgs/DiagnosticArray) with random values -- random string lengths and sequence counts,
  so every alignment case occurs -- from the message object and from its field dict;
* the field dicts the node cores really publish (study 2, both cable models), as ``conversions.fill`` would build
  the message;
* the markers the recorder writes;
* the message convention of the environment's gradients (EnvSample.msg): the single-point requesters get them.
"""
import array
import importlib
import random
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from iac_runtime import wire as C
from iac_runtime.cdr import CanonicalBytes, canonical, encoder, fields_encoder
from iac_analysis.typestore import interface_msg_dir

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_cdr_decoder import fill as random_message  # noqa: E402

TYPES = sorted(p.stem for p in interface_msg_dir().glob('*.msg'))
N_SAMPLES = 20


def _cls(name):
    if name == 'Clock':
        from rosgraph_msgs.msg import Clock
        return Clock
    if name == 'Header':
        from std_msgs.msg import Header
        return Header
    return getattr(importlib.import_module('iac_interfaces.msg'), name)


def _ref(msg):
    return canonical(serialize_message(msg), type(msg))


def as_fields(msg, arrays='numpy'):
    """The field dict of a message; numeric arrays as numpy arrays, lists or as they are (array.array)."""
    out = {}
    for f in msg.get_fields_and_field_types():
        v = getattr(msg, f)
        if hasattr(v, 'get_fields_and_field_types'):
            v = as_fields(v, arrays)
        elif isinstance(v, list) and v and hasattr(v[0], 'get_fields_and_field_types'):
            v = [as_fields(e, arrays) for e in v]
        elif isinstance(v, (array.array, np.ndarray)) and arrays != 'as_is':
            v = np.asarray(v) if arrays == 'numpy' else list(v)
        out[f] = v
    return out


@pytest.mark.parametrize('name', TYPES + ['Clock', 'Header'])
def test_encoders_equal_canonical_rclpy_serialization(name):
    cls = _cls(name)
    rng = random.Random(name)
    enc, fenc = encoder(cls), fields_encoder(cls)
    for i in range(N_SAMPLES):
        msg = random_message(cls, rng)
        ref = _ref(msg)
        got = enc(msg)
        assert type(got) is CanonicalBytes and got == ref and len(got) % 4 == 0
        assert canonical(got, cls) is got                      # recognised as canonical: no second walk
        assert fenc(as_fields(msg, ('numpy', 'list', 'as_is')[i % 3])) == ref
    assert fenc({}) == _ref(cls())                             # missing fields: the message's defaults


def test_generated_encoders_cover_every_type_of_the_run():
    """Generated (not the rclpy fallback) for every per-step type; the fallback still gives the same bytes."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from iac_runtime import cdr
    for name in TYPES + ['Clock', 'Header']:
        assert _cls(name) not in cdr._FALLBACK, name
    arr = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name='ac', message='x' * 7,
                                                   hardware_id='ac', values=[KeyValue(key='step', value='3')])])
    arr.header.frame_id = 'ab'
    assert encoder(DiagnosticArray)(arr) == _ref(arr)
    assert fields_encoder(DiagnosticArray)({'header': {'frame_id': 'ab'}}) == _ref(DiagnosticArray(
        header=arr.header))


def test_fields_encoder_errors_name_the_field():
    from iac_interfaces.msg import EnvSample, InterfaceForce, VehicleState
    with pytest.raises(KeyError, match=r"VehicleState: unknown field\(s\) \['mas'\]"):
        fields_encoder(VehicleState)({'mas': 1.0})
    with pytest.raises(KeyError, match=r"header\.stamp: unknown field\(s\) \['nsec'\]"):
        fields_encoder(VehicleState)({'header': {'stamp': {'nsec': 1}}})
    with pytest.raises(ValueError, match='stiffness_device: expected 9 values, got 8'):
        fields_encoder(InterfaceForce)({'stiffness_device': np.zeros(8)})
    with pytest.raises(ValueError, match='points_ecef: a sequence field needs a 1-D array'):
        fields_encoder(EnvSample)({'points_ecef': np.zeros((2, 3))})


# ------------------------------------------------------------------------------------------- the cores' fields
@pytest.fixture(scope='module', params=['modal_beam', 'rigid'])
def core_fields(request):
    """Every field dict the node cores publish in the first two steps of study 2 (ROS-free data flow)."""
    from lockstep_emulation import configs_of

    from iac_core.assembly import assemble
    from iac_interfaces.msg import EnvSample, InterfaceForce, VehicleState
    from iac_runtime.cdr import decoder
    from iac_runtime.participants.cable import CableCore
    from iac_runtime.participants.config import CableConfig, EnvConfig, SensorConfig, VehicleConfig
    from iac_runtime.participants.env import EnvCore
    from iac_runtime.participants.sensor import DistanceSensorCore
    from iac_runtime.participants.vehicle import VehicleCore
    sc, cfgs = configs_of('study2_formation', [f'cable.model={request.param}'])
    b = assemble(sc)
    veh = {c.name: VehicleCore(c) for c in cfgs if isinstance(c, VehicleConfig)}
    env = EnvCore.from_config(next(c for c in cfgs if isinstance(c, EnvConfig)))
    cab = CableCore(next(c for c in cfgs if isinstance(c, CableConfig)))
    sensor = DistanceSensorCore.from_config(next(c for c in cfgs if isinstance(c, SensorConfig)))
    out = []

    def emit(typ, f):
        out.append((typ, f))
        return decoder(typ)(fields_encoder(typ)(f))
    from iac_interfaces.msg import CableState, EnvRequest, RelativeDistance, VehicleCommand
    for k in range(2):
        t = k * b.dt_ns
        states = {v: emit(VehicleState, c.tick(k, t)) for v, c in veh.items()}
        req = emit(EnvRequest, cab.tick(k, t))
        pts = {v: (s.position_ecef.x, s.position_ecef.y, s.position_ecef.z) for v, s in states.items()}
        pts['cable'] = req.points_ecef
        es = emit(EnvSample, env.serve(k, t, pts))
        ff, sf = cab.step(k, t, states['ac'], states['cd'], es)
        force = emit(InterfaceForce, ff)
        emit(CableState, sf)
        emit(RelativeDistance, sensor.measure(k, t, states['lv'], states['cd']))
        emit(VehicleCommand, C.command_fields('ac', k, t, {'theta_rad': 0.01, 'throttle': 0.5}, 'test'))
        for v, c in veh.items():
            c.step(k, t, es, force if c.needs_force else None)
    return b, out


def test_core_fields_encode_like_fill_and_serialize(core_fields):
    _, out = core_fields
    assert len({typ for typ, _ in out}) == 7
    for typ, f in out:
        assert fields_encoder(typ)(f) == _ref(C.fill(typ(), f)), typ.__name__


def test_env_sample_carries_gradients_for_the_single_point_requesters_only(core_fields):
    """EnvSample.msg: gradients for the vehicles (one point each), none for the cable's points; the vehicles'
    gradients are those of the full environment at their point."""
    from iac_interfaces.msg import EnvSample
    from iac_runtime.cdr import decoder
    b, out = core_fields
    f = [f for typ, f in out if typ is EnvSample][-1]
    msg = decoder(EnvSample)(fields_encoder(EnvSample)(f))
    assert list(msg.requesters) == ['lv', 'ac', 'cd', 'cable'] and list(msg.point_count)[:3] == [1, 1, 1]
    assert C.env_gradient_points(msg.point_count) == [0, 1, 2]
    assert len(msg.d_density_dalt) == 3 and len(msg.gravity_gradient_ecef) == 27 and len(msg.lat) > 3
    _, g_cable = C.env_from_msg(msg, 'cable')
    assert g_cable is None
    pts = np.asarray(msg.points_ecef).reshape(-1, 3)
    _, full = b.environment.sample_with_gradients(pts)
    for i, v in enumerate(('lv', 'ac', 'cd')):
        smp, g = C.env_from_msg(msg, v)
        assert np.array_equal(g.gravity_gradient_ecef_ps2[0], full.gravity_gradient_ecef_ps2[i])
        assert g.d_density_d_alt_kgpm4[0] == full.d_density_d_alt_kgpm4[i]
        lin = C.linearized_env_from_msg(msg, v, b.environment.omega_ecef_radps)
        assert lin.sample(pts[i]).density_kgpm3[0] == smp.density_kgpm3[0]
    with pytest.raises(Exception, match="'cable' has 21 points and no gradients"):
        C.linearized_env_from_msg(msg, 'cable', b.environment.omega_ecef_radps)


def test_env_gradient_points_convention():
    assert C.env_gradient_points([1, 1, 1, 21]) == [0, 1, 2]
    assert C.env_gradient_points([1, 21, 1]) == [0, 22]
    assert C.env_gradient_points([]) == []


def test_marker_bytes_equal_the_rclpy_marker_array():
    from visualization_msgs.msg import MarkerArray
    from iac_runtime import markers as MK
    rng = np.random.default_rng(3)
    r0 = np.array([4.2e6, 7.0e5, 4.7e6])
    ltp = MK.LocalTangentPlane.at(r0)
    veh = [MK.VehicleMarkerInput(n, t, r0 + rng.normal(size=3) * 500.0, rng.normal(size=3) * 100.0)
           for n, t in (('lv', 'lv'), ('ac', 'ac'), ('cd', 'cd'), ('p', 'prescribed'))]
    specs = MK.build_markers(ltp, veh, r0 + rng.normal(size=(21, 3)) * 300.0)
    for t_ns in (0, 12_340_000_000):
        ref = canonical(serialize_message(MK.to_marker_array(specs, t_ns)), MarkerArray)
        assert MK.marker_array_cdr(specs, t_ns) == ref


@pytest.mark.parametrize('participant', ['lv', 'a', 'ab', 'abc', 'recorder', 'ü' * 3])
def test_struct_built_control_messages_equal_rclpy(participant):
    """The ack, tick and /clock bytes the framework publishes (struct-built, no rosidl message)."""
    from iac_interfaces.msg import StepAck, StepTick
    from rosgraph_msgs.msg import Clock
    from iac_runtime.lockstep import _AckEncoder, clock_cdr, parse_ack, parse_tick, tick_cdr, time_msg
    for run_id in (0, 12345, 2**63 - 1):
        ack = _AckEncoder(participant, run_id)
        for k, t in ((0, 0), (7, 70_000_000_123), (2**40, 5)):
            assert ack(k, t) == _ref(StepAck(stamp=time_msg(t), step=k, participant=participant, run_id=run_id))
            assert parse_ack(ack(k, t)) == (k, participant, '', run_id)
            assert tick_cdr(k, t, 10, 2**41, run_id) == _ref(StepTick(stamp=time_msg(t), step=k, t_ns=t, dt_ns=10,
                                                                      last_step=2**41, run_id=run_id))
            assert parse_tick(tick_cdr(k, t, 10, 99, run_id)) == (k, t, 10, 99, run_id)
            assert clock_cdr(t) == _ref(Clock(clock=time_msg(t)))


@pytest.mark.parametrize('name', TYPES)
def test_canonical_fast_path_equals_zeroing_every_padding_byte(name):
    """canonical() recognises already-canonical input (one struct read of the cached layout) and otherwise zeroes
    the padding: the result equals the padding zeroed by a fresh walk of the layout, for clean, dirty, unpadded,
    over-long and memoryview input, with a cold and a warm layout cache."""
    import os

    from iac_runtime import cdr
    cls = _cls(name)
    rng = random.Random('canonical' + name)

    def by_walk(buf):
        w = cdr._Walker(buf, True)
        w.message(cls)
        out = bytearray(buf[:w.pos])
        for a, b in w.pads:
            out[a:b] = bytes(b - a)
        out[2:4] = b'\x00\x00'
        return bytes(out + bytes(-len(out) % 4))
    for _ in range(10):
        msg = random_message(cls, rng)
        raw = serialize_message(msg)
        w = cdr._Walker(raw, True)
        w.message(cls)
        dirty = bytearray(raw)
        for a, b in w.pads:
            dirty[a:b] = os.urandom(b - a)
        dirty[2:4] = b'\x01\x02'
        clean = bytes(encoder(cls)(msg))
        for x in (raw, bytes(dirty), clean, clean[:w.pos], clean + bytes(4), memoryview(bytes(dirty)),
                  bytes(dirty) + b'\x07' * 3):
            for _ in range(2):
                assert canonical(x, cls) == by_walk(bytes(x))


def test_env_from_msg_one_point_equals_the_message_slices(core_fields):
    """The one-point decode (the vehicles' per-step path) returns exactly the message's values at that point, as
    float64 arrays of length 1, from rclpy-decoded and from rosbags-decoded messages alike."""
    from iac_interfaces.msg import EnvSample
    from iac_runtime.cdr import decoder
    from iac_runtime.monolithic_bag import make_typestore
    _, out = core_fields
    data = fields_encoder(EnvSample)([f for typ, f in out if typ is EnvSample][-1])
    ts = make_typestore()
    per = {'lat_rad': 'lat', 'lon_rad': 'lon', 'alt_m': 'alt', 'temperature_K': 'temperature',
           'pressure_Pa': 'pressure', 'density_kgpm3': 'density', 'speed_of_sound_mps': 'speed_of_sound',
           'dynamic_viscosity_Pas': 'dynamic_viscosity', 'gravitation_ecef_mps2': 'gravitation_ecef',
           'gravity_ecef_mps2': 'gravity_ecef', 'wind_ecef_mps': 'wind_ecef', 'dcm_ned_from_ecef': 'dcm_ned_from_ecef'}
    grad = {'gravity_gradient_ecef_ps2': 'gravity_gradient_ecef', 'gravitation_gradient_ecef_ps2':
            'gravity_gradient_ecef', 'd_temperature_d_alt_Kpm': 'd_temperature_dalt',
            'd_pressure_d_alt_Papm': 'd_pressure_dalt', 'd_density_d_alt_kgpm4': 'd_density_dalt',
            'd_speed_of_sound_d_alt_ps': 'd_speed_of_sound_dalt',
            'd_dynamic_viscosity_d_alt_Paspm': 'd_dynamic_viscosity_dalt'}
    for msg in (decoder(EnvSample)(data), ts.deserialize_cdr(bytes(data), 'iac_interfaces/msg/EnvSample')):
        for i, v in enumerate(('lv', 'ac', 'cd')):
            smp, g = C.env_from_msg(msg, v)
            for obj, names, j in ((smp, per, i), (g, grad, i)):
                for f, m in names.items():
                    k = 9 if m in ('dcm_ned_from_ecef', 'gravity_gradient_ecef') else (3 if m.endswith('ecef') else 1)
                    got = getattr(obj, f)
                    assert got.dtype == np.float64 and got.shape[0] == 1, f
                    assert np.array_equal(got.reshape(-1), np.asarray(getattr(msg, m))[k * j:k * j + k]), f
