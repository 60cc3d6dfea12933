# CD: capturing device, a small agile unpowered winged body on the cable (seed paper sec. 3.3).
# Its Missile-DATCOM data (DLR-RY) are not public: a linear lift curve + parabolic polar per Mach node,
# tabulated by iac_core.vehicles.linear_polar_table (docs/vehicles.md).
name: cd
type: glider
description: "capturing device, 135 kg, unpowered, subsonic, ball-jointed to the cable (seed paper sec. 3.3)"
mass_kg: {value: 135.0, source: "seed paper sec. 3.3: overall mass constant at around 135 kg"}
reference_area_m2:
  value: 2.0
  assumption: "small winged body of ~135 kg: wing of ~2.8 m span and ~0.7 m chord (aspect ratio ~4); wing loading at 12 km / 260 m/s lift = weight needs CL ~ 0.06, i.e. the device has ample control authority"
aero:
  model: linear_polar
  out_of_table: clamp
  alpha_deg:
    value: [-10, -8, -6, -4, -2, 0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20]
    assumption: "control range of an agile device (limits below), 2 deg spacing (the lift curve is linear between the stall limits)"
  mach:
    value: [0.1, 0.6, 0.8, 0.9, 0.95]
    assumption: "subsonic regime only (seed paper: DATCOM data for the subsonic regime); the device flies at the aircraft speed, M ~0.88 at 12 km / 260 m/s"
  CL_alpha_per_rad:
    value: [3.5, 3.8, 4.1, 4.3, 4.3]
    assumption: "wing + body of aspect ratio ~4: Helmbold 2 pi A/(2 + sqrt(A^2+4)) ~ 4.1/rad minus body/tail losses -> 3.5/rad at low Mach; compressibility rise (Prandtl-Glauert on the Helmbold formula) up to M0.9, flat beyond"
  alpha0_deg: {value: 0.0, assumption: "symmetric section (a device that must manoeuvre both ways)"}
  CD0:
    value: [0.12, 0.12, 0.125, 0.14, 0.17]
    assumption: "a clean small winged body has CD0 ~0.03-0.05; the device carries a bluff capture mechanism (clamp/gripper) and the cable fitting, which dominate: CD0 ~0.12 on 2 m^2 gives ~2.5 kN at q = 10.5 kPa (12 km, 260 m/s), the 'few kN' of the cable reference case (shared/reference/README.md sec. 3 uses 5000 N device drag); drag rise above M0.8 (thick mechanism)"
  k_induced:
    value: [0.10, 0.10, 0.10, 0.10, 0.10]
    assumption: "k = 1 / (pi e A) with A = 4, Oswald e = 0.8"
  CL_max:
    value: [1.1, 1.0, 0.9, 0.8, 0.75]
    assumption: "CL_max of a small wing with no high-lift devices ~1.1 at low Mach, decreasing with Mach (shock-induced separation); CL is held at CL_max beyond the stall angle"
  CY_beta_per_rad:
    value: -0.8
    assumption: "body + fins side force, of order -1/rad for small missile-like bodies (DATCOM typical); the nominal sideslip is 0"
limits:
  alpha_rad: {value: [-10.0, 20.0], unit: deg, assumption: "the table range; stall near 15 deg at M0.9 is reached inside it"}
  mu_rad: {value: [-90.0, 90.0], unit: deg, assumption: "highly agile device (seed paper sec. 3.3): knife-edge at most"}
  beta_rad: {value: [-10.0, 10.0], unit: deg, assumption: "nominal 0; small sideslip for optional lateral control"}
rate_limits:
  alpha_rad: {value: 30.0, unit: deg/s, assumption: "highly agile small vehicle (seed paper sec. 3.3): servo-driven surfaces, tens of deg/s"}
  mu_rad: {value: 90.0, unit: deg/s, assumption: "small-vehicle roll rate (missile-like airframes reach several 100 deg/s; limited by the cable attachment)"}
  beta_rad: {value: 30.0, unit: deg/s, assumption: "same as alpha"}
validity:
  load_factor_max: {value: 10.0, assumption: "not public; a 135 kg agile missile-like winged device (seed paper sec. 3.3) built like a target drone / small UAV airframe, designed to ~+-9..10 g; monitored on |n| incl. the cable force (iac_core.monitors)"}
