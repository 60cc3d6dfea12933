# Registration of a lock-step participant with the clock master on /sim/register, resent every
# ~0.1 s until a RegisterAck with ready = true (graph discovery can precede endpoint matching).
string participant              # unique participant name, e.g. "lv", "env", "recorder"
uint64 nonce                    # random per process start: tells a restarted participant from a duplicate
int32 pid                       # OS process id (diagnostics)
string[] inputs                 # topics this participant subscribes to (step-gated or latest)
uint32[] input_publishers       # matched publisher count of each input subscription
string[] outputs                # topics this participant publishes
uint32[] output_subscribers     # matched subscription count of each output publisher
uint64 run_id                   # the run's identity (random, from run_sim); another run's master ignores it
