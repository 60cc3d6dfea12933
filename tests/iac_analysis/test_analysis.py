"""Analysis of recorded runs (iac_analysis, scripts/analyze_bag.py) on small bags written in a temp dir.

Truths used: closed-form damped linear oscillator responses (frequency omega_n, damping ratio zeta:
x = c + exp(-zeta omega_n t) (A cos omega_d t + B sin omega_d t), omega_d = omega_n sqrt(1 - zeta^2); e.g.
Thomson & Dahleh, Theory of Vibration with Applications, 5th ed., sec. 2.6); a synthetic bag whose kinematics
are closed-form (iac_analysis.synthetic: straight-line AC, LV-CD distance sqrt(d0^2 + u^2 (t - t_min)^2),
constant cable end forces so that the work in is -F . (r(t) - r(0)) exactly); the gradient of the potential
against iac_core's independently written central gravity (second formulation).
"""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from iac_core.errors import ConfigError
from iac_core.gravity import CentralGravity
from iac_core.constants import OMEGA_EARTH_RADPS
from iac_analysis import BagError, read_bag
from iac_analysis import metrics as M
from iac_analysis.bagio import interface_typestore, make_message
from iac_analysis.synthetic import SyntheticTruth, write_synthetic_bag

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable
ANALYZE = REPO / 'scripts' / 'analyze_bag.py'

# Exact-model fits: the data are the model itself, so only the solver's stopping tolerances (xtol/ftol 1e-12
# on the projected residual) limit the recovered parameters; 1e-6 relative leaves six orders of margin.
FIT_EXACT_REL_TOL = 1e-6
# Log decrement: parabolic interpolation of a sampled extremum has an O((omega h)^2) relative error in the
# extremum time; with omega h <= 0.06 rad that is < 4e-3 of a sample interval, i.e. < 1e-4 of the half period
# (pi / omega >= 52 samples), which bounds the frequency and (through the amplitudes) the damping error.
LOGDEC_REL_TOL = 1e-4
# Noisy fit: white noise of 0.5 % of the amplitude over ~1000 samples; the Cramer-Rao bound of a sinusoid's
# frequency in white noise (Rife & Boorstyn 1974) is ~ sqrt(12) sigma / (A sqrt(N) T) ~ 1e-5 relative here;
# damping is estimated with a comparable bound on sigma. 1 % relative is > 100 times those bounds.
FIT_NOISY_REL_TOL = 1e-2
# Bag round trip: float64 fields are stored bit-exactly in CDR.
ROUNDTRIP_ATOL = 0.0


def damped(t, wn, zeta, c=0.0, a=1.0, b=0.5, drift=0.0):
    s, wd = zeta * wn, wn * math.sqrt(1.0 - zeta ** 2)
    return c + drift * t + np.exp(-s * t) * (a * np.cos(wd * t) + b * np.sin(wd * t))


# ------------------------------------------------------------------------------------------ signal metrics
@pytest.mark.parametrize('wn,zeta,h', [(0.5, 0.02, 0.02), (1.2, 0.08, 0.05), (3.0, 0.2, 0.02), (1.2, 0.35, 0.01),
                                       (6.0, 0.01, 0.01)])
def test_fit_recovers_omega_and_zeta_of_exact_damped_sinusoid(wn, zeta, h):
    """Damped-sinusoid least squares returns the generating omega_n and zeta (with offset and drift)."""
    t = np.arange(0.0, 8 * 2 * math.pi / wn, h)
    x = damped(t, wn, zeta, c=3.0, a=1.5, b=-0.4, drift=0.01)
    f = M.fit_damped_sinusoid(t, x)
    assert f.ok, f.note
    assert f.omega_n_radps == pytest.approx(wn, rel=FIT_EXACT_REL_TOL)
    assert f.zeta == pytest.approx(zeta, rel=FIT_EXACT_REL_TOL)
    assert f.offset == pytest.approx(3.0, rel=FIT_EXACT_REL_TOL)
    assert f.amplitude == pytest.approx(math.hypot(1.5, 0.4), rel=FIT_EXACT_REL_TOL)


