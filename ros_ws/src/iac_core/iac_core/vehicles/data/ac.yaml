# AC: 747-like towing aircraft (seed paper sec. 3.2), semi-3-DOF: inputs throttle c_s, aerodynamic
# (spoiler) scaling c_a, heading Psi and pitch Theta (roll 0).
# Aero: the four clean 747 flight points of Heffley & Jewell (NASA CR-2144), fitted to
# CL = CL_alpha(M) (alpha - alpha0), CD = CD0(M) + k(M) CL^2 by iac_core.vehicles.fit_drag_polar (docs/vehicles.md).
name: ac
type: aircraft
description: "747-like towing aircraft, 200 t, max thrust 270 kN at 10 km (seed paper sec. 3.2)"
mass_kg: {value: 200000.0, source: "seed paper sec. 3.2: total mass of 200 t"}
reference_area_m2: {value: 511.0, source: "Boeing 747 wing area, Heffley & Jewell 1972 NASA CR-2144 (shared/reference/README.md sec. 4)"}
aero:
  model: fitted_polar
  out_of_table: clamp
  alpha_deg:
    value: [-6, -5, -4, -3, -2, -1, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
    assumption: "body-axis angle of attack range of a transport in up-and-away flight (cruise ~2-5 deg, stall ~15-18 deg low speed); 1 deg spacing keeps the bilinear error of the parabolic polar below h^2/8 * 2 k CL_alpha^2 = 1.1e-4 in CD (0.3% of cruise CD)"
  mach:
    value: [0.2, 0.5, 0.8, 0.9]
    assumption: "the Mach numbers of the 747 data (0.5, 0.8, 0.9) plus 0.2 for slow flight; clamped (and flagged) above M0.9"
  fit_points:
    value:
      - [20000, 0.5, 0.680, 0.0393, 4.67]
      - [20000, 0.8, 0.266, 0.0174, 4.24]
      - [40000, 0.8, 0.660, 0.0415, 4.92]
      - [40000, 0.9, 0.521, 0.0415, 5.57]
    source: "Boeing 747 clean-configuration CL, CD, CL_alpha [1/rad] at (altitude ft, Mach), Heffley & Jewell 1972 NASA CR-2144 / Nelson, Flight Stability and Automatic Control (shared/reference/README.md sec. 4)"
  alpha0_deg:
    value: -3.0
    assumption: "body-axis zero-lift angle: wing incidence ~2 deg plus cambered-section zero-lift angle ~-1 deg; gives cruise alpha ~4-5 deg at CL 0.6 (typical 747 cruise attitude); the source lists no alpha"
  CL_max:
    value: [1.45, 1.35, 1.0, 0.85]
    assumption: "clean-wing CL_max ~1.45 at low speed, buffet-limited ~1.0 at M0.8 and ~0.85 at M0.9 (typical swept-wing transport)"
  CY_beta_per_rad:
    value: -0.96
    assumption: "747 side-force derivative of order -0.9..-1.0/rad (Heffley & Jewell cruise cases); the AC flies with beta ~0 (bank 0, heading ~ track)"
propulsion:
  T_ref_N: {value: 270000.0, source: "seed paper sec. 3.2: total maximum thrust of 270 kN at an altitude of 10 km"}
  rho_ref_kgpm3: {value: 0.41351, source: "USSA76 density at 10 km geometric (shared/reference/README.md sec. 1)"}
  density_exponent:
    value: 0.7
    assumption: "high-bypass turbofan thrust lapse T ~ sigma^0.7 at cruise Mach (Mattingly, Aircraft Engine Design, lapse ~ sigma^0.6-0.8); Mach dependence neglected over M0.6-0.9"
limits:
  throttle: {value: [0.0, 1.0], source: "throttle factor c_s in [0, 1] (issue 2, item 6)"}
  c_a:
    value: [1.0, 2.0]
    assumption: "CD_eff = c_a CD; c_a = 1 clean; 2 = full in-flight speed brakes: 747 flight spoilers roughly double the cruise drag (parasite + induced ~0.03 -> ~0.06)"
  psi_rad: {value: [-360.0, 360.0], unit: deg, assumption: "heading, unwrapped to allow continuous turns"}
  theta_rad: {value: [-15.0, 25.0], unit: deg, assumption: "passenger-transport pitch envelope"}
rate_limits:
  throttle: {value: 0.2, assumption: "turbofan spool-up: idle to max in ~5 s"}
  c_a: {value: 0.5, assumption: "spoiler deployment in ~2 s"}
  psi_rad: {value: 3.0, unit: deg/s, assumption: "standard-rate turn (3 deg/s)"}
  theta_rad: {value: 3.0, unit: deg/s, assumption: "gentle transport-aircraft pitch rate"}
validity:
  load_factor_max: {value: 2.5, source: "14 CFR 25.337(b): the positive limit manoeuvring load factor of a transport-category aircraft of the 747's weight is 2.5 (2.1 + 24000/(W_lb + 10000), need not exceed 2.5); monitored on |n| of aerodynamic + thrust + cable force (iac_core.monitors)"}
