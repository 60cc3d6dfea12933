# State and flight quantities of one vehicle at the sim time t_k of lock-step k.
# Published once per step on /<name>/state (e.g. /lv/state). Frames: ECEF rotates with the Earth;
# NED is the local geodetic north-east-down frame at the vehicle. SI units throughout.
std_msgs/Header header                     # stamp = sim time t_k (= step * dt_ns); frame_id = "ecef"
string name                                # vehicle name from the scenario ("lv", "ac", "cd", ...)
string vehicle_type                        # "lv" | "ac" | "cd" | "prescribed"
uint64 step                                # lock-step index k
float64 mass                               # [kg]

# Translational state (integration state), ECEF, relative to the rotating Earth
geometry_msgs/Point position_ecef          # [m]
geometry_msgs/Vector3 velocity_ecef        # [m/s] ground velocity (relative to the rotating Earth)
geometry_msgs/Vector3 acceleration_ecef    # [m/s^2] dv/dt at t_k in the rotating frame (cable end extrapolation)

# Position outputs
float64 lat_geodetic                       # [rad] geodetic latitude (WGS84)
float64 lon                                # [rad] longitude
float64 alt                                # [m] height above the WGS84 ellipsoid
float64 lat_geocentric                     # [rad] geocentric latitude
float64 radius                             # [m] |position_ecef|, distance from the Earth's centre
geometry_msgs/Vector3 velocity_ned         # [m/s] ground velocity in NED (x north, y east, z down)
float64 gamma                              # [rad] flight-path angle of the ground velocity, positive up
float64 chi                                # [rad] heading (azimuth) of the ground velocity from north, east positive

# Air data and aerodynamics (wind frame as in docs/core-api.md)
float64 airspeed                           # [m/s] |v - wind|
float64 mach                               # [-]
float64 dynamic_pressure                   # [Pa] q = rho V^2 / 2
float64 alpha                              # [rad] angle of attack
float64 beta                               # [rad] sideslip angle
float64 mu                                 # [rad] bank angle about the air-relative velocity (wind-frame vehicles)
float64 cl                                 # [-] lift coefficient
float64 cd                                 # [-] drag coefficient
float64 cy                                 # [-] side-force coefficient
float64 lift                               # [N]
float64 drag                               # [N]
float64 side_force                         # [N]
float64 thrust                             # [N] along body +x (AC), 0 for unpowered vehicles
float64 load_factor                        # [-] |aerodynamic + thrust + interface force| / (m g0)
geometry_msgs/Vector3 interface_force_ecef # [N] external (cable) force applied at t_k, ECEF

# Body attitude (AC; has_body_attitude = false for wind-frame vehicles, fields then zero)
bool has_body_attitude
float64 psi                                # [rad] heading, 3-2-1 Euler angles from NED
float64 theta                              # [rad] pitch
float64 phi                                # [rad] roll
float64[9] dcm_body_from_ecef              # [-] row-major C with v_body = C v_ecef
geometry_msgs/Vector3 angular_rate_body    # [rad/s] body rate w.r.t. ECEF, body axes

# Flags
bool aero_clamped                          # aero table evaluated outside its range and clamped
bool command_saturated                     # a command exceeded its limit and was saturated
