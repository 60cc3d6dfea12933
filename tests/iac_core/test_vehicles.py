"""Vehicle data files and command handling (iac_core.vehicles).

Truths: the seed paper's published masses (sec. 3.1-3.3) and max thrust (sec. 3.2); the Boeing 747 flight
points of Heffley & Jewell 1972, NASA CR-2144 (shared/reference/README.md sec. 4), which the fitted polar must
reproduce; USSA76 density at 10 km for the thrust reference.
"""
import math
import os

import numpy as np
import pytest
import yaml

from iac_core.errors import CommandError, ConfigError
from iac_core.vehicles import AircraftCommand, DATA_DIR, GliderCommand, load_vehicle

# the 747 points are printed with 3-4 significant digits; the least-squares fit is exact where a Mach has
# <= 2 points (one equation per unknown), so only round-off remains
FIT_TOL = 1e-9
# published masses and thrust are exact inputs
EXACT = 1e-12


def test_published_numbers():
    """Masses and thrust from the seed paper sec. 3.1-3.3; 747 wing area from Heffley & Jewell."""
    lv, ac, cd = (load_vehicle(n) for n in ('lv', 'ac', 'cd'))
    assert (lv.mass_kg, ac.mass_kg, cd.mass_kg) == (205000.0, 200000.0, 135.0)
    assert ac.reference_area_m2 == 511.0
    assert (lv.kind, ac.kind, cd.kind) == ('glider', 'aircraft', 'glider')
    # T_max at 10 km (USSA76 rho = 0.41351) is 270 kN
    assert ac.propulsion.max_thrust_N(0.41351) == pytest.approx(270e3, rel=EXACT)


def test_every_number_has_source_or_assumption():
    """The loader collects a citation/rationale for every numeric node; a bare number is refused."""
    for name in ('lv', 'ac', 'cd'):
        v = load_vehicle(name)
        assert 'mass_kg' in v.provenance and 'reference_area_m2' in v.provenance
        assert all(text.startswith(('source: ', 'assumption: ')) and len(text) > 20 for text in v.provenance.values())


def test_bare_number_rejected(tmp_path):
    with open(os.path.join(DATA_DIR, 'cd.yaml')) as fh:
        raw = yaml.safe_load(fh)
    raw['mass_kg'] = 135.0
    p = tmp_path / 'bad.yaml'
    p.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match='mass_kg'):
        load_vehicle(str(p))
    raw['mass_kg'] = {'value': 135.0}
    p.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match='mass_kg.*source or assumption'):
        load_vehicle(str(p))


def test_747_polar_reproduces_flight_points():
    """CD(CL) of the fitted polar reproduces the four 747 points (Heffley & Jewell via reference README)."""
    ac = load_vehicle('ac')
    t = ac.aero
    pts = [(0.5, 0.680, 0.0393), (0.8, 0.266, 0.0174), (0.8, 0.660, 0.0415), (0.9, 0.521, 0.0415)]
    for mach, cl, cd in pts:
        j = int(np.where(t.mach == mach)[0][0])
        # invert CL(alpha) at this Mach node on the linear part of the lift curve
        cla = (t.CL[1, j] - t.CL[0, j]) / math.radians(t.alpha_deg[1] - t.alpha_deg[0])
        alpha = math.radians(-3.0) + cl / cla
        c = t.coefficients(alpha, mach)
        # CL is linear in alpha: exact; CD = CD0 + k CL^2 is quadratic: the bilinear table is off by at most
        # h^2/8 |d2CD/dalpha2| = h^2/8 * 2 k CL_alpha^2 (linear-interpolation error bound), h = node spacing
        h = math.radians(t.alpha_deg[1] - t.alpha_deg[0])
        k = (cd - t.CD[3, j]) / cl ** 2          # alpha node 3 is alpha0 = -3 deg: CD there is CD0
        assert c.CL == pytest.approx(cl, abs=FIT_TOL)
        assert c.CD == pytest.approx(cd, abs=h * h / 8 * 2 * k * cla ** 2 + FIT_TOL)

    # closed-form two-point fit at M0.8: k = dCD / d(CL^2), CD0 = CD - k CL^2 (at the zero-lift node alpha0 = -3 deg)
    j = int(np.where(t.mach == 0.8)[0][0])
    k08 = (0.0415 - 0.0174) / (0.660 ** 2 - 0.266 ** 2)
    assert t.CD[3, j] == pytest.approx(0.0174 - k08 * 0.266 ** 2, abs=FIT_TOL)
    # the lift slope at M0.5 is the published 4.67 /rad
    j = int(np.where(t.mach == 0.5)[0][0])
    assert (t.CL[4, j] - t.CL[3, j]) / math.radians(1.0) == pytest.approx(4.67, rel=FIT_TOL)


