# Cable end forces for the macro step [t_k, t_k+1] with the CD-end impedance (iac_core.coupling.ImpedanceForce):
#   f_cd(tau, x) = f_cd0 + fdot_cd tau + K (r - r_ref(tau)) + C (v - v_ref(tau)),
#   r_ref(tau) = r0 + v0 tau + a0 tau^2/2, v_ref = v0 + a0 tau;  f_ac(tau) = f_ac0 + fdot_ac tau.
# Published on /<cable>/force once per step. All vectors ECEF.
std_msgs/Header header                        # stamp = sim time t_k; frame_id = "ecef"
uint64 step                                   # lock-step index k
string name                                   # cable name
string aircraft                               # vehicle name of the aircraft end
string device                                 # vehicle name of the capturing-device end
geometry_msgs/Vector3 force_on_aircraft       # [N] at t_k
geometry_msgs/Vector3 moment_on_aircraft      # [N m] at t_k, about the AC attachment point
geometry_msgs/Vector3 force_on_device         # [N] at t_k, on the reference CD path
geometry_msgs/Vector3 force_rate_aircraft     # [N/s] mean rate over the step
geometry_msgs/Vector3 force_rate_device       # [N/s] mean rate over the step
float64[9] stiffness_device                   # [N/m] K = dF_device/dr_device, row-major
float64[9] damping_device                     # [N s/m] C = dF_device/dv_device, row-major
geometry_msgs/Point reference_position        # [m] r0, CD reference path at t_k
geometry_msgs/Vector3 reference_velocity      # [m/s] v0
geometry_msgs/Vector3 reference_acceleration  # [m/s^2] a0
