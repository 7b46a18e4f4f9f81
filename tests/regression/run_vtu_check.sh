#!/bin/sh
# Runs a short punch pull-off (3 VTU frames) and checks its VTU/PVD output with the independent
# reader check_vtu.py.
# Usage: run_vtu_check.sh MCAFRAC SOURCE_DIR OUT_DIR
set -u
MCAFRAC=$1
SRC=$2
OUT=$3
rm -rf "$OUT"
"$MCAFRAC" run "$SRC/examples/punch_tension.toml" --set geometry.element_size=2e-3 --set run.max_displacement=2e-6 \
    --set output.snapshots=3 -q -o "$OUT" || { echo "mcafrac run failed ($?)" >&2; exit 1; }
exec /usr/bin/python3 "$SRC/tests/regression/check_vtu.py" "$OUT" --frames 3
