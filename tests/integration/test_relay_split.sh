#!/usr/bin/env bash
# test_relay_split: the relay in two processes (run_scenario.sh --relay-split,
# relay/vsm_relay_half.h). A bridged run whose relay is split equals vsm-reference at tolerance 0
# in every exchange (one-round all-to-all, two-round with delays, jitter and loss, four-round
# with a mixed fleet); each half discovers only its own nodes; the relay killed (-9) or stopped
# (-STOP) mid-run aborts the run naming it, and its second half killed fails the run, with
# nothing left behind either way; a node of the second half killed is named by the coordinator;
# bad values of --relay-split and of the relay's split
# variables are usage errors (exit 2) naming them. (The auto rule, 100 nodes and more, is
# test_scale's 118-node all-to-all run.)
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
D=$SRC/tests/data/scenarios

gone() { # gone PID: it has ended, or does within 10 s (killed with its parent, it may still be exiting)
  local i
  [[ -n $1 ]] || return 1
  for ((i = 0; i < 100; i++)); do
    alive "$1" || return 0
    sleep 0.1
  done
  return 1
}
half_pid() { sed -n 's/.*its second half (pid \([0-9]*\)).*/\1/p' "$1/logs/relay.log" | head -n 1; }
SPLIT=(--bridge on --relay-split on)

# --- one-round, all-to-all 12: six nodes each
a2a 12 0.4 relay >"$TMP/a12.json"
check "all-to-all 12, split: exits 0" "$RS" "$TMP/a12.json" --out "$TMP/a12" --quiet "${SPLIT[@]}"
check "all-to-all 12, split: the relay says so" \
  grep -Eq "split: this relay discovers 6 nodes, its second half \(pid [0-9]+\) the other 6" "$TMP/a12/logs/relay.log"
check "all-to-all 12, split: summary says one-round, relay" test "$(jget "$TMP/a12/summary.json" exchange)" = "one-round, relay"
check "all-to-all 12, split: equal to vsm-reference" same_as_reference "$TMP/a12.json" "$TMP/a12"
check "all-to-all 12, split: the relay bundled every step and passed every node's Joins on ($(grep -o "[0-9]* bundles.*Configs" "$TMP/a12/logs/relay.log"))" \
  grep -q "relay: 400 bundles up to step 399; passed on 36 Joins, 12 Configs" "$TMP/a12/logs/relay.log"
check "all-to-all 12, split: the second half said its memory" grep -Eq "the second half \(pid [0-9]+\) max RSS [0-9.]+ MB" "$TMP/a12/logs/relay.log"
check "all-to-all 12, split: no warning from the coordinator ($(grep -m1 warning "$TMP/a12/logs/coordinator.log"))" bash -c '! grep -q "warning" "$1"' _ "$TMP/a12/logs/coordinator.log"
check "all-to-all 12, split: the coordinator dropped nothing ($(grep -m1 dropped "$TMP/a12/logs/coordinator.log"))" bash -c '! grep -q "dropped" "$1"' _ "$TMP/a12/logs/coordinator.log"
h=$(half_pid "$TMP/a12")
check "all-to-all 12, split: the second half is gone" gone "$h"
check "all-to-all 12, split: nothing left" none_alive "$TMP/a12/pids"
# each half discovers only its nodes (and the relay the coordinator): Cyclone's traces of both
rm -rf "$TMP/tr"
mkdir -p "$TMP/tr"
check "all-to-all 12, split, traced: exits 0" env VSM_DDS_TRACE="$TMP/tr/t-\${CYCLONEDDS_PID}.log" \
  "$RS" "$TMP/a12.json" --out "$TMP/a12t" --quiet "${SPLIT[@]}"
relay=$(pid_of "$TMP/a12t" relay) h=$(half_pid "$TMP/a12t")
peers_of() { grep -o "SPDP ST0 [0-9a-f:]*" "$1" 2>/dev/null | sort -u | wc -l; }
# (a new peer's first SPDP: one line per participant it discovered)
check "split, traced: the relay discovered its 6 nodes and the coordinator, not the other 6 ($(peers_of "$TMP/tr/t-$relay.log"))" \
  test "$(peers_of "$TMP/tr/t-$relay.log")" = 7
check "split, traced: its second half discovered its 6 nodes only ($(peers_of "$TMP/tr/t-$h.log"))" \
  test "$(peers_of "$TMP/tr/t-$h.log")" = 6
check "split, traced: the second half has the relay's writer limit and receive buffers" \
  bash -c 'grep -q "Internal/Watermarks/WhcHighInit/#text: 100 KiB" "$1" && grep -q "Sizing/ReceiveBufferSize/#text: 140 KiB" "$1"' _ "$TMP/tr/t-$h.log"
check "split, traced: and no participant index" grep -q "ParticipantIndex/#text: none" "$TMP/tr/t-$h.log"

