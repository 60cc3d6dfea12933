"""The one model assembly (iac_core.assembly): initial states, the cable equilibrium and the CD placement, the
command rule (CommandProcessor) and the vehicle data's command limits.

Truths: iac_core.earth's inverse conversions for the initial states; the statics' chord and stretch for the CD
placement; the vehicle data files' limits and rate limits.
"""
import math

import numpy as np
import pytest

from iac_core.assembly import assemble, initial_state, vehicle_accel
from iac_core.dynamics import vehicle_outputs
from iac_core.earth import dcm_ned_from_ecef, flight_path_angles, geodetic_from_ecef
from iac_core.errors import ConfigError, ScenarioError
from iac_scenario.loader import load_scenario

# geodetic_from_ecef iterates to < 1e-12 rad (iac_core.earth docstring): 1e-9 leaves room for the ECEF round-off
ANGLE_TOL_RAD = 1e-9
ALT_TOL_M = 1e-6          # 1e-12 rad ~ 6e-6 m at the Earth's radius: the altitude is good to ~1e-6 m
SPEED_TOL_MPS = 1e-9
# Trim tolerance: the YAML rounds the trimmed pitch/throttle to 4 decimals (1e-4 deg, 1e-4 throttle), which leaves
# an initial acceleration of order 1e-3..1e-2 m/s^2; 0.05 m/s^2 = 0.5% of g separates "trimmed" from "not".
TRIM_TOL_MPS2 = 0.05
# The CD starts in force balance on the modal beam's own equilibrium: measured 1.9e-3 N (study 1) / 5e-4 N
# (study 2), the Newton tolerance (1e-9 m) and the CD's ECEF position resolution (~1e-9 m) times the joint's
# 3.4e5 N/m; before the beam solved its own equilibrium (CD on the statics chord) 630 N.
CD_BALANCE_TOL_N = 0.01
# ... and within the joint's stretch T/k (9 mm) and the bending's foreshortening of the chord point L (1 + T/EA)
CHORD_POINT_TOL_M = 0.02


@pytest.fixture(scope='module')
def s2():
    return assemble(load_scenario('study2_formation', ['cable.model=rigid']))


def test_initial_state_from_geodetic_matches_the_inverse_conversions():
    sc = load_scenario('study2_formation')
    init = sc.vehicle('lv').initial
    x = initial_state(init)
    lat, lon, alt = geodetic_from_ecef(x[:3])
    assert abs(lat - math.radians(init.lat_deg)) < ANGLE_TOL_RAD
    assert abs(lon - math.radians(init.lon_deg)) < ANGLE_TOL_RAD
    assert abs(alt - init.alt_m) < ALT_TOL_M
    gamma, chi = flight_path_angles(dcm_ned_from_ecef(lat, lon) @ x[3:])
    assert abs(np.linalg.norm(x[3:]) - init.speed_mps) < SPEED_TOL_MPS
    assert abs(gamma - math.radians(init.gamma_deg)) < ANGLE_TOL_RAD
    assert abs(chi - math.radians(init.chi_deg)) < ANGLE_TOL_RAD


@pytest.mark.parametrize('name', ['study1_ac_cd', 'study2_formation'])
def test_scenarios_start_trimmed_on_the_cable_equilibrium(name):
    """The AC starts trimmed (cable force included); the CD starts where the modal beam's own static equilibrium
    holds it (ModalBeamCable.initialize returns it): its own forces and the cable's balance, near the chord point
    L (1 + T/EA) from the attachment, behind and below the AC."""
    b = assemble(load_scenario(name))
    ac = b.vehicles['ac']
    o = vehicle_outputs(0.0, ac.x0, ac.model, ac.command_processor(b.dt_ns).prev, b.environment,
                        b.initial_forces['ac'])
    assert np.linalg.norm(o.accel_ecef_mps2) < TRIM_TOL_MPS2
    cd = b.vehicles['cd']
    a_own = vehicle_accel(cd.model, cd.x0, cd.command_processor(b.dt_ns).prev, b.environment)
    imbalance = cd.model.mass_kg * (a_own - b.ends0.device.a_ecef_mps2) + b.initial_forces['cd']
    assert np.linalg.norm(imbalance) < CD_BALANCE_TOL_N
    eq = b.equilibrium
    L = b.cable_params.length_m
    d = np.linalg.norm(b.vehicles['cd'].x0[:3] - ac.x0[:3])
    stretch = L * 0.5 * (eq.tension_aircraft_N + eq.tension_device_N) / b.cable_params.ea_N
    assert abs(d - (L + stretch)) < CHORD_POINT_TOL_M
    lat, lon, alt = geodetic_from_ecef(b.vehicles['cd'].x0[:3])
    c = dcm_ned_from_ecef(*geodetic_from_ecef(ac.x0[:3])[:2])
    rel = c @ (b.vehicles['cd'].x0[:3] - ac.x0[:3])
    v_ned = c @ ac.x0[3:]
    assert rel[:2] @ v_ned[:2] < 0 and rel[2] > 0          # behind and below
    assert abs(math.atan2(rel[2], np.hypot(*rel[:2])) - eq.chord_angle_rad) < 0.02 + abs(o.gamma_rad)


def test_command_processor_rejects_saturates_and_rate_limits(s2):
    """NaN -> rejected, last valid holds; beyond the limits -> saturated and flagged; steps -> rate limited
    (limits and rates from iac_core/vehicles/data/ac.yaml)."""
    ac = s2.vehicles['ac']
    cp = ac.command_processor(s2.dt_ns)
    rate = ac.model.rate_limits['theta_rad'] * s2.dt_s
    th0 = cp.prev.theta_rad
    r = cp.next(0, 0, {'theta_rad': th0 + 1.0}, 'test')
    assert r.command.theta_rad == pytest.approx(th0 + rate, abs=1e-15) and 'theta_rad' in r.rate_limited
    r = cp.next(1, s2.dt_ns, {'throttle': float('nan')}, 'test')
    assert 'rejected' in r.rejected and r.command.throttle == cp.spec.command['throttle']
    lo, hi = ac.model.limits['theta_rad']
    for k in range(2, 2 + int((hi - lo) / rate) + 10):      # long enough for the rate limit to reach hi
        r = cp.next(k, k * s2.dt_ns, {'theta_rad': hi + 1.0}, 'test')
    assert r.command.theta_rad == hi and 'theta_rad' in r.saturated
    with pytest.raises(Exception, match='consecutive'):
        cp.next(1000, 0)


def test_schedule_limits_are_checked_against_the_vehicle_data():
    with pytest.raises(ScenarioError, match=r'vehicles\.cd\.schedule\[0\]\.alpha_deg: 30 is outside the cd limits'):
        assemble(load_scenario('study1_ac_cd', ['vehicles.cd.schedule.0.alpha_deg=30']))
    assert isinstance(ScenarioError('x'), ConfigError)
