#!/usr/bin/env bash
# Delayed coupling and reference over real DDS messages against the in-process solver of the
# same delayed system (same discretisation, same jitter/loss draws): bit for bit.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
base=$SRC/tests/data/scenarios/short_pi.json
mk() { # mk NAME --set ... : derive a scenario variant
  local name=$1
  shift
  "$BIN/vsm-scenario" "$base" --set name="\"$name\"" "$@" --out "$TMP/$name.json"
}
mk coupling --set delay.coupling=0.05
mk links --set delay.coupling=0.02 --set 'delay.links=[{"from":2,"to":1,"delay":0.2},{"from":1,"to":3,"delay":0}]'
mk reference --set delay.reference=0.1 --set 'omega_ref=[{"t":0,"value":0},{"t":2,"value":0.05}]'
mk ramp --set delay.coupling=0.01 --set 'omega_ref={"t":1.5,"ramp_to":-0.03,"over":0.75}'
mk jitter7 --set 'delay={"coupling":0.03,"jitter":0.02,"loss":0.1,"seed":7}'
mk jitter8 --set 'delay={"coupling":0.03,"jitter":0.02,"loss":0.1,"seed":8}'
mk zero --set 'delay={"coupling":0,"jitter":0.004,"seed":3}'
mk zoh --set coupling_mode=zoh
mk zohdelay --set coupling_mode=zoh --set 'delay={"coupling":0.02,"jitter":0.01,"loss":0.2,"seed":5}'

for c in coupling links reference ramp jitter7 jitter8 zero zoh zohdelay; do
  check "$c: DDS run exits 0" "$RS" "$TMP/$c.json" --out "$TMP/$c" --quiet
  check "$c: reference exits 0" "$BIN/vsm-reference" "$TMP/$c.json" --out "$TMP/ref-$c" --quiet
  check "$c: DDS matches the in-process delayed solver exactly" \
    "$BIN/vsm-compare" "$TMP/$c/trajectory.csv" "$TMP/ref-$c/trajectory.csv" --tol 0
  check "$c: no process left behind" none_alive "$TMP/$c/pids"
done
"$BIN/vsm-reference" "$base" --out "$TMP/ref-none" --quiet
check "a coupling delay changes the trajectory" bash -c "! '$BIN/vsm-compare' '$TMP/ref-none/trajectory.csv' '$TMP/ref-coupling/trajectory.csv' >/dev/null"
check "zero-order hold differs from the exact coupling" bash -c "! '$BIN/vsm-compare' '$TMP/ref-none/trajectory.csv' '$TMP/ref-zoh/trajectory.csv' >/dev/null"
check "zero-order hold is close to it at dt = 1 ms (1e-3)" "$BIN/vsm-compare" "$TMP/ref-none/trajectory.csv" "$TMP/ref-zoh/trajectory.csv" --tol 1e-3
check "different seeds give different runs" bash -c "! '$BIN/vsm-compare' '$TMP/jitter7/trajectory.csv' '$TMP/jitter8/trajectory.csv' >/dev/null"
check "same seed again: bit-identical run" "$RS" "$TMP/jitter7.json" --out "$TMP/jitter7b" --quiet
check "same seed again: bit-identical run (compare)" cmp "$TMP/jitter7/trajectory.csv" "$TMP/jitter7b/trajectory.csv"
s=$TMP/links/summary.json
check "summary records the effective link delay 2->1 in steps" test "$(jget "$s" delay.links.0.steps)" = 200
check "summary records the coupling delay in steps" test "$(jget "$s" delay.coupling_steps)" = 20
check "summary records the seed" test "$(jget "$TMP/jitter7/summary.json" delay.seed)" = 7
check "summary has observed latency per link" lt 0 "$(jget "$s" latency.0.samples)"
check "latency median is a positive number" lt 0 "$(jget "$s" latency.0.median_s)"
s=$TMP/reference/summary.json
check "reference step: final reference 0.05 recorded" approx "$(jget "$s" omega_ref_final)" 0.05 1e-12
# the washout hands the frequency back to the power balance: a reference step is not tracked
check "reference step is not fully tracked with the washout (tracking error $(jget "$s" tracking_error))" \
  lt 0.01 "$(awk -v e="$(jget "$s" tracking_error)" 'BEGIN { print (e < 0 ? -e : e) }')"

# bad delay input: refused with one line naming the field, exit 2
bad=(
  "delay.coupling=-0.01|delay.coupling must be >= 0"
  "delay.coupling=0.0505|nearest valid values are 0.05 and 0.051"
  "delay.loss=1|delay.loss must be in [0, 1)"
  "delay.jitter=-1|delay.jitter must be >= 0"
  'delay.links=[{"from":1,"to":9,"delay":0.1}]|delay.links[0].to names unknown node 9'
  'omega_ref={"t":1,"ramp_to":0.1,"over":0}|omega_ref.over must be > 0'
)
for b in "${bad[@]}"; do
  IFS='|' read -r set expect <<<"$b"
  rc=0; msg=$("$BIN/vsm-scenario" "$base" --set "$set" 2>&1 >/dev/null) || rc=$?
  check "bad $set: exit 2 (got $rc)" test "$rc" = 2
  check "bad $set: says '$expect' ($msg)" contains "$msg" "$expect"
done
# and the run itself refuses the file the same way
printf '%s' "$(sed 's/"controller"/"delay": {"loss": 2}, "controller"/' "$base")" >"$TMP/badloss.json"
rc=0; msg=$("$RS" "$TMP/badloss.json" --out "$TMP/badloss" 2>&1) || rc=$?
check "run_scenario.sh refuses loss 2 with exit 2 (got $rc)" test "$rc" = 2
check "and names the field: $msg" contains "$msg" "delay.loss must be in [0, 1) (got 2)"
finish
