"""same_results.py A.json B.json: compares two `study run --json` outputs field by field, the
run's wall time left out. Prints `identical`, or each differing field with the largest relative
difference found in it (inf where the values are not both numbers), and exits 1."""
import json
import sys


def walk(x, y, path, worst):
    if isinstance(x, dict) and isinstance(y, dict):
        if set(x) != set(y):
            worst[path + " (keys)"] = float("inf")
            return
        for k in x:
            walk(x[k], y[k], f"{path}/{k}", worst)
    elif isinstance(x, list) and isinstance(y, list):
        if len(x) != len(y):
            worst[path + " (length)"] = float("inf")
            return
        for u, v in zip(x, y):
            walk(u, v, path, worst)
    elif isinstance(x, float) and isinstance(y, float):
        if x != y and not (x != x and y != y):
            rel = abs(x - y) / max(abs(x), abs(y)) if max(abs(x), abs(y)) > 0 else float("inf")
            worst[path] = max(worst.get(path, 0.0), rel)
    elif x != y:
        worst[path] = float("inf")


a, b = (json.load(open(f)) for f in sys.argv[1:3])
for d in (a, b):
    d.get("run", {}).pop("wall_time_s", None)
worst = {}
walk(a, b, "", worst)
if not worst:
    print("identical")
for k, v in sorted(worst.items()):
    print(k, v)
sys.exit(1 if worst else 0)
