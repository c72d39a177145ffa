#!/usr/bin/env bash
# Networks other than the paper's: a 6-node meshed ring with PI (unsorted ids, two
# disturbances at the same step) and a 4-node ring with unbalanced steps at t = 0 and t_end;
# the DDS run must match the in-process solver bit for bit.
source "$(dirname "$0")/lib.sh"
for scn in ring6_pi good_edges; do
  f=$SRC/tests/data/scenarios/$scn.json
  check "$scn: DDS run exits 0" "$SRC/launch_scripts/run_scenario.sh" "$f" --out "$TMP/$scn" --quiet
  check "$scn: reference exits 0" "$BIN/vsm-reference" "$f" --out "$TMP/ref-$scn" --quiet
  check "$scn: DDS matches the in-process solver exactly" \
    "$BIN/vsm-compare" "$TMP/$scn/trajectory.csv" "$TMP/ref-$scn/trajectory.csv" --tol 0
  check "$scn: no process left behind" none_alive "$TMP/$scn/pids"
done
n=$(find "$TMP/ring6_pi/logs" -name 'node-*.log' | wc -l)
check "ring6_pi: six node processes ran (got $n)" test "$n" = 6
finish
