# Lock-step tick from the clock master on /sim/tick: "compute step k, i.e. [t_k, t_k+1]".
builtin_interfaces/Time stamp   # sim time t_k (same value as /clock)
uint64 step                     # k
int64 t_ns                      # [ns] t_k = k * dt_ns
int64 dt_ns                     # [ns] macro step
uint64 last_step                # index of the final step K: at k = K participants publish their t_K outputs and do not integrate further
uint64 run_id                   # the run's identity (random, from run_sim); participants ignore ticks of another run
