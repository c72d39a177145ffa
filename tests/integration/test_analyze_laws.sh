#!/usr/bin/env bash
# vsm-analyze for every node type and mixed fleets (issue 11) against an independent numpy/scipy
# oracle (analysis_oracle.py: its own Jacobian from the issue's equations, scipy's eigenvalues
# and eigenvectors, the critical delay from the unit-circle crossings of a matrix pencil instead
# of collocation) and against vsm-reference runs after a small step: the slowest mode's decay
# and frequency for a fleet with governors and first-order nodes, the decay of a first-order
# fleet. No DDS. Skips (77) without /usr/bin/python3 with numpy and scipy.
source "$(dirname "$0")/lib.sh"
PY=${VSM_PYTHON:-/usr/bin/python3}
"$PY" -c 'import numpy, scipy.linalg' 2>/dev/null || { echo "skip: $PY with numpy and scipy needed"; exit 77; }
O=$SRC/tests/integration/analysis_oracle.py
D=$SRC/tests/data/scenarios

oracle() { # oracle WHAT SCENARIO ANALYZE.json [--fit RUN A B T0]
  local what=$1 out
  shift
  if out=$("$PY" "$O" "$@" 2>&1); then pass "$what"; else fail "$what"; fi
  printf '    %s\n' "${out//$'\n'/$'\n'    }"
}
analyze() { # analyze NAME SCENARIO [FLAGS]: NAME.json in TMP
  local rc=0 name=$1 f=$2
  shift 2
  "$BIN/vsm-analyze" "$f" --json "$@" >"$TMP/$name.json" 2>"$TMP/$name.err" || rc=$?
  check "$name: vsm-analyze --json exits 0 (got $rc)" test "$rc" = 0
}

# five laws (vsm, droop with and without the filter, dvoc, sg), lossy, omega_ref != 0, drifting,
# with a coupling delay and a critical delay below 2 s
analyze mixed "$D/analyze_mixed_delay.json"
oracle "mixed fleet with a delay: states, modes, participation, delayed roots, critical delay" \
  "$D/analyze_mixed_delay.json" "$TMP/mixed.json"
check "mixed: stable_with_delay" test "$(jget "$TMP/mixed.json" stable_with_delay)" = true
# vsm only: the oracle's vsm rows are the paper's
analyze paper "$SRC/scenarios/paper_natural.json"
oracle "paper natural: modes and the critical delay 0.5217 s" "$SRC/scenarios/paper_natural.json" "$TMP/paper.json"

# simulations: vsm-reference after a small step, the slowest mode's decay (and frequency)
g=$D/analyze_governors.json
analyze gov "$g"
rc=0
"$BIN/vsm-analyze" "$g" >"$TMP/gov.txt" 2>&1 || rc=$?
check "governors: vsm-analyze (text) exits 0 (got $rc)" test "$rc" = 0
check "governors: the node table names the governor state" \
  grep -qE '^  node 1 +sg +none +theta1 omega1 p_m1$' "$TMP/gov.txt"
check "governors: ... and node 3's algebraic omega" \
  grep -qE '^  node 3 +droop +none +theta3  \(omega algebraic, eliminated\)$' "$TMP/gov.txt"
check "governors: the modes name their states" \
  grep -qE '^ +1 +-0\.182255542 +\+2\.060775771 +0\.08810 +0\.32798  omega2 [0-9]+%, .*<- least damped$' "$TMP/gov.txt"
check "governors: the verdict" grep -qF "stability without delay: stable (spectral abscissa -0.182256 1/s)" "$TMP/gov.txt"
check "governors: the critical delay line" \
  grep -qE '^critical coupling delay \(uniform on every link\): 0\.42974[0-9]* s' "$TMP/gov.txt"
check "governors + first-order: vsm-reference exits 0" "$BIN/vsm-reference" "$g" --out "$TMP/gov" --quiet
oracle "governors + first-order (sg, sg, droop tau_f 0, dvoc): the slowest mode is the simulated one" \
  "$g" "$TMP/gov.json" --fit "$TMP/gov" 1 2 10
f=$D/analyze_first_order.json
analyze first "$f"
check "first-order fleet: vsm-reference exits 0" "$BIN/vsm-reference" "$f" --out "$TMP/first" --quiet
oracle "first-order fleet (droop tau_f 0, dvoc, PI): the slowest mode is the simulated one" \
  "$f" "$TMP/first.json" --fit "$TMP/first" 1 3 10

# the oracle can fail: one mode moved, the critical delay moved, the run 1 % slower
rejects() { # rejects WHAT FAIL-TEXT ORACLE-ARGS...: exit 1, with that check failing
  local what=$1 want=$2 rc=0 out
  shift 2
  out=$("$PY" "$O" "$@" 2>&1) || rc=$?
  check "the oracle rejects $what (rc $rc)" test "$rc" = 1
  check "... at its check: $want" contains "$out" "FAIL: $want"
}
sed -E '0,/"re":[[:space:]]*-0\.53255/s//"re":\t-0.53355/' "$TMP/mixed.json" >"$TMP/bad-mode.json"
rejects "a moved mode" "modes vs scipy" "$D/analyze_mixed_delay.json" "$TMP/bad-mode.json"
sed -E 's/"coupling":[[:space:]]*0\.4410/"coupling":\t0.4411/' "$TMP/mixed.json" >"$TMP/bad-cd.json"
rejects "a moved critical delay" "critical delay" "$D/analyze_mixed_delay.json" "$TMP/bad-cd.json"
mkdir -p "$TMP/slow"
awk -F, -v OFS=, 'NR > 1 { $1 = $1 * 1.01 } 1' "$TMP/gov/trajectory.csv" >"$TMP/slow/trajectory.csv"
rejects "the same run 1 % slower" "simulated" "$g" "$TMP/gov.json" --fit "$TMP/slow" 1 2 10
finish