@pytest.mark.parametrize('wn,zeta,h', [(0.5, 0.02, 0.02), (1.2, 0.2, 0.05), (3.0, 0.08, 0.02), (3.0, 0.35, 0.01)])
def test_log_decrement_recovers_omega_and_zeta(wn, zeta, h):
    """Successive-extrema decrement with the offset estimated from three extrema (no offset given)."""
    t = np.arange(0.0, 6 * 2 * math.pi / wn, h)
    x = damped(t, wn, zeta, c=-1.0, a=0.0, b=2.0)
    ld = M.log_decrement(t, x)
    assert ld.ok
    assert ld.n_extrema >= 11
    assert ld.omega_n_radps == pytest.approx(wn, rel=LOGDEC_REL_TOL)
    assert ld.zeta == pytest.approx(zeta, rel=LOGDEC_REL_TOL)
    # the decrement per period is delta = 2 pi zeta / sqrt(1 - zeta^2)
    delta = ld.zeta * ld.omega_n_radps * ld.period_s
    assert delta == pytest.approx(2 * math.pi * zeta / math.sqrt(1 - zeta ** 2), rel=LOGDEC_REL_TOL)


def test_fit_with_noise_within_tolerance():
    rng = np.random.default_rng(5)
    wn, zeta = 1.7, 0.06
    t = np.arange(0.0, 20.0, 0.02)
    x = damped(t, wn, zeta, a=1.0, b=0.0) + 0.005 * rng.standard_normal(t.size)
    f = M.fit_damped_sinusoid(t, x)
    assert f.ok
    assert f.omega_n_radps == pytest.approx(wn, rel=FIT_NOISY_REL_TOL)
    assert f.zeta == pytest.approx(zeta, rel=FIT_NOISY_REL_TOL * 5)  # zeta ~ sigma / omega: 5x smaller quantity


def test_find_extrema_of_sine_at_known_times():
    t = np.arange(0.0, 10.0, 0.01)
    te, ye = M.find_extrema(t, np.sin(2.0 * t))
    expect = (np.arange(te.size) + 0.5) * math.pi / 2.0
    assert te == pytest.approx(expect, abs=1e-6)
    assert np.abs(ye) == pytest.approx(np.ones(te.size), abs=1e-6)


def test_no_oscillation_is_reported_not_invented():
    t = np.arange(0.0, 10.0, 0.01)
    for x in (np.full_like(t, 2.0), 1.0 - np.exp(-t)):       # constant, overdamped-like monotone
        f, ld = M.fit_damped_sinusoid(t, x), M.log_decrement(t, x)
        assert not ld.ok and ld.note
        assert not f.ok and f.note
        json.dumps(f.as_dict())                               # NaN -> None: JSON-safe


def test_oscillations_after_each_excitation_use_their_window():
    """Two different oscillators in consecutive windows: each window returns its own."""
    t = np.arange(0.0, 40.0, 0.02)
    x = np.where(t < 20.0, damped(t, 2.0, 0.05), damped(t - 20.0, 0.9, 0.12, c=4.0))
    out = M.oscillations_after(t, x, [0.0, 20.0])
    assert [w['t_excitation_s'] for w in out] == [0.0, 20.0]
    assert out[0]['fit']['omega_n_radps'] == pytest.approx(2.0, rel=FIT_EXACT_REL_TOL)
    assert out[1]['fit']['omega_n_radps'] == pytest.approx(0.9, rel=FIT_EXACT_REL_TOL)
    assert out[1]['fit']['zeta'] == pytest.approx(0.12, rel=FIT_EXACT_REL_TOL)


def test_cable_potential_gradient_matches_central_gravity():
    """dU/dr of the cable potential = -m g_eff, with g_eff from iac_core's CentralGravity.gravity_ecef
    (gravitation + centrifugal): second formulation. Central differences over 1 m: O(h^2 g'') ~ 1e-12 rel."""
    from iac_core.earth import ecef_from_geodetic
    r = ecef_from_geodetic(math.radians(45.0), math.radians(10.0), 10000.0)
    m = 500.0
    g = CentralGravity().gravity_ecef(r[None, :], OMEGA_EARTH_RADPS)[0]
    grad = np.empty(3)
    for i in range(3):
        d = np.zeros(3)
        d[i] = 1.0
        up = M.cable_potential_J(np.tile(r + d, 4)[None, :], m, OMEGA_EARTH_RADPS)[0]
        dn = M.cable_potential_J(np.tile(r - d, 4)[None, :], m, OMEGA_EARTH_RADPS)[0]
        grad[i] = (up - dn) / 2.0
    # potential ~ 3e10 J: float64 differences of 1 m resolve to ~1e-5 J of 5e3 J/m, i.e. ~1e-8 relative
    assert grad == pytest.approx(-m * g, rel=1e-6, abs=1e-6 * m * 9.8)


