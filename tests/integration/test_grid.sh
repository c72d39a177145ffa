#!/usr/bin/env bash
# vsm-grid: the shipped cases convert; a case whose solution does not hold is refused without
# --solve-pf and accepted with it (and the power flow finds the same operating point); the
# dynamic data may come from a CSV; every bad input is one line "vsm-grid: error: FILE:LINE:
# problem" with exit 2; out-of-service units are skipped and said so. No DDS.
source "$(dirname "$0")/lib.sh"
G=$BIN/vsm-grid
C9=$SRC/cases/case9.m
C39=$SRC/cases/case39.m

# run_ok FILE ARGS...: exit 0 and the scenario written
for c in "$C9" "$C39"; do
  rc=0; msg=$("$G" "$c" --out "$TMP/$(basename "$c" .m).json" 2>&1) || rc=$?
  check "$(basename "$c"): exit 0 (got $rc: $msg)" test "$rc" = 0
  check "$(basename "$c"): reports the mismatch" contains "$msg" "largest bus power mismatch of the case's solution"
done
n39=$(grep -c '"i":' "$TMP/case39.json")
check "case39: 10 nodes, 45 edges (dense), got $n39 edges" test "$n39" = 45 -a "$(grep -c '"M":' "$TMP/case39.json")" = 10
check "case39: node ids are the generator buses" test "$(grep -o '"id":[[:space:]]*[0-9]*' "$TMP/case39.json" | grep -o '[0-9]*$' | tr '\n' ' ')" = "30 31 32 33 34 35 36 37 38 39 "
check "case39: lossy, so allow_imbalance" grep -q '"allow_imbalance":[[:space:]]*true' "$TMP/case39.json"

# --- both power-flow paths ------------------------------------------------------------------
flat=$SRC/tests/data/grid/case9_matpower.m
rc=0; msg=$("$G" "$flat" --out "$TMP/flat.json" 2>&1) || rc=$?
check "flat-start case9 refused without --solve-pf: exit 2 (got $rc)" test "$rc" = 2
check "refusal names file, line and the mismatch: $msg" contains "$msg" "vsm-grid: error: $flat:"
check "refusal says the mismatch and the way out" contains "$msg" "--solve-pf"
check "refusal is one line" test "$(wc -l <<<"$msg")" = 1
check "no scenario written on refusal" test ! -e "$TMP/flat.json"
rc=0; msg=$("$G" "$flat" --out "$TMP/flat.json" --solve-pf 2>&1) || rc=$?
check "flat-start case9 accepted with --solve-pf (got $rc: $msg)" test "$rc" = 0
check "says Q limits are ignored" contains "$msg" "Q limits ignored"
check "reports convergence" contains "$msg" "power flow converged"

# case39 with bus 5's angle disturbed by 0.3 deg: refused, then solved back to the same point
sed 's/^\t5\t1\t0\t0\t0\t0\t1\t1.0060063\t-11.192339/\t5\t1\t0\t0\t0\t0\t1\t1.0060063\t-11.492339/' "$C39" >"$TMP/c39p.m"
check "the perturbation changed the case" bash -c "! cmp -s '$C39' '$TMP/c39p.m'"
rc=0; msg=$("$G" "$TMP/c39p.m" --out "$TMP/c39p.json" 2>&1) || rc=$?
check "perturbed case39 refused (got $rc: $msg)" test "$rc" = 2
check "perturbed case39: message names the file" contains "$msg" "$TMP/c39p.m:"
rc=0; "$G" "$TMP/c39p.m" --out "$TMP/c39p.json" --solve-pf --name case39 -q || rc=$?
check "perturbed case39 accepted with --solve-pf" test "$rc" = 0
rc=0; "$G" "$C39" --out "$TMP/c39s.json" --solve-pf -q || rc=$?
check "case39 with --solve-pf" test "$rc" = 0
# the same operating point: every number agrees to 1e-9 (the Newton tolerance is 1e-10 pu)
maxdiff=$(paste <(grep -oE -- '-?[0-9.]+(e[-+]?[0-9]+)?' "$TMP/c39p.json") \
                <(grep -oE -- '-?[0-9.]+(e[-+]?[0-9]+)?' "$TMP/c39s.json") |
  awk '{d = $1 - $2; if (d < 0) d = -d; if (d > m) m = d} END {printf "%.3g", m + 0}')
