#!/usr/bin/env bash
# delay_sweep.sh: sweep one communication delay of a scenario over a list of values, for each
# controller, with one real distributed run (run_scenario.sh) per case. Writes DIR/sweep.csv
# and one PNG per metric; with --critical, also bisects (with real runs) for the smallest
# delay that makes each controller's run unstable and compares it with vsm-analyze.
#
#   launch_scripts/delay_sweep.sh SCENARIO.json --param coupling|reference|link:A-B \
#     --values V1,V2,... [--controllers none,pi_washout] [--out DIR] [--jobs N] [--t-end S] \
#     [--critical [--max-delay S]] [--domain-base D]
#
# Exit status: 0 ok, 1 a run failed, 2 usage error or invalid scenario/case.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
RS=$here/run_scenario.sh
prog=delay_sweep.sh
KNOWN_CONTROLLERS=(none pi_washout)
METRICS=(peak_abs_omega settling_time zero_crossings max_abs_theta_rel)
HEADER=delay,controller,peak_abs_omega,settling_time,zero_crossings,max_abs_theta_rel,stable,wall_seconds

usage() {
  cat <<EOF
usage: $prog SCENARIO.json --param P --values V1,V2,... [options]
Sweep one communication delay of SCENARIO over VALUES (seconds) for each controller; every
case is a real distributed run (launch_scripts/run_scenario.sh: coordinator + one vsm-node per
generator over DDS).
  --param P            which delay: coupling  (delay.coupling = v, every neighbour angle),
                       reference (delay.reference = v, the broadcast frequency reference), or
                       link:A-B  (delay.links = [{"from": A, "to": B, "delay": v}]: the angle
                       of node A (sender) as seen by node B (receiver); other links undelayed)
  --values LIST        comma-separated delays in s, each >= 0 and a whole number of steps of
                       the scenario's dt (checked for every case before anything runs);
                       required unless --critical is given
  --controllers LIST   comma-separated, of: ${KNOWN_CONTROLLERS[*]} (default none,pi_washout;
                       "none" is the natural response, pi_washout the PI reference tracking)
  --out DIR            output directory (default out/sweep-<scenario file name>)
  --jobs N             run up to N cases at once, each on its own DDS domain (default 1)
  --t-end S            override t_end (s) for every case, e.g. to resolve the stability of
                       slowly growing or decaying oscillations (default: the scenario's)
  --critical           for each controller, bisect with real runs for the smallest delay (whole
                       steps of dt) at which the run is unstable, searching [0, --max-delay]:
                       the delay at --max-delay is run first (stable there: no critical delay,
                       null), then 0 (unstable there: 0), then bisection to one step of dt.
                       Compared with vsm-analyze's prediction (critical_delay.coupling of the
                       case scenario with delay 0; only for --param coupling, else null).
                       One search runs per controller, one run at a time; with --jobs >= 2
                       the controllers' searches run side by side.
  --max-delay S        upper bound of the --critical search in s (default 1.0; rounded down to
                       whole steps of dt)
  --domain-base D      DDS domains D .. D+N-1 are used for the N job slots (default
                       \$VSM_DOMAIN+100, or 100 if VSM_DOMAIN is unset, lowered so that
                       D+N-1 <= 229)
  -h, --help           this text
Outputs in DIR:
  cases/<controller>-<param>-<value>/   one run_scenario.sh output per case (scenario.json,
                       summary.json, trajectory.csv, logs/, pids, run_scenario.log)
  sweep.csv            $HEADER
                       one row per case, sorted by controller then delay; zero_crossings is
                       the sum over the nodes, settling_time is empty when the run never
                       settled, wall_seconds is the time of the run_scenario.sh call
  peak_abs_omega.png settling_time.png zero_crossings.png max_abs_theta_rel.png
                       each metric against the delay, one line per controller; unstable cases
                       are circled
  critical.json        (--critical) {"<controller>": {"simulated": s|null, "predicted": s|null}}
  critical/<controller>/   (--critical) the bisection's runs and vsm-analyze's output
The sweep table goes to stdout (and the critical-delay table with --critical), progress to
stderr.
Stability: a case is unstable when the simulator's summary says "stable": false. A run that
diverges (and stops early, status "unstable") is unstable; otherwise the sign of the growth
rate decides: per node, a least-squares fit of the log of the oscillation's lobe amplitudes
(max |omega| between sign changes) against time, over the lobes in the second half of the
post-disturbance interval; the largest rate over the nodes, > 0 meaning unstable. This is robust
to the beating of close modes, which makes a comparison of two windows' envelopes unreliable.
Runs must be long enough (--t-end) for this fit to see the slow growth or decay near the
stability boundary: close to it the growth rate is small and short runs can misclassify, and a
run with too few lobes there (fewer than 4) has no growth rate (null) and counts as stable.
Settings: VSM_BUILD_DIR (binaries; now $BUILD_DIR), VSM_DOMAIN.
Exit status: 0 ok, 1 a run failed (the sweep stops; the message names the case and its logs),
2 usage error or invalid scenario/case.
Example: $prog scenarios/paper_natural.json --param coupling --values 0,0.2,0.4,0.8 \\
           --controllers none --t-end 40 --jobs 2 --critical
EOF
}

