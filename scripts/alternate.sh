#!/bin/bash
# usage: alternate.sh REPS SPEC.toml BIN... : runs `BIN run SPEC.toml --json` for builds of the study
# binary interleaved REPS times; prints per binary the min and median wall time (the run's
# wall_time_s), and the median of its ratio to the first binary within the same round.
reps=$1; spec=$2; shift 2
for r in $(seq $reps); do
  for b in "$@"; do
    echo "$r $b $($b run "$spec" --json 2>/dev/null |
      python3 -c 'import json, sys; print(json.load(sys.stdin)["run"]["wall_time_s"])')"
  done
done | python3 "$(dirname "$0")/paired.py" "wall s"
