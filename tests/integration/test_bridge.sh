#!/usr/bin/env bash
# test_bridge: bridged runs (docs/protocol.md section 2, "Bridged runs";
# relay/vsm_relay_bridge.h). With --bridge on the relay carries the handshake and the clock,
# and the discovery layout hides the nodes from the coordinator: a ring (direct exchange, a
# relay that only bridges) and an all-to-all network (relayed exchange) equal vsm-reference at
# tolerance 0, as do the two-round exchange with delays and the four-round one with a mixed
# fleet; --bridge auto bridges 80 nodes, not 79. The coordinator does not see the nodes: the relay killed takes the whole run with it,
# named by the coordinator, even in a ring, where nothing else needs it. A node killed or
# stopped is still named (its loss comes through the relay), the coordinator killed ends
# every node and the relay, a process claiming a taken id is still refused, and nothing is
# left behind. --bridge auto leaves small runs alone; bad values are usage errors (exit 2).
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
D=$SRC/tests/data/scenarios
bridged() { grep -q "^vsm-coordinator: bridged: the relay carries" "$1/logs/coordinator.log"; }

# --- a ring: direct exchange, a relay that only bridges
"$SRC/scenarios/make_network.sh" --topology ring --nodes 8 --steps 400 --out "$TMP/ring8.json" >/dev/null
check "ring8 bridged: exits 0" "$RS" "$TMP/ring8.json" --out "$TMP/r8" --quiet --bridge on
check "ring8 bridged: the coordinator says so" bridged "$TMP/r8"
check "ring8 bridged: the exchange stays direct" test "$(jget "$TMP/r8/summary.json" exchange)" = "one-round"
check "ring8 bridged: equal to vsm-reference" same_as_reference "$TMP/ring8.json" "$TMP/r8"
check "ring8 bridged: the relay passed on every hello, ready and goodbye, and every Config" \
  grep -q "passed on 24 Joins, 8 Configs" "$TMP/r8/logs/relay.log"
check "ring8 bridged: the relay gathered no bundle" grep -q "relay: 0 bundles" "$TMP/r8/logs/relay.log"
check "ring8 bridged: nothing left" none_alive "$TMP/r8/pids"
check "ring8 --bridge off: exits 0" "$RS" "$TMP/ring8.json" --out "$TMP/r8o" --quiet --bridge off
check "ring8 --bridge off: not bridged, no relay" bash -c '! grep -q "bridged:" "$1/logs/coordinator.log" && test ! -e "$1/logs/relay.log"' _ "$TMP/r8o"
check "ring8: bridged and not, the same trajectory" cmp -s "$TMP/r8/trajectory.csv" "$TMP/r8o/trajectory.csv"
check "ring8 --bridge auto (8 nodes): not bridged" "$RS" "$TMP/ring8.json" --out "$TMP/r8a" --quiet
check "ring8 --bridge auto: no relay" test ! -e "$TMP/r8a/logs/relay.log"

# --- --bridge auto: 80 nodes and more are bridged, 79 are not (a short ring)
for n in 79 80; do
  "$SRC/scenarios/make_network.sh" --topology ring --nodes "$n" --steps 50 --out "$TMP/ring$n.json" >/dev/null
  check "ring$n (auto): exits 0" "$RS" "$TMP/ring$n.json" --out "$TMP/r$n" --quiet
done
check "ring80 (auto): bridged" bridged "$TMP/r80"
check "ring80 (auto): equal to vsm-reference" same_as_reference "$TMP/ring80.json" "$TMP/r80"
check "ring79 (auto): not bridged, no relay" bash -c '! grep -q "bridged:" "$1/logs/coordinator.log" && test ! -e "$1/logs/relay.log"' _ "$TMP/r79"

# --- all-to-all: the relayed exchange, bridged too; and the other exchanges
"$SRC/scenarios/make_network.sh" --topology all --nodes 10 --steps 400 --out "$TMP/all10.json" >/dev/null
check "all10 bridged: exits 0" "$RS" "$TMP/all10.json" --out "$TMP/a10" --quiet --bridge on
check "all10 bridged: the coordinator says so" bridged "$TMP/a10"
check "all10 bridged: one-round, relay" test "$(jget "$TMP/a10/summary.json" exchange)" = "one-round, relay"
check "all10 bridged: equal to vsm-reference" same_as_reference "$TMP/all10.json" "$TMP/a10"
check "all10 bridged: the relay bundled every step" grep -q "relay: 400 bundles up to step 399" "$TMP/a10/logs/relay.log"
for s in delay_ring mixed4; do
  check "$s bridged: exits 0" "$RS" "$D/$s.json" --out "$TMP/$s" --quiet --bridge on
  check "$s bridged: equal to vsm-reference" same_as_reference "$D/$s.json" "$TMP/$s"
done
check "delay_ring bridged: two-round" test "$(jget "$TMP/delay_ring/summary.json" exchange)" = "two-round"
check "mixed4 bridged: four-round" test "$(jget "$TMP/mixed4/summary.json" exchange)" = "four-round"

