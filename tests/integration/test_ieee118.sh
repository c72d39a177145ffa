#!/usr/bin/env bash
# launch_scripts/ieee118.sh, short (t_end 0.3 s: the loss of generation at 0.1 s and 200 steps
# after it, 300 steps at dt = 1 ms; 54 all-to-all nodes): exit 0, both DDS runs (coordinator +
# 54 nodes) bit-identical to the in-process reference, the report table with both columns, the
# machine data from the nishikawa-motter rule, every figure a non-empty PNG, no process left
# behind; vsm-grid refuses a bad --dyn-rule naming the flag (exit 2).
source "$(dirname "$0")/lib.sh"
O=$TMP/ieee118

rc=0; "$SRC/launch_scripts/ieee118.sh" --out "$O" --t-end 0.3 --domain "$VSM_DOMAIN" --no-build \
  >"$TMP/out.txt" 2>"$TMP/err.txt" || rc=$?
check "ieee118.sh exits 0 (got $rc; $(tail -n 2 "$TMP/err.txt" | tr '\n' ' '))" test "$rc" = 0
r=$O/report.txt
check "report.txt written and printed" test -s "$r" -a -n "$(grep -F 'COI frequency nadir' "$TMP/out.txt")"
for case in natural pi; do
  check "$case: DDS trajectory matches the reference exactly (the script's check)" \
    grep -q "^DDS run vs in-process reference ($case), trajectory.csv: .*ok: within tolerance 0" "$r"
  check "$case: coi.csv identical to the reference" grep -qF "($case), coi.csv: identical" "$r"
  check "$case: and by our own check" cmp -s "$O/$case/trajectory.csv" "$O/reference/$case/trajectory.csv"
  check "$case: no process left behind" none_alive "$O/$case/pids"
  check "$case: one log per process (55)" test "$(find "$O/$case/logs" -name '*.log' | wc -l)" -ge 55
  check "$case: status ok" test "$(jget "$O/$case/summary.json" status)" = ok
  check "$case: 300 steps" test "$(jget "$O/$case/summary.json" steps)" = 300
  check "$case: 54 machines" test "$(grep -c '"M":' "$O/scenarios/$case.json")" = 54
  check "$case: the scenario names the rule" grep -q '"name":[[:space:]]*"ieee118-'"$case"'-nishikawa-motter"' "$O/scenarios/$case.json"
done
check "report: no FAIL" bash -c "! grep -q FAIL '$r'"
check "report: header has both columns" grep -q '^| metric | natural | PI |$' "$r"
for m in "peak ω deviation" "COI frequency nadir" "time of the nadir" "max RoCoF" "final COI frequency" \
  "max θ_rel" "inter-area mode" "least damped mode"; do
  # shellcheck disable=SC2016  # an awk program
  check "report row '$m' has two values" \
    awk -F' [|] ' -v m="$m" 'index($1, "| " m) == 1 && NF >= 3 && $2 != "" && $2 != "–" && $3 != "" && $3 != "–" { ok = 1 } END { exit !ok }' "$r"
done
# the rule's machines: bus 89 (Pg 607 MW) has H = 24.28 s, M = 2H/(2 pi 60); a unit at Pg = 0
# has H = 0.1 s; D = 50/(2 pi 60) everywhere
m89=$(awk 'BEGIN { printf "%.12f", 2 * 24.28 / (2 * atan2(0, -1) * 60) }')
check "bus 89: M of H = 0.04 * 607 s ($m89)" approx "$(jget "$O/scenarios/natural.json" nodes.39.M)" "$m89" 1e-12
check "node 39 is bus 89" test "$(jget "$O/scenarios/natural.json" nodes.39.id)" = 89
check "bus 1 (Pg 0): M of H = 0.1 s" approx "$(jget "$O/scenarios/natural.json" nodes.0.M)" 0.000530516477 1e-12
# the unbalanced loss of generation: the COI frequency falls in both runs, less with PI
nn=$(jget "$O/natural/summary.json" nadir.value) np=$(jget "$O/pi/summary.json" nadir.value)
check "COI nadir negative in both (natural $nn, PI $np)" lt "$nn" 0 && check "... PI nadir shallower" lt "$nn" "$np"
check "uniform gains in the PI scenario (default Kp 0.5 on all 54)" \
  test "$(grep -c '"Kp":[[:space:]]*0.5' "$O/scenarios/pi.json")" = 54
for f in coi_frequency natural_omega_heatmap pi_omega_heatmap natural_top_omega pi_top_omega; do
  p=$O/figures/$f.png
  check "figure $f.png is a non-empty PNG" test -s "$p" -a "$(head -c 8 "$p" 2>/dev/null | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a
done
# a bad --dyn-rule: one line naming the flag and the value, exit 2, nothing written
for bad in nishikawa "" Nishikawa-Motter; do
  rc=0; msg=$("$BIN/vsm-grid" "$SRC/cases/case118.m" --solve-pf --dyn-rule "$bad" --out "$TMP/bad.json" 2>&1) || rc=$?
  check "--dyn-rule '$bad' exits 2 (got $rc)" test "$rc" = 2
  check "... one line naming the flag and the value: $msg" \
    test "$(wc -l <<<"$msg")" = 1 -a -n "$(grep -F -- "--dyn-rule must be one of none, nishikawa-motter (got '$bad')" <<<"$msg")"
  check "... nothing written" test ! -e "$TMP/bad.json"
done
rc=0; msg=$("$BIN/vsm-grid" "$SRC/cases/case118.m" --solve-pf --out "$TMP/bad.json" 2>&1) || rc=$?
check "case118 without machine data or a rule: exit 2 ($msg)" test "$rc" = 2 -a -n "$(grep -F -- '--dyn-rule' <<<"$msg")"
rc=0; "$SRC/launch_scripts/ieee118.sh" --kp -1 >/dev/null 2>&1 || rc=$?
check "a bad flag exits 2 (got $rc)" test "$rc" = 2
rc=0; "$SRC/launch_scripts/ieee118.sh" --t-end 0.05 --no-build >/dev/null 2>&1 || rc=$?
check "--t-end before the disturbance exits 2 (got $rc)" test "$rc" = 2
check "--help exits 0, shows the defaults and names the rule" \
  bash -c "'$SRC/launch_scripts/ieee118.sh' --help | grep -q 'default 0.5' && '$SRC/launch_scripts/ieee118.sh' --help | grep -q nishikawa-motter"
finish