check "perturbed and unperturbed solve to the same scenario (max diff $maxdiff)" lt "$maxdiff" 1e-9
maxdiff=$(paste <(grep -oE -- '-?[0-9.]+(e[-+]?[0-9]+)?' "$TMP/case39.json") \
                <(grep -oE -- '-?[0-9.]+(e[-+]?[0-9]+)?' "$TMP/c39s.json") |
  awk '{d = $1 - $2; if (d < 0) d = -d; if (d > m) m = d} END {printf "%.3g", m + 0}')
check "case39's own solution is within 1e-4 of the solved one (max diff $maxdiff)" lt "$maxdiff" 1e-4

# --- dynamic data from a CSV ------------------------------------------------------------------
sed '/^mpc.gen_dyn/,/^];/d' "$C9" >"$TMP/c9nodyn.m"
printf 'bus,xd_prime,H,D\n1,0.0608,23.64,2\n2,0.1198,6.4,2\n3,0.1813,3.01,2\n' >"$TMP/dyn.csv"
rc=0; "$G" "$TMP/c9nodyn.m" --dyn "$TMP/dyn.csv" --name case9 --out "$TMP/c9csv.json" -q || rc=$?
check "--dyn CSV accepted" test "$rc" = 0
check "--dyn CSV gives the same scenario as mpc.gen_dyn" cmp -s "$TMP/c9csv.json" "$TMP/case9.json"
rc=0; msg=$("$G" "$TMP/c9nodyn.m" --out "$TMP/x.json" 2>&1) || rc=$?
check "no dynamic data: exit 2 and said ($msg)" test "$rc" = 2 -a -n "$(grep -F 'no mpc.gen_dyn' <<<"$msg")"

# --- out of service: skipped and said so ------------------------------------------------------
sed 's/^\t3\t85\t-10.859709\t300\t-300\t1.025\t100\t1/\t3\t85\t-10.859709\t300\t-300\t1.025\t100\t0/' "$C9" >"$TMP/c9off.m"
rc=0; msg=$("$G" "$TMP/c9off.m" --out "$TMP/c9off.json" --solve-pf 2>&1) || rc=$?
check "generator 3 out of service: accepted with --solve-pf (got $rc)" test "$rc" = 0
check "... and said so: $msg" contains "$msg" "generator on bus 3 is out of service: skipped"
check "... 2 nodes" test "$(grep -c '"M":' "$TMP/c9off.json")" = 2
sed 's/^\t8\t9\t0.032\t0.161\t0.306\t250\t250\t250\t0\t0\t1/\t8\t9\t0.032\t0.161\t0.306\t250\t250\t250\t0\t0\t0/' "$C9" >"$TMP/c9broff.m"
rc=0; msg=$("$G" "$TMP/c9broff.m" --out "$TMP/c9broff.json" --solve-pf 2>&1) || rc=$?
check "branch 8-9 out of service: accepted with --solve-pf (got $rc)" test "$rc" = 0
check "... and said so" contains "$msg" "branch 8-9 is out of service: skipped"

# --- bad input: "description|sed expression|expected text after FILE:LINE: |line pattern" -----
line_of() { grep -n -- "$1" "$C9" | head -n 1 | cut -d: -f1; }
cases=(
  "missing matrix|s/^mpc.branch = \[/mpc.branchx = [/|end of file: no mpc.branch matrix|\$"
  "wrong column count|s/^\t8\t9\t0.032\t0.161\t0.306\t250\t250\t250\t0\t0\t1\t-360\t360;/\t8\t9\t0.032\t0.161\t0.306\t250\t250\t250\t0\t0\t1\t-360;/|mpc.branch row has 12 columns, expected at least 13|^\t8\t9\t0.032"
  "branch to an unknown bus|s/^\t8\t9\t0.032/\t8\t99\t0.032/|mpc.branch: branch to unknown bus 99|^\t8\t9\t0.032"
  "x'_d <= 0|s/^\t0.0608\t23.64\t2;/\t0\t23.64\t2;/|generator on bus 1: x'_d must be > 0 (got 0)|^\t0.0608\t23.64"
  "H <= 0|s/^\t0.1198\t6.4\t2;/\t0.1198\t-6.4\t2;/|generator on bus 2: H must be > 0 (got -6.4)|^\t0.1198\t6.4"
  "islanded network|s/^\(\t9\t4\t0.01\t0.085\t0.176\t250\t250\t250\t0\t0\t\)1/\10/;s/^\(\t8\t9\t0.032\t0.161\t0.306\t250\t250\t250\t0\t0\t\)1/\10/|islanded network: bus 9 is not connected to bus 1|^\t9\t1\t125"
  "two generators on one bus|s/^\t3\t85\t-10.859709/\t2\t85\t-10.859709/|mpc.gen: a second generator on bus 2|^\t3\t85"
  "no reference bus|s/^\t1\t3\t0\t0/\t1\t2\t0\t0/|mpc.bus: no reference bus (type 3)|^mpc.bus = \["
  "not a number|s/^\t4\t5\t0.017/\t4\t5\t0.017x/|mpc.branch: expected a number, got '0.017x|^\t4\t5\t0.017"
  "unclosed matrix|s/^];//|mpc.bus: no closing ']' before line|^mpc.bus = \["
)
for c in "${cases[@]}"; do
  IFS='|' read -r what expr expect pat <<<"$c"
  f=$TMP/bad.m
  sed "$expr" "$C9" >"$f"
  if cmp -s "$f" "$C9"; then fail "$what: the test's edit did not change the case"; continue; fi
  if [[ $pat == '$' ]]; then line=$(wc -l <"$f"); else line=$(grep -n -- "$(printf '%b' "$pat")" "$C9" | head -n 1 | cut -d: -f1); fi
  rc=0; msg=$("$G" "$f" --out "$TMP/bad.json" 2>&1) || rc=$?
  check "$what: exit 2 (got $rc)" test "$rc" = 2
  check "$what: '$msg' is 'vsm-grid: error: $f:$line: $expect'" contains "$msg" "vsm-grid: error: $f:$line: $expect"
  check "$what: one line" test "$(wc -l <<<"$msg")" = 1
  check "$what: no scenario written" test ! -e "$TMP/bad.json"
