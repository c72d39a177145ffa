#!/usr/bin/env bash
# delay_sweep.sh: a real DDS sweep (3 delays x 2 controllers, 2 at once) gives the CSV, the four
# plots and leaves no process behind; invalid delays and flags are refused (exit 2) before
# anything runs; a coupling delay known to destabilise the paper's natural case is reported
# unstable; a link delay reaches the scenario; and --critical bisects (on a dt = 0.01 fixture)
# to the step where the natural case turns unstable, next to vsm-analyze's prediction.
source "$(dirname "$0")/lib.sh"
DS=$SRC/launch_scripts/delay_sweep.sh
short=$SRC/tests/data/scenarios/sweep_short.json
coarse=$SRC/tests/data/scenarios/sweep_coarse.json
natural=$SRC/scenarios/paper_natural.json
header=delay,controller,peak_abs_omega,settling_time,zero_crossings,max_abs_theta_rel,stable,wall_seconds

# csv_field CSV DELAY CONTROLLER COLUMN: one field of the row for that case
csv_field() { awk -F, -v d="$2" -v c="$3" -v k="$4" 'NR > 1 && $1 == d && $2 == c { print $k }' "$1"; }
# every PID in every pids file under DIR is gone
none_alive_under() {
  local f n=0
  for f in "$1"/*/pids "$1"/*/*/pids; do
    [[ -f $f ]] || continue
    n=$((n + 1))
    none_alive "$f" || return 1
  done
  ((n > 0)) || { echo "  no pids files under $1"; return 1; }
}
one_error_line() { # the output is exactly one "delay_sweep.sh: error: ..." line
  [[ $(wc -l <<<"$1") == 1 && $1 == "delay_sweep.sh: error: "* ]] || { echo "  got: $1"; return 1; }
}

# the sweeps' two job slots: domains DB and DB + 1, clear of the suite's own (one per test
# from VSM_TEST_DOMAIN_BASE + 1) and, with the default base 40, below domain 102, where the
# ports fall in Linux's ephemeral range (README): delay_sweep.sh's default, $VSM_DOMAIN + 100,
# put them there, and once in a sanitized pass another process's socket took a port a node
# needed ("node(s) 3 never joined")
DB=$((VSM_DOMAIN + 50))
# --- the sweep: 3 coupling delays x 2 controllers, 2 cases at once ------------------------
rc=0
"$DS" --domain-base "$DB" "$short" --param coupling --values 0,0.05,0.2 --jobs 2 --out "$TMP/sweep" \
  >"$TMP/sweep.out" 2>"$TMP/sweep.err" || rc=$?
check "sweep exits 0 (got $rc)" test "$rc" = 0
csv=$TMP/sweep/sweep.csv
check "sweep.csv has the exact header" test "$(head -n 1 "$csv")" = "$header"
check "sweep.csv has 6 rows" test "$(tail -n +2 "$csv" | wc -l)" = 6
check "rows are sorted by controller, then delay" test \
  "$(tail -n +2 "$csv" | cut -d, -f1,2 | tr '\n' ' ')" \
  = "0,none 0.05,none 0.2,none 0,pi_washout 0.05,pi_washout 0.2,pi_washout "
# shellcheck disable=SC2016  # the $ are awk's
check "every row: stable is true/false, zero_crossings a count, wall_seconds > 0" \
  awk -F, 'NR > 1 { if (NF != 8 || ($7 != "true" && $7 != "false") || $5 !~ /^[0-9]+$/ || !($8 > 0)) bad = 1 }
           END { exit bad }' "$csv"
check "PI without delay: peak |omega| 0.0801 (the paper case)" \
  approx "$(csv_field "$csv" 0 pi_washout 3)" 0.0801 0.0005
check "PI without delay settles; settling_time is filled in" lt "$(csv_field "$csv" 0 pi_washout 4)" 5
check "the natural case does not settle within t_end 6: settling_time is empty" \
  test -z "$(csv_field "$csv" 0 none 4)"
c=$TMP/sweep/cases/pi_washout-coupling-0.05
check "the case scenario has the delay and the controller" test \
  "$(jget "$c/scenario.json" delay.coupling) $(jget "$c/scenario.json" controller)" = "0.050000000000000003 pi_washout"
zc=0
for i in 0 1 2; do zc=$((zc + $(jget "$c/summary.json" "nodes.$i.zero_crossings"))); done
check "zero_crossings is the sum over the nodes ($zc)" test "$(csv_field "$csv" 0.05 pi_washout 5)" = "$zc"
check "peak_abs_omega is the summary's" test "$(csv_field "$csv" 0.05 pi_washout 3)" = "$(jget "$c/summary.json" peak_abs_omega)"
check "the delay makes the peak larger (PI: 0 < 0.2)" \
  lt "$(csv_field "$csv" 0 pi_washout 3)" "$(csv_field "$csv" 0.2 pi_washout 3)"
for m in peak_abs_omega settling_time zero_crossings max_abs_theta_rel; do
  check "$m.png is a non-empty PNG" bash -c "[[ -s '$TMP/sweep/$m.png' ]] && head -c 8 '$TMP/sweep/$m.png' | grep -q PNG"
done
check "the table goes to stdout" grep -q "pi_washout" "$TMP/sweep.out"
check "progress goes to stderr (case i/N)" grep -q "case 6/6" "$TMP/sweep.err"
check "two DDS domains were used" test "$(grep -o 'started (domain [0-9]*)' "$TMP/sweep.err" | sort -u | wc -l)" = 2
check "no process left behind (every case's pids)" none_alive_under "$TMP/sweep/cases"

