# A participant finished step k (outputs of step k published). On /sim/ack (shared by all participants).
builtin_interfaces/Time stamp   # sim time t_k
uint64 step                     # k
uint64 run_id                   # the run's identity; the clock master ignores acks of another run
string participant              # registered participant name
string error                    # empty: success. Non-empty: the participant failed at step k (one-line reason);
                                # the clock master then stops the run with RunStatus FAILED naming it.
