#!/bin/bash
# Regression tests of the study figure script scripts/study_report.py on the fixture study
# tests/fixtures/study (3 sizes, e = 1, tension and shear, a mesh-dependent rerun, two runs'
# loading diagrams, profiles). Checks: every PNG is written and is a real PNG of non-trivial
# size and pixel dimensions, figures.md links them, the input files are byte-identical afterwards
# and nothing but the figures and figures.md is added; a missing or malformed CSV skips only
# its figures, with a message naming the figure and the reason, and removes a stale PNG; exit
# status 0 with at least one figure, 1 with none.
#
# Usage: test_study_report.sh SOURCE_DIR WORK_DIR CASE
#   CASE: full | missing_profiles | missing_runs | bad_column | no_inputs | not_a_directory
set -u

SRC=$1
WORK=$2
CASE=$3
PY=/usr/bin/python3
SCRIPT="$SRC/scripts/study_report.py"
FIXTURE="$SRC/tests/fixtures/study"
FIGURES="fig1_sample.png fig2_tension_strength.png fig3_shear_strength.png fig4_profiles.png
fig5_profile_fit.png fig6a_loading.png fig6b_deviation.png"
MIN_BYTES=10000 # a labelled 150 dpi figure is tens of kB; an empty canvas is a few kB

failures=0
fail() {
    echo "FAIL [$CASE]: $*" >&2
    failures=$((failures + 1))
}

rm -rf "$WORK"
mkdir -p "$WORK"
export MPLCONFIGDIR="$WORK/mplconfig" # no writes to $HOME, no cache warnings

# run_report DIR [ARGS...]: runs the script, output (stdout + stderr) in $WORK/out.txt, sets RC.
run_report() {
    "$PY" "$SCRIPT" "$@" >"$WORK/out.txt" 2>&1
    RC=$?
}

expect_rc() {
    if [ "$RC" -ne "$1" ]; then
        fail "exit status $RC, expected $1; output: $(head -c 1500 "$WORK/out.txt")"
    fi
}

expect_output() {
    if ! grep -qF -- "$1" "$WORK/out.txt"; then
        fail "output does not contain '$1': $(head -c 1500 "$WORK/out.txt")"
    fi
}

# check_png FILE: exists, PNG signature, IHDR chunk, > MIN_BYTES, width and height >= 300 px.
check_png() {
    local f=$1
    if [ ! -f "$f" ]; then
        fail "$(basename "$f") not written"
        return
    fi
    local magic
    magic=$(od -An -tx1 -N8 "$f" | tr -d ' \n')
    [ "$magic" = "89504e470d0a1a0a" ] || fail "$(basename "$f"): not a PNG (signature $magic)"
    local ihdr
    ihdr=$(od -An -c -j12 -N4 "$f" | tr -d ' \n')
    [ "$ihdr" = "IHDR" ] || fail "$(basename "$f"): first chunk is '$ihdr', not IHDR"
    local size
    size=$(wc -c <"$f")
    [ "$size" -gt "$MIN_BYTES" ] || fail "$(basename "$f"): only $size bytes"
    local w h
    w=$(od -An -tu1 -j16 -N4 "$f" | awk '{print $1*16777216 + $2*65536 + $3*256 + $4}')
    h=$(od -An -tu1 -j20 -N4 "$f" | awk '{print $1*16777216 + $2*65536 + $3*256 + $4}')
    if [ "$w" -lt 300 ] || [ "$h" -lt 300 ]; then
        fail "$(basename "$f"): ${w}x${h} pixels"
    fi
}

# check_inputs_unchanged DIR [REMOVED]: every fixture file (but REMOVED) is byte-identical in DIR.
check_inputs_unchanged() {
    local dir=$1 removed=${2:-}
    local n=0
    while IFS= read -r rel; do
        [ "$rel" = "$removed" ] && continue
        n=$((n + 1))
        cmp -s "$FIXTURE/$rel" "$dir/$rel" || fail "input $rel was modified or removed"
    done < <(cd "$FIXTURE" && find . -type f | sed 's|^\./||' | sort)
    [ "$n" -ge 8 ] || fail "only $n fixture files found in $FIXTURE"
}

# check_no_extra_files DIR: the script added only PNGs and figures.md (no temporary files).
check_no_extra_files() {
    local dir=$1
    while IFS= read -r rel; do
        case "$rel" in
        fig*.png | figures.md) ;;
        *) [ -f "$FIXTURE/$rel" ] || fail "unexpected file $rel left in the study directory" ;;
        esac
    done < <(cd "$dir" && find . -type f | sed 's|^\./||' | sort)
}

study_copy() {
    cp -r "$FIXTURE" "$WORK/study"
    echo "$WORK/study"
}

