"""Monolithic reference runner (iac_core.monolithic).

Truths: energy conservation of two masses on a linear spring in vacuum with uniform gravity (a test-local
CableModel through the runner's cable hook; closed-form invariant E = T + V_grav + V_spring), and agreement with
the independent fixed-step RK4 of iac_core.dynamics for piecewise-constant (step) commands.
"""
import math

import numpy as np
import pytest

from iac_core.atmosphere import ConstantAtmosphere
from iac_core.cable.base import CableModel, CableOutputs, CableParams, EndForces
from iac_core.dynamics import step
from iac_core.earth import dcm_ned_from_ecef, ecef_from_geodetic
from iac_core.environment import Environment
from iac_core.errors import CommandError, ConfigError
from iac_core.gravity import CentralGravity
from iac_core.monolithic import MonolithicRunner
from iac_core.vehicles import AircraftCommand, GliderCommand, load_vehicle

VACUUM = ConstantAtmosphere(density_kgpm3=0.0, temperature_K=216.65, pressure_Pa=0.0)
AIR12 = ConstantAtmosphere(density_kgpm3=0.311938, temperature_K=216.65, pressure_Pa=19399.4)
# DOP853 at rtol 1e-11: the invariant drifts by ~1e-11 of the total; 1e-8 relative to the spring energy scale
ENERGY_TOL = 1e-8
# RK4 at dt = 0.02 s: local error ~ (dt/T)^5 of the motion; measured ~1e-7 m over 20 s; 1e-4 m leaves room for
# the kinks of the bilinear aero tables (RK4 drops to 2nd order locally across a node)
RK4_AGREEMENT_M = 1e-4


class LinearSpring(CableModel):
    """Massless linear spring between the aircraft CG and the device (test double for the cable contract)."""
    name = 'spring'

    def __init__(self, k_Npm, rest_length_m):
        super().__init__(CableParams())
        self.k, self.l0 = k_Npm, rest_length_m

    @property
    def state_size(self):
        return 0

    def initialize(self, ends, env=None, mode='straight'):
        pass

    def get_state(self):
        return np.zeros(0)

    def set_state(self, y):
        pass

    def interpolation_points_ecef(self, ends=None):
        return np.stack((ends.aircraft.r_ecef_m, ends.device.r_ecef_m))

    def _force_on_device(self, ends):
        d = ends.device.r_ecef_m - ends.aircraft.r_ecef_m
        ln = np.linalg.norm(d)
        return -self.k * (ln - self.l0) * d / ln, 0.5 * self.k * (ln - self.l0) ** 2

    def derivative(self, t, y, ends, env):
        self.last_ends = ends
        f, _ = self._force_on_device(ends)
        return np.zeros(0), EndForces(-f, np.zeros(3), f)

    def step(self, t, dt, ends, env):  # pragma: no cover - not used by the monolithic runner
        raise NotImplementedError

    def outputs(self, ends):
        f, e = self._force_on_device(ends)
        n = float(np.linalg.norm(f))
        return CableOutputs(self.interpolation_points_ecef(ends), n, n, e, 0.0, np.zeros(0), 0.0, 0.0, 0.0, 0.0)