# --- every exchange through a split relay (two nodes each)
for s in delay_ring ring4_lossy mixed4; do
  "$BIN/vsm-scenario" "$D/$s.json" --set exchange=relay --out "$TMP/$s.json"
  check "$s, split: exits 0" "$RS" "$TMP/$s.json" --out "$TMP/$s" --quiet "${SPLIT[@]}"
  check "$s, split: the relay split" grep -q "split: this relay discovers 2 nodes" "$TMP/$s/logs/relay.log"
  check "$s, split: equal to vsm-reference" same_as_reference "$TMP/$s.json" "$TMP/$s"
done
check "delay_ring, split: two-round, relay" test "$(jget "$TMP/delay_ring/summary.json" exchange)" = "two-round, relay"
check "mixed4, split: four-round, relay" test "$(jget "$TMP/mixed4/summary.json" exchange)" = "four-round, relay"

# --- losses mid-run: the relay (-9, -STOP), its second half (-9), one of the second half's nodes
a2a 12 60 relay >"$TMP/long.json"
# node 12's layout position (the second half has positions 7..12)
check "node 12 is one of the second half's (layout position 12)" \
  test "$("$BIN/vsm-coordinator" --dds-layout "$TMP/long.json" | awk '$1 == 12 { print $2 }')" = 12
for how in KILL STOP HALF NODE; do
  out=$TMP/lost-$how
  "$RS" "$TMP/long.json" --out "$out" --quiet "${SPLIT[@]}" >"$out.log" 2>&1 &
  rs=$!
  BG_PIDS+=("$rs")
  relay="" h=""
  if wait_clock "$out"; then
    relay=$(pid_of "$out" relay) h=$(half_pid "$out")
  fi
  check "$how: the relay (pid ${relay:-none}) and its second half (pid ${h:-none}) run" test -n "$relay" -a -n "$h"
  check "$how: the second half is the relay's child" test "$(awk '/^PPid:/ { print $2 }' "/proc/${h:-0}/status" 2>/dev/null)" = "$relay"
  victim=$(pid_of "$out" node-12)
  case $how in
    HALF) [[ -z $h ]] || kill -KILL "$h" ;;
    NODE) [[ -z $victim ]] || kill -KILL "$victim" ;;
    *) [[ -z $relay ]] || kill "-$how" "$relay" ;;
  esac
  rc=0
  wait "$rs" || rc=$?
  [[ $how != STOP || -z $relay ]] || kill -CONT "$relay" 2>/dev/null || true
  check "$how: the run fails (exit 1, got $rc)" test "$rc" = 1
  why=$(grep -o '"reason":.*' "$out/summary.json" 2>/dev/null)
  check "$how: aborted" test "$(jget "$out/summary.json" status)" = aborted
  if [[ $how == NODE ]]; then
    check "NODE: the reason names node 12 ($why)" grep -Eq '"reason":[[:space:]]*"node 12 \(pid '"$victim"'\) was lost at step' "$out/summary.json"
  else
    check "$how: the reason names the relay ($why)" grep -Eq '"reason":[[:space:]]*"the relay \(pid '"$relay"'\) was lost at step' "$out/summary.json"
  fi
  [[ $how != HALF ]] ||
    check "HALF: the relay's log names its second half" grep -q "lost the relay's second half (pid $h)" "$out/logs/relay.log"
  check "$how: nothing left" none_alive "$out/pids"
  check "$how: the second half is gone" gone "$h"
done

# --- bad input
rc=0
msg=$("$RS" "$TMP/a12.json" --out "$TMP/bad" --relay-split sometimes 2>&1) || rc=$?
check "--relay-split sometimes: exit 2 (got $rc)" test "$rc" = 2
check "--relay-split sometimes: one line naming the flag" contains "$msg" "--relay-split must be auto, on or off (got 'sometimes'"
rc=0
msg=$(VSM_RELAY_SPLIT=maybe "$RS" "$TMP/a12.json" --out "$TMP/bad" 2>&1) || rc=$?
check "VSM_RELAY_SPLIT=maybe: exit 2 (got $rc)" test "$rc" = 2
check "VSM_RELAY_SPLIT=maybe: names it" contains "$msg" "VSM_RELAY_SPLIT sets the default"
rc=0
msg=$(VSM_RELAY_HALF_IDS=3,x VSM_RELAY_HALF_PEERS=5 "$BIN/vsm-relay" --run 1 --start-timeout 1 2>&1) || rc=$?
check "VSM_RELAY_HALF_IDS=3,x: vsm-relay exits 2 (got $rc)" test "$rc" = 2
check "VSM_RELAY_HALF_IDS=3,x: names it" contains "$msg" "VSM_RELAY_HALF_IDS must be a comma-separated list of distinct node ids (got '3,x')"
rc=0
msg=$(VSM_RELAY_HALF_IDS=3 "$BIN/vsm-relay" --run 1 --start-timeout 1 2>&1) || rc=$?
check "VSM_RELAY_HALF_IDS without its peers: exit 2 (got $rc)" test "$rc" = 2
check "VSM_RELAY_HALF_IDS without its peers: names VSM_RELAY_HALF_PEERS" contains "$msg" "VSM_RELAY_HALF_PEERS"
finish