# --- failures: the relay, a node, the coordinator
"$SRC/scenarios/make_network.sh" --topology ring --nodes 8 --steps 60000 --out "$TMP/long.json" >/dev/null
# start RUNDIR: a long bridged ring, paced, in the background (rs: the launcher's PID)
start() {
  "$RS" "$TMP/long.json" --out "$1" --quiet --bridge on --realtime 1 >"$1.log" 2>&1 &
  rs=$!
  BG_PIDS+=("$rs")
  wait_rows "$1" 60 0.05
}
for how in KILL STOP; do
  out=$TMP/relay-$how
  check "relay SIG$how: the bridged run is under way" start "$out"
  relay=$(pid_of "$out" relay)
  check "relay SIG$how: there is a relay (pid ${relay:-none})" test -n "$relay"
  [[ -z $relay ]] || kill "-$how" "$relay"
  rc=0
  wait "$rs" || rc=$?
  [[ $how != STOP || -z $relay ]] || kill -CONT "$relay" 2>/dev/null || true
  check "relay SIG$how: the run fails (exit 1, got $rc)" test "$rc" = 1
  check "relay SIG$how: the reason names the relay, not a node" \
    grep -Eq '"reason":[[:space:]]*"the relay \(pid '"$relay"'\) was lost at step' "$out/summary.json"
  check "relay SIG$how: node 3 says it lost the coordinator" grep -q "lost the coordinator" "$out/logs/node-3.log"
  check "relay SIG$how: nothing left" none_alive "$out/pids"
done
for how in KILL STOP; do
  out=$TMP/node-$how
  check "node SIG$how: the bridged run is under way" start "$out"
  victim=$(pid_of "$out" node-5)
  [[ -z $victim ]] || kill "-$how" "$victim"
  rc=0
  wait "$rs" || rc=$?
  [[ $how != STOP || -z $victim ]] || kill -CONT "$victim" 2>/dev/null || true
  check "node SIG$how: the run fails (exit 1, got $rc)" test "$rc" = 1
  check "node SIG$how: the coordinator names node 5: $(jget "$out/summary.json" reason)" \
    grep -Eq '"reason":[[:space:]]*"node 5 \(pid '"$victim"'\) was lost at step' "$out/summary.json"
  check "node SIG$how: nothing left" none_alive "$out/pids"
done
out=$TMP/coord
check "coordinator -9: the bridged run is under way" start "$out"
kill -KILL "$(pid_of "$out" coordinator)"
rc=0
wait "$rs" || rc=$?
check "coordinator -9: the run fails (got $rc)" test "$rc" -ne 0
check "coordinator -9: the relay says it lost the coordinator" grep -q "lost the coordinator" "$out/logs/relay.log"
for i in 1 4 8; do
  check "coordinator -9: node $i says it lost the coordinator" grep -q "lost the coordinator" "$out/logs/node-$i.log"
done
check "coordinator -9: nothing left" none_alive "$out/pids"

# --- a second process claiming node 2 of a bridged run is refused (the refusal comes to it
# directly and through the relay: it discovers everyone), and the run, stopped later, still
# ends well, node 2's goodbye included (the relay counts a node as gone by the Join the
# coordinator accepted, not by its id alone; that the refused one's going could end the
# relay's wait early is a race this test does not force)
"$RS" "$TMP/long.json" --out "$TMP/dup" --quiet --bridge on --realtime 1 --t-end inf --run b41d9e >"$TMP/dup.log" 2>&1 &
rs=$!
BG_PIDS+=("$rs")
if wait_clock "$TMP/dup"; then
  rc=0
  "$BIN/vsm-node" --id 2 --run b41d9e --start-timeout 20 >"$TMP/dup-node.log" 2>&1 || rc=$?
  check "a taken id in a bridged run: refused (exit 2, got $rc)" test "$rc" = 2
  check "a taken id in a bridged run: says why" grep -q "node 2 is already taken by pid" "$TMP/dup-node.log"
  check "then stopped: vsm-inject --stop is answered" "$BIN/vsm-inject" --stop --run b41d9e --timeout 20
else
  fail "the bridged run for the duplicate id did not start"
fi
rc=0
wait "$rs" 2>/dev/null || rc=$?
check "the run with a refused duplicate: exits 0 (got $rc)" test "$rc" = 0
check "the run with a refused duplicate: no node lost" bash -c '! grep -q "was lost" "$1"' _ "$TMP/dup/logs/coordinator.log"
check "the run with a refused duplicate: node 2 left with its latencies" \
  bash -c 'tr -d " \t\n" <"$1" | grep -q "\"to\":2,"' _ "$TMP/dup/summary.json"
check "duplicate id: nothing left" none_alive "$TMP/dup/pids"

# --- bad values
rc=0
msg=$("$RS" "$TMP/ring8.json" --out "$TMP/bad" --bridge sometimes 2>&1) || rc=$?
check "--bridge sometimes: exit 2 (got $rc)" test "$rc" = 2
check "--bridge sometimes: one line naming the flag" contains "$msg" "--bridge must be auto, on or off (got 'sometimes'"
rc=0
msg=$(VSM_BRIDGE=maybe "$RS" "$TMP/ring8.json" --out "$TMP/bad" 2>&1) || rc=$?
check "VSM_BRIDGE=maybe: exit 2 (got $rc)" test "$rc" = 2
check "VSM_BRIDGE=maybe: names the variable" contains "$msg" "VSM_BRIDGE sets the default"
rc=0
msg=$(VSM_DDS_BRIDGE=2 "$BIN/vsm-coordinator" "$TMP/ring8.json" --out "$TMP/bad" 2>&1) || rc=$?
check "VSM_DDS_BRIDGE=2: the coordinator exits 2 (got $rc)" test "$rc" = 2
check "VSM_DDS_BRIDGE=2: names the variable" contains "$msg" "VSM_DDS_BRIDGE must be 0 or 1 (got '2')"
finish
