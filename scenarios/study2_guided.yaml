# Study 2 with external guidance in the loop: iac_guidance.law:MatchDescentGuidance (lock-step, deterministic)
# flies the aircraft's pitch, throttle and spoilers to match the LV's descent so the LV-CD distance closes.
# Otherwise identical to study2_formation.yaml (formation flight of all three vehicles, no LV-CD coupling).
#
# Reference trajectory (chosen here; the paper's TOSCA trajectory is not public): the LV (SpaceLiner booster,
# 205 t) flies its unpowered subsonic descent at constant alpha = 18 deg, bank 0, sideslip 0 -- the paper's
# reference attitudes. It starts 1.5 km above the aircraft and ~0.6 km behind it (i.e. ~0.3 km behind the CD),
# on the same easterly track, at its equilibrium glide (lift = weight cos(gamma) at alpha 18 deg gives
# q ~ 2.9 kPa, i.e. ~131 m/s at 11.5 km, and L/D ~ 2.8, i.e. gamma ~ -20 deg: a steep descent of ~45 m/s).
# The aircraft flies near-horizontally at 10 km and ~140 m/s (slow flight, so its ground speed is close to
# the LV's horizontal speed), towing the CD at its cable equilibrium. The LV closes on the CD but, without
# guidance, does not reach it in the 30 s run: the LV-CD distance falls from 1666 m to 898 m at 28 s, the LV still
# ~330 m above and ~800 m behind the CD (docs/results.md; study2_guided closes it further); /sensors/lv_cd_distance
# records the LV-CD distance every macro step.
# Schema: scenarios/schema.md.
name: study2_guided
description: study 2 with the example guidance (the AC matches the LV's descent)
macro_step_s: 0.01
duration_s: 30.0
environment:
  gravity: {model: egm96, degree: 8}
  atmosphere: {model: ussa76}
  earth_rotation: true
  wind_ned_mps: [0.0, 0.0, 0.0]
vehicles:
  lv:
    type: lv
    # 600 m west of the AC at 45 deg N: 600 m / ((N + h) cos(lat)) = 0.00761 deg of longitude
    initial: {lat_deg: 45.0, lon_deg: 9.99239, alt_m: 11500.0, speed_mps: 131.0, gamma_deg: -20.0, chi_deg: 90.0}
    command: {alpha_deg: 18.0, mu_deg: 0.0, beta_deg: 0.0}
  ac:
    type: ac
    initial: {lat_deg: 45.0, lon_deg: 10.0, alt_m: 10000.0, speed_mps: 140.0, gamma_deg: 0.0, chi_deg: 90.0}
    # trimmed for level flight incl. the cable's pull (initial acceleration along/normal to the path = 0;
    # alpha = 8.6 deg at this slow speed, CL ~ 0.9)
    command: {throttle: 0.5030, c_a: 1.0, theta_deg: 8.6024, psi_deg: 90.0}
  cd:
    type: cd
    # alpha 1 deg: the towed cable is nearly straight (chord 299.83 m of 300 m) at 140 m/s
    command: {alpha_deg: 1.0, mu_deg: 0.0, beta_deg: 0.0}
cable:
  model: modal_beam
  link: [ac, cd]
  init: equilibrium
  params: {length_m: 300.0, mass_kg: 500.0}
  options:                 # per model; the one of `model` is used (switch with --set cable.model=...)
    # order second: geometric stiffening (a towed cable's lateral stiffness comes from its tension).
    # joint_stiffness_Npm 337500 = iac_core.cable.modal_beam.coupled_joint_stiffness_Npm(135 kg, 0.01 s), as in
    # study2_formation: the ball joint to the CD is exchanged once per macro step; bounded needs sqrt(k/m_CD) dt <=
    # 0.5 (docs/cable.md, "Modal beam / Coupling"; iac_core.stability refuses a macro step beyond it -- the former
    # 1e6 N/m is 0.86, the value that grew in study 1 from 75 s).
    modal_beam: {order: second, joint_stiffness_Npm: 337500.0}
    lumped_mass: {n_segments: 20}
sensors:
  lv_cd_distance: {type: distance, between: [lv, cd]}
recording:
  storage: mcap
  topics: all
guidance:
  pilot:
    plugin: iac_guidance.law:MatchDescentGuidance
    mode: lockstep
    controls: [ac]
    parameters: {trim_theta_deg: 8.6024, trim_throttle: 0.5030}
