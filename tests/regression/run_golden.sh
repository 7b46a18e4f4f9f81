#!/bin/sh
# Golden regression: run tests/regression/golden/small_punch.toml and compare it with the stored
# load.csv and broken_pairs.csv (tolerances in compare_golden.py).
# Regenerate the golden files after an intended change of the results:
#   build/mcafrac run tests/regression/golden/small_punch.toml -q -o /tmp/g &&
#   cp /tmp/g/load.csv tests/regression/golden/small_punch.load.csv &&
#   cp /tmp/g/broken_pairs.csv tests/regression/golden/small_punch.broken_pairs.csv
# Usage: run_golden.sh MCAFRAC SOURCE_DIR WORK_DIR
set -eu
MCAFRAC=$1
SRC=$2
WORK=$3
rm -rf "$WORK"
"$MCAFRAC" run "$SRC/tests/regression/golden/small_punch.toml" -q -o "$WORK" >/dev/null
/usr/bin/python3 "$SRC/tests/regression/compare_golden.py" "$WORK" \
    "$SRC/tests/regression/golden/small_punch"