# --- refused before anything runs -------------------------------------------------------
rc=0
err=$("$DS" "$short" --param coupling --values 0,0.0005 --out "$TMP/bad" 2>&1 >/dev/null) || rc=$?
check "a delay of 0.0005 with dt 0.001 exits 2 (got $rc)" test "$rc" = 2
check "... naming the nearest valid values" contains "$err" "nearest valid values are 0 and 0.001"
check "... in one line" one_error_line "$err"
check "... before running anything" test ! -e "$TMP/bad/cases"
for args in "--bogus" "--param velocity" "--param link:2" "--values 0,-0.1" "--values 0,x" "--values ," \
  "--jobs 0" "--controllers none,lqr" "--values"; do
  rc=0
  # shellcheck disable=SC2086  # word splitting of the arguments is intended
  err=$("$DS" "$short" --param coupling --values 0 $args --out "$TMP/bad" 2>&1 >/dev/null) || rc=$?
  check "usage error '$args' exits 2 (got $rc)" test "$rc" = 2
  check "usage error '$args': one error line" one_error_line "$err"
done
check "--help exits 0 and documents the stability criterion" \
  bash -c "'$DS' --help | grep -q 'growth'"

# --- a coupling delay that destabilises the paper's natural case ------------------------
# vsm-reference: with delay.coupling 0.8 s the natural response grows (growth rate ~ +0.05/s
# at t_end 20, 30 and 80), while without delay it decays.
rc=0
"$DS" --domain-base "$DB" "$natural" --param coupling --values 0,0.8 --controllers none --jobs 2 --out "$TMP/unstable" \
  >"$TMP/unstable.out" 2>"$TMP/unstable.err" || rc=$?
check "natural sweep exits 0 (got $rc)" test "$rc" = 0
check "natural, coupling delay 0: stable" test "$(csv_field "$TMP/unstable/sweep.csv" 0 none 7)" = true
check "natural, coupling delay 0.8 s: unstable" test "$(csv_field "$TMP/unstable/sweep.csv" 0.8 none 7)" = false
check "natural sweep: no process left behind" none_alive_under "$TMP/unstable/cases"

# --- a link delay (A sender, B receiver) ------------------------------------------------
rc=0
"$DS" --domain-base "$DB" "$short" --param link:2-1 --values 0.1 --controllers none --out "$TMP/link" >/dev/null 2>&1 || rc=$?
check "link sweep exits 0 (got $rc)" test "$rc" = 0
s=$TMP/link/cases/none-link2-1-0.1/scenario.json
check "link:2-1 sets delay.links = [{from 2, to 1, delay 0.1}]" test \
  "$(jget "$s" delay.links.0.from) $(jget "$s" delay.links.0.to) $(jget "$s" delay.links.0.delay) $(jget "$s" delay.links.1 || echo none)" \
  = "2 1 0.10000000000000001 none"
check "link sweep: one row" test "$(tail -n +2 "$TMP/link/sweep.csv" | wc -l)" = 1

# --- --critical: bisection with real runs on dt = 0.01, t_end 60 ------------------------
rc=0
"$DS" --domain-base "$DB" "$coarse" --param coupling --critical --max-delay 1.0 --jobs 2 --out "$TMP/crit" \
  >"$TMP/crit.out" 2>"$TMP/crit.err" || rc=$?
check "critical search exits 0 (got $rc)" test "$rc" = 0
cj=$TMP/crit/critical.json
num='(null|[0-9.]+([eE][-+]?[0-9]+)?)'
check "critical.json has exactly the two controllers' simulated/predicted" grep -Eqx \
  "\{\"none\": \{\"simulated\": $num, \"predicted\": $num\}, \"pi_washout\": \{\"simulated\": $num, \"predicted\": $num\}\}" "$cj"
sim=$(jget "$cj" none.simulated)
[[ $sim == null ]] || sim=$(awk -v s="$sim" 'BEGIN { printf "%.10g", s }') # 0.52, as in the run's directory name
check "natural: a critical coupling delay in [0.4, 0.65] s (got $sim)" \
  bash -c "[[ '$sim' != null ]] && awk -v s='$sim' 'BEGIN { exit !(s >= 0.4 && s <= 0.65) }'"
check "PI with washout: stable up to 1 s (simulated null)" test "$(jget "$cj" pi_washout.simulated)" = null
if [[ $sim != null ]]; then
  below=$(awk -v s="$sim" 'BEGIN { printf "%.10g", s - 0.01 }')
  check "the run at $sim s is unstable" test "$(jget "$TMP/crit/critical/none/coupling-$sim/summary.json" stable)" = false
  check "the run one step below ($below s) is stable" \
    test "$(jget "$TMP/crit/critical/none/coupling-$below/summary.json" stable)" = true
fi
pred=$(jget "$cj" none.predicted)
if [[ -x $BIN/vsm-analyze ]]; then
  check "vsm-analyze's prediction ($pred) is within 2 steps of the simulated ($sim)" approx "$pred" "$sim" 0.02
else
  check "no vsm-analyze: predicted is null" test "$pred" = null
fi
check "the critical table goes to stdout" grep -q "simulated" "$TMP/crit.out"
check "critical search: no process left behind" none_alive_under "$TMP/crit/critical"
finish
