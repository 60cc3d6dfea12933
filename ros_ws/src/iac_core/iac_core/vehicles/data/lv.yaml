# LV: SpaceLiner booster stage (SLB) during the unpowered descent / in-air-capturing phase.
# Every number: {value, source} (published) or {value, assumption} (chosen, with the rationale).
# The booster's real aerodynamic data (DLR-RY, CAC/HOTSOSE) are not public: the tables are built by
# iac_core.vehicles.winged_body_table from the normal/axial-force parameters below (docs/vehicles.md).
name: lv
type: glider
description: "SpaceLiner booster stage, 205 t, unpowered winged glider (seed paper sec. 3.1)"
mass_kg: {value: 205000.0, source: "seed paper sec. 3.1: overall mass constant at around 205 t during descent"}
reference_area_m2:
  value: 600.0
  assumption: "not public; the SpaceLiner booster (length ~83 m, delta wing span ~36 m) has a wing of order 500-700 m^2; 600 m^2 is the middle of that range"
aero:
  model: winged_body
  out_of_table: clamp
  alpha_deg:
    value: [0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30, 32, 34, 36, 38, 40]
    assumption: "0..40 deg covers the descent (alpha ~18 deg nominal, seed paper sec. 3.1) and the hypersonic re-entry at high alpha; 2 deg spacing resolves the sin^2 term to < 0.5% in CL"
  mach:
    value: [0.3, 0.6, 0.8, 0.95, 1.1, 1.3, 2.0, 3.0, 5.0, 8.0, 15.0]
    assumption: "subsonic to hypersonic (the booster re-enters); nodes dense where the coefficients change fastest (transonic)"
  CN_alpha_per_rad:
    value: [2.6, 2.7, 2.8, 2.9, 2.8, 2.5, 2.0, 1.4, 0.8, 0.4, 0.2]
    assumption: "linear normal-force slope: subsonic Helmbold low-aspect-ratio formula 2 pi A / (2 + sqrt(A^2 + 4)) = 2.6/rad for a delta of A ~ 2, mild compressibility rise to M0.95; supersonic decay like linear theory ~4/sqrt(M^2-1) bounded by the slender-wing value pi A / 2; hypersonic -> small (Newtonian flow has no linear term)"
  CN2:
    value: [3.1, 3.1, 3.0, 2.8, 2.5, 2.2, 2.0, 1.95, 1.9, 1.84, 1.84]
    assumption: "nonlinear sin^2(alpha) normal force: subsonic leading-edge vortex lift K_v ~ pi (Polhamus 1966, NASA TN D-3767, sharp-edged delta); supersonic cross-flow ~2; hypersonic modified-Newtonian C_p,max = 1.84 (gamma = 1.4, normal-shock stagnation pressure) on a planform equal to the reference area"
  CA0:
    value: [0.040, 0.040, 0.045, 0.070, 0.110, 0.100, 0.080, 0.065, 0.050, 0.040, 0.030]
    assumption: "zero-lift axial force: skin friction ~0.010 plus base drag of the blunt engine base with engines off ~0.030 subsonic; transonic drag rise peaking near M1.1 (+0.07, area-rule-free slender body); decaying supersonic wave + base drag; hypersonic base drag vanishes (base pressure -> 0 of small q fraction)"
  CY_beta_per_rad:
    value: -0.6
    assumption: "side force of the fuselage and vertical fin per rad of sideslip, of order -0.5..-1/rad for winged bodies; sideslip is nominally 0 (seed paper sec. 3.1), so this only matters for off-nominal studies"
limits:
  alpha_rad: {value: [0.0, 40.0], unit: deg, assumption: "the table range; the descent flies ~18 deg"}
  mu_rad: {value: [-80.0, 80.0], unit: deg, assumption: "bank-reversal capable return maneuver; beyond 80 deg the vertical lift vanishes"}
  beta_rad: {value: [-10.0, 10.0], unit: deg, assumption: "nominal 0 (seed paper sec. 3.1); small sideslip as optional control"}
rate_limits:
  alpha_rad: {value: 5.0, unit: deg/s, assumption: "large, heavy booster with body flap/elevon trim: a few deg/s"}
  mu_rad: {value: 10.0, unit: deg/s, assumption: "roll rate typical of large winged re-entry vehicles (Shuttle ~5-10 deg/s)"}
  beta_rad: {value: 5.0, unit: deg/s, assumption: "same order as alpha"}
validity:
  load_factor_max: {value: 2.5, assumption: "not public for the SpaceLiner booster; the Space Shuttle orbiter's design limit load factor of +2.5 g (a winged re-entry stage of similar structural philosophy); the study-2 glide flies |n| ~ 1.0 (iac_core.monitors)"}
