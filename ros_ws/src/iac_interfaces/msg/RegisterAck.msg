# Clock master's answer on /sim/register_ack.
string participant              # the participant answered
uint64 nonce                    # the nonce of the Register answered
bool accepted                   # false: refused (message says why, e.g. unexpected name or duplicate)
bool ready                      # true: every endpoint of this participant is matched; stop resending
string message
int64 dt_ns                     # [ns] macro step of the run
uint64 last_step                # index of the final step
uint64 run_id                   # the run's identity; a participant ignores acks of another run
uint8[] members                 # ready: the DDS participant GUID prefixes (12 bytes each) of the run's registered
                                # participants: a participant takes data only from these publishers
