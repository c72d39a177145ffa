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
  # issue 20: an event at t_end acts on no step (yet counted in the metrics): refused, naming
  # the event and the last step at which one still acts
  "disturbance at t_end|s/\"t\": 3.0/\"t\": 20.0/|disturbances[0].t = 20 is t_end: an event at the end of the run acts on nothing (the last step at which an event still acts starts at t = 19.999)"
  "omega_ref step at t_end|s/\"omega_ref\": 0.0/\"omega_ref\": [{\"t\": 0, \"value\": 0}, {\"t\": 20, \"value\": 0.05}]/|omega_ref[1].t = 20 is t_end: an event at the end of the run acts on nothing (the last step at which an event still acts starts at t = 19.999)"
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

# and at a --t-end that falls on an event: the same refusal, naming the flag
rc=0; msg=$("$RS" "$base" --t-end 3 --out "$TMP/out-te" --quiet 2>&1) || rc=$?
check "--t-end at a disturbance: exit 2 (got $rc)" test "$rc" = 2
check "--t-end at a disturbance: says why, one line: $msg" test "$(wc -l <<<"$msg"):$(grep -c -- "--t-end 3 is the time of disturbances\[0\]: an event at the end of the run acts on nothing (the last step at which an event still acts starts at t = 2.999)" <<<"$msg")" = 1:1
check "--t-end at a disturbance: nothing started" test ! -e "$TMP/out-te/pids"
rc=0; "$BIN/vsm-coordinator" --check "$base" --t-end 3.001 >/dev/null 2>&1 || rc=$?
check "--t-end a step after it: accepted (got $rc)" test "$rc" = 0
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
# --- issue 20's weak points --------------------------------------------------------------
# a tab or a newline in --out (the spawner's spec is TAB-separated): refused up front, one line
# naming --out, exit 2, nothing created
for sep in tab newline; do
  if [[ $sep == tab ]]; then bad=$TMP/a$'\t'b; else bad=$TMP/a$'\n'b; fi
  for prog in run_scenario vsm-coordinator vsm-reference; do
    rc=0
    case $prog in
      run_scenario) msg=$("$RS" "$base" --out "$bad" --quiet 2>&1) || rc=$? ;;
      vsm-coordinator) msg=$("$BIN/vsm-coordinator" "$base" --out "$bad" --start-timeout 1 2>&1) || rc=$? ;;
      vsm-reference) msg=$("$BIN/vsm-reference" "$base" --out "$bad" --quiet 2>&1) || rc=$? ;;
    esac
    check "$prog --out with a $sep: exit 2 (got $rc)" test "$rc" = 2
    check "$prog --out with a $sep: one line naming --out: $msg" \
      bash -c '[[ $(wc -l <<<"$1") == 1 && $1 == *"--out must not contain a"* ]]' _ "$msg"
    check "$prog --out with a $sep: nothing created" test ! -e "$bad"
  done
done
# a bad VSM_DDS_INDEX is a usage error (exit 2) of every program that opens DDS
for cmd in "vsm-node --id 1 --start-timeout 1" "vsm-coordinator $base --out $TMP/idx --start-timeout 1" \
  "vsm-relay --start-timeout 1" "vsm-inject --stop --timeout 1" "vsm-monitor --timeout 1"; do
  read -r -a argv <<<"$cmd"
  rc=0; msg=$(VSM_DDS_INDEX=abc "$BIN/${argv[0]}" "${argv[@]:1}" 2>&1 </dev/null) || rc=$?
  check "VSM_DDS_INDEX=abc ${argv[0]}: exit 2 (got $rc)" test "$rc" = 2
  check "VSM_DDS_INDEX=abc ${argv[0]}: names it: $msg" contains "$msg" "VSM_DDS_INDEX must be a participant index"
done
rc=0; msg=$(VSM_DDS_INDEX=abc "$RS" "$base" --out "$TMP/idx-rs" --quiet 2>&1) || rc=$?
check "VSM_DDS_INDEX=abc run_scenario.sh: exit 2 before anything starts (got $rc)" \
  bash -c '[[ $1 == 2 && ! -e $2/pids ]]' _ "$rc" "$TMP/idx-rs"
# a step too large for a law's fastest mode: --check, run_scenario.sh and vsm-analyze warn,
# naming the mode's states and the dt it needs (RK4: 2.785 / |lambda| on the real axis)
"$BIN/vsm-scenario" "$SRC/scenarios/families/sg.json" --set dt=0.001 --set t_end=3.5 \
  --set nodes.2.T_g=1e-9 --out "$TMP/stiff_sg.json"
"$BIN/vsm-scenario" "$SRC/scenarios/families/droop.json" --set dt=0.001 --set t_end=3.5 \
  --set nodes.0.tau_f=1e-12 --out "$TMP/stiff_droop.json"
rc=0; msg=$("$BIN/vsm-coordinator" --check "$TMP/stiff_sg.json" 2>&1 >/dev/null) || rc=$?
check "stiff sg: --check still exits 0 (a warning; got $rc)" test "$rc" = 0
check "stiff sg: --check warns, naming p_m3 and dt <= 2.785e-09 s: $msg" \
  bash -c '[[ $1 == *"warning:"*"stability region"*"p_m3"*"needs dt <= 2.785e-09 s"* ]]' _ "$msg"
rc=0; msg=$("$BIN/vsm-coordinator" --check "$TMP/stiff_droop.json" 2>&1 >/dev/null) || rc=$?
check "stiff droop: --check warns, naming omega1: $msg" \
  bash -c '[[ $2 == 0 && $1 == *"warning:"*"omega1"*"needs dt <= 7.596e-13 s"* ]]' _ "$msg" "$rc"
rc=0; msg=$("$BIN/vsm-coordinator" --check "$base" 2>&1 >/dev/null) || rc=$?
check "paper_pi: --check says nothing (exit $rc): $msg" test "$rc" = 0 -a -z "$msg"
rc=0; "$RS" "$TMP/stiff_sg.json" --t-end 0.01 --out "$TMP/stiff-run" --quiet >"$TMP/stiff-run.out" 2>&1 || rc=$?
check "stiff sg: run_scenario.sh runs it (exit $rc) and warns first" \
  bash -c '[[ $1 == 0 && $(head -n 1 "$2") == *"warning:"*"p_m3"*"2.785e-09"* ]]' _ "$rc" "$TMP/stiff-run.out"
check "stiff sg run: nothing left" none_alive "$TMP/stiff-run/pids"
rc=0; txt=$("$BIN/vsm-analyze" "$TMP/stiff_sg.json" --no-critical-delay 2>/dev/null) || rc=$?
check "stiff sg: vsm-analyze says stable, but not integrable at this dt (exit $rc)" \
  contains "$txt" "stability without delay: stable, but not integrable at this dt"
"$BIN/vsm-analyze" "$TMP/stiff_sg.json" --no-critical-delay --json >"$TMP/stiff.json" 2>/dev/null || true
check "stiff sg: --json integrable false" test "$(jget "$TMP/stiff.json" integrable)" = false
check "stiff sg: --json dt_needed 2.785e-9 ($(jget "$TMP/stiff.json" dt_needed))" \
  approx "$(jget "$TMP/stiff.json" dt_needed)" 2.785293563e-9 1e-15
check "stiff sg: --json names the states" contains "$(jget "$TMP/stiff.json" not_integrable.states)" "p_m3"
"$BIN/vsm-analyze" "$base" --no-critical-delay --json >"$TMP/pi.json" 2>/dev/null || true
check "paper_pi: --json integrable true" test "$(jget "$TMP/pi.json" integrable)" = true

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