def test_spring_hook_conserves_energy():
    """AC (200 t, throttle 0) and CD (135 kg) on a spring, vacuum, flat Earth: T + m g h + k dl^2 / 2 is constant."""
    lat0, lon0 = math.radians(45.0), math.radians(10.0)
    env = Environment.flat_earth(lat0, lon0, 12000.0, VACUUM)
    ac, cd = load_vehicle('ac'), load_vehicle('cd')
    c = dcm_ned_from_ecef(lat0, lon0)
    r_ac = ecef_from_geodetic(lat0, lon0, 12000.0)
    r_cd = r_ac + c.T @ np.array([-300.0, 20.0, 40.0])
    v_ac = c.T @ np.array([100.0, 0.0, 0.0])
    v_cd = c.T @ np.array([95.0, 3.0, -2.0])
    spring = LinearSpring(2e4, 290.0)
    runner = MonolithicRunner(env, {'ac': (ac, np.r_[r_ac, v_ac], [(0.0, AircraftCommand(0.0))]),
                                    'cd': (cd, np.r_[r_cd, v_cd], [(0.0, GliderCommand())])},
                              cable=spring, rtol=1e-11)
    res = runner.run(20.0, 1.0)
    g = env.sample(r_ac).gravity_ecef_mps2[0]

    def energy(k):
        e = 0.0
        for name, veh in (('ac', ac), ('cd', cd)):
            x = res.states[name][k]
            e += 0.5 * veh.mass_kg * x[3:] @ x[3:] - veh.mass_kg * g @ (x[:3] - r_ac)   # heights from r_ac
        return e + res.cable_outputs['strain_energy_J'][k]

    e0 = energy(0)
    scale = res.cable_outputs['strain_energy_J'].max() + 0.5 * ac.mass_kg * 100.0 ** 2
    assert scale > 1e5          # the spring actually oscillates
    for k in range(len(res.times_s)):
        assert abs(energy(k) - e0) < ENERGY_TOL * scale
    # momentum: the spring is internal, so total momentum changes only by gravity
    p0 = ac.mass_kg * v_ac + cd.mass_kg * v_cd
    p = ac.mass_kg * res.states['ac'][-1, 3:] + cd.mass_kg * res.states['cd'][-1, 3:]
    np.testing.assert_allclose(p, p0 + (ac.mass_kg + cd.mass_kg) * g * 20.0, atol=1e-6 * np.linalg.norm(p0))
    # the output forces are reported and equal/opposite
    np.testing.assert_allclose(res.cable_outputs['force_on_aircraft_ecef_N'],
                               -res.cable_outputs['force_on_device_ecef_N'])
    assert np.allclose(res.outputs['cd']['f_ext_ecef_N'], res.cable_outputs['force_on_device_ecef_N'])


def test_step_commands_match_fixed_step_rk4():
    """LV and CD with alpha/bank steps at 10 s (paper's step excitations) vs dynamics.step at dt = 0.02 s."""
    env = Environment(CentralGravity(), AIR12)
    lv, cd = load_vehicle('lv'), load_vehicle('cd')
    lat, lon = math.radians(45.0), math.radians(10.0)
    c = dcm_ned_from_ecef(lat, lon)
    x_lv = np.r_[ecef_from_geodetic(lat, lon, 14000.0), c.T @ np.array([250.0, 0.0, 30.0])]
    x_cd = np.r_[ecef_from_geodetic(lat, lon, 12000.0), c.T @ np.array([260.0, 0.0, 0.0])]
    s_lv = [(0.0, GliderCommand(math.radians(18.0))), (10.0, GliderCommand(math.radians(12.0), math.radians(20.0)))]
    s_cd = [(0.0, GliderCommand(math.radians(2.0))), (10.0, GliderCommand(math.radians(6.0), math.radians(-30.0)))]
    runner = MonolithicRunner(env, {'lv': (lv, x_lv, s_lv), 'cd': (cd, x_cd, s_cd)}, rtol=1e-11)
    res = runner.run(20.0, 5.0)
    assert np.allclose(res.times_s, [0, 5, 10, 15, 20])
    for name, veh, x0, sched in (('lv', lv, x_lv, s_lv), ('cd', cd, x_cd, s_cd)):
        x = x0.copy()
        dt = 0.02
        for n in range(1000):
            t = n * dt
            cmd = sched[1][1] if t >= 10.0 - 1e-9 else sched[0][1]
            x = step(t, dt, x, veh, cmd, env)
        assert np.linalg.norm(x[:3] - res.states[name][-1, :3]) < RK4_AGREEMENT_M
    # the step is visible in the outputs: alpha jumps at t = 10 s
    assert res.outputs['cd']['alpha_rad'][1] == pytest.approx(math.radians(2.0))
    assert res.outputs['cd']['alpha_rad'][2] == pytest.approx(math.radians(6.0))
    assert res.outputs['lv']['mu_rad'][3] == pytest.approx(math.radians(20.0))


