#!/usr/bin/env bash
# Networks other than the paper's: a 6-node meshed ring with PI (unsorted ids, two
# disturbances at the same step), a 4-node ring with unbalanced steps at t = 0 and t_end, and
# a 24-node ring (24 processes; each node hears only its two neighbours); the DDS run must
# match the in-process solver bit for bit.
source "$(dirname "$0")/lib.sh"
for scn in ring6_pi good_edges ring24_pi; do
  f=$SRC/tests/data/scenarios/$scn.json
  check "$scn: DDS run exits 0" "$SRC/launch_scripts/run_scenario.sh" "$f" --out "$TMP/$scn" --quiet
  check "$scn: reference exits 0" "$BIN/vsm-reference" "$f" --out "$TMP/ref-$scn" --quiet
  check "$scn: DDS matches the in-process solver exactly" \
    "$BIN/vsm-compare" "$TMP/$scn/trajectory.csv" "$TMP/ref-$scn/trajectory.csv" --tol 0
  check "$scn: no process left behind" none_alive "$TMP/$scn/pids"
done
# The one-round exchange (default for undelayed runs) against the two-round one: the same bits.
check "ring6_pi, two-round exchange: exits 0" env VSM_EXCHANGE=two-round "$SRC/launch_scripts/run_scenario.sh" \
  "$SRC/tests/data/scenarios/ring6_pi.json" --out "$TMP/ring6-two" --quiet
check "ring6_pi: one round and two rounds give the identical trajectory" \
  cmp "$TMP/ring6-two/trajectory.csv" "$TMP/ring6_pi/trajectory.csv"
n=$(find "$TMP/ring6_pi/logs" -name 'node-*.log' | wc -l)
check "ring6_pi: six node processes ran (got $n)" test "$n" = 6
n=$(find "$TMP/ring24_pi/logs" -name 'node-*.log' | wc -l)
check "ring24_pi: 24 node processes ran (got $n)" test "$n" = 24
# A step far beyond what the coupling can carry: synchronism is lost, the angles run away, and
# the run stops early as "unstable" (a result, exit 0) at the same step in both solvers.
"$BIN/vsm-scenario" "$SRC/tests/data/scenarios/short_pi.json" --set name='"runaway"' \
  --set controller='"none"' --set 'disturbances=[{"t": 0.5, "node": 1, "dP": 40.0}]' --out "$TMP/runaway.json"
check "runaway: DDS run exits 0" "$SRC/launch_scripts/run_scenario.sh" "$TMP/runaway.json" --out "$TMP/runaway" --quiet
check "runaway: reference exits 0" "$BIN/vsm-reference" "$TMP/runaway.json" --out "$TMP/ref-runaway" --quiet
check "runaway: status unstable" test "$(jget "$TMP/runaway/summary.json" status)" = unstable
check "runaway: stable is false" test "$(jget "$TMP/runaway/summary.json" stable)" = false
steps=$(jget "$TMP/runaway/summary.json" steps)
check "runaway: stopped early (step $steps of 4000)" lt "$steps" 4000
check "runaway: the reference stops at the same step" test "$(jget "$TMP/ref-runaway/summary.json" steps)" = "$steps"
check "runaway: DDS matches the in-process solver exactly" \
  "$BIN/vsm-compare" "$TMP/runaway/trajectory.csv" "$TMP/ref-runaway/trajectory.csv" --tol 0
check "runaway: no process left behind" none_alive "$TMP/runaway/pids"
finish
