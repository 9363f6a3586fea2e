"""Reads lines `ROUND BINARY VALUE` from stdin (interleave.sh, alternate.sh) and prints, per
binary, the min and median value and the median of its ratio to the first binary in the same
round, with the number of rounds in which it was lower. On a shared machine whose speed drifts
from minute to minute, the paired ratio is the figure to compare; the medians carry the drift."""
import collections
import statistics
import sys

unit = sys.argv[1] if len(sys.argv) > 1 else ""
rounds = collections.defaultdict(dict)
order = []
for line in sys.stdin:
    r, b, v = line.split()
    rounds[b][r] = float(v)
    if b not in order:
        order.append(b)
base = rounds[order[0]]
for b in order:
    v = rounds[b]
    ratios = [v[r] / base[r] for r in v if r in base]
    lower = sum(x < 1 for x in ratios)
    print(f"{b:28s} {unit} min {min(v.values()):8.3f} median {statistics.median(v.values()):8.3f}"
          f"  ratio {statistics.median(ratios):.3f} (lower in {lower}/{len(ratios)})  all",
          " ".join(f"{x:.4g}" for x in v.values()))