# ------------------------------------------------------------------------------------------ bags
@pytest.fixture(scope='module')
def synth(tmp_path_factory):
    p = tmp_path_factory.mktemp('bags') / 'synthetic'
    tr = write_synthetic_bag(p)
    return p, tr, read_bag(p)


def test_bag_round_trip_values_and_stamps(synth):
    p, tr, bag = synth
    a = tr.arrays
    assert bag.storage == 'mcap'
    for name, key in (('ac', 'r_ac'), ('cd', 'r_cd'), ('lv', 'r_lv')):
        s = bag[f'/{name}/state']
        assert np.array_equal(s.t_ns, np.round(a['t'] * 1e9).astype(np.int64))
        np.testing.assert_allclose(s.vec('position_ecef'), a[key], rtol=0, atol=ROUNDTRIP_ATOL)
        assert list(s['name']) == [name] * len(s)
    np.testing.assert_allclose(bag['/sensors/lv_cd_distance']['distance'], a['distance'], rtol=0, atol=0)
    np.testing.assert_allclose(bag['/cable/state']['tip_deflection_xz'], a['z'], rtol=0, atol=0)
    assert bag['/cable/state']['points_ecef'].shape == (a['t'].size, 3 * tr.n_points)
    assert bag.scenario['name'] == 'synthetic'
    assert bag.version == 'synthetic 0'
    assert bag.vehicle_names == ['lv', 'ac', 'cd']      # scenario order
    assert bag.cable_names == ['cable']
    # constants of the message definitions are not data columns
    assert 'WAITING' not in bag['/sim/status'].columns


def test_sqlite3_bag_reads_the_same(tmp_path):
    tr = SyntheticTruth(duration_s=2.0)
    write_synthetic_bag(tmp_path / 'b', tr, storage='sqlite3')
    bag = read_bag(tmp_path / 'b')
    assert bag.storage == 'sqlite3'
    np.testing.assert_array_equal(bag['/ac/state'].vec('position_ecef'), tr.arrays['r_ac'])


