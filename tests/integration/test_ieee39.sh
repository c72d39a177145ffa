#!/usr/bin/env bash
# launch_scripts/ieee39.sh, short (t_end 1.3 s: the disturbance at 1 s and 0.3 s after
# it): exit 0, both DDS runs (coordinator + 10 nodes) bit-identical to the in-process reference,
# the report table with both columns, every figure a non-empty PNG, no process left behind.
source "$(dirname "$0")/lib.sh"
O=$TMP/ieee39

rc=0; "$SRC/launch_scripts/ieee39.sh" --out "$O" --t-end 1.3 --domain "$VSM_DOMAIN" --no-build \
  >"$TMP/out.txt" 2>"$TMP/err.txt" || rc=$?
check "ieee39.sh exits 0 (got $rc; $(tail -n 2 "$TMP/err.txt" | tr '\n' ' '))" test "$rc" = 0
r=$O/report.txt
check "report.txt written and printed" test -s "$r" -a -n "$(grep -F 'COI frequency nadir' "$TMP/out.txt")"
for case in natural pi; do
  check "$case: DDS trajectory matches the reference exactly (the script's check)" \
    grep -q "^DDS run vs in-process reference ($case), trajectory.csv: .*ok: within tolerance 0" "$r"
  check "$case: coi.csv identical to the reference" grep -qF "($case), coi.csv: identical" "$r"
  check "$case: and by our own check" "$BIN/vsm-compare" "$O/$case/trajectory.csv" "$O/reference/$case/trajectory.csv" --tol 0
  check "$case: no process left behind" none_alive "$O/$case/pids"
  check "$case: one log per process (11)" test "$(find "$O/$case/logs" -name '*.log' | wc -l)" -ge 11
  check "$case: status ok" test "$(jget "$O/$case/summary.json" status)" = ok
  check "$case: 1300 steps" test "$(jget "$O/$case/summary.json" steps)" = 1300
done
check "report: no FAIL" bash -c "! grep -q FAIL '$r'"
check "report: header has both columns" grep -q '^| metric | natural | PI |$' "$r"
for m in "peak ω deviation" "settling, 2 % band around ω = 0" "COI frequency nadir" "time of the nadir" \
  "max RoCoF" "final COI frequency" "max θ_rel"; do
  # shellcheck disable=SC2016  # an awk program
  check "report row '$m' has two values" \
    awk -F' [|] ' -v m="$m" 'index($1, "| " m) == 1 && NF >= 3 && $2 != "" && $3 != "" { ok = 1 } END { exit !ok }' "$r"
done
# the unbalanced loss of generation: the COI frequency falls in both runs, less with PI
nn=$(jget "$O/natural/summary.json" nadir.value) np=$(jget "$O/pi/summary.json" nadir.value)
check "COI nadir negative in both (natural $nn, PI $np)" lt "$nn" 0 && check "... PI nadir shallower" lt "$nn" "$np"
check "uniform gains in the PI scenario (default Kp 0.5 on all 10)" \
  test "$(grep -c '"Kp":[[:space:]]*0.5' "$O/scenarios/pi.json")" = 10
for f in natural_omega natural_theta_rel pi_omega pi_theta_rel compare_omega compare_theta_rel coi_frequency; do
  p=$O/figures/$f.png
  check "figure $f.png is a non-empty PNG" test -s "$p" -a "$(head -c 8 "$p" 2>/dev/null | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a
done
rc=0; "$SRC/launch_scripts/ieee39.sh" --kp -1 >/dev/null 2>&1 || rc=$?
check "a bad flag exits 2 (got $rc)" test "$rc" = 2
rc=0; "$SRC/launch_scripts/ieee39.sh" --t-end 0.5 --no-build >/dev/null 2>&1 || rc=$?
check "--t-end before the disturbance exits 2 (got $rc)" test "$rc" = 2
check "--help exits 0 and shows the defaults" bash -c "'$SRC/launch_scripts/ieee39.sh' --help | grep -q 'default 0.5'"
finish
