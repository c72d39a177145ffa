#!/usr/bin/env bash
# Lossy lines (edge phi): a 4-node ring with phase shifts, PI control, a coupling delay and an
# unbalanced step, run over DDS (phi travels in Config.neighbors) and by the in-process solver:
# the trajectories must agree bit for bit. summary.json reports the synchronous frequency of
# the initial and final equilibria, vsm-analyze the same final one.
source "$(dirname "$0")/lib.sh"
f=$SRC/tests/data/scenarios/ring4_lossy.json
check "lossy ring: DDS run exits 0" "$SRC/launch_scripts/run_scenario.sh" "$f" --out "$TMP/dds" --quiet
check "lossy ring: reference exits 0" "$BIN/vsm-reference" "$f" --out "$TMP/ref" --quiet
check "lossy ring: DDS matches the in-process solver exactly" \
  "$BIN/vsm-compare" "$TMP/dds/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0
check "lossy ring: no process left behind" none_alive "$TMP/dds/pids"
check "lossy ring: coi.csv of the DDS run is the reference's" cmp "$TMP/dds/coi.csv" "$TMP/ref/coi.csv"
check "coi.csv header" test "$(head -1 "$TMP/dds/coi.csv")" = "t,omega_coi,rocof"
rows=$(($(wc -l <"$TMP/dds/coi.csv") - 1))
check "coi.csv: one row per output sample (121, got $rows)" test "$rows" = 121
for k in nadir.value nadir.t rocof_max t_rocof_max omega_coi_final; do
  v=$(jget "$TMP/dds/summary.json" $k)
  check "summary $k ($v) is the reference's" test "$v" = "$(jget "$TMP/ref/summary.json" $k)"
done
w0=$(jget "$TMP/dds/summary.json" synchronous_frequency.initial)
wf=$(jget "$TMP/dds/summary.json" synchronous_frequency.final)
check "lossy ring: synchronous_frequency.initial ($w0) is the reference's" \
  test "$w0" = "$(jget "$TMP/ref/summary.json" synchronous_frequency.initial)"
check "lossy ring: Omega0 = $w0 is not 0 (lossy and unbalanced)" lt 0.1 "$w0"
check "lossy ring: synchronous_frequency.final ($wf) differs from the initial" test "$wf" != "$w0"
if [[ -x $BIN/vsm-analyze ]]; then
  rc=0
  "$BIN/vsm-analyze" "$f" --json >"$TMP/analyze.json" 2>"$TMP/analyze.err" || rc=$?
  check "vsm-analyze exits 0 on the lossy ring (got $rc)" test "$rc" = 0
  check "vsm-analyze gives the same synchronous frequency" \
    approx "$(jget "$TMP/analyze.json" synchronous_frequency)" "$wf" 1e-15
fi
# vsm-analyze with phi against a simulation: two equal nodes, so the relative angle is one
# mode whose frequency depends on phi (2 K cos(d) cos(phi) / M); the simulated decay and
# frequency after the step must be the least damped mode's
two=$SRC/tests/data/scenarios/two_lossy.json
check "two lossy nodes: reference exits 0" "$BIN/vsm-reference" "$two" --out "$TMP/two" --quiet
if [[ -x $BIN/vsm-analyze && -x /usr/bin/python3 ]]; then
  "$BIN/vsm-analyze" "$two" --json >"$TMP/two.json"
  rc=0
  msg=$(/usr/bin/python3 "$SRC/tests/integration/data/fit_mode.py" "$TMP/two" "$TMP/two.json" 2>&1) || rc=$?
  check "two lossy nodes: vsm-analyze's least damped mode is the simulated one: $msg" test "$rc" = 0
fi
# without allow_imbalance the same ring is refused, naming Omega
"$BIN/vsm-scenario" "$f" --set allow_imbalance=false --out "$TMP/strict.json" >/dev/null
rc=0
msg=$("$BIN/vsm-reference" "$TMP/strict.json" --out "$TMP/strict" 2>&1) || rc=$?
check "strict lossy ring refused with exit 2 (got $rc)" test "$rc" = 2
check "the message gives Omega: $msg" contains "$msg" "synchronous frequency is Omega = 0.5404"
finish