case "$CASE" in
full)
    D=$(study_copy)
    run_report "$D" --paper-table
    expect_rc 0
    for f in $FIGURES; do
        check_png "$D/$f"
        expect_output "wrote $f"
        grep -qF "[$f]($f)" "$D/figures.md" || fail "figures.md does not link $f"
    done
    expect_output "wrote 7 of 7 figures"
    # The fixture lists a third rerun run without load.csv: one curve left out, with a note.
    expect_output "run tension_e1_d0.5mm_mesh"
    # Fits: the fixture's strengths follow s ≈ 0.407, its profile λ ≈ 0.39.
    grep -qF "s = 0.407" "$D/figures.md" || fail "figures.md lacks the tension exponent s = 0.407"
    grep -qF "λ = 0.389" "$D/figures.md" || fail "figures.md lacks the profile exponent λ = 0.389"
    grep -qF "| 1 | 0.40 | 0.41 |" "$D/figures.md" || fail "figures.md lacks the paper's Table 1"
    if grep -qF "table1.csv gives" "$WORK/out.txt"; then
        fail "the script's fit disagrees with the fixture's table1.csv"
    fi
    check_inputs_unchanged "$D"
    check_no_extra_files "$D"
    # A second run over existing figures succeeds and still leaves the inputs alone.
    run_report "$D"
    expect_rc 0
    check_inputs_unchanged "$D"
    ;;
missing_profiles)
    D=$(study_copy)
    rm "$D/profiles.csv"
    printf 'stale' >"$D/fig4_profiles.png" # from an earlier run: must not survive
    run_report "$D"
    expect_rc 0
    expect_output "fig4_profiles.png: skipped: profiles.csv not found"
    expect_output "fig5_profile_fit.png: skipped: profiles.csv not found"
    expect_output "removed the stale fig4_profiles.png"
    [ ! -e "$D/fig4_profiles.png" ] || fail "stale fig4_profiles.png left in place"
    [ ! -e "$D/fig5_profile_fit.png" ] || fail "fig5_profile_fit.png written without profiles.csv"
    for f in fig1_sample.png fig2_tension_strength.png fig3_shear_strength.png fig6a_loading.png \
        fig6b_deviation.png; do
        check_png "$D/$f"
    done
    expect_output "wrote 5 of 7 figures"
    grep -qF "fig4_profiles.png: not produced (profiles.csv not found)" "$D/figures.md" ||
        fail "figures.md does not list fig4 as not produced"
    check_inputs_unchanged "$D" profiles.csv
    check_no_extra_files "$D"
    ;;
missing_runs)
    D=$(study_copy)
    rm "$D/runs.csv"
    run_report "$D"
    expect_rc 0
    expect_output "fig6a_loading.png: skipped: runs.csv not found"
    [ ! -e "$D/fig6a_loading.png" ] || fail "fig6a_loading.png written without runs.csv"
    for f in $FIGURES; do
        [ "$f" = fig6a_loading.png ] || check_png "$D/$f"
    done
    check_inputs_unchanged "$D" runs.csv
    ;;
bad_column)
    # strength.csv without strength_Pa: Figs. 2 and 3 are skipped naming the column; Fig. 6b
    # still comes from invariance.csv, Fig. 1 takes d from study.json.
    D=$(study_copy)
    sed -i '1s/strength_Pa/strength/' "$D/strength.csv"
    cp "$D/strength.csv" "$WORK/strength.expected"
    run_report "$D"
    expect_rc 0
    expect_output "fig2_tension_strength.png: skipped: strength.csv: missing column(s) strength_Pa"
    expect_output "fig3_shear_strength.png: skipped: strength.csv: missing column(s) strength_Pa"
    for f in fig1_sample.png fig4_profiles.png fig5_profile_fit.png fig6a_loading.png \
        fig6b_deviation.png; do
        check_png "$D/$f"
    done
    cmp -s "$WORK/strength.expected" "$D/strength.csv" || fail "strength.csv was modified"
    check_inputs_unchanged "$D" strength.csv
    ;;
no_inputs)
    # An empty directory: only the sample layout (paper's default dimensions) can be drawn.
    mkdir -p "$WORK/empty"
    run_report "$WORK/empty"
    expect_rc 0
    check_png "$WORK/empty/fig1_sample.png"
    for f in $FIGURES; do
        [ "$f" = fig1_sample.png ] && continue
        expect_output "$f: skipped:"
        [ ! -e "$WORK/empty/$f" ] || fail "$f written from no input"
    done
    expect_output "wrote 1 of 7 figures"
    ;;
not_a_directory)
    run_report "$WORK/does_not_exist"
    expect_rc 1
    expect_output "not a directory"
    [ ! -e "$WORK/does_not_exist" ] || fail "the missing directory was created"
    run_report
    expect_rc 2 # argparse: missing DIR
    ;;
*)
    echo "unknown case '$CASE'" >&2
    exit 2
    ;;
esac

if [ "$failures" -ne 0 ]; then
    echo "test_study_report.sh [$CASE]: $failures failure(s)" >&2
    exit 1
fi
echo "test_study_report.sh [$CASE]: ok"
