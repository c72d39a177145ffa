#!/usr/bin/env bash
# Bad input is refused before any process starts, with one line naming the file, field and
# rule, and exit status 2; wrong flags on every binary are usage errors (exit 2).
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
base=$SRC/scenarios/paper_pi.json

# scenario variants: "description|sed expression|expected text in the message"
cases=(
  "M <= 0|s/\"M\": 3.0/\"M\": -1/|nodes[1].M must be > 0 (got -1)"
  "D < 0|s/\"D\": 3.0, \"P\": 0.6/\"D\": -2, \"P\": 0.6/|nodes[0].D must be >= 0"
  "unknown key|s/\"dt\"/\"dtt\"/|unknown key \"dtt\""
  "missing key|s/\"t_end\": 20.0,//|missing required key \"t_end\""
  "wrong type|s/\"dt\": 0.001/\"dt\": \"fast\"/|dt must be a number (got string)"
  "duplicate id|s/\"id\": 3/\"id\": 2/|nodes[2].id duplicates nodes[1].id"
  "unknown disturbance node|s/\"node\": 1/\"node\": 9/|disturbances[0].node names unknown node 9"
  "dt <= 0|s/\"dt\": 0.001/\"dt\": 0/|dt must be > 0"
  "t_end < dt|s/\"t_end\": 20.0/\"t_end\": 0.0001/|t_end must be >= dt"
  "non-finite|s/\"P\": 0.6/\"P\": 1e999/|nodes[0].P is out of range: a number beyond +1.8e308"
  "missing Kp with PI|s/\"Kp\": 4.0, //|nodes[1].Kp is required when controller is \"pi_washout\""
  "imbalance|s/\"P\": 0.6/\"P\": 0.7/|the base powers are not balanced: their synchronous frequency is Omega = "
  "no synchronous start|s/\"all_to_all\": 8.0/\"all_to_all\": 0.2/|no synchronous equilibrium"
  "coupling mode|s/\"omega_ref\": 0.0,/\"coupling_mode\": \"fast\",/|coupling_mode must be \"exact\" or \"zoh\" (got \"fast\")"
)
for c in "${cases[@]}"; do
  IFS='|' read -r what expr expect <<<"$c"
  f=$TMP/bad.json
  sed "$expr" "$base" >"$f"
  if cmp -s "$f" "$base"; then fail "$what: the test's edit did not change the scenario"; continue; fi
  rc=0
  msg=$("$RS" "$f" --out "$TMP/out-bad" --quiet 2>&1) || rc=$?
  check "$what: run_scenario.sh exits 2 (got $rc)" test "$rc" = 2
  check "$what: message names the file and rule: $msg" contains "$msg" "$f: $expect"
  check "$what: one line" test "$(wc -l <<<"$msg")" = 1
  check "$what: no process was started" test ! -e "$TMP/out-bad/pids"
  rc=0
  "$BIN/vsm-reference" "$f" --out "$TMP/ref-bad" >/dev/null 2>&1 || rc=$?
  check "$what: vsm-reference exits 2" test "$rc" = 2
done

rc=0; msg=$("$RS" "$TMP/does-not-exist.json" 2>&1) || rc=$?
check "missing file: exit 2 and named ($msg)" test "$rc" = 2 -a -n "$(grep -F does-not-exist.json <<<"$msg")"

# flags: unknown flag, missing value, out-of-range numbers -> usage error, exit 2
flagcases=(
  "vsm-node --id 0" "vsm-node --id abc" "vsm-node --id 1 --bogus" "vsm-node" "vsm-node --id 1 --domain 999"
  "vsm-node --id 1 --run xyz" "vsm-node --id 1 --start-timeout -1" "vsm-node --id"
  "vsm-coordinator" "vsm-coordinator $base --bogus" "vsm-coordinator $base --step-timeout 0"
  "vsm-coordinator $base --run 0" "vsm-coordinator $base --domain -3" "vsm-coordinator $base --out"
  "vsm-reference" "vsm-reference $base --what" "vsm-compare a" "vsm-compare a b --tol -1"
  "vsm-coordinator $base --realtime 0" "vsm-coordinator $base --realtime fast" "vsm-coordinator $base --t-end -1"
  "vsm-coordinator $base --t-end 1.0005" "vsm-reference $base --replay"
  "vsm-inject" "vsm-inject --node 1" "vsm-inject --dp 1" "vsm-inject --node 0 --dp 1" "vsm-inject --node 1 --dp nan"
  "vsm-inject --node 1 --dp 1 --at 1 --in 1" "vsm-inject --node 1 --dp 1 --duration 0" "vsm-inject --stop --omega-ref 1"
  "vsm-inject --stop --timeout 0" "vsm-inject --stop --run 0" "vsm-inject --stop --bogus"
  "vsm-monitor --bogus" "vsm-monitor --interval 0" "vsm-monitor --run zz"
  "vsm-analyze" "vsm-analyze $base --max-delay -1" "vsm-analyze $base --bogus"
  "vsm-scenario" "vsm-scenario $base --set" "vsm-scenario $base --set dt" "vsm-scenario $base --set dt=-1"
  "vsm-report onlyone"
)
for fc in "${flagcases[@]}"; do
  read -r -a argv <<<"$fc"
  rc=0; msg=$("$BIN/${argv[0]}" "${argv[@]:1}" 2>&1 </dev/null) || rc=$?
  check "'$fc' exits 2 (got $rc: $msg)" test "$rc" = 2
  check "'$fc' says what is wrong" test -n "$msg"
done
for s in run_scenario.sh paper.sh ieee39.sh plot_figures.sh delay_sweep.sh make_credentials.sh; do
  [[ -e $SRC/launch_scripts/$s ]] || continue
  rc=0; "$SRC/launch_scripts/$s" --bogus >/dev/null 2>&1 || rc=$?
  check "$s --bogus exits 2" test "$rc" = 2
  check "$s --help exits 0" "$SRC/launch_scripts/$s" --help
done
for b in vsm-node vsm-coordinator vsm-reference vsm-compare vsm-inject vsm-monitor vsm-analyze vsm-scenario vsm-report vsm-grid; do
  check "$b --help exits 0" "$BIN/$b" --help
done
finish
