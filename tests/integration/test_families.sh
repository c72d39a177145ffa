#!/usr/bin/env bash
# launch_scripts/families.sh --quick (t_end 6 s: 3 s after the events): exit 0; all 30 DDS runs
# (vsm, droop, dvoc, sg and the mixed fleet; step, loss, ref; natural and PI) bit-identical to
# vsm-reference; results.md/csv and every figure written; no process left behind; and the key
# properties as numbers: equal sharing gives every family the same synchronous frequency after
# the unbalanced step, droop keeps a steady frequency error there that the PI reduces, VSM rings
# after the paper's step and the PI calms it, dVOC follows a reference step at once while a
# natural VSM does not see it. Bad input: a wrong flag exits 2 with one line; an --out that
# cannot be created exits 2 naming it.
source "$(dirname "$0")/lib.sh"
FS=$SRC/launch_scripts/families.sh
O=$TMP/families

# --- bad input (fast, nothing runs) ----------------------------------------------------------
rc=0; "$FS" --bogus >"$TMP/bad.out" 2>"$TMP/bad.err" || rc=$?
check "a wrong flag exits 2 (got $rc)" test "$rc" = 2
check "... with one line on stderr ($(head -c 200 "$TMP/bad.err"))" test "$(wc -l <"$TMP/bad.err")" = 1
check "... naming the flag" grep -q -- "--bogus" "$TMP/bad.err"
check "... and nothing on stdout" test ! -s "$TMP/bad.out"
for bad in "--jobs 0" "--t-end 2" "--t-end abc" "--tau-f -1" "--domain 300" "--quick --t-end 9" "--out"; do
  rc=0
  # shellcheck disable=SC2086  # the flags are split on purpose
  "$FS" $bad --no-build >/dev/null 2>"$TMP/bad.err" || rc=$?
  check "'$bad' exits 2 with one line (got $rc: $(head -c 160 "$TMP/bad.err"))" \
    test "$rc" = 2 -a "$(wc -l <"$TMP/bad.err")" = 1
done
: >"$TMP/plainfile"
rc=0; "$FS" --out "$TMP/plainfile/sub" --no-build >/dev/null 2>"$TMP/out.err" || rc=$?
check "--out under a regular file exits 2 (got $rc)" test "$rc" = 2
check "... saying it cannot create it ($(head -c 200 "$TMP/out.err"))" grep -q "cannot create $TMP/plainfile/sub" "$TMP/out.err"
check "... before any run" test ! -e "$TMP/plainfile/sub"
check "--help exits 0 and shows the defaults" bash -c "'$FS' --help | grep -q 'default 2'"

# --- the study, short ------------------------------------------------------------------------
D=$((VSM_DOMAIN + 50)) # domains D and D + 1 (two job slots), clear of the other tests'
# (and, with the default base 40, below domain 102: see test_delay_sweep.sh)
rc=0; "$FS" --quick --no-build --out "$O" --domain "$D" >"$TMP/run.out" 2>"$TMP/run.err" || rc=$?
check "families.sh --quick exits 0 (got $rc; $(tail -n 2 "$TMP/run.err" | tr '\n' ' '))" test "$rc" = 0
check "results.md written and printed" test -s "$O/results.md" -a -n "$(grep -F '### loss' "$TMP/run.out")"
check "results.csv: a header and 30 rows" test "$(wc -l <"$O/results.csv")" = 31
check "30 scenarios written" test "$(find "$O/scenarios" -name '*.json' | wc -l)" = 30
check "every results.csv row: DDS identical to the reference" \
  test "$(awk -F, 'NR > 1 && $14 == "identical"' "$O/results.csv" | wc -l)" = 30
