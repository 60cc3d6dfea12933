#!/usr/bin/env bash
# Robustness under load (issue 12): run the reliability and integration tests N times in a row while two CPU-bound
# processes run beside them, and print the pass/fail counts.
#
#   scripts/stress_tests.sh [N] [pytest targets/options ...]      (default: N=20, every test that
#                                                                  starts ROS or processes: tests -m 'ros or subprocess')
#
# The two burners (python -c 'while 1: pass') are started by this script and killed by their PIDs when it ends
# (also on Ctrl-C). Every run's pytest output goes to runs/stress/<timestamp>/run_<i>.log; a failed run's failing
# test ids are printed. Exit 0 when every run passed, 1 otherwise. Needs `make setup` first.
set -u
cd "$(dirname "$0")/.."
N=${1:-20}
if [ $# -gt 0 ]; then shift; fi
if ! [[ "$N" =~ ^[1-9][0-9]*$ ]]; then
    echo "stress: error: N must be a positive integer, got '$N'" >&2
    exit 2
fi
TARGETS=("$@")
if [ ${#TARGETS[@]} -eq 0 ]; then TARGETS=(tests -m 'ros or subprocess'); fi
PY=.venv/bin/python
if [ ! -x "$PY" ]; then
    echo "stress: error: $PY not found; run make setup first" >&2
    exit 2
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
LOG_DIR="runs/stress/$(date +%Y%m%d-%H%M%S)"
mkdir -p "$LOG_DIR"

BURNERS=()
PYTEST=
cleanup() {
    for pid in "${BURNERS[@]}"; do
        kill "$pid" 2>/dev/null
    done
    wait "${BURNERS[@]}" 2>/dev/null
}
interrupted() {
    echo "stress: interrupted"
    if [ -n "$PYTEST" ]; then
        # SIGINT lets pytest clean up (namespaces, runs); rclpy's in-process signal handler can swallow it: SIGTERM
        # after 30 s
        kill -INT "$PYTEST" 2>/dev/null
        for _ in $(seq 1 300); do
            kill -0 "$PYTEST" 2>/dev/null || break
            sleep 0.1
        done
        kill -TERM "$PYTEST" 2>/dev/null
        wait "$PYTEST" 2>/dev/null
    fi
    exit 130
}
trap cleanup EXIT
trap interrupted INT TERM
for _ in 1 2; do
    "$PY" -c 'while 1: pass' &
    BURNERS+=($!)
done
echo "stress: $N runs of ${TARGETS[*]} beside 2 CPU burners (pids ${BURNERS[*]}); logs in $LOG_DIR"

pass=0
fail=0
for i in $(seq 1 "$N"); do
    t0=$(date +%s)
    load=$(cut -d' ' -f1 /proc/loadavg)
    "$PY" -m pytest "${TARGETS[@]}" -q -p no:cacheprovider > "$LOG_DIR/run_$i.log" 2>&1 &
    PYTEST=$!
    wait "$PYTEST"                 # (a trapped signal interrupts the wait, not a foreground command)
    rc=$?
    PYTEST=
    if [ "$rc" -eq 0 ]; then
        pass=$((pass + 1))
        result=pass
    else
        fail=$((fail + 1))
        result=FAIL
    fi
    last=$(grep -E '(passed|failed|error)' "$LOG_DIR/run_$i.log" | tail -1)
    echo "stress: run $i/$N: $result in $(( $(date +%s) - t0 )) s (load at start $load): $last"
    if [ "$result" = FAIL ]; then
        grep -E '^(FAILED|ERROR) ' "$LOG_DIR/run_$i.log" | sed 's/^/stress:   /'
    fi
done
echo "stress: $pass passed, $fail failed of $N runs (2 CPU burners beside them)"
[ "$fail" -eq 0 ]
