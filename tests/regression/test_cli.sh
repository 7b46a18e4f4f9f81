#!/bin/bash
# Regression tests of the mcafrac command-line interface: exit codes (0 success, 2 bad input),
# error messages naming the offending key, nothing written on bad input, the files of a short
# valid run (columns of load.csv, keys of summary.json), reproducibility of a re-run from
# config.resolved.toml (byte-identical load.csv), `verify --list/--case/--json`, and plain
# (non-TTY) progress lines.
#
# Usage: test_cli.sh MCAFRAC SOURCE_DIR WORK_DIR CASE
#   CASE: help | no_config | unknown_key | bad_plane | time_step | unwritable | memory | valid_run |
#         verify_list | verify_json | verify_unknown | progress
set -u

MCAFRAC=$1
SRC=$2
WORK=$3
CASE=$4
EXAMPLE="$SRC/examples/punch_tension.toml"
PY=/usr/bin/python3

failures=0
fail() {
    echo "FAIL [$CASE]: $*" >&2
    failures=$((failures + 1))
}

# expect_exit CODE CMD...: runs CMD with stdout/stderr in $WORK/out.txt, $WORK/err.txt.
expect_exit() {
    local want=$1
    shift
    "$@" >"$WORK/out.txt" 2>"$WORK/err.txt"
    local got=$?
    if [ "$got" -ne "$want" ]; then
        fail "'$*' exited $got, expected $want; stderr: $(head -c 400 "$WORK/err.txt")"
    fi
}

# expect_stderr TEXT: the last command's stderr contains TEXT (fixed string).
expect_stderr() {
    if ! grep -qF -- "$1" "$WORK/err.txt"; then
        fail "stderr does not mention '$1': $(head -c 400 "$WORK/err.txt")"
    fi
}

expect_absent() {
    if [ -e "$1" ]; then
        fail "$1 was created on bad input"
    fi
}

expect_file() {
    if [ ! -s "$1" ]; then
        fail "$1 is missing or empty"
    fi
}

rm -rf "$WORK"
mkdir -p "$WORK" || exit 1

case "$CASE" in
help)
    expect_exit 0 "$MCAFRAC" --help
    grep -q "run" "$WORK/out.txt" || fail "--help does not list the run subcommand"
    expect_exit 0 "$MCAFRAC" run --help
    grep -q -- "--set" "$WORK/out.txt" || fail "run --help does not list --set"
    ;;
no_config)
    expect_exit 2 "$MCAFRAC" run
    expect_exit 2 "$MCAFRAC" # no subcommand
    expect_exit 2 "$MCAFRAC" run "$WORK/does_not_exist.toml" -o "$WORK/out"
    expect_stderr "does_not_exist.toml"
    expect_absent "$WORK/out"
    ;;
unknown_key)
    cp "$EXAMPLE" "$WORK/case.toml"
    # The example ends with the [output] table: the key lands in it.
    printf 'no_such_key = 1\n' >>"$WORK/case.toml"
    expect_exit 2 "$MCAFRAC" run "$WORK/case.toml" -q -o "$WORK/out"
    expect_stderr "output.no_such_key"
    expect_absent "$WORK/out"
    # The same through --set.
    expect_exit 2 "$MCAFRAC" run "$EXAMPLE" --set run.no_such_key=3 -q -o "$WORK/out"
    expect_stderr "run.no_such_key"
    expect_absent "$WORK/out"
    ;;
bad_plane)
    expect_exit 2 "$MCAFRAC" run "$EXAMPLE" --set model.plane=bogus -q -o "$WORK/out"
    expect_stderr "model.plane"
    expect_absent "$WORK/out"
    ;;
time_step)
    expect_exit 2 "$MCAFRAC" run "$EXAMPLE" --set run.time_step=1 -q -o "$WORK/out"
    expect_stderr "run.time_step"
    expect_absent "$WORK/out"
    ;;
