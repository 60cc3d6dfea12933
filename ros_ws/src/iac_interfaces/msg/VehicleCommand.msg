# Command for one vehicle for the macro step [t_k, t_k+1]: published on /<name>/command.
# Generic for every vehicle type: `mask` says which fields are set; unset fields keep their last value.
# Lock-step guidance publishes once per step with stamp = t_k (the state time the command was computed from).
std_msgs/Header header        # stamp = sim time t_k the command applies from
string name                   # target vehicle name
uint64 step                   # lock-step index k
string source                 # who commanded: "schedule", a guidance node name, ...
uint32 mask                   # bitwise OR of the flags below

uint32 ALPHA=1
uint32 MU=2
uint32 BETA=4
uint32 THROTTLE=8
uint32 AERO_SCALE=16
uint32 PSI=32
uint32 THETA=64
uint32 PHI=128

float64 alpha                 # [rad] angle of attack (wind-frame vehicles LV, CD)
float64 mu                    # [rad] bank angle (wind-frame vehicles)
float64 beta                  # [rad] sideslip angle
float64 throttle              # [-] 0..1 thrust setting (AC)
float64 aero_scale            # [-] c_a: AC spoiler/drag scaling (scenario key c_a), >= 0
float64 psi                   # [rad] heading (AC body attitude, 3-2-1 from NED)
float64 theta                 # [rad] pitch (AC)
float64 phi                   # [rad] roll (AC)
