# Points where a participant needs the environment at step k (e.g. the cable's interpolation points).
# Published on /<requester>/env_request once per step.
std_msgs/Header header        # stamp = sim time t_k
uint64 step                   # lock-step index k
string requester              # participant name, e.g. "cable"
float64[] points_ecef         # [m] ECEF, 3N values, row-major (x0, y0, z0, x1, ...)
