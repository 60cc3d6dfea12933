# Run state from the clock master on /sim/status (transient local, depth 1). Published on changes and at ~2 Hz.
builtin_interfaces/Time stamp   # sim time of the last completed step
uint8 state
uint8 WAITING=0                 # waiting for participants to register
uint8 RUNNING=1
uint8 DONE=2                    # all steps acknowledged
uint8 FAILED=3                  # message names the failing participant
uint8 STOPPED=4                 # stopped on request (signal)
string message
uint64 step                     # last completed step
uint64 last_step                # final step index
float64 sim_time                # [s] sim time of the last completed step
float64 wall_time               # [s] since the first tick
string[] participants           # registered participant names
uint64 run_id                   # the run's identity; participants ignore the status of another run
