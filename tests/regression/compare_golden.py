#!/usr/bin/env python3
"""Compare a run of tests/regression/golden/small_punch.toml with its golden files.

Usage: compare_golden.py RUN_DIR GOLDEN_PREFIX

Tolerances (stated, not tuned):
- before the first break the model is linear elastic and deterministic: every column of
  load.csv must match to 1e-9 of the column's largest magnitude (summation order may change
  between code paths, which moves the last ~3 digits only);
- the first break happens in the same step +-2 (a failure index crossing 1 can move by a step
  when its stress changes in the last digits) and breaks the same pairs;
- after the first break, rows may be shifted by such a step: forces must agree to 1e-3 of the
  peak force (one step of loading changes the force by ~1e-4 of the peak).
"""
import csv
import sys


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def main():
    run, golden = sys.argv[1], sys.argv[2]
    h1, a = read(run + "/load.csv")
    h2, b = read(golden + ".load.csv")
    bad = []
    if h1 != h2:
        bad.append("load.csv header differs: %s vs %s" % (h1, h2))
    if len(a) != len(b):
        bad.append("load.csv has %d rows, golden %d" % (len(a), len(b)))
    col = {name: k for k, name in enumerate(h2)}
    fa = [[float(v) for v in r] for r in a]
    fb = [[float(v) for v in r] for r in b]
    scale = [max(abs(r[k]) for r in fb) or 1.0 for k in range(len(h2))]
    peak = scale[col["force_N_per_m"]]
    for ra, rb in zip(fa, fb):
        pre_break = rb[col["broken_pairs"]] == 0 and ra[col["broken_pairs"]] == 0
        for k, name in enumerate(h2):
            if name == "broken_pairs":
                continue
            if pre_break:
                tol = 1e-9 * scale[k]
            elif name in ("force_N_per_m", "support_force_N_per_m"):
                tol = 1e-3 * peak
            elif name == "nominal_stress_Pa":
                tol = 1e-3 * scale[k]
            else:
                continue
            if abs(ra[k] - rb[k]) > tol:
                bad.append("step %d, %s: %.12g vs golden %.12g (tol %.3g)"
                           % (rb[0], name, ra[k], rb[k], tol))
    h1, ba = read(run + "/broken_pairs.csv")
    h2, bb = read(golden + ".broken_pairs.csv")
    if not bb:
        bad.append("golden has no break: the case must include crack initiation")
    elif not ba:
        bad.append("no pair broke; golden breaks at step %s" % bb[0][0])
    else:
        s1, s2 = int(ba[0][0]), int(bb[0][0])
        if abs(s1 - s2) > 2:
            bad.append("first break at step %d, golden %d" % (s1, s2))
        first = lambda rows, s: sorted((r[2], r[3]) for r in rows if int(r[0]) == s)
        if first(ba, s1) != first(bb, s2):
            bad.append("first broken pairs %s, golden %s" % (first(ba, s1), first(bb, s2)))
    for line in bad[:20]:
        print("MISMATCH", line)
    print("compared %d rows, %d mismatches" % (len(fb), len(bad)))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
