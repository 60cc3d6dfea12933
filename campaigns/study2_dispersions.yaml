# Monte Carlo campaign over study 2 (formation flight, seed paper sec. 4): the LV's start point and its
# aerodynamics dispersed around the study's reference trajectory (scenarios/study2_formation.yaml).
# Format: ros_ws/src/iac_campaign/README.md. Run: scripts/campaign.py --spec campaigns/study2_dispersions.yaml --out DIR
#
# Chosen here (the capture maneuver, study 3, and turbulence in the environment node are not yet wired: issues 14
# and 15): 1-sigma 50 m in the LV's start altitude and 2 m/s in its speed (a separation/glide-back state known to a
# few tens of metres), 0.5 deg in its flight-path angle (truncated at +-1 deg), the cable model a discrete choice,
# Dryden turbulence (MIL-F-8785C) light or moderate with its seed dispersed (each run its own frozen field).
# Not dispersed yet: the LV's aerodynamics (the scenario offers only a constant-coefficient replacement of the
# tables, not a scale factor). Success: the LV comes within 600 m of the CD in the 20 s window (study 2 without guidance
# reaches ~900 m at 28 s; a dispersed start closer in or a better glide gets nearer).
name: study2_dispersions
scenario: study2_formation
runs: 100
master_seed: 20261218
mode: batch
set: {duration_s: 20.0, environment.turbulence.model: dryden}
dispersions:
  vehicles.lv.initial.alt_m: {dist: normal, mean: 11500.0, std: 50.0}
  vehicles.lv.initial.speed_mps: {dist: normal, mean: 131.0, std: 2.0}
  vehicles.lv.initial.gamma_deg: {dist: truncnormal, mean: -20.0, std: 0.5, low: -21.0, high: -19.0}
  cable.model: {dist: choice, values: [modal_beam, rigid], weights: [0.5, 0.5]}
  environment.turbulence.severity: {dist: choice, values: [light, moderate]}
  environment.turbulence.seed: {dist: seed}
metrics: [min_lv_cd_distance.min_m, max_tension_N.tension_aircraft.max_abs, final_states.lv.alt_m]
success: {metric: min_lv_cd_distance.min_m, max: 600.0}
bags: [0]