def test_callable_schedule_and_bad_input():
    env = Environment(CentralGravity(), AIR12)
    cd = load_vehicle('cd')
    lat, lon = math.radians(45.0), math.radians(10.0)
    x0 = np.r_[ecef_from_geodetic(lat, lon, 12000.0), dcm_ned_from_ecef(lat, lon).T @ np.array([260.0, 0.0, 0.0])]
    runner = MonolithicRunner(env, {'cd': (cd, x0, lambda t: GliderCommand(0.02 + 0.001 * t))})
    res = runner.run(2.0, 1.0)
    assert res.outputs['cd']['alpha_rad'][-1] == pytest.approx(0.022)
    with pytest.raises(CommandError, match='alpha_rad'):
        MonolithicRunner(env, {'cd': (cd, x0, [(0.0, GliderCommand(float('nan')))])})
    with pytest.raises(ConfigError, match='x0'):
        MonolithicRunner(env, {'cd': (cd, x0[:5], [(0.0, GliderCommand())])})
    with pytest.raises(ConfigError, match='start at t <= 0'):
        MonolithicRunner(env, {'cd': (cd, x0, [(1.0, GliderCommand())])})
    with pytest.raises(ConfigError, match='cable_link'):
        MonolithicRunner(env, {'cd': (cd, x0, [(0.0, GliderCommand())])}, cable=LinearSpring(1.0, 1.0))


