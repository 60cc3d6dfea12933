# Distance sensor between two vehicles at sim time t_k (e.g. /sensors/lv_cd_distance). Published once per step
# by the distance-sensor participant from both vehicles' states stamped t_k (deterministic).
std_msgs/Header header                    # stamp = sim time t_k; frame_id = "ecef"
uint64 step                               # lock-step index k
string sensor                             # sensor name from the scenario (e.g. "lv_cd_distance")
string target                             # vehicle measured (e.g. "lv")
string reference                          # vehicle the sensor sits on (e.g. "cd")
float64 distance                          # [m] |r_target - r_reference|
float64 range_rate                        # [m/s] d distance / dt (negative: closing)
geometry_msgs/Vector3 relative_position_ecef  # [m] r_target - r_reference, ECEF
geometry_msgs/Vector3 relative_velocity_ecef  # [m/s] v_target - v_reference, ECEF (rotating frame)
geometry_msgs/Vector3 relative_position_ned   # [m] r_target - r_reference in the reference vehicle's NED frame