# shellcheck source=launch_scripts/vsm_lib.sh
source "$here/vsm_lib.sh"
die_usage() { vsm_err "$@"; exit 2; }
die() { vsm_err "$@"; exit 1; }
warn() { vsm_warn "$@"; }
note() { vsm_note "$@"; }

need_value() { vsm_has_value "$@" || die_usage "option $1 needs a value"; }
is_num() { [[ $1 != +* ]] && vsm_is_num "$1"; } # no sign here: "+1" is refused
# %.10g: a canonical spelling of a value (0.050 -> 0.05), used in names, the CSV and JSON.
canon() { awk -v v="$1" 'BEGIN { printf "%.10g", v + 0 }'; }

scenario="" param="" values_arg="" have_values=0 controllers_arg="none,pi_washout" out=""
jobs=1 t_end="" critical=0 max_delay=1.0 have_max=0 domain_base=""
while [[ $# -gt 0 ]]; do
  case $1 in
    --param) need_value "$@"; param=$2; shift 2 ;;
    --values)
      # A value may start with '-' (refused below as negative), so only --* is taken as a flag.
      [[ $# -ge 2 && $2 != --* ]] || die_usage "option --values needs a value"
      values_arg=$2; have_values=1; shift 2 ;;
    --controllers) need_value "$@"; controllers_arg=$2; shift 2 ;;
    --out) need_value "$@"; out=$2; shift 2 ;;
    --jobs) need_value "$@"; jobs=$2; shift 2 ;;
    --t-end) need_value "$@"; t_end=$2; shift 2 ;;
    --critical) critical=1; shift ;;
    --max-delay) need_value "$@"; max_delay=$2; have_max=1; shift 2 ;;
    --domain-base) need_value "$@"; domain_base=$2; shift 2 ;;
    -h | --help) usage; exit 0 ;;
    -*) die_usage "unknown option $1 (see --help)" ;;
    *)
      [[ -z $scenario ]] || die_usage "only one SCENARIO.json may be given (got '$scenario' and '$1')"
      scenario=$1; shift ;;
  esac
done

