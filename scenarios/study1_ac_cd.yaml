# Study 1 of the seed paper (sec. 4): the aircraft (AC) towing its capturing device (CD) on the flexible
# 300 m / 500 kg steel cable. The AC starts at 12 km and 260 m/s in a gentle continuous descent (fixed pitch
# and throttle below the level-flight trim); the CD's angle of attack is stepped at 10 s, its angle of attack and
# bank angle together at 50 s. The cable starts at its towed static equilibrium (cable.init: equilibrium:
# iac_core.cable.statics.towed_equilibrium gives the shape, the attachment rotation phi and the CD position),
# so the run starts without an artificial transient. Schema: scenarios/schema.md.
name: study1_ac_cd
description: AC + CD on the flexible cable; CD alpha step at 10 s, alpha + bank step at 50 s (seed paper, study 1)
macro_step_s: 0.01
duration_s: 100.0
environment:
  gravity: {model: egm96, degree: 8}
  atmosphere: {model: ussa76}
  earth_rotation: true
  wind_ned_mps: [0.0, 0.0, 0.0]
vehicles:
  ac:
    type: ac
    initial: {lat_deg: 45.0, lon_deg: 10.0, alt_m: 12000.0, speed_mps: 260.0, gamma_deg: -1.0, chi_deg: 90.0}
    # trimmed for the steady 1-deg descent incl. the cable's pull (fsolve on the initial acceleration along and
    # normal to the flight path; alpha = 0.85 deg): fixed pitch and throttle, no autopilot
    command: {throttle: 0.6095, c_a: 1.0, theta_deg: -0.1516, psi_deg: 90.0}
  cd:
    type: cd
    # no initial state: the cable places the CD at its towed equilibrium behind and below the AC
    # alpha 0.5 deg: lift ~ weight, the towed cable is nearly straight (chord 299.94 m of 300 m)
    command: {alpha_deg: 0.5, mu_deg: 0.0, beta_deg: 0.0}
    # small steps: the floating-frame beam is a small-deflection model clamped at the initial chord angle; the
    # first version's +1.5 deg / 15 deg steps pushed its tip 60-100 m off the frame axis and the run diverged
    # after ~75 s (measured). +0.5 deg of alpha moves the CD's equilibrium ~15 m.
    schedule:
      - {t_s: 10.0, alpha_deg: 1.0}
      - {t_s: 50.0, alpha_deg: 1.5, mu_deg: 5.0}
cable:
  model: modal_beam
  link: [ac, cd]
  init: equilibrium
  params: {length_m: 300.0, mass_kg: 500.0}
  options:                 # per model; the one of `model` is used (switch with --set cable.model=...)
    # order second: geometric stiffening (a towed cable's lateral stiffness comes from its tension).
    # joint_stiffness_Npm 337500 = iac_core.cable.modal_beam.coupled_joint_stiffness_Npm(135 kg, 0.01 s): the ball
    # joint to the CD is exchanged once per macro step (the CD integrates K = -k I while the beam follows the CD's
    # extrapolated path); bounded needs sqrt(k/m_CD) dt <= ~0.5 (docs/cable.md, "Modal beam / Coupling"; study 1
    # measured: 0.47 bounded over 100 s, 0.86 (1e6 N/m) grew from 75 s, the default 100 EA/L = 1.5e7 N/m diverges
    # within 1 s). At a 20 ms macro step use 8.4e4. Static compliance error: T/k = 1 cm at 3.3 kN (the cable itself
    # stretches 2.2 cm); the axial frequency of cable + CD drops ~17 % (series-spring estimate).
    modal_beam: {order: second, joint_stiffness_Npm: 337500.0}
    lumped_mass: {n_segments: 20}
recording:
  storage: mcap
  topics: all
