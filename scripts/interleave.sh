#!/bin/bash
# usage: interleave.sh REPS N WARM DUR BIN... : runs builds of engine/examples/elastic_box interleaved
# REPS times; prints per binary the min and median ns/coll, and the median of its ratio to the first
# binary within the same round, with the number of rounds in which it was faster.
reps=$1; n=$2; warm=$3; dur=$4; shift 4
for r in $(seq $reps); do for b in "$@"; do echo "$r $b $($b $n $warm $dur | sed 's/.*ns\/coll \([0-9.]*\).*/\1/')"; done; done |
  python3 "$(dirname "$0")/paired.py" "N=$n ns/coll"
