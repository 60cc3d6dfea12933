"""ROS-free pieces of the distributed runtime: msg <-> iac_core conversions (iac_runtime.wire) and the
participants' cores exchanging them (the ROS-free emulation of a lock-step run).

Truths: exact round trips (CDR serialization of float64 is lossless, so every value must come back bit-identical);
the full Environment for the linearized one at its reference point; r0 + v0 t for the prescribed vehicle.
"""
import math

import numpy as np
import pytest

from iac_analysis.typestore import make_typestore
from iac_core.assembly import assemble, initial_state
from iac_core.coupling import ImpedanceForce
from iac_core.dynamics import vehicle_outputs
from iac_runtime import wire as C
from iac_scenario.loader import load_scenario

TS = make_typestore()


def roundtrip(typ, fields):
    """fields -> rosbags message -> CDR bytes -> message (what a subscriber gets)."""
    typename = f'iac_interfaces/msg/{typ}'
    raw = TS.serialize_cdr(C.to_rosbags(TS, typename, fields), typename)
    return TS.deserialize_cdr(raw, typename), bytes(raw)


@pytest.fixture(scope='module')
def s2():
    return assemble(load_scenario('study2_formation', ['cable.model=rigid']))


def test_vehicle_state_roundtrip_is_bit_exact(s2):
    ac = s2.vehicles['ac']
    cmd = ac.command_processor(s2.dt_ns).prev
    o = vehicle_outputs(0.0, ac.x0, ac.model, cmd, s2.environment, s2.initial_forces['ac'])
    msg, _ = roundtrip('VehicleState', C.vehicle_state_fields('ac', 'ac', 3, 30_000_000, ac.x0, o, ac.model.mass_kg))
    view = C.StateView(msg)
    assert view.step == 3 and view.t_ns == 30_000_000 and view.name == 'ac'
    assert np.array_equal(view.x, ac.x0)
    assert np.array_equal(view.a_ecef_mps2, o.accel_ecef_mps2)
    assert np.array_equal(view.dcm_body_from_ecef, o.dcm_body_from_ecef)
    assert np.array_equal(view.omega_body_radps, o.omega_body_radps)
    assert msg.has_body_attitude and msg.mach == o.mach and msg.cl == o.CL and msg.alt == o.alt_geodetic_m


def test_command_mask_roundtrip_keeps_non_finite_values_for_the_vehicle_to_reject():
    f = C.command_fields('ac', 7, 70_000_000, {'theta_rad': 0.1, 'throttle': float('nan')}, 'pilot')
    msg, _ = roundtrip('VehicleCommand', f)
    assert msg.mask == C.COMMAND_BITS['theta_rad'][0] | C.COMMAND_BITS['throttle'][0]
    got = C.command_from_msg(msg)
    assert set(got) == {'theta_rad', 'throttle'} and got['theta_rad'] == 0.1 and math.isnan(got['throttle'])
    with pytest.raises(KeyError):
        C.command_fields('ac', 0, 0, {'elevator': 1.0})


def test_env_sample_batch_roundtrip_and_linearized_environment(s2):
    env = s2.environment
    pts = {'lv': s2.vehicles['lv'].x0[:3], 'ac': s2.vehicles['ac'].x0[:3],
           'cable': np.asarray(s2.cable.interpolation_points_ecef(s2.ends0))}
    allp = np.vstack([np.atleast_2d(p) for p in pts.values()])
    smp, grads = env.sample_with_gradients(allp)
    fields = C.env_sample_fields(5, 50_000_000, list(pts), [1, 1, len(pts['cable'])], allp, smp, grads)
    msg, _ = roundtrip('EnvSample', fields)
    cab, _ = C.env_from_msg(msg, 'cable')
    ref = env.sample(pts['cable'])
    for f in ('lat_rad', 'alt_m', 'density_kgpm3', 'gravity_ecef_mps2', 'dcm_ned_from_ecef', 'wind_ecef_mps'):
        assert np.array_equal(getattr(cab, f), getattr(ref, f)), f
    lin = C.linearized_env_from_msg(msg, 'ac', env.omega_ecef_radps)
    at_ref, full = lin.sample(pts['ac']), env.sample(pts['ac'])
    for f in ('density_kgpm3', 'speed_of_sound_mps', 'gravity_ecef_mps2', 'alt_m'):
        assert np.array_equal(getattr(at_ref, f), getattr(full, f)), f
    with pytest.raises(KeyError, match='no points for'):
        C.env_from_msg(msg, 'cd')


