#!/usr/bin/env bash
# Two runs at once on the SAME DDS domain (different run ids, same node ids) never mix: each
# matches its own in-process reference exactly. And start order does not matter: nodes first,
# staggered, gives the identical trajectory.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
a=$SRC/tests/data/scenarios/short_pi.json
b=$TMP/short_natural.json
sed -e 's/"pi_washout"/"none"/' -e 's/"short-pi"/"short-natural"/' -e 's/"dP": 2.0/"dP": 1.5/' "$a" >"$b"

"$RS" "$a" --out "$TMP/a" --run a1 --quiet >"$TMP/a.out" 2>&1 &
pa=$!
"$RS" "$b" --out "$TMP/b" --run b2 --quiet >"$TMP/b.out" 2>&1 &
pb=$!
BG_PIDS+=("$pa" "$pb")
rc=0; wait "$pa" || rc=$?
check "run a exits 0 (got $rc)" test "$rc" = 0
rc=0; wait "$pb" || rc=$?
check "run b exits 0 (got $rc)" test "$rc" = 0
"$BIN/vsm-reference" "$a" --out "$TMP/ref-a" --quiet
"$BIN/vsm-reference" "$b" --out "$TMP/ref-b" --quiet
check "run a matches its reference exactly" "$BIN/vsm-compare" "$TMP/a/trajectory.csv" "$TMP/ref-a/trajectory.csv" --tol 0
check "run b matches its reference exactly" "$BIN/vsm-compare" "$TMP/b/trajectory.csv" "$TMP/ref-b/trajectory.csv" --tol 0
check "the two runs differ (the comparison can fail)" bash -c "! '$BIN/vsm-compare' '$TMP/a/trajectory.csv' '$TMP/b/trajectory.csv' >/dev/null"

check "nodes first, staggered 0.4 s: exits 0" "$RS" "$a" --out "$TMP/c" --nodes-first --stagger 0.4 --quiet
check "nodes first gives the identical trajectory" cmp "$TMP/c/trajectory.csv" "$TMP/a/trajectory.csv"
check "no process left behind" none_alive "$TMP/c/pids"
# nodes first, forked (--stagger 0: the spawner forks the coordinator after the nodes)
check "nodes first, forked: exits 0" "$RS" "$a" --out "$TMP/d" --nodes-first --quiet
check "nodes first, forked: the spawner forked the coordinator last" \
  test "$(tail -n 1 "$TMP/d/logs/.spawned" | cut -d' ' -f1)" = coordinator
check "nodes first, forked: the identical trajectory" cmp "$TMP/d/trajectory.csv" "$TMP/a/trajectory.csv"
check "nodes first, forked: no process left behind" none_alive "$TMP/d/pids"
finish
