#!/usr/bin/env bash
# Node types over DDS (issue 11): a mixed fleet of vsm, algebraic droop, dvoc and sg nodes (each
# a process) runs bit-identical to vsm-reference in the four-round exchange, also with zoh and
# with delays, jitter, loss and an undelayed link; a fleet of dynamic laws (vsm, filtered
# droop, sg) keeps the one-round exchange and equals the two-round one; both agree with an
# independent integration of the issue's equations (law_oracle.py, scipy); a disturbance
# injected at run time into the dvoc node replays bit for bit; bad node types exit 2 before any
# process starts, naming node and key.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
D=$SRC/tests/data/scenarios
ORACLE=$SRC/tests/integration/law_oracle.py

same_as_reference() { # NAME SCENARIO [run_scenario flags]: DDS run == vsm-reference
  local name=$1 scn=$2
  shift 2
  check "$name: vsm-reference exits 0" "$BIN/vsm-reference" "$scn" --out "$TMP/$name-ref" --quiet
  check "$name: the DDS run exits 0" "$RS" "$scn" --out "$TMP/$name" --quiet "$@"
  check "$name: DDS == reference, bit for bit" cmp "$TMP/$name/trajectory.csv" "$TMP/$name-ref/trajectory.csv"
}

# 1. the mixed fleet: four rounds, the rows' frequencies and types
same_as_reference mixed4 "$D/mixed4.json"
check "mixed4: the exchange is four-round (got $(jget "$TMP/mixed4/summary.json" exchange))" \
  test "$(jget "$TMP/mixed4/summary.json" exchange)" = four-round
types=""
for k in 0 1 2 3; do types+="$(jget "$TMP/mixed4/summary.json" nodes.$k.type) "; done
check "summary.json nodes[].type: $types" test "$types" = "vsm droop dvoc sg "
check "the dvoc node's frequency jumps with the step at t = 0.5 (algebraic)" \
  awk -F, '$1 == "0.5" && $2 == 3 { found = 1; exit !($4 != 0) } END { if (!found) exit 1 }' "$TMP/mixed4/trajectory.csv"
if /usr/bin/python3 -c 'import numpy, scipy' 2>/dev/null; then
  check "mixed4 agrees with scipy on the issue's equations" \
    /usr/bin/python3 "$ORACLE" "$D/mixed4.json" "$TMP/mixed4/trajectory.csv" --summary "$TMP/mixed4/summary.json" --tol 1e-8
else
  echo "skip: /usr/bin/python3 has no numpy/scipy: no oracle"
fi

# 2. zoh, and delays with jitter, loss and one undelayed link (samples of the same step)
same_as_reference zoh "$D/mixed4_zoh.json"
check "zoh: the exchange says so" test "$(jget "$TMP/zoh/summary.json" exchange)" = zoh
same_as_reference delay "$D/mixed4_delay.json"

# 3. dynamic laws only: one round per step, equal to two rounds
same_as_reference dyn "$D/mixed_dyn.json"
check "dyn: one-round exchange (got $(jget "$TMP/dyn/summary.json" exchange))" test "$(jget "$TMP/dyn/summary.json" exchange)" = one-round
check "dyn, two rounds: exits 0" env VSM_EXCHANGE=two-round "$RS" "$D/mixed_dyn.json" --out "$TMP/dyn2" --quiet
check "dyn: two rounds == one round" cmp "$TMP/dyn/trajectory.csv" "$TMP/dyn2/trajectory.csv"
if /usr/bin/python3 -c 'import numpy, scipy' 2>/dev/null; then
  check "dyn agrees with scipy" /usr/bin/python3 "$ORACLE" "$D/mixed_dyn.json" "$TMP/dyn/trajectory.csv" --tol 1e-8
fi

# 4. run-time injection into the dvoc node (four-round), replayed
"$RS" "$D/mixed4.json" --out "$TMP/live" --run 4e11 --t-end inf --realtime 1 --quiet >"$TMP/live.out" 2>&1 &
live=$!
BG_PIDS+=("$live")
check "the live run is under way" wait_rows "$TMP/live"
rc=0; ack=$("$BIN/vsm-inject" --run 4e11 --node 3 --dp 0.25 --unbalanced --timeout 5 2>&1) || rc=$?
check "vsm-inject --dp into the dvoc node (exit $rc): $ack" test "$rc" = 0
sleep 0.3 # not an event: the run goes on with the injection in force, for the replay below
rc=0; msg=$("$BIN/vsm-inject" --run 4e11 --stop --timeout 5 2>&1) || rc=$?
check "stop (exit $rc): $msg" test "$rc" = 0
rc=0; wait "$live" || rc=$?
check "the live run exits 0 (got $rc)" test "$rc" = 0
check "events.csv has the injection" grep -q ",dP,3,0.25,false,vsm-inject" "$TMP/live/events.csv"
check "replayed in-process, bit for bit" "$BIN/vsm-reference" "$D/mixed4.json" --replay "$TMP/live/events.csv" --out "$TMP/live-ref" --quiet
check "the replay equals the live run" cmp "$TMP/live/trajectory.csv" "$TMP/live-ref/trajectory.csv"
check "no process left (live run)" none_alive "$TMP/live/pids"

# 5. bad node types: exit 2, one line naming node and key, no process started
bad() { # WHAT EXPECTED-SUBSTRING SED-EXPRESSION (an edit of mixed4.json)
  local what=$1 want=$2 rc=0 msg
  sed "$3" "$D/mixed4.json" >"$TMP/bad.json"
  msg=$("$RS" "$TMP/bad.json" --out "$TMP/bad-out" --quiet 2>&1) || rc=$?
  check "$what: exit 2 (got $rc)" test "$rc" = 2
  check "$what: names it: $(head -1 <<<"$msg")" contains "$msg" "$want"
  check "$what: no process was started" test ! -e "$TMP/bad-out/pids"
}
bad "unknown type" 'nodes[2].type must be "vsm", "droop", "dvoc" or "sg" (got "vco")' 's/"type": "dvoc"/"type": "vco"/'
bad "M on a droop node" 'nodes[1].M is not a parameter of type "droop" (a droop node takes mp, tau_f)' 's/"type": "droop", /"type": "droop", "M": 2, /'
bad "tau_f < 0" 'nodes[1].tau_f must be >= 0 (got -0.5)' 's/"tau_f": 0.0/"tau_f": -0.5/'
bad "eta = 0" 'nodes[2].eta must be > 0 (got 0)' 's/"eta": 0.3/"eta": 0/'
bad "T_g missing" 'nodes[3]: missing required key "T_g" (a sg node takes it)' 's/, "T_g": 0.5//'
finish