@pytest.mark.subprocess
def test_reading_needs_no_ros(synth):
    """Decode the bag in a fresh interpreter in which rclpy, iac_interfaces and every ROS message package
    cannot be imported: the definitions must come from the bag itself."""
    p, tr, _ = synth
    code = f'''
import sys
BLOCK = ('rclpy', 'iac_interfaces', 'rosidl', 'std_msgs', 'geometry_msgs', 'rosgraph_msgs', 'builtin_interfaces',
         'visualization_msgs', 'rpyutils', 'rcl_interfaces')
class Blocker:
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in BLOCK or name.split('.')[0].endswith('_msgs'):
            raise ImportError('blocked for the test: ' + name)
        return None
sys.meta_path.insert(0, Blocker())
import iac_analysis.bagio as b
import iac_analysis.bagio
b.interface_msg_dirs = lambda: []        # no fallback to the repository's .msg files either
bag = b.read_bag({str(p)!r})
from iac_analysis import metrics, plots      # the whole analysis (figures included) is ROS-free
metrics.summarize(bag)
assert not any(m.split('.')[0] in BLOCK for m in sys.modules), [m for m in sys.modules if m.split('.')[0] in BLOCK]
print(len(bag['/cd/state']), bag['/sensors/lv_cd_distance']['distance'].min())
'''
    r = subprocess.run([PY, '-c', code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    n, dmin = r.stdout.split()
    assert int(n) == tr.t_s.size
    assert float(dmin) == tr.d0_m


def test_summary_of_synthetic_bag(synth):
    p, tr, bag = synth
    s = M.summarize(bag)
    # LV-CD distance: minimum d0 at t_min (a sample time), from the sensor topic
    d = s['lv_cd_distance']
    assert d['min_m'] == pytest.approx(tr.d0_m, rel=1e-12)
    assert d['t_s'] == pytest.approx(tr.t_min_s, abs=1e-9)
    assert d['source'] == '/sensors/lv_cd_distance'
    assert s['run_status'] == {'state': 'DONE', 'message': 'done', 'step': tr.t_s.size - 1,
                               'sim_time_s': tr.duration_s}
    # excitations from the stored scenario
    assert [e['t_s'] for e in s['excitations']] == list(tr.t_exc_s)
    # max deflections equal the generated signal's
    z = tr.arrays['z']
    assert s['max_deflections']['tip_deflection_xz']['max_abs'] == pytest.approx(np.max(np.abs(z)), rel=1e-12)
    assert s['max_deflections']['tip_deflection_xz']['t_s'] == pytest.approx(tr.t_s[np.argmax(np.abs(z))])
    # frequency and damping after each excitation (xz: one oscillator restarted at each excitation)
    for w in s['oscillations']['cable.tip_deflection_xz']:
        assert w['fit']['ok']
        assert w['fit']['omega_n_radps'] == pytest.approx(tr.omega_n, rel=FIT_EXACT_REL_TOL)
        assert w['fit']['zeta'] == pytest.approx(tr.zeta, rel=FIT_EXACT_REL_TOL)
        assert w['log_decrement']['omega_n_radps'] == pytest.approx(tr.omega_n, rel=LOGDEC_REL_TOL)
        assert w['log_decrement']['zeta'] == pytest.approx(tr.zeta, rel=LOGDEC_REL_TOL)
    w = s['oscillations']['cable.tip_deflection_xy'][0]
    assert w['fit']['omega_n_radps'] == pytest.approx(tr.omega_n2, rel=FIT_EXACT_REL_TOL)
    # energy residual = p_loss t. The exact work in is -F.(r(t)-r(0)); the analysis integrates F.v by the
    # trapezoid rule, whose error is (h^2/12) [P'] summed over the kinks of P: the CD's acceleration jumps by
    # a omega_n^2 at each excitation, |P'| jump <= |F_cd| a omega_n^2.
    er = M.energy_residual(bag)
    f_cd = np.linalg.norm(tr.f_cd_N)
    trap_bound = sum(abs(a) for a in tr.amp_m) * tr.omega_n ** 2 * f_cd * tr.dt_s ** 2 / 12.0
    np.testing.assert_allclose(er['residual_J'], tr.arrays['residual'], rtol=0, atol=trap_bound)
    assert er['summary']['potential_included']
    np.testing.assert_allclose(er['w_in_J'], tr.arrays['w_in'], rtol=0, atol=trap_bound)
    # final states
    fs = s['final_states']
    assert fs['ac']['position_ecef_m'] == pytest.approx(list(tr.arrays['r_ac'][-1]), rel=1e-15)
    assert fs['cable']['tension_device'] == tr.tension_cd_N


def test_distance_from_states_when_no_sensor(tmp_path):
    tr = write_synthetic_bag(tmp_path / 'b', SyntheticTruth(duration_s=20.0), with_sensor=False)
    bag = read_bag(tmp_path / 'b')
    t, d, src = M.lv_cd_distance(bag)
    assert 'position_ecef' in src
    # |r_lv - r_cd| recomputed from positions of ~6.4e6 m: rounding ~1e-9 m
    np.testing.assert_allclose(d, tr.arrays['distance'], rtol=0, atol=1e-6)


@pytest.mark.subprocess
def test_analyze_bag_end_to_end(synth, tmp_path):
    p, tr, _ = synth
    out = tmp_path / 'ana'
    r = subprocess.run([PY, str(ANALYZE), str(p), '--out', str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert 'min LV-CD distance 50.00 m at t = 17.50 s' in r.stdout
    for f in ('vehicles.png', 'trajectory.png', 'formation.png', 'cd_flight.png', 'cable_deflections.png',
              'cable_tension.png', 'energy_residual.png'):
        assert (out / f).stat().st_size > 10_000, f
        assert (out / f).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    s = json.loads((out / 'summary.json').read_text())
    assert s['lv_cd_distance']['min_m'] == pytest.approx(tr.d0_m)
    assert s['scenario'] == 'synthetic'
    assert s['steps'] == tr.t_s.size
    osc = s['oscillations']['cable.tip_deflection_xz']
    assert [w['t_excitation_s'] for w in osc] == list(tr.t_exc_s)
    assert osc[1]['fit']['zeta'] == pytest.approx(tr.zeta, rel=FIT_EXACT_REL_TOL)
    lines = (out / 'timeseries.csv').read_text().splitlines()
    head = lines[0].split(',')
    assert head[0] == 't_s' and 'lv_cd_distance_m' in head and 'cable_tip_deflection_xz_m' in head
    assert len(lines) == 1 + tr.t_s.size
    row = np.array(lines[1 + 350].split(','), dtype=float)
    assert row[head.index('lv_cd_distance_m')] == pytest.approx(tr.arrays['distance'][350], rel=1e-9)


def _run_analyze(path, tmp_path):
    return subprocess.run([PY, str(ANALYZE), str(path), '--out', str(tmp_path / 'o'), '--no-figures'],
                          capture_output=True, text=True, timeout=60)


def _analyze_main():
    """scripts/analyze_bag.py's main() in this process (the same code path as the CLI, without an interpreter
    start per case)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location('analyze_bag_script', ANALYZE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.main


def _run_analyze_inproc(path, tmp_path, capsys):
    rc = _analyze_main()([str(path), '--out', str(tmp_path / 'o'), '--no-figures'])
    cap = capsys.readouterr()
    return rc, cap.err


@pytest.mark.subprocess
def test_missing_bag_is_one_line_exit_2(tmp_path):
    r = _run_analyze(tmp_path / 'nope', tmp_path)
    assert r.returncode == 2
    assert r.stderr.count('\n') == 1 and 'no such bag' in r.stderr


def test_corrupt_bags_are_one_line_exit_2(synth, tmp_path, capsys):
    p, _, _ = synth
    import shutil
    cases = {}
    # truncated MCAP file
    b1 = tmp_path / 'trunc'
    shutil.copytree(p, b1)
    mcap = next(b1.glob('*.mcap'))
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 3])
    cases['trunc'] = b1
    # garbage metadata
    b2 = tmp_path / 'meta'
    shutil.copytree(p, b2)
    (b2 / 'metadata.yaml').write_text('::: not yaml [')
    cases['meta'] = b2
    # a directory that is no bag
    b3 = tmp_path / 'empty'
    b3.mkdir()
    cases['empty'] = b3
    for name, b in cases.items():
        rc, err = _run_analyze_inproc(b, tmp_path, capsys)
        assert rc == 2, (name, err)
        assert err.count('\n') == 1 and err.startswith('analyze_bag: error:'), (name, err)
        assert str(b) in err
        with pytest.raises(BagError):
            read_bag(b)


def test_bag_without_vehicle_states_is_rejected(tmp_path, capsys):
    from rosbags.rosbag2 import Writer
    ts = interface_typestore()
    with Writer(tmp_path / 'b', version=9) as w:
        c = w.add_connection('/sim/scenario', 'std_msgs/msg/String', typestore=ts)
        w.write(c, 0, ts.serialize_cdr(make_message(ts, 'std_msgs/msg/String', data=yaml.safe_dump({'name': 'x'})),
                                       'std_msgs/msg/String'))
    rc, err = _run_analyze_inproc(tmp_path / 'b', tmp_path, capsys)
    assert rc == 2 and 'no /<vehicle>/state topic' in err


def test_run_output_directory_resolves_to_its_bag(synth, tmp_path):
    p, _, _ = synth
    import shutil
    run = tmp_path / 'run'
    run.mkdir()
    shutil.copytree(p, run / 'bag')
    assert read_bag(run).path == run / 'bag'
    assert read_bag(next((run / 'bag').glob('*.mcap'))).path == run / 'bag'


def test_env_var_house_rule_in_scripts():
    for s in ('analyze_bag.py', 'play_bag.py', 'compare_reference.py'):
        text = (REPO / 'scripts' / s).read_text()
        assert "os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'" in text, s
        env_at = text.index('ROS_AUTOMATIC_DISCOVERY_RANGE')
        others = [i for i, line in enumerate(text.splitlines(keepends=True)) if line.startswith(('import ', 'from '))
                  and line.strip() != 'import os']
        offsets = [sum(len(x) for x in text.splitlines(keepends=True)[:i]) for i in others]
        assert others and env_at < min(offsets), s      # set before every other import


# ------------------------------------------------------------------------------------------ reference comparison
def test_observed_order_of_power_laws():
    """e = C h^p gives order p exactly (pairwise and fitted), whatever the order of the inputs."""
    from iac_analysis.compare import observed_order
    h = [0.05, 0.005, 0.02, 0.01]
    for p in (1.0, 2.0):
        o = observed_order(h, [3.0 * x ** p for x in h])
        assert o['h'] == sorted(h)
        assert o['pairwise'] == pytest.approx([p] * 3, rel=1e-12)
        assert o['fit'] == pytest.approx(p, rel=1e-12)
    o = observed_order([0.01, 0.02, 0.05], [0.0, 1e-3, 4e-3])       # a zero error: no order for that pair
    assert o['pairwise'][0] is None and o['pairwise'][1] == pytest.approx(math.log(4) / math.log(2.5))
    with pytest.raises(ConfigError, match='observed_order'):
        observed_order([0.01], [1.0])


def test_compare_bags_known_offsets(tmp_path):
    """Two synthetic runs differing by 1 m in the CD's (and the LV's) trail distance and by 100 N in the CD-end
    tension: the comparison returns exactly those (AC identical)."""
    from iac_analysis.compare import compare_bags
    base = dict(duration_s=3.0)
    write_synthetic_bag(tmp_path / 'ref', SyntheticTruth(**base))
    write_synthetic_bag(tmp_path / 'dist', SyntheticTruth(**base, behind_m=251.0, tension_cd_N=25100.0))
    c = compare_bags(read_bag(tmp_path / 'ref'), read_bag(tmp_path / 'dist'))
    # positions of ~6.4e6 m: the difference of two float64 ECEF points is exact to ~1e-9 m
    np.testing.assert_allclose(c['vehicles']['cd']['position_m'], 1.0, atol=1e-6)
    np.testing.assert_allclose(c['vehicles']['lv']['position_m'], 1.0, atol=1e-6)
    assert np.all(c['vehicles']['ac']['position_m'] == 0.0)
    assert np.all(c['vehicles']['cd']['velocity_mps'] == 0.0)
    assert c['cables']['cable']['stats']['tension_device_N']['max'] == pytest.approx(100.0, rel=1e-12)
    assert c['cables']['cable']['stats']['tension_aircraft_N']['max'] == 0.0
    assert c['summary']['max_position_error_m'] == pytest.approx(1.0, abs=1e-6)
    assert c['summary']['common_steps'] == SyntheticTruth(**base).t_s.size


@pytest.mark.subprocess
def test_compare_reference_on_existing_bags(tmp_path):
    base = dict(duration_s=2.0)
    write_synthetic_bag(tmp_path / 'ref', SyntheticTruth(**base))
    write_synthetic_bag(tmp_path / 'dist', SyntheticTruth(**base, behind_m=252.0))
    out = tmp_path / 'cmp'
    r = subprocess.run([PY, str(REPO / 'scripts' / 'compare_reference.py'), '--reference-bag', str(tmp_path / 'ref'),
                        '--distributed-bag', str(tmp_path / 'dist'), '--out', str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert (out / 'comparison.png').stat().st_size > 10_000
    j = json.loads((out / 'compare.json').read_text())
    assert j['runs'][0]['max_position_error_m'] == pytest.approx(2.0, abs=1e-6)
    r = subprocess.run([PY, str(REPO / 'scripts' / 'compare_reference.py'), '--reference-bag', str(tmp_path / 'no'),
                        '--distributed-bag', str(tmp_path / 'dist'), '--out', str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and r.stderr.count('\n') == 1 and 'no such bag' in r.stderr


def test_plot_sweep_and_comparison_write_pngs(tmp_path, synth):
    from iac_analysis.compare import compare_bags
    from iac_analysis.plots import plot_comparison, plot_sweep
    _, _, bag = synth
    rows = [{'macro_step_s': h, 'max_position_error_m': 3.0 * h ** 2, 'max_velocity_error_mps': h,
             'max_tension_error_N': None} for h in (0.005, 0.01, 0.02, 0.05)]
    for p in (plot_sweep(rows, tmp_path / 's.png'), plot_comparison(compare_bags(bag, bag), tmp_path / 'c.png')):
        assert Path(p).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