n_same=0 n_dead=0 n_steps=0
for d in "$O"/runs/*/*/; do
  d=${d%/} r=$O/reference/${d#"$O"/runs/}
  cmp -s "$d/trajectory.csv" "$r/trajectory.csv" && cmp -s "$d/coi.csv" "$r/coi.csv" && n_same=$((n_same + 1))
  none_alive "$d/pids" && n_dead=$((n_dead + 1))
  [[ $(jget "$d/summary.json" steps) == 1200 ]] && n_steps=$((n_steps + 1))
done
check "our own cmp: 30 DDS runs equal their reference (got $n_same)" test "$n_same" = 30
check "no process left behind (30 pid files; got $n_dead)" test "$n_dead" = 30
check "every run 1200 steps (t_end 6 s at dt 5 ms; got $n_steps)" test "$n_steps" = 30
check "the mixed fleet has one node of each type" \
  test "$(for i in 0 1 2 3; do jget "$O/runs/mixed4/step_natural/summary.json" "nodes.$i.type"; done | tr '\n' ' ')" = "vsm droop dvoc sg "
for f in vsm droop dvoc sg mixed4; do
  for q in omega theta_rel; do
    p=$O/figures/${f}_$q.png
    check "figure ${f}_$q.png is a non-empty PNG" test -s "$p" -a "$(head -c 8 "$p" 2>/dev/null | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a
  done
done
p=$O/figures/overlay_omega.png
check "figure overlay_omega.png is a non-empty PNG" test -s "$p" -a "$(head -c 8 "$p" 2>/dev/null | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a

# --- the key properties ----------------------------------------------------------------------
S() { jget "$O/runs/$1/summary.json" "$2"; }
zc() { # summed zero crossings of a run
  local i=0 s=0 z
  while z=$(jget "$O/runs/$1/summary.json" "nodes.$i.zero_crossings" 2>/dev/null); do s=$((s + z)) i=$((i + 1)); done
  echo "$s"
}
# equal sharing: after the unbalanced step every family's synchronous frequency is dP / sum(alpha)
for f in vsm droop dvoc sg; do
  check "$f loss: synchronous frequency 2/9 rad/s (equal alpha = 3; got $(S $f/loss_natural synchronous_frequency.final))" \
    approx "$(S $f/loss_natural synchronous_frequency.final)" 0.2222222222 1e-8
done
check "mixed loss: synchronous frequency 2/12 (four nodes, alpha = 3 each)" \
  approx "$(S mixed4/loss_natural synchronous_frequency.final)" 0.1666666667 1e-8
# droop keeps a steady frequency error under the unbalanced step; the PI reduces it
te_n=$(S droop/loss_natural tracking_error) te_p=$(S droop/loss_pi tracking_error)
check "droop loss natural: steady error 2/9 rad/s (got $te_n)" approx "$te_n" 0.2222222222 1e-3
check "droop loss PI: steady error below half of natural ($te_p vs $te_n)" \
  awk -v p="$te_p" -v n="$te_n" 'BEGIN { if (p < 0) p = -p; exit !(p > 0.01 && p < n / 2) }'
check "droop loss PI: about 2/31 (the washout's static share Kp + Ki tau; got $te_p)" approx "$te_p" 0.0645 0.002
# VSM rings after the paper's step, the PI calms it; first-order droop and dvoc do not ring
z_n=$(zc vsm/step_natural) z_p=$(zc vsm/step_pi)
check "vsm step natural rings (zero crossings $z_n > 2)" test "$z_n" -gt 2
check "vsm step PI rings less ($z_p < $z_n)" test "$z_p" -lt "$z_n"
check "vsm step natural: the paper run's peak 0.1470 rad/s (got $(S vsm/step_natural peak_abs_omega))" \
  approx "$(S vsm/step_natural peak_abs_omega)" 0.1470 5e-4
check "vsm step PI: the paper run's peak 0.0801 rad/s" approx "$(S vsm/step_pi peak_abs_omega)" 0.0801 5e-4
check "droop and dvoc step natural: no ringing" test "$(zc droop/step_natural)$(zc dvoc/step_natural)" = 00
# dVOC follows a reference step in its primary law; a natural VSM does not see it at all
check "dvoc ref natural: tracks omega_ref (steady error $(S dvoc/ref_natural tracking_error))" \
  abs_lt "$(S dvoc/ref_natural tracking_error)" 1e-6
tf=$(awk -F, '$1 == "dvoc" && $2 == "ref" && $3 == "natural" { print $12 }' "$O/results.csv")
check "dvoc ref natural: COI frequency within 5 % of the step at once (t_follow $tf s <= 0.05)" lt "$tf" 0.05
check "vsm ref natural: the reference does not reach it (steady error -0.1)" \
  approx "$(S vsm/ref_natural tracking_error)" -0.1 1e-12
check "vsm ref PI: follows part of the step (|error| < 0.05; got $(S vsm/ref_pi tracking_error))" \
  abs_lt "$(S vsm/ref_pi tracking_error)" 0.05
check "vsm ref PI: but not at once (results.csv t_follow null)" \
  test "$(awk -F, '$1 == "vsm" && $2 == "ref" && $3 == "pi" { print $12 }' "$O/results.csv")" = null
# droop and dvoc are the same law (alpha = 3, first order) until omega_ref moves
check "droop = dvoc bit for bit where omega_ref = 0 (step, loss; natural, PI)" bash -c "
  for c in step_natural step_pi loss_natural loss_pi; do cmp -s '$O/runs/droop/'\$c/trajectory.csv '$O/runs/dvoc/'\$c/trajectory.csv || exit 1; done"
check "... and differ after the reference step" bash -c "! cmp -s '$O/runs/droop/ref_natural/trajectory.csv' '$O/runs/dvoc/ref_natural/trajectory.csv'"
# the report names every family in every case
for f in vsm droop dvoc sg "mixed (4 nodes)"; do
  check "results.md: six rows for $f" test "$(grep -c "^| $f | " "$O/results.md")" = 6
done
finish