unwritable)
    expect_exit 2 "$MCAFRAC" run "$EXAMPLE" --set geometry.element_size=2e-3 --set run.max_displacement=1e-6 -q \
        -o /proc/mcafrac_test
    expect_stderr "/proc/mcafrac_test"
    # An existing regular file in place of the directory.
    printf 'x\n' >"$WORK/a_file"
    expect_exit 2 "$MCAFRAC" run "$EXAMPLE" --set geometry.element_size=2e-3 --set run.max_displacement=1e-6 -q -o "$WORK/a_file"
    [ "$(cat "$WORK/a_file")" = "x" ] || fail "the file given as output directory was changed"
    ;;
valid_run)
    OUT="$WORK/run1"
    expect_exit 0 "$MCAFRAC" run "$EXAMPLE" --set geometry.element_size=2e-3 --set run.max_displacement=1e-6 -q -o "$OUT"
    for f in config.resolved.toml load.csv summary.json broken_pairs.csv elements.pvd; do
        expect_file "$OUT/$f"
    done
    head -n 1 "$OUT/broken_pairs.csv" | grep -q '^step,time_s,i,j' ||
        fail "broken_pairs.csv header: $(head -n 1 "$OUT/broken_pairs.csv")"
    grep -q '^version = 1' "$OUT/config.resolved.toml" ||
        fail "config.resolved.toml has no 'version = 1'"
    "$PY" - "$OUT" <<'EOF' || fail "load.csv / summary.json checks (see above)"
import csv, json, os, sys
out = sys.argv[1]
bad = []
with open(os.path.join(out, "load.csv"), newline="") as f:
    rows = list(csv.reader(f))
header = rows[0]
for col in ("time_s", "displacement_m", "force_N_per_m", "nominal_stress_Pa",
            "kinetic_energy_J_per_m"):
    if col not in header:
        bad.append("load.csv has no column %s (header %s)" % (col, header))
data = [[float(v) for v in r] for r in rows[1:]]
if len(data) < 2:
    bad.append("load.csv has %d data rows" % len(data))
elif "displacement_m" in header and "time_s" in header:
    u = [r[header.index("displacement_m")] for r in data]
    t = [r[header.index("time_s")] for r in data]
    if u[0] != 0 or t[0] != 0:
        bad.append("first row is not at t = 0, u = 0")
    if any(b <= a for a, b in zip(t, t[1:])):
        bad.append("time_s does not increase")
    # The run stops on the first step at or beyond max_displacement = 1e-6 m; one step adds
    # less than 1e-8 m (v0 dt = 0.0465 m/s x 1.3e-7 s).
    if not (1e-6 <= u[-1] < 1.01e-6):
        bad.append("final displacement %g, expected in [1e-6, 1.01e-6)" % u[-1])
with open(os.path.join(out, "summary.json")) as f:
    s = json.load(f)
for key in ("elements", "pairs", "steps", "time_step_s", "wall_seconds", "peak_force_N_per_m",
            "strength_Pa"):
    if key not in s:
        bad.append("summary.json has no key %s" % key)
if not bad:
    if s["elements"] != 3726 or s["pairs"] != 10903:
        bad.append("elements/pairs %s/%s, expected 3726/10903" % (s["elements"], s["pairs"]))
    if not s["steps"] > 0 or s["steps"] != int(data[-1][0]):
        bad.append("steps %s vs last load.csv step %s" % (s["steps"], data[-1][0]))
    if not 0 < s["time_step_s"] <= s.get("critical_time_step_s", float("inf")):
        bad.append("time_step_s %s" % s["time_step_s"])
    if not s["peak_force_N_per_m"] > 0:
        bad.append("peak force %s" % s["peak_force_N_per_m"])
    # strength = peak force / contact width 2a0 = 0.02 m (1e-12 relative: one division).
    if abs(s["strength_Pa"] - s["peak_force_N_per_m"] / 0.02) > 1e-12 * s["strength_Pa"]:
        bad.append("strength_Pa %s != peak/0.02" % s["strength_Pa"])
for b in bad:
    print("  " + b, file=sys.stderr)