done
rc=0; msg=$("$G" "$SRC/tests/data/grid/singular.m" --out "$TMP/bad.json" 2>&1) || rc=$?
check "singular reduction: exit 2, one line, named ($msg)" test "$rc" = 2 -a "$(wc -l <<<"$msg")" = 1
check "singular reduction: says so" contains "$msg" "singular.m:10: singular reduction"
rc=0; msg=$("$G" "$TMP/missing.m" --out "$TMP/bad.json" 2>&1) || rc=$?
check "missing file: exit 2 and named ($msg)" test "$rc" = 2 -a -n "$(grep -F "$TMP/missing.m: cannot read" <<<"$msg")"
printf 'bus,xd_prime,H,D\n1,0.0608,23.64,2\n2,0.1198,0,2\n3,0.1813,3.01,2\n' >"$TMP/baddyn.csv"
rc=0; msg=$("$G" "$TMP/c9nodyn.m" --dyn "$TMP/baddyn.csv" --out "$TMP/bad.json" 2>&1) || rc=$?
check "CSV H = 0: exit 2, names the CSV line ($msg)" test "$rc" = 2 -a -n "$(grep -F "$TMP/baddyn.csv:3: generator on bus 2: H must be > 0" <<<"$msg")"

# --- flags --------------------------------------------------------------------------------------
flagcases=("" "$C9" "$C9 --out" "$C9 --out x.json --bogus" "$C9 --out x.json --dt 0"
  "$C9 --out x.json --dt abc" "$C9 --out x.json --t-end -1" "$C9 --out x.json --controller pid"
  "$C9 --out x.json --controller pi_washout" "$C9 --out x.json --kp 1" "$C9 $C39 --out x.json"
  "$C9 --out x.json --controller pi_washout --kp 1 --ki 1 --tau 0")
for fc in "${flagcases[@]}"; do
  read -r -a argv <<<"$fc"
  rc=0; msg=$(cd "$TMP" && "$G" "${argv[@]}" 2>&1 </dev/null) || rc=$?
  check "'vsm-grid $fc' exits 2 (got $rc: $msg)" test "$rc" = 2
done
check "vsm-grid --help exits 0" "$G" --help
rc=0; msg=$("$G" "$C9" --out "$TMP/x.json" --t-end 1.0005 2>&1) || rc=$?
check "t_end off the step grid: exit 2, one line, from the scenario check ($msg)" \
  test "$rc" = 2 -a "$(wc -l <<<"$msg")" = 1 -a -n "$(grep -F 'nearest valid values' <<<"$msg")"
rc=0; "$G" "$C9" --out "$TMP/pi.json" --controller pi_washout --kp 8 --ki 4 --tau 1 --dt 0.002 --t-end 10 -q || rc=$?
check "pi_washout scenario written" test "$rc" = 0
check "pi_washout gains on every node" test "$(grep -c '"Kp":[[:space:]]*8' "$TMP/pi.json")" = 3
check "--dt and --t-end used" grep -q '"t_end":[[:space:]]*10' "$TMP/pi.json"
finish