# ---------------------------------------------------------------- check the arguments
[[ -n $scenario ]] || die_usage "missing SCENARIO.json (see --help)"
[[ -n $param ]] || die_usage "missing --param coupling|reference|link:A-B"
link_from="" link_to=""
case $param in
  coupling | reference) plabel=$param; xlabel="$param delay (s)" ;;
  link:*)
    [[ $param =~ ^link:([0-9]+)-([0-9]+)$ ]] ||
      die_usage "--param link must be link:A-B with node ids A (sender) and B (receiver) (got '$param')"
    link_from=$((10#${BASH_REMATCH[1]})) link_to=$((10#${BASH_REMATCH[2]}))
    plabel=link$link_from-$link_to
    xlabel="delay of link $link_from -> $link_to (s)" ;;
  *) die_usage "--param must be coupling, reference or link:A-B (got '$param')" ;;
esac

values=()
if ((have_values)); then
  declare -A seen_value=()
  [[ -n ${values_arg//[[:space:],]/} ]] || die_usage "--values is empty"
  IFS=, read -r -a raw_values <<<"$values_arg,"
  for v in "${raw_values[@]}"; do
    v=${v//[[:space:]]/}
    [[ -n $v ]] || die_usage "--values has an empty entry (got '$values_arg')"
    if [[ $v == -* ]] && is_num "${v#-}"; then die_usage "--values must be >= 0 (got $v)"; fi
    is_num "$v" || die_usage "--values must be numbers in seconds (got '$v')"
    v=$(canon "$v")
    [[ -z ${seen_value[$v]:-} ]] || continue
    seen_value[$v]=1
    values+=("$v")
  done
elif ((!critical)); then
  die_usage "missing --values (or give --critical)"
fi

controllers=()
declare -A seen_controller=()
[[ -n ${controllers_arg//[[:space:],]/} ]] || die_usage "--controllers is empty"
IFS=, read -r -a raw_controllers <<<"$controllers_arg,"
for c in "${raw_controllers[@]}"; do
  c=${c//[[:space:]]/}
  [[ -n $c ]] || die_usage "--controllers has an empty entry (got '$controllers_arg')"
  ok=0
  for k in "${KNOWN_CONTROLLERS[@]}"; do [[ $c == "$k" ]] && ok=1; done
  ((ok)) || die_usage "unknown controller '$c' (known: ${KNOWN_CONTROLLERS[*]})"
  [[ -z ${seen_controller[$c]:-} ]] || continue
  seen_controller[$c]=1
  controllers+=("$c")
done

if ! [[ $jobs =~ ^[0-9]+$ ]] || ((10#$jobs < 1)); then die_usage "--jobs must be an integer >= 1 (got '$jobs')"; fi
jobs=$((10#$jobs))
((jobs <= 230)) || die_usage "--jobs $jobs needs $jobs DDS domains; at most 230 exist (0-229)"
if [[ -n $t_end ]]; then
  if ! is_num "$t_end" || ! awk -v t="$t_end" 'BEGIN { exit !(t > 0) }'; then
    die_usage "--t-end must be a number of seconds > 0 (got '$t_end')"
  fi
fi
((!have_max || critical)) || die_usage "--max-delay only applies with --critical"
if [[ $max_delay == -* ]] && is_num "${max_delay#-}"; then die_usage "--max-delay must be >= 0 (got $max_delay)"; fi
is_num "$max_delay" || die_usage "--max-delay must be a number of seconds (got '$max_delay')"

if [[ -n $domain_base ]]; then
  [[ $domain_base =~ ^[0-9]+$ ]] || die_usage "--domain-base must be an integer in [0, 229] (got '$domain_base')"
  domain_base=$((10#$domain_base))
  ((domain_base + jobs - 1 <= 229)) ||
    die_usage "--domain-base $domain_base with --jobs $jobs would use domains up to $((domain_base + jobs - 1)); the largest is 229"
else
  env_domain=${VSM_DOMAIN:-0}
  [[ $env_domain =~ ^[0-9]+$ ]] || die_usage "VSM_DOMAIN must be an integer (got '$env_domain')"
  domain_base=$((10#$env_domain + 100))
  ((domain_base + jobs - 1 <= 229)) || domain_base=$((230 - jobs))
fi

bins=(vsm-scenario vsm-json vsm-coordinator vsm-node)
((!critical)) || bins+=(vsm-bisect)
for b in "${bins[@]}"; do
  [[ -x $BUILD_DIR/$b ]] || { echo "$prog: error: $BUILD_DIR/$b not found: build first (cmake --build build)" >&2; exit 2; }
done
[[ -r $scenario && -f $scenario ]] || { echo "$prog: error: $scenario: cannot read scenario file" >&2; exit 2; }
jget() { "$BUILD_DIR/vsm-json" "$1" "$2"; }
dt=$(jget "$scenario" dt 2>/dev/null) || { echo "$prog: error: $scenario: no readable dt (is it a scenario?)" >&2; exit 2; }
if ! is_num "$dt" || ! awk -v d="$dt" 'BEGIN { exit !(d > 0) }'; then echo "$prog: error: $scenario: dt must be > 0 (got '$dt')" >&2; exit 2; fi
max_steps=$(awk -v m="$max_delay" -v d="$dt" 'BEGIN { printf "%d", m / d + 1e-9 }')
if ((critical)) && ! awk -v m="$max_delay" -v d="$dt" -v n="$max_steps" 'BEGIN { x = m - n * d; exit !(x < 1e-9 * d + 1e-12) }'; then
  warn "--max-delay $max_delay is not a whole number of steps of dt = $dt; searching up to $(canon "$(awk -v n="$max_steps" -v d="$dt" 'BEGIN { print n * d }')") s"
fi
[[ -n $out ]] || out=out/sweep-$(basename "$scenario" .json)

# ---------------------------------------------------------------- state and cleanup
stage=$(mktemp -d "${TMPDIR:-/tmp}/delay_sweep.XXXXXX")
declare -A task_kind=() task_name=() task_start=() task_ctrl=() task_steps=()
vsm_jobs_init "$jobs"

# Stop only what this script started: the run_scenario.sh processes still running and the PIDs
# they recorded in their pids files (vsm_jobs_stop).
# shellcheck disable=SC2317  # invoked through the EXIT trap
cleanup() {
  trap '' INT TERM
  vsm_jobs_stop
  wait 2>/dev/null || true
  rm -rf -- "$stage"
}
trap cleanup EXIT
trap 'echo "$prog: interrupted; stopping the runs" >&2; exit 130' INT TERM

# ---------------------------------------------------------------- derive and validate
# derive CONTROLLER VALUE OUT.json: the scenario with the controller and the delay set.
derive_err=""
derive() {
  local c=$1 v=$2 outj=$3 set
  case $param in
    coupling) set="delay.coupling=$v" ;;
    reference) set="delay.reference=$v" ;;
    *) set="delay.links=[{\"from\": $link_from, \"to\": $link_to, \"delay\": $v}]" ;;
  esac
  local args=(--set "controller=\"$c\"" --set "$set")
  [[ -z $t_end ]] || args+=(--set "t_end=$t_end")
  if ! "$BUILD_DIR/vsm-scenario" "$scenario" "${args[@]}" --out "$outj" 2>"$stage/derive.err" >/dev/null; then
    derive_err=$(grep -v '^[[:space:]]*$' "$stage/derive.err" | head -n 1 | sed 's/^vsm-scenario: error: //')
    [[ -n $derive_err ]] || derive_err="vsm-scenario refused the case"
    return 1
  fi
}

cases=()
for c in "${controllers[@]}"; do
  for v in "${values[@]}"; do
    name=$c-$plabel-$v
    derive "$c" "$v" "$stage/$name.json" || die_usage "case $name: $derive_err"
    cases+=("$name")
  done
done
if ((critical)); then
  crit_max=$(canon "$(awk -v n="$max_steps" -v d="$dt" 'BEGIN { print n * d }')")
  for c in "${controllers[@]}"; do
    derive "$c" 0 "$stage/crit-$c-0.json" || die_usage "critical search for $c, delay 0: $derive_err"
    derive "$c" "$crit_max" "$stage/crit-$c-max.json" ||
      die_usage "critical search for $c, delay $crit_max: $derive_err"
  done
fi

# Everything is valid: replace this script's previous outputs in DIR.
mkdir -p -- "$out" 2>/dev/null || die_usage "cannot create output directory '$out'"
rm -rf -- "$out/cases" "$out/critical"
rm -f -- "$out/sweep.csv" "$out/critical.json"
for m in "${METRICS[@]}"; do rm -f -- "$out/$m.png"; done
for name in "${cases[@]}"; do
  mkdir -p "$out/cases/$name"
  mv "$stage/$name.json" "$out/cases/$name/scenario.json"
done

# ---------------------------------------------------------------- scheduler
queue=()   # items: case:<name> or crit:<controller>:<steps>
n_cases=${#cases[@]}
declare -A case_index=()
i=0
for name in "${cases[@]}"; do i=$((i + 1)); case_index[$name]=$i; queue+=("case:$name"); done

# launch KIND NAME DIR: start run_scenario.sh on DIR/scenario.json in the free slot VSM_SLOT.
launch() {
  local kind=$1 name=$2 dir=$3
  vsm_jobs_start "$dir" "$dir/run_scenario.log" \
    "$RS" "$dir/scenario.json" --out "$dir" --domain $((domain_base + VSM_SLOT)) --build "$BUILD_DIR" --quiet
  task_kind[$VSM_JOB_PID]=$kind task_name[$VSM_JOB_PID]=$name task_start[$VSM_JOB_PID]=$EPOCHREALTIME
}

# Read a finished run's summary into r_* (stable, metrics) with one vsm-json call; return 1 if
# it is unusable.
read_summary() {
  local f=$1/summary.json v=() zc
  [[ -f $f ]] || return 1
  mapfile -t v < <("$BUILD_DIR/vsm-json" "$f" peak_abs_omega settling_time max_abs_theta_rel stable \
    'nodes.*.zero_crossings' 2>/dev/null)
  ((${#v[@]} == 5)) && [[ -n ${v[4]} ]] || return 1
  r_peak=${v[0]} r_settle=${v[1]} r_theta=${v[2]} r_stable=${v[3]}
  [[ $r_settle != null ]] || r_settle=""
  [[ $r_stable == true || $r_stable == false ]] || return 1
  r_zc=0
  for zc in ${v[4]}; do
    [[ $zc =~ ^[0-9]+$ ]] || return 1
    r_zc=$((r_zc + zc))
  done
}

fail_run() { # fail_run WHAT DIR RC
  echo "$prog: error: $1 failed (run_scenario.sh exit $3); logs in $2/logs/ and $2/run_scenario.log:" >&2
  grep -v '^[[:space:]]*$' "$2/run_scenario.log" 2>/dev/null | tail -n 4 | sed 's/^/  /' >&2 || true
  exit 1
}

rows=$stage/rows.csv
: >"$rows"
declare -A crit_sim=() crit_pred=()

steps_value() { canon "$(awk -v n="$1" -v d="$dt" 'BEGIN { print n * d }')"; }

# crit_queue CONTROLLER STEPS: derive the bisection's scenario for STEPS and queue its run.
crit_queue() {
  local c=$1 n=$2 v dir
  v=$(steps_value "$n")
  dir=$out/critical/$c/$plabel-$v
  mkdir -p "$dir"
  derive "$c" "$v" "$dir/scenario.json" || die_usage "critical search for $c, delay $v: $derive_err"
  queue+=("crit:$c:$n")
}

# crit_next CONTROLLER: the search's next step after its results so far, decided by vsm-bisect
# (the bound, then 0, then each bracket's midpoint to one step): queue that run, or note the end
# and set crit_sim.
declare -A crit_runs=() # per controller: its results so far, "STEPS:stable STEPS:unstable ..."
crit_next() {
  local c=$1 line d=() v
  # shellcheck disable=SC2086  # the results are one word each
  line=$("$BUILD_DIR/vsm-bisect" "$max_steps" ${crit_runs[$c]:-}) ||
    die "critical search for $c: vsm-bisect refused the results (${crit_runs[$c]:-none})"
  read -r -a d <<<"$line"
  case ${d[0]:-} in
    next)
      ((${#d[@]} == 2)) ||
        note "critical $c: bracket [$(steps_value "${d[2]}"), $(steps_value "${d[3]}")] s ($((d[3] - d[2])) steps)"
      crit_queue "$c" "${d[1]}" ;;
    none)
      crit_sim[$c]=null
      v=$(steps_value "$max_steps")
      note "critical $c: stable at the search bound $v s: no critical delay in [0, $v]" ;;
    bound) crit_sim[$c]=0 ;;
    zero)
      crit_sim[$c]=0
      note "critical $c: already unstable without delay" ;;
    found)
      crit_sim[$c]=$(steps_value "${d[2]}")
      note "critical $c: stable at $(steps_value "${d[1]}") s, unstable at ${crit_sim[$c]} s" ;;
    *) die "critical search for $c: vsm-bisect said '$line'" ;;
  esac
}

# crit_done CONTROLLER STEPS STABLE: advance that controller's search after a run.
crit_done() {
  local c=$1 n=$2 st=unstable
  [[ $3 != true ]] || st=stable
  crit_runs[$c]+=" $n:$st"
  crit_next "$c"
}

# Start the critical searches (after the sweep's cases in the queue), with the predictions.
if ((critical)); then
  analyze=$BUILD_DIR/vsm-analyze
  [[ $param == coupling ]] || note "predicted critical delays are only computed for --param coupling; writing null"
  [[ $param != coupling || -x $analyze ]] || warn "$analyze not found: predicted critical delays are null"
  for c in "${controllers[@]}"; do
    mkdir -p "$out/critical/$c"
    mv "$stage/crit-$c-0.json" "$out/critical/$c/scenario-delay0.json"
    crit_pred[$c]=null
    if [[ $param == coupling && -x $analyze ]]; then
      if "$analyze" "$out/critical/$c/scenario-delay0.json" --json --max-delay "$crit_max" \
        >"$out/critical/$c/analysis.json" 2>"$out/critical/$c/analysis.log" &&
        p=$(jget "$out/critical/$c/analysis.json" critical_delay.coupling 2>/dev/null) &&
        { [[ $p == null ]] || is_num "$p"; }; then
        [[ $p == null ]] || p=$(canon "$p")
        crit_pred[$c]=$p
      else
        warn "vsm-analyze failed for $c (see $out/critical/$c/analysis.log): predicted null"
      fi
    fi
    crit_next "$c"
  done
fi

note "$n_cases case(s)$( ((critical)) && echo " + critical search for ${controllers[*]}"), up to $jobs at once on DDS domains $domain_base-$((domain_base + jobs - 1)); outputs in $out"
while ((${#queue[@]})) || vsm_jobs_running; do
  while ((${#queue[@]})) && vsm_jobs_free; do
    item=${queue[0]}
    queue=("${queue[@]:1}")
    if [[ $item == case:* ]]; then
      name=${item#case:}
      note "case ${case_index[$name]}/$n_cases $name: started (domain $((domain_base + VSM_SLOT)))"
      launch case "$name" "$out/cases/$name"
    else
      IFS=: read -r _ c n <<<"$item"
      v=$(steps_value "$n")
      note "critical $c: running $param delay $v s ($n steps, domain $((domain_base + VSM_SLOT)))"
      launch crit "$c" "$out/critical/$c/$plabel-$v"
      task_ctrl[$VSM_JOB_PID]=$c task_steps[$VSM_JOB_PID]=$n
    fi
  done
  vsm_jobs_wait || die "lost track of the running cases"
  done_pid=$VSM_JOB_PID rc=$VSM_JOB_RC dir=$VSM_JOB_DIR
  wall=$(awk -v a="${task_start[$done_pid]}" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.3f", b - a }')
  kind=${task_kind[$done_pid]} name=${task_name[$done_pid]}
  if [[ $kind == case ]]; then
    what="case ${case_index[$name]}/$n_cases $name"
    ((rc == 0)) || fail_run "$what" "$dir" "$rc"
    read_summary "$dir" || die "$what: no usable summary in $dir/summary.json (logs in $dir/logs/)"
    ctrl=${name%%-"$plabel"-*} v=${name##*-"$plabel"-}
    echo "$v,$ctrl,$r_peak,$r_settle,$r_zc,$r_theta,$r_stable,$wall" >>"$rows"
    st=stable; [[ $r_stable == true ]] || st=UNSTABLE
    note "case ${case_index[$name]}/$n_cases $name: done in ${wall} s: $st, peak |omega| $(printf '%.4g' "$r_peak") rad/s"
  else
    c=${task_ctrl[$done_pid]} n=${task_steps[$done_pid]}
    ((rc == 0)) || fail_run "critical search for $c at $(steps_value "$n") s" "$dir" "$rc"
    read_summary "$dir" || die "critical search for $c: no usable summary in $dir/summary.json (logs in $dir/logs/)"
    st=stable; [[ $r_stable == true ]] || st=unstable
    note "critical $c: $param delay $(steps_value "$n") s is $st (${wall} s)"
    crit_done "$c" "$n" "$r_stable"
  fi
done

# ---------------------------------------------------------------- sweep.csv, table, plots
if ((n_cases)); then
  { echo "$HEADER"; LC_ALL=C sort -t, -k2,2 -k1,1g "$rows"; } >"$out/sweep.csv"
  echo "sweep of the $param delay: $(basename "$scenario"), $n_cases case(s) -> $out/sweep.csv"
  awk -F, 'NR == 1 { printf "%-10s %-11s %14s %12s %9s %16s %-7s %9s\n", "delay (s)", "controller",
                       "peak|w| rad/s", "settle (s)", "zero-x", "max|theta| rad", "stable", "wall (s)"; next }
           { printf "%-10s %-11s %14.5g %12s %9d %16.5g %-7s %9.2f\n", $1, $2, $3,
               ($4 == "" ? "-" : sprintf("%.4g", $4)), $5, $6, $7, $8 }' "$out/sweep.csv"

  if ! command -v gnuplot >/dev/null 2>&1; then
    warn "gnuplot not found: no plots"
  else
    if gnuplot -e 'set terminal' 2>&1 | grep -w pngcairo >/dev/null; then
      terminal='set terminal pngcairo size 900,560 enhanced font "DejaVu Sans,11"'
    else
      terminal='set terminal png size 900,560'
    fi
    # Per controller: delay peak settling zc theta stable(1/0), '?' for a missing settling time.
    for c in "${controllers[@]}"; do
      awk -F, -v c="$c" 'NR > 1 && $2 == c { print $1, $3, ($4 == "" ? "?" : $4), $5, $6, ($7 == "true") }' \
        "$out/sweep.csv" >"$stage/plot-$c.dat"
    done
    colours=("#0072B2" "#D55E00" "#009E73" "#CC79A7")
    gq() { printf "'%s'" "${1//\'/\'\'}"; }
    # The delay axis: the swept range with 4 % padding (the values are >= 0).
    xrange=$(LC_ALL=C sort -g -u "$stage"/plot-*.dat | awk 'NR == 1 { lo = $1 } { hi = $1 }
      END { p = (hi > lo) ? 0.04 * (hi - lo) : (hi > 0 ? 0.1 * hi : 0.01); printf "[%.10g:%.10g]", lo - p, hi + p }')
    col=2
    for m in "${METRICS[@]}"; do
      none_note="no value"
      case $m in
        peak_abs_omega) ylabel="peak |ω| after the disturbance (rad/s)"; title="Peak frequency deviation" ;;
        settling_time)
          ylabel="settling time into the 2 % band (s)"; title="Settling time"
          none_note="never settled by t_end" ;;
        zero_crossings) ylabel="zero crossings of ω (sum over nodes)"; title="Zero crossings" ;;
        max_abs_theta_rel) ylabel="max |θ_{rel}| (rad)"; title="Largest relative angle" ;;
      esac
      gp=$stage/$m.gp
      {
        printf '%s\n' "set encoding utf8" "$terminal" 'set datafile missing "?"'
        printf 'set output %s\n' "$(gq "$out/$m.png")"
        printf 'set xlabel %s\nset ylabel %s\n' "$(gq "$xlabel")" "$(gq "$ylabel")"
        printf 'set title %s noenhanced\n' "$(gq "$title vs $param delay — $(basename "$scenario" .json)")"
        printf 'set xrange %s\n' "$xrange"
        cat <<'GP'
set grid xtics ytics lc rgb "#c4c4c4" lw 1 dt 3
set key outside below center horizontal reverse Left samplen 2.5 spacing 1.3 width 2 noenhanced
set xlabel offset 0, 0.4
set bmargin 6
set border 3 lw 1.2
set tics nomirror out
set offsets 0, 0, graph 0.06, graph 0.06
GP
        # No value at all (settling_time may be null everywhere): a fixed y range.
        if ! awk -v k="$col" '$k != "?" { f = 1 } END { exit !f }' "$stage"/plot-*.dat; then
          printf 'set yrange [0:1]\nset label 1 %s at graph 0.5, 0.5 center\n' "$(gq "no case has a value ($none_note)")"
        fi
        sep="plot "
        idx=0
        for c in "${controllers[@]}"; do
          if [[ $c == none ]]; then t="natural (none)"; else t="PI reference tracking ($c)"; fi
          style=$(printf 'with linespoints lw 2 pt 7 ps 1.1 lc rgb "%s"' "${colours[idx % ${#colours[@]}]}")
          if awk -v k="$col" '$k != "?" { f = 1 } END { exit !f }' "$stage/plot-$c.dat"; then
            printf '%s%s using 1:%d %s title %s' "$sep" "$(gq "$stage/plot-$c.dat")" "$col" "$style" "$(gq "$t")"
          else # keep it in the legend, saying why there is no line
            printf '%sNaN %s title %s' "$sep" "$style" "$(gq "$t: $none_note")"
          fi
          sep=", \\"$'\n'"     "
          idx=$((idx + 1))
        done
        # Circle the unstable cases.
        for c in "${controllers[@]}"; do
          if awk -v k="$col" '$6 == 0 && $k != "?" { f = 1 } END { exit !f }' "$stage/plot-$c.dat"; then
            # shellcheck disable=SC2016  # $6 is gnuplot's column 6
            printf '%s%s using 1:($6 == 0 ? column(%d) : NaN) with points pt 6 ps 2.4 lw 2 lc rgb "black" title %s' \
              "$sep" "$(gq "$stage/plot-$c.dat")" "$col" "$(gq "unstable ($c)")"
          fi
        done
        printf '\n'
      } >"$gp"
      if ! gnuplot "$gp" >"$stage/$m.log" 2>&1 || [[ ! -s $out/$m.png ]]; then
        die "gnuplot failed for $m.png: $(grep -v '^[[:space:]]*$' "$stage/$m.log" | tail -n 1)"
      fi
      col=$((col + 1))
    done
    note "plots: $(printf '%s.png ' "${METRICS[@]}")in $out"
  fi
fi

# ---------------------------------------------------------------- critical.json and table
if ((critical)); then
  json="{" sep=""
  for c in "${controllers[@]}"; do
    json+="$sep\"$c\": {\"simulated\": ${crit_sim[$c]}, \"predicted\": ${crit_pred[$c]}}"
    sep=", "
  done
  json+="}"
  echo "$json" >"$out/critical.json"
  ((n_cases == 0)) || echo
  echo "critical $param delay (s): smallest unstable delay in [0, $crit_max] s, to one step of dt = $dt -> $out/critical.json"
  printf '%-12s %12s %12s\n' controller simulated predicted
  for c in "${controllers[@]}"; do
    printf '%-12s %12s %12s\n' "$c" "${crit_sim[$c]}" \
      "$( [[ ${crit_pred[$c]} == null ]] && echo null || printf '%.6g' "${crit_pred[$c]}")"
  done
fi
exit 0
