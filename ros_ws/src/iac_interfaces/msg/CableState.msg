# Cable state after the macro step [t_k, t_k+1] was computed, reported at t_k. Published on /cable/state.
std_msgs/Header header              # stamp = sim time t_k; frame_id = "ecef"
uint64 step                         # lock-step index k
string name                         # cable name ("cable")
string model                        # "modal_beam" | "lumped_mass" | "rigid"
float64[] elastic_coordinates       # model-specific generalized coordinates (modal amplitudes [m|rad], node offsets [m])
float64 tip_deflection_xy           # [m] CD-end deflection in the cable frame x-y plane (paper Fig. 8)
float64 tip_deflection_xz           # [m] CD-end deflection in the x-z plane
float64 tip_lengthening             # [m] elongation of the CD end along x_c
float64 tip_torsion                 # [rad] torsion at the CD end
float64 tension_aircraft            # [N] tension at the AC attachment
float64 tension_device              # [N] tension at the CD end
float64 strain_energy               # [J]
float64 kinetic_energy              # [J] relative to the rotating Earth
uint32 substeps                     # internal sub-steps used in the macro step
float64[] points_ecef               # [m] 3N interpolation points, ECEF, attachment first, CD end last
# Energy balance and validity (iac_core.cable.CableOutputs; docs/cable.md "Energy balance"; NaN: not reported)
float64 drag_dissipation            # [W] minus the power of the aerodynamic forces on the cable (>= 0 in still air)
float64 damping_dissipation         # [W] power removed by structural damping and the joint damper (>= 0)
float64 potential_energy            # [J] gravitational + centrifugal potential of the cable's mass (iac_core.monitors.cable_potential_J)
float64 min_axial_force             # [N] most compressive axial force along the cable (< 0: compression)
float64 max_deflection              # [m] largest elastic deflection from the cable frame's x axis (modal beam)