@pytest.mark.subprocess
def test_make_sim_demo(tmp_path):
    """`make sim` demo: runs, writes summary.json; the trim holds at t = 0 (dV/dt = 0 means the initial and
    next-second speeds differ by << 1 m/s) and the aircraft descends (gamma0 = -2 deg)."""
    import json
    import subprocess
    import sys
    script = __file__.rsplit('/tests/', 1)[0] + '/scripts/demo_core.py'
    proc = subprocess.run([sys.executable, script, '--out', str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert 'altitude_m' in proc.stdout and 'throttle' in proc.stdout
    s = json.loads((tmp_path / 'summary.json').read_text())
    assert s['initial']['altitude_m'] == pytest.approx(12000.0, abs=1e-3)
    assert s['initial']['speed_mps'] == pytest.approx(260.0, abs=1e-6)
    assert s['initial']['gamma_deg'] == pytest.approx(-2.0, abs=1e-6)
    assert 10000.0 < s['final']['altitude_m'] < 12000.0 - 100 * 260.0 * math.sin(math.radians(1.0))
    assert 0.0 < s['trim']['throttle'] < 1.0
    traj = np.loadtxt(tmp_path / 'trajectory.csv', delimiter=',', skiprows=1)
    assert abs(traj[1, 4] - traj[0, 4]) < 0.05        # trimmed: speed change over the first second is tiny


def test_cable_ends_carry_aircraft_attitude_and_rate():
    """The AircraftEnd handed to the cable has the AC's dcm_body_from_ecef and omega_body (transport rate) exactly
    as dynamics.vehicle_outputs reports them (second computation path), on the rotating Earth."""
    from iac_core.dynamics import vehicle_outputs
    env = Environment(CentralGravity(), AIR12)
    ac, cd = load_vehicle('ac'), load_vehicle('cd')
    lat, lon = math.radians(45.0), math.radians(10.0)
    c = dcm_ned_from_ecef(lat, lon)
    r_ac = ecef_from_geodetic(lat, lon, 12000.0)
    x_ac = np.r_[r_ac, c.T @ np.array([200.0, 150.0, 5.0])]
    x_cd = np.r_[r_ac + c.T @ np.array([-250.0, -150.0, 40.0]), x_ac[3:]]
    cmd = AircraftCommand(0.5, 1.0, math.radians(37.0), math.radians(2.0))
    spring = LinearSpring(1e3, 250.0)
    runner = MonolithicRunner(env, {'ac': (ac, x_ac, [(0.0, cmd)]), 'cd': (cd, x_cd, [(0.0, GliderCommand())])},
                              cable=spring)
    dy = runner._rhs(0.0, runner.y0, runner.commands(0.0))
    o = vehicle_outputs(0.0, x_ac, ac, cmd, env)
    np.testing.assert_allclose(spring.last_ends.aircraft.dcm_body_from_ecef, o.dcm_body_from_ecef, atol=1e-14)
    np.testing.assert_allclose(spring.last_ends.aircraft.omega_body_radps, o.omega_body_radps, atol=1e-18)
    assert np.linalg.norm(o.omega_body_radps) > 1e-5          # transport rate ~ V / R is really there
    # the spring force reaches both vehicles: AC acceleration differs from the cable-free one by F / m
    f_dev, _ = spring._force_on_device(spring.last_ends)
    np.testing.assert_allclose(dy[3:6], o.accel_ecef_mps2 - f_dev / ac.mass_kg, rtol=0, atol=1e-12)


class InertialSpring(LinearSpring):
    """The spring plus an inertial end load on the aircraft, -m_c a_AC (a cable mass carried by the aircraft's
    acceleration, like the modal beam's frame inertia): its force depends on the end acceleration the runner gives."""

    def __init__(self, k_Npm, rest_length_m, m_c_kg):
        super().__init__(k_Npm, rest_length_m)
        self.m_c = m_c_kg
        self.seen = []

    def derivative(self, t, y, ends, env):
        self.last_ends = ends
        self.seen.append(np.array(ends.aircraft.a_ecef_mps2))
        f, _ = self._force_on_device(ends)
        return np.zeros(0), EndForces(-f - self.m_c * ends.aircraft.a_ecef_mps2, np.zeros(3), f)


# one fixed-point pass: the cable sees a1 = a_own + F(a_own)/m; the final a2 = a_own + F(a1)/m differs from a1 by
# exactly (m_c/m) |a1 - a_own| for this affine load (the error the pass leaves); 1 % for the rounding
FIXED_POINT_MARGIN = 1.01


def test_cable_ends_carry_the_total_accelerations():
    """The ends handed to the cable carry each vehicle's total acceleration, the cable's force included (what a
    distributed run's vehicle states carry), solved by one fixed-point pass for a model that reads them; a model
    that does not (LinearSpring) is evaluated once. Before: the acceleration without the cable force."""
    env = Environment(CentralGravity(), AIR12)
    ac, cd = load_vehicle('ac'), load_vehicle('cd')
    lat, lon = math.radians(45.0), math.radians(10.0)
    c = dcm_ned_from_ecef(lat, lon)
    r_ac = ecef_from_geodetic(lat, lon, 12000.0)
    x_ac = np.r_[r_ac, c.T @ np.array([260.0, 0.0, 0.0])]
    x_cd = np.r_[r_ac + c.T @ np.array([-300.5, 0.0, 20.0]), x_ac[3:]]
    vehicles = {'ac': (ac, x_ac, [(0.0, AircraftCommand(0.5, 1.0, 0.0, math.radians(90.0)))]),
                'cd': (cd, x_cd, [(0.0, GliderCommand())])}
    cab = InertialSpring(1e4, 300.0, 500.0)
    runner = MonolithicRunner(env, vehicles, cable=cab)
    assert runner.reads_end_accelerations
    cab.seen.clear()
    dy = runner._rhs(0.0, runner.y0, runner.commands(0.0))
    assert len(cab.seen) == 2                      # one fixed-point pass
    a_total, a_own, a_seen = dy[3:6], cab.seen[0], cab.seen[-1]
    pull = np.linalg.norm(a_seen - a_own)
    assert pull > 1e-3                                # the spring's pull and the inertial load are really there
    assert np.linalg.norm(a_seen - a_total) <= FIXED_POINT_MARGIN * (cab.m_c / ac.mass_kg) * pull
    plain = MonolithicRunner(env, vehicles, cable=LinearSpring(1e4, 300.0))
    assert not plain.reads_end_accelerations