def test_impedance_roundtrip_reproduces_the_force_model():
    rng = np.random.default_rng(1)
    k, c = -rng.random((3, 3)) * 1e5, -rng.random((3, 3)) * 1e3
    r0, v0, a0 = rng.random(3) * 1e6, rng.random(3) * 100, rng.random(3)
    imp = ImpedanceForce(rng.random(3) * 1e3, k, c, r0, v0, a0, rng.random(3))

    class Res:
        force_on_aircraft_ecef_N = rng.random(3)
        moment_on_aircraft_ecef_Nm = rng.random(3)
        force_on_device_ecef_N = imp.f0_ecef_N
        force_rate_aircraft_ecef_Nps = rng.random(3)
        force_rate_device_ecef_Nps = imp.fdot_ecef_Nps
        stiffness_device_Npm = k
        damping_device_Nspm = c
    msg, _ = roundtrip('InterfaceForce', C.interface_force_fields(2, 20_000_000, 'cable', 'ac', 'cd', Res, r0, v0, a0))
    got = C.impedance_from_msg(msg)
    x = np.concatenate((r0 + 0.3, v0 - 0.2))
    assert np.array_equal(got(0.005, x), imp(0.005, x))
    ramp = C.aircraft_force_from_msg(msg)
    assert np.array_equal(ramp(0.01, x), Res.force_on_aircraft_ecef_N + Res.force_rate_aircraft_ecef_Nps * 0.01)


def test_cores_are_deterministic_and_the_lockstep_flow_closes():
    """Two ROS-free emulations of the lock-step data flow (the participants' cores exchanging CDR bytes) give
    bit-identical payloads."""
    from lockstep_emulation import emulate
    a = emulate('study2_formation', 5, ['cable.model=rigid'])
    b = emulate('study2_formation', 5, ['cable.model=rigid'])
    assert a.keys() == b.keys() and all(a[t] == b[t] for t in a)
    assert len(a['/lv/state']) == 6 and len(a['/cable/force']) == 6 and len(a['/sensors/lv_cd_distance']) == 6


def test_prescribed_vehicle_moves_at_constant_velocity(tmp_path):
    """Verification vehicle: r(t) = r0 + v0 t exactly in ECEF (flat Earth scenario), published every step."""
    import yaml
    from lockstep_emulation import emulate
    raw = {'macro_step_s': 0.01, 'duration_s': 0.1,
           'environment': {'gravity': {'model': 'uniform'}, 'atmosphere': {'model': 'constant'},
                           'flat_earth': {'lat_deg': 45.0, 'lon_deg': 10.0, 'alt_m': 0.0}},
           'vehicles': {'p': {'type': 'prescribed', 'initial': {'lat_deg': 45.0, 'lon_deg': 10.0, 'alt_m': 1000.0,
                                                                'speed_mps': 100.0, 'gamma_deg': 10.0,
                                                                'chi_deg': 30.0}}}}
    f = tmp_path / 'p.yaml'
    f.write_text(yaml.safe_dump(raw))
    out = emulate(str(f))
    x0 = initial_state(load_scenario(str(f)).vehicle('p').initial)
    for k, b in enumerate(out['/p/state']):
        m = TS.deserialize_cdr(b, 'iac_interfaces/msg/VehicleState')
        v = C.StateView(m)
        assert np.array_equal(v.x[3:], x0[3:]) and np.allclose(v.x[:3], x0[:3] + x0[3:] * k * 0.01, rtol=0, atol=1e-9)
        assert m.vehicle_type == 'prescribed' and m.airspeed == pytest.approx(100.0, abs=1e-9)


