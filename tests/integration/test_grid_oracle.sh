#!/usr/bin/env bash
# vsm-grid against an independent numpy/scipy implementation (grid_oracle.py: its own case
# parser, MATPOWER's makeYbus with incidence matrices, scipy's hybrid root finder for the power
# flow, numpy's solve for Y_red = Y_gg - Y_gb Y_bb^-1 Y_bg): K, phi and P to 1e-10, M and D to
# 1e-12, and theta = arg(E) solving the scenario's equilibrium. Skips (77) without
# /usr/bin/python3 with numpy and scipy.
source "$(dirname "$0")/lib.sh"
PY=${VSM_PYTHON:-/usr/bin/python3}
"$PY" -c 'import numpy, scipy.optimize' 2>/dev/null || { echo "skip: $PY with numpy and scipy needed"; exit 77; }
G=$BIN/vsm-grid
O=$SRC/tests/integration/grid_oracle.py

oracle() { # oracle WHAT CASE SCENARIO [oracle flags]
  local what=$1 out
  shift
  if out=$("$PY" "$O" "$@" 2>&1); then pass "$what"; else fail "$what"; fi
  printf '    %s\n' "${out//$'\n'/$'\n'    }"
}

"$G" -q "$SRC/cases/case9.m" --out "$TMP/case9.json"
oracle "case9: the reduction agrees with numpy" "$SRC/cases/case9.m" "$TMP/case9.json"
"$G" -q "$SRC/cases/case39.m" --out "$TMP/case39.json" --reduction "$TMP/case39-red.csv"
oracle "case39: the reduction agrees with numpy" "$SRC/cases/case39.m" "$TMP/case39.json" \
  --reduction "$TMP/case39-red.csv"
# the oracle can fail: one coupling changed
sed -E '0,/"K":[[:space:]]*[0-9]/s//"K":\t9/' "$TMP/case9.json" >"$TMP/case9-bad.json"
rc=0; "$PY" "$O" "$SRC/cases/case9.m" "$TMP/case9-bad.json" >/dev/null 2>&1 || rc=$?
check "the oracle rejects a scenario with one K changed (rc $rc)" test "$rc" = 1
flat=$SRC/tests/data/grid/case9_matpower.m
"$G" -q "$flat" --solve-pf --out "$TMP/flat.json" --reduction "$TMP/flat-red.csv"
oracle "MATPOWER case9 (flat start), --solve-pf: agrees with scipy's power flow" "$flat" \
  "$TMP/flat.json" --solve-pf --reduction "$TMP/flat-red.csv"
sed 's/^\t5\t1\t0\t0\t0\t0\t1\t1.0060063\t-11.192339/\t5\t1\t0\t0\t0\t0\t1\t1.0060063\t-11.492339/' \
  "$SRC/cases/case39.m" >"$TMP/c39p.m"
"$G" -q "$TMP/c39p.m" --solve-pf --out "$TMP/c39p.json"
oracle "perturbed case39, --solve-pf: agrees with scipy's power flow" "$TMP/c39p.m" "$TMP/c39p.json" --solve-pf
sed '/^mpc.gen_dyn/,/^];/d' "$SRC/cases/case9.m" >"$TMP/c9nodyn.m"
printf 'bus,xd_prime,H,D\n3,0.1813,3.01,2\n1,0.0608,23.64,2\n2,0.1198,6.4,2\n' >"$TMP/dyn.csv"
"$G" -q "$TMP/c9nodyn.m" --dyn "$TMP/dyn.csv" --out "$TMP/c9csv.json"
oracle "case9 with --dyn CSV agrees with numpy" "$TMP/c9nodyn.m" "$TMP/c9csv.json" --dyn "$TMP/dyn.csv"
# The scenario's equilibrium (vsm-reference's equilibrium_initial, COI-referenced) is arg(E)
# COI-referenced, to the power flow's accuracy: MATPOWER's rounded case39 data (mismatch
# 2.9e-5 pu) and the solved ones.
for s in case9 case39 flat c39p; do
  case $s in
    case9|case39) m=$SRC/cases/$s.m; pf=() ;;
    flat) m=$flat; pf=(--solve-pf) ;;
    c39p) m=$TMP/c39p.m; pf=(--solve-pf) ;;
  esac
  rc=0; "$BIN/vsm-coordinator" --check "$TMP/$s.json" >/dev/null || rc=$?
  check "$s: vsm-coordinator --check accepts the scenario" test "$rc" = 0
  rc=0; "$BIN/vsm-reference" "$TMP/$s.json" --out "$TMP/ref-$s" --quiet >/dev/null || rc=$?
  check "$s: vsm-reference runs it" test "$rc" = 0
  oracle "$s: equilibrium_initial = arg(E), COI-referenced" "$m" "$TMP/$s.json" "${pf[@]}" \
    --summary "$TMP/ref-$s/summary.json"
done
finish
