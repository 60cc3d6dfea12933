# Environment at N points for step k, batched over requesters: requester i owns the points
# first_point[i] .. first_point[i] + point_count[i] - 1. Published once per step on /env/sample.
# Per-point arrays have N values; vectors 3N (row-major x0,y0,z0,...); matrices 9N (row-major per point).
# Mirrors iac_core.environment.EnvSample (+ the gradients the linearized environment needs).
std_msgs/Header header              # stamp = sim time t_k; frame_id = "ecef"
uint64 step                         # lock-step index k
string[] requesters                 # e.g. ["lv", "ac", "cd", "cable"]
uint32[] first_point                # index of each requester's first point
uint32[] point_count                # number of points of each requester
float64[] points_ecef               # [m] 3N, the points sampled (ECEF)
float64[] lat                       # [rad] N, geodetic latitude
float64[] lon                       # [rad] N, longitude
float64[] alt                       # [m] N, height above the ellipsoid
float64[] dcm_ned_from_ecef         # [-] 9N, row-major C with v_ned = C v_ecef
float64[] gravitation_ecef          # [m/s^2] 3N, mass attraction only
float64[] gravity_ecef              # [m/s^2] 3N, gravitation + centrifugal (rotating Earth)
float64[] temperature               # [K] N
float64[] pressure                  # [Pa] N
float64[] density                   # [kg/m^3] N
float64[] speed_of_sound            # [m/s] N
float64[] dynamic_viscosity         # [Pa s] N
float64[] wind_ecef                 # [m/s] 3N, air velocity relative to the Earth surface, ECEF
# Gradients for iac_core's LinearizedEnvironment: G values per quantity (9G for the matrix). Either at every point
# (G = N; e.g. a GetEnvironment answer with with_gradients) or, as /env/sample carries them, for the points of the
# single-point requesters only (the vehicles, whose LinearizedEnvironment expands about their one point), in
# requester order: G = number of single-point requesters; a multi-point requester (the cable, which uses the
# sampled values at each of its points) gets none. Empty when the server was asked for no gradients.
# Decoding: iac_sim.conversions.env_from_msg.
float64[] gravity_gradient_ecef     # [1/s^2] 9G, d gravity_ecef / d r_ecef, row-major per point
float64[] d_temperature_dalt        # [K/m] G
float64[] d_pressure_dalt           # [Pa/m] G
float64[] d_density_dalt            # [kg/m^4] G
float64[] d_speed_of_sound_dalt     # [1/s] G
float64[] d_dynamic_viscosity_dalt  # [Pa s/m] G
