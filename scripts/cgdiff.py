#!/usr/bin/env python3
"""Per-source-line cachegrind counts of B minus A (A = a run's set-up only, B = set-up + events).
usage: cgdiff.py A.out B.out [min_LL_misses] [events]"""
import sys, collections
def load(path):
    ev, acc, fl = None, collections.defaultdict(lambda: None), None
    for line in open(path):
        if line.startswith('events:'): ev = line.split()[1:]; continue
        if line.startswith('fl='): fl = line[3:].strip(); continue
        if line.startswith(('fn=', 'desc', 'cmd', 'summary', 'version', 'creator', 'pid', 'positions')): continue
        p = line.split()
        if not p or not p[0].isdigit(): continue
        key = (fl, int(p[0])); v = [int(x) for x in p[1:]] + [0] * (len(ev) - len(p) + 1)
        acc[key] = v if acc[key] is None else [a + b for a, b in zip(acc[key], v)]
    return ev, acc
ev, a = load(sys.argv[1]); _, b = load(sys.argv[2])
thr = int(sys.argv[3]) if len(sys.argv) > 3 else 100000
per = float(sys.argv[4]) if len(sys.argv) > 4 else 0
ix = {e: k for k, e in enumerate(ev)}
src = {}
def text(fl, ln):
    if fl not in src:
        try: src[fl] = open(fl).read().split('\n')
        except OSError: src[fl] = []
    return src[fl][ln - 1].strip()[:80] if 0 < ln <= len(src[fl]) else ''
rows, tot = [], [0] * len(ev)
for k, v in b.items():
    d = [x - y for x, y in zip(v, a.get(k) or [0] * len(ev))]
    tot = [t + x for t, x in zip(tot, d)]
    if d[ix['DLmr']] + d[ix['DLmw']] >= thr: rows.append((k, d))
rows.sort(key=lambda r: -(r[1][ix['DLmr']] + r[1][ix['DLmw']]))
f = lambda x: f"{x/per:8.2f}" if per else f"{x:12,}"
print(f"{'Ir':>12} {'D1mr':>12} {'D1mw':>12} {'DLmr':>12} {'DLmw':>12}  line" + ("   (per event)" if per else ""))
print(' '.join(f(tot[ix[e]]) for e in ['Ir', 'D1mr', 'D1mw', 'DLmr', 'DLmw']), ' TOTAL')
for (fl, ln), d in rows:
    print(' '.join(f(d[ix[e]]) for e in ['Ir', 'D1mr', 'D1mw', 'DLmr', 'DLmw']), f" {fl.split('/')[-1]}:{ln}  {text(fl, ln)}")
