#!/usr/bin/env bash
# The quasi-static study's mesh-dependent rerun by exact scaling (docs/quasi_static.md §7) against
# the same rerun actually run: a tiny sweep of the small punch (tension, 3 and 2 mm) twice, with
# study.mesh_dependent.scaled_rerun = true and false. The strengths and broken-pair counts must
# agree; the scaled runs must be marked "scaled" in runs.csv and not have been run.
# Usage: test_study_scaled.sh MCAFRAC SOURCE_DIR WORK_DIR
set -u
MCAFRAC=$1
SRC=$2
WORK=$3
rm -rf "$WORK"
mkdir -p "$WORK"
fail() {
    echo "FAIL: $*" >&2
    exit 1
}
for scaled in true false; do
    cat >"$WORK/study_$scaled.toml" <<EOT
version = 1
[study]
base = "$SRC/tests/regression/golden/small_punch.toml"
solver = "quasi_static"
element_sizes = [3e-3, 2e-3]
modes = ["tension"]
[study.mesh_dependent]
enabled = true
size_exponent = 0.3
scaled_rerun = $scaled
[study.overrides]
"run.max_displacement" = 1e-4
EOT
    "$MCAFRAC" study "$WORK/study_$scaled.toml" -o "$WORK/out_$scaled" -q -j 2 >"$WORK/log_$scaled.txt" 2>&1 ||
        fail "study (scaled_rerun = $scaled) failed: $(cat "$WORK/log_$scaled.txt")"
done
grep -q ',scaled$' "$WORK/out_true/runs.csv" || fail "no rerun marked scaled: $(cat "$WORK/out_true/runs.csv")"
grep -q ',scaled$' "$WORK/out_false/runs.csv" && fail "scaled_rerun = false still scaled"
[ -e "$WORK/out_true/runs/tension_e1_d2mm_mesh/summary.json" ] && fail "a scaled rerun was run"
[ -e "$WORK/out_false/runs/tension_e1_d2mm_mesh/summary.json" ] || fail "the rerun was not run"
# Same strengths: the load factors differ by the round-off of 1/(f/s) against s/f (a few ulps);
# 1e-9 relative is far above that and far below any real difference (one break more or less
# before the peak changes the strength by percents). Same broken pairs.
/usr/bin/python3 - "$WORK/out_true/strength.csv" "$WORK/out_false/strength.csv" <<'EOT' || fail "strengths differ"
import csv, sys
a = list(csv.DictReader(open(sys.argv[1])))
b = list(csv.DictReader(open(sys.argv[2])))
assert len(a) == len(b) == 4, (len(a), len(b))
for x, y in zip(a, b):
    assert x["d"] == y["d"] and x["size_exponent"] == y["size_exponent"], (x, y)
    sx, sy = float(x["strength_Pa"]), float(y["strength_Pa"])
    assert abs(sx - sy) <= 1e-9 * abs(sy), (x, y)
    assert x["broken_pairs"] == y["broken_pairs"], (x, y)
    print(x["d"], x["size_exponent"], sx, sy)
EOT
echo "scaled rerun = run rerun"