sys.exit(1 if bad else 0)
EOF
    # Re-running the resolved configuration reproduces the run exactly.
    OUT2="$WORK/run2"
    expect_exit 0 "$MCAFRAC" run "$OUT/config.resolved.toml" -q -o "$OUT2"
    cmp "$OUT/load.csv" "$OUT2/load.csv" || fail "re-run load.csv differs"
    cmp "$OUT/config.resolved.toml" "$OUT2/config.resolved.toml" ||
        fail "re-run config.resolved.toml differs"
    ;;
verify_list)
    expect_exit 0 "$MCAFRAC" verify --list
    for c in objectivity waves; do
        grep -q "^$c " "$WORK/out.txt" || fail "verify --list does not list $c"
    done
    [ "$(wc -l <"$WORK/out.txt")" -ge 3 ] || fail "verify --list lists fewer than 3 cases"
    ;;
verify_json)
    expect_exit 0 "$MCAFRAC" verify --case objectivity --json "$WORK/f.json"
    grep -q "^PASS objectivity" "$WORK/out.txt" || fail "no 'PASS objectivity' line"
    "$PY" -m json.tool "$WORK/f.json" >/dev/null || fail "f.json is not valid JSON"
    "$PY" - "$WORK/f.json" <<'EOF' || fail "f.json content"
import json, sys
r = json.load(open(sys.argv[1]))
ok = (isinstance(r, list) and len(r) == 1 and r[0]["case"] == "objectivity"
      and r[0]["passed"] is True and len(r[0]["checks"]) > 0)
sys.exit(0 if ok else 1)
EOF
    ;;
verify_unknown)
    expect_exit 2 "$MCAFRAC" verify --case nonexistent --json "$WORK/g.json"
    expect_absent "$WORK/g.json"
    ;;
memory)
    # An element size that would need more memory than the machine has: refused before any
    # allocation (exit 2, key named, nothing written).
    expect_exit 2 "$MCAFRAC" run "$EXAMPLE" --set geometry.element_size=2e-5 -q -o "$WORK/out"
    expect_stderr "geometry.element_size"
    expect_stderr "GiB"
    expect_absent "$WORK/out"
    # The quasi-static solver's factor needs about 11× the explicit memory per element (16× with
    # run.zone = "all"): at d = 5e-5 m (about 6e6 elements) the explicit estimate is 9 GiB, the
    # quasi-static 94 GiB.
    expect_exit 2 "$MCAFRAC" run "$EXAMPLE" --set run.solver=quasi_static --set geometry.element_size=5e-5 -q -o "$WORK/out"
    expect_stderr "quasi_static solver"
    expect_absent "$WORK/out"
    ;;
progress)
    # stderr is a file, not a terminal: plain lines, no carriage returns or escape sequences.
    expect_exit 0 "$MCAFRAC" run "$EXAMPLE" --set geometry.element_size=2e-3 --set run.max_displacement=1e-6 -o "$WORK/out"
    grep -qE '^\[ *[0-9]+%\]' "$WORK/err.txt" || fail "no '[ nn%]' progress line on stderr"
    grep -q '\[100%\]' "$WORK/err.txt" || fail "no final [100%] line"
    if grep -q "$(printf '\r')" "$WORK/err.txt"; then
        fail "progress output contains a carriage return"
    fi
    if grep -q "$(printf '\033')" "$WORK/err.txt"; then
        fail "progress output contains an escape sequence"
    fi
    # -q silences it.
    expect_exit 0 "$MCAFRAC" run "$EXAMPLE" --set geometry.element_size=2e-3 --set run.max_displacement=1e-6 -q -o "$WORK/out"
    if grep -q '%\]' "$WORK/err.txt"; then
        fail "-q still prints progress"
    fi
    ;;
*)
    echo "unknown case '$CASE'" >&2
    exit 2
    ;;
esac

if [ "$failures" -ne 0 ]; then
    echo "$CASE: $failures failure(s)" >&2
    exit 1
fi
echo "$CASE: OK"
exit 0
