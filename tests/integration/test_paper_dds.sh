#!/usr/bin/env bash
# The paper's two cases as real DDS co-simulations (coordinator + 3 node processes through
# run_scenario.sh) against the in-process reference, and the paper's steady-state claims.
source "$(dirname "$0")/lib.sh"

for case in natural pi; do
  scn=$SRC/scenarios/paper_$case.json
  check "$case: run_scenario.sh exits 0" "$SRC/launch_scripts/run_scenario.sh" "$scn" --out "$TMP/$case" --quiet
  check "$case: vsm-reference exits 0" "$BIN/vsm-reference" "$scn" --out "$TMP/ref-$case" --quiet
  check "$case: DDS trajectory matches the in-process solver to 1e-9" \
    "$BIN/vsm-compare" "$TMP/$case/trajectory.csv" "$TMP/ref-$case/trajectory.csv" --tol 1e-9
  check "$case: no process left behind" none_alive "$TMP/$case/pids"
  check "$case: one log per process" test -s "$TMP/$case/logs/coordinator.log" -a -e "$TMP/$case/logs/node-1.log" \
    -a -e "$TMP/$case/logs/node-2.log" -a -e "$TMP/$case/logs/node-3.log"
  s=$TMP/$case/summary.json
  check "$case: status ok" test "$(jget "$s" status)" = ok
  check "$case: 20000 steps" test "$(jget "$s" steps)" = 20000
  # Tables II/III: steady-state mechanical power after the balanced step
  check "$case: p_m(1) = 1.9333" approx "$(jget "$s" nodes.0.p_m)" 1.933333 1e-5
  check "$case: p_m(2) = -0.96667" approx "$(jget "$s" nodes.1.p_m)" -0.966667 1e-5
  check "$case: p_m(3) = -0.96667" approx "$(jget "$s" nodes.2.p_m)" -0.966667 1e-5
  for i in 0 1 2; do
    check "$case: node $((i + 1)) power balance error < 1e-4 at t_end" abs_lt "$(jget "$s" nodes.$i.error)" 1e-4
  done
  sep=$(awk -v a="$(jget "$s" nodes.0.theta_rel_final)" -v b="$(jget "$s" nodes.1.theta_rel_final)" 'BEGIN { print a - b }')
  check "$case: final separation theta_1 - theta_2 ~ 0.121 rad (got $sep)" approx "$sep" 0.1211 0.0005
  eq=$(awk -v a="$(jget "$s" equilibrium.0.theta_rel)" -v b="$(jget "$s" equilibrium.1.theta_rel)" 'BEGIN { print a - b }')
  check "$case: run ends at the solver's post-disturbance equilibrium" approx "$sep" "$eq" 1e-4
  check "$case: power-sharing table printed" grep -q "Steady-state power sharing" "$TMP/$case/power_sharing.txt"
done

s=$TMP/pi/summary.json
for i in 0 1 2; do
  check "pi: |u| of node $((i + 1)) < 1e-5 at t = 20 (washout)" abs_lt "$(jget "$s" nodes.$i.u)" 1e-5
done
pn=$(jget "$TMP/natural/summary.json" peak_abs_omega) pp=$(jget "$s" peak_abs_omega)
check "natural peak ~0.15 rad/s (got $pn)" approx "$pn" 0.15 0.01
check "PI peak ($pp) below natural peak ($pn)" lt "$pp" "$pn"
check "PI settles faster than natural" lt "$(jget "$s" settling_time)" "$(jget "$TMP/natural/summary.json" settling_time)"
check "PI rings less (node 1 zero crossings)" lt "$(jget "$s" nodes.0.zero_crossings)" "$(jget "$TMP/natural/summary.json" nodes.0.zero_crossings)"
check "trajectory header is exact" test "$(head -1 "$TMP/pi/trajectory.csv")" = "t,node,theta,omega,theta_rel,z,u,p_m,p_e"
check "trajectory has t = 0 and t_end for 3 nodes (2001 samples)" test "$(($(wc -l <"$TMP/pi/trajectory.csv") - 1))" = 6003
finish