def test_lv_subsonic_lift_to_drag_plausible():
    """Winged booster at alpha 18 deg, subsonic: L/D within 2..3.5 (the design target; seed paper sec. 3.1 alpha)."""
    c = load_vehicle('lv').aero.coefficients(math.radians(18.0), 0.5)
    assert 2.0 < c.CL / c.CD < 3.5
    # hypersonic: L/D at 40 deg near the Shuttle's ~1 (Newtonian limit dominates)
    c = load_vehicle('lv').aero.coefficients(math.radians(40.0), 15.0)
    assert 0.8 < c.CL / c.CD < 1.5


def test_cd_drag_few_kN_at_reference_condition():
    """12 km, 260 m/s (q = 10.54 kPa with USSA76 rho 0.311938): device drag a few kN at moderate alpha."""
    q = 0.5 * 0.311938 * 260.0 ** 2
    cd = load_vehicle('cd')
    c = cd.aero.coefficients(math.radians(5.0), 260.0 / 295.070)
    assert 1e3 < q * cd.reference_area_m2 * c.CD < 6e3


def test_overrides_and_bad_mass():
    v = load_vehicle('cd', overrides={'mass_kg': 150.0, 'aero.out_of_table': 'error'})
    assert v.mass_kg == 150.0 and v.aero.out_of_table == 'error'
    assert 'override' in v.provenance['mass_kg']
    with pytest.raises(ConfigError, match=r'cd\.mass_kg.*> 0.*-5'):
        load_vehicle('cd', overrides={'mass_kg': -5.0})
    with pytest.raises(ConfigError, match='nonexistent'):
        load_vehicle('cd', overrides={'nonexistent': 1.0})
    with pytest.raises(ConfigError, match='no such vehicle'):
        load_vehicle('zz')


def test_command_validation_names_field():
    ac, cd = load_vehicle('ac'), load_vehicle('cd')
    with pytest.raises(CommandError, match='throttle.*finite'):
        ac.validate_command(AircraftCommand(throttle=float('nan')))
    with pytest.raises(CommandError, match='mu_rad.*finite'):
        cd.validate_command({'alpha_rad': 0.1, 'mu_rad': float('inf')})
    with pytest.raises(CommandError, match='unknown.*throttle'):
        cd.validate_command({'throttle': 0.5})
    assert cd.validate_command({'alpha_rad': 0.1}) == GliderCommand(0.1, 0.0, 0.0)


def test_saturation_clamps_and_flags():
    ac = load_vehicle('ac')
    cmd, sat = ac.saturate_command(AircraftCommand(throttle=1.5, c_a=0.5, psi_rad=0.0, theta_rad=0.0))
    assert cmd.throttle == 1.0 and cmd.c_a == 1.0 and set(sat) == {'throttle', 'c_a'}
    cmd, sat = ac.saturate_command(AircraftCommand(throttle=0.5))
    assert sat == () and cmd.throttle == 0.5
    cd = load_vehicle('cd')
    cmd, sat = cd.saturate_command(GliderCommand(alpha_rad=math.radians(35.0)))
    assert sat == ('alpha_rad',) and cmd.alpha_rad == pytest.approx(math.radians(20.0), rel=EXACT)


def test_rate_limit():
    ac = load_vehicle('ac')
    prev = AircraftCommand(throttle=0.0)
    cmd, lim = ac.rate_limit_command(prev, AircraftCommand(throttle=1.0), 1.0)
    assert lim == ('throttle',) and cmd.throttle == pytest.approx(0.2, rel=EXACT)   # 0.2 /s from ac.yaml
