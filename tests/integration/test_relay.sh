#!/usr/bin/env bash
# test_relay: the relay of dense runs (relay/vsm_relay.h, docs/protocol.md section 3). Relayed
# runs equal vsm-reference at tolerance 0 in every exchange (one-round chosen by auto on an
# all-to-all network; two-round with delays, jitter and loss; four-round with a mixed fleet;
# zoh), and equal the direct run of the same scenario; a ring stays direct under auto. A relay
# killed (-9) or stopped (-STOP) mid-run aborts the run naming it (exit 1), with nothing left
# behind (the spawner forks the relay beside the nodes, --spawn exec runs vsm-relay); a relay
# started by hand for a run without one is refused (exit 2); a bad "exchange"
# value and bad vsm-relay flags are usage errors (exit 2) naming the key or flag.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
D=$SRC/tests/data/scenarios

# with_exchange IN OUT VALUE: the scenario with "exchange" set
with_exchange() { "$BIN/vsm-scenario" "$1" --set exchange="$3" --out "$2"; }

# --- auto: all-to-all 10 goes through the relay, bit-identical to the reference and to direct
a2a 10 0.5 >"$TMP/a10.json"
check "all-to-all 10 (auto): exits 0" "$RS" "$TMP/a10.json" --out "$TMP/a10" --quiet
check "all-to-all 10 (auto): summary says one-round, relay" test "$(jget "$TMP/a10/summary.json" exchange)" = "one-round, relay"
check "all-to-all 10 (auto): the coordinator says why" grep -q "through the relay (auto: a mean two-hop neighbourhood of 9.0 nodes >= 5)" "$TMP/a10/logs/coordinator.log"
check "all-to-all 10 (auto): equal to vsm-reference" same_as_reference "$TMP/a10.json" "$TMP/a10"
check "all-to-all 10 (auto): the relay bundled every step" grep -q "relay: 500 bundles up to step 499" "$TMP/a10/logs/relay.log"
a2a 10 0.5 direct >"$TMP/a10d.json"
check "all-to-all 10 direct: exits 0" "$RS" "$TMP/a10d.json" --out "$TMP/a10d" --quiet
check "all-to-all 10 direct: summary says one-round" test "$(jget "$TMP/a10d/summary.json" exchange)" = "one-round"
check "all-to-all 10: direct and relay give the same trajectory" cmp -s "$TMP/a10/trajectory.csv" "$TMP/a10d/trajectory.csv"
check "direct: no relay process" test ! -e "$TMP/a10d/logs/relay.log"
# Through the relay a node says its links' latencies once for all of them (VSM_LATENCY_EVERY_LINK,
# transport/vsm_codec.h): summary.json still lists every incoming link, in the direct run's
# order, each with its own samples and latencies.
links() { python3 -c 'import json, sys
for l in json.load(open(sys.argv[1]))["latency"]: print(l["from"], l["to"])' "$1"; }
counted() { # counted SUMMARY SAMPLES: every link has SAMPLES samples and positive latencies
  python3 -c 'import json, sys
ls = json.load(open(sys.argv[1]))["latency"]
sys.exit(not ls or any(l["samples"] != int(sys.argv[2]) or not l["median_s"] > 0 or not l["p99_s"] >= l["median_s"] for l in ls))' "$1" "$2"
}
same_links() { # same_links A B N: the same N links (from, to) in the same order
  cmp -s <(links "$1") <(links "$2") && test "$(links "$1" | wc -l)" = "$3"
}
check "all-to-all 10: the relay run lists the direct run's 90 links, in its order" \
  same_links "$TMP/a10/summary.json" "$TMP/a10d/summary.json" 90
check "all-to-all 10 through the relay: each link counted its 2 x 500 samples" counted "$TMP/a10/summary.json" 1000
check "all-to-all 10 through the relay: every node said its latencies once" \
  grep -q "latencies: 10 of 10 nodes said them once for all their links" "$TMP/a10/logs/coordinator.log"
check "all-to-all 10 direct: no node did" bash -c '! grep -q "said them once" "$1"' _ "$TMP/a10d/logs/coordinator.log"
# uneven degrees and ids that are not 1..N (the coordinator lists each node's links from its plan)
uneven='{"name":"uneven","dt":0.001,"t_end":0.3,"output_interval":0.01,"controller":"pi_washout","exchange":"%s",
"nodes":[{"id":7,"M":1.1,"D":1.2,"P":0.5,"Kp":2,"Ki":1,"tau":1},{"id":3,"M":1.3,"D":1.0,"P":-0.5,"Kp":2,"Ki":1,"tau":1},
{"id":12,"M":1.2,"D":1.1,"P":0.25,"Kp":2,"Ki":1,"tau":1},{"id":5,"M":1.4,"D":1.2,"P":-0.25,"Kp":2,"Ki":1,"tau":1},
{"id":9,"M":1.0,"D":1.3,"P":0,"Kp":2,"Ki":1,"tau":1}],
"coupling":{"edges":[{"i":7,"j":3,"K":3},{"i":3,"j":12,"K":2},{"i":12,"j":5,"K":4},{"i":5,"j":9,"K":3},{"i":7,"j":12,"K":2},{"i":3,"j":5,"K":1}]},
"disturbances":[{"t":0.1,"node":7,"dP":0.5,"balanced":true}]}'
for ex in relay direct; do
  # shellcheck disable=SC2059  # the scenario is the format
  printf "$uneven\n" "$ex" >"$TMP/uneven-$ex.json"
  check "uneven degrees ($ex): exits 0" "$RS" "$TMP/uneven-$ex.json" --out "$TMP/uneven-$ex" --quiet
