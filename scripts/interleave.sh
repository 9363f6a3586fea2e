#!/bin/bash
# usage: interleave.sh REPS N WARM DUR BIN... : runs the binaries interleaved REPS times, prints ns/coll per binary (min, median)
reps=$1; n=$2; warm=$3; dur=$4; shift 4
for r in $(seq $reps); do for b in "$@"; do echo "$b $($b $n $warm $dur | sed 's/.*ns\/coll \([0-9.]*\).*/\1/')"; done; done | python3 -c "
import sys,collections,statistics
d=collections.defaultdict(list)
for l in sys.stdin: b,v=l.split(); d[b].append(float(v))
for b,v in d.items(): print(f'{b:24s} N=$n min {min(v):7.1f} median {statistics.median(v):7.1f}  all', ' '.join(f'{x:.0f}' for x in v))"
