#!/usr/bin/env bash
# End-to-end test of `mcafrac study` on a tiny sweep (small punch sample, 2 coarse sizes, tension,
# plus the mesh-dependent rerun), including a resume after an interrupted study:
#  1. start the study, interrupt it (SIGINT) once the first run has finished;
#  2. run it again: the finished run is reused (its summary.json is untouched), the interrupted
#     run (status "interrupted", with a checkpoint) is resumed from its checkpoint, the others
#     are done, and every output of the study exists;
#  3. a run whose summary.json is missing (a killed run) is redone, never trusted.
# Usage: test_study.sh MCAFRAC SOURCE_DIR WORK_DIR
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
cat >"$WORK/tiny.toml" <<EOT
version = 1
[study]
base = "$SRC/tests/regression/golden/small_punch.toml"
element_sizes = [3e-3, 2e-3]
modes = ["tension"]
profile_stress = 30e6
[study.mesh_dependent]
enabled = true
[study.overrides]
"run.max_displacement" = 1e-4
EOT
OUT="$WORK/out"

# 1. Start and interrupt after the first finished run, while the second one is stepping (it has
#    rows in its load.csv and no summary yet).
setsid "$MCAFRAC" study "$WORK/tiny.toml" -o "$OUT" -j 1 -q >"$WORK/first.log" 2>&1 &
PID=$!
second_running() {
    for d in "$OUT"/runs/*/; do
        [ ! -e "$d/summary.json" ] && [ -f "$d/load.csv" ] &&
            [ "$(wc -l <"$d/load.csv")" -gt 2 ] && return 0
    done
    return 1
}
for _ in $(seq 1 1200); do
    ls "$OUT"/runs/*/summary.json >/dev/null 2>&1 && second_running && break
    sleep 0.05
done
kill -INT -- -"$PID" 2>/dev/null
wait "$PID"
first_done=$(grep -l '"status": "completed"' "$OUT"/runs/*/summary.json 2>/dev/null | head -n 1)
[ -n "$first_done" ] || fail "no run finished before the interruption"
# The run that was going when the study was interrupted stopped cleanly with a checkpoint.
stopped=$(grep -l '"status": "interrupted"' "$OUT"/runs/*/summary.json 2>/dev/null | head -n 1)
[ -n "$stopped" ] || fail "no run was interrupted with status 'interrupted': $(cat "$WORK/first.log")"
stopped_dir=$(dirname "$stopped")
[ -s "$stopped_dir/checkpoint.bin" ] || fail "the interrupted run $stopped_dir has no checkpoint"
stamp=$(stat -c %Y.%s "$first_done")
sleep 1

# 2. Resume.
"$MCAFRAC" study "$WORK/tiny.toml" -o "$OUT" -j 2 -q >"$WORK/second.log" 2>&1 ||
    fail "resumed study failed: $(tail -5 "$WORK/second.log")"
[ "$(stat -c %Y.%s "$first_done")" = "$stamp" ] || fail "finished run $first_done was redone"
grep -q "resuming" "$stopped_dir/log.txt" || fail "the interrupted run was not resumed: $(cat "$stopped_dir/log.txt")"
grep -q '"status": "completed"' "$stopped_dir/summary.json" || fail "the resumed run did not complete"
[ ! -e "$stopped_dir/checkpoint.bin" ] || fail "a completed run kept its checkpoint"
for f in runs.csv strength.csv table1.csv profiles.csv invariance.csv study.json report.md; do
    [ -s "$OUT/$f" ] || fail "missing $f"
done
[ "$(grep -c completed "$OUT/runs.csv")" = 4 ] || fail "runs.csv: $(cat "$OUT/runs.csv")"
[ "$(wc -l <"$OUT/strength.csv")" = 5 ] || fail "strength.csv: $(cat "$OUT/strength.csv")"
grep -q "^1,tension," "$OUT/table1.csv" || fail "table1.csv: $(cat "$OUT/table1.csv")"
grep -q "Table 1" "$OUT/report.md" || fail "report.md has no Table 1"
grep -q "0.4555" "$OUT/report.md" || fail "report.md has no bonded corner exponent"

# 3. A run without summary.json (killed) is redone.
victim="$OUT/runs/tension_e1_d2mm"
rm -f "$victim/summary.json"
"$MCAFRAC" study "$WORK/tiny.toml" -o "$OUT" -q >"$WORK/third.log" 2>&1 || fail "third run failed"
grep -q '"status": "completed"' "$victim/summary.json" || fail "the killed run was not redone"
echo "study: 1 passed, 0 failed"