done
check "uneven degrees: the relay run lists the direct run's 12 links, in its order" \
  same_links "$TMP/uneven-relay/summary.json" "$TMP/uneven-direct/summary.json" 12
check "uneven degrees through the relay: each link counted its 2 x 300 samples" counted "$TMP/uneven-relay/summary.json" 600
check "uneven degrees: equal to vsm-reference" same_as_reference "$TMP/uneven-relay.json" "$TMP/uneven-relay"
# --spawn exec: the relay is its own vsm-relay process (forked by the spawner otherwise)
check "all-to-all 10, --spawn exec: exits 0" "$RS" "$TMP/a10.json" --out "$TMP/a10x" --quiet --spawn exec
check "all-to-all 10, --spawn exec: the same trajectory" cmp -s "$TMP/a10/trajectory.csv" "$TMP/a10x/trajectory.csv"
check "all-to-all 10, --spawn exec: the relay bundled every step" grep -q "relay: 500 bundles up to step 499" "$TMP/a10x/logs/relay.log"
check "all-to-all 10, --spawn fork: the spawner forked the relay" grep -q '^relay [0-9]*$' "$TMP/a10/logs/.spawned"
check "all-to-all 10, --spawn exec: no spawner" test ! -e "$TMP/a10x/logs/.spawned"

# --- a ring stays direct under auto
check "ring6 (auto): exits 0" "$RS" "$D/ring6_pi.json" --out "$TMP/ring" --quiet
check "ring6 (auto): direct" test "$(jget "$TMP/ring/summary.json" exchange)" = "one-round"

# --- every exchange through the relay
for s in delay_ring ring4_lossy mixed4 mixed4_delay mixed4_zoh; do
  with_exchange "$D/$s.json" "$TMP/$s.json" relay
  check "$s through the relay: exits 0" "$RS" "$TMP/$s.json" --out "$TMP/$s" --quiet
  check "$s through the relay: equal to vsm-reference" same_as_reference "$TMP/$s.json" "$TMP/$s"
done
check "delay_ring: two-round, relay" test "$(jget "$TMP/delay_ring/summary.json" exchange)" = "two-round, relay"
check "ring4_lossy (jitter, loss): two-round, relay" test "$(jget "$TMP/ring4_lossy/summary.json" exchange)" = "two-round, relay"
check "mixed4: four-round, relay" test "$(jget "$TMP/mixed4/summary.json" exchange)" = "four-round, relay"
check "mixed4_zoh: zoh, relay" test "$(jget "$TMP/mixed4_zoh/summary.json" exchange)" = "zoh, relay"
# the two-round exchange through the relay takes the neighbours from the Config, not the
# Network: its links too as a direct run lists them (a direct run's counts may be short by
# the samples that came too late to be used, so they are not compared)
with_exchange "$D/delay_ring.json" "$TMP/delay_ring_d.json" direct
check "delay_ring direct: exits 0" "$RS" "$TMP/delay_ring_d.json" --out "$TMP/delay_ring_d" --quiet
check "delay_ring: the relay run lists the direct run's 8 links, in its order" \
  same_links "$TMP/delay_ring/summary.json" "$TMP/delay_ring_d/summary.json" 8
check "delay_ring through the relay: every node said its latencies once" \
  grep -q "latencies: 4 of 4 nodes said them once for all their links" "$TMP/delay_ring/logs/coordinator.log"
check "delay_ring through the relay: each link counted its 2 x 500 samples (State and Stage)" \
  counted "$TMP/delay_ring/summary.json" 1000

# --- the relay killed, and stopped, mid-run: the run aborts naming it, nothing is left
a2a 10 60 >"$TMP/long.json"
for how in KILL STOP; do
  out=$TMP/lost-$how
  "$RS" "$TMP/long.json" --out "$out" --quiet >"$out.log" 2>&1 &
  rs=$!
  BG_PIDS+=("$rs")
  relay=""
  # the spawner forks the relay beside the nodes (nodes/vsm_spawn.h) and says its pid
  if wait_clock "$out"; then
    relay=$(pid_of "$out" relay)
  fi
  check "SIG$how: the spawner started the relay (pid ${relay:-none})" test -n "$relay"
  check "SIG$how: the relay is the spawner's child" test "$(awk '/^PPid:/ { print $2 }' "/proc/${relay:-0}/status" 2>/dev/null)" = "$(pid_of "$out" spawner)"
  check "SIG$how: ps shows it as the relay" grep -q "^vsm-relay run " <(ps -o args= -p "${relay:-0}")
  [[ -z $relay ]] || kill "-$how" "$relay"
  rc=0
  wait "$rs" || rc=$?
  [[ $how != STOP || -z $relay ]] || kill -CONT "$relay" 2>/dev/null || true
  check "SIG$how to the relay: the run fails (exit 1, got $rc)" test "$rc" = 1
  check "SIG$how to the relay: aborted" test "$(jget "$out/summary.json" status)" = aborted
  check "SIG$how to the relay: the reason names it" grep -Eq '"reason":[[:space:]]*"the relay \(pid '"$relay"'\) was lost at step' "$out/summary.json"
  check "SIG$how to the relay: nothing left" none_alive "$out/pids"
done

# --- a relay for a run that has none is refused; bad input
"$RS" "$D/ring6_pi.json" --out "$TMP/norelay" --quiet --t-end inf --run 5eed1 >"$TMP/norelay.log" 2>&1 &
rs=$!
BG_PIDS+=("$rs")
if wait_clock "$TMP/norelay"; then
  rc=0
  "$BIN/vsm-relay" --run 5eed1 --start-timeout 10 >"$TMP/hand-relay.log" 2>&1 || rc=$?
  check "a relay for a direct run: refused (exit 2, got $rc)" test "$rc" = 2
  check "a relay for a direct run: says why" grep -q "run 0005eed1 has no relay" "$TMP/hand-relay.log"
else
  fail "the direct run for the hand-started relay did not start"
fi
kill -TERM "$rs" 2>/dev/null || true
wait "$rs" 2>/dev/null || true
sed 's/^{/{"exchange":"bundled",/' "$D/ring6_pi.json" >"$TMP/bad.json" # (vsm-scenario refuses it too)
rc=0
msg=$("$RS" "$TMP/bad.json" --out "$TMP/bad" 2>&1) || rc=$?
check "a bad exchange: usage error (exit 2, got $rc)" test "$rc" = 2
check "a bad exchange: one line naming the key" contains "$msg" 'exchange must be "auto", "direct" or "relay" (got "bundled")'
rc=0
msg=$("$BIN/vsm-relay" --bogus 2>&1) || rc=$?
check "vsm-relay --bogus: exit 2 (got $rc)" test "$rc" = 2
check "vsm-relay --bogus: names the flag" contains "$msg" "--bogus"
check "vsm-relay --help: exit 0" "$BIN/vsm-relay" --help
finish
