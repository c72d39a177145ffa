#!/usr/bin/env bash
# families.sh: the paper's three grid-forming laws (droop, VSM, dVOC) and the synchronous
# machine with a governor (sg), on the paper's three-node network, each natural (controller
# "none") and with reference tracking (pi_washout), plus a mixed fleet (one node of each type on
# a 4-node network). Every run is a real DDS co-simulation (run_scenario.sh: a coordinator and
# one process per node), checked bit for bit (cmp of trajectory.csv and coi.csv) against
# vsm-reference; then the results table and the figures.
#   launch_scripts/families.sh [--out DIR] [--domain D] [--jobs N] [--t-end S] [--tau-f S]
#                              [--quick] [--build DIR] [--no-build]
#
# Comparable parameters: equal steady-state power sharing. At a common frequency Omega every
# law gives P_e = P - alpha Omega (vsm_law_steady), so alpha decides how a power step is shared
# and where the frequency settles. Each node's alpha is the paper's D_i = 3 pu s/rad:
#   vsm    M_i = 2, 3, 2.5 and D_i = 3 (the paper's Table I)             alpha = D = 3
#   droop  mp = 1/3 rad/s per pu, tau_f = 0 (the paper's algebraic law)  alpha = 1/mp = 3
#   dvoc   eta = 1/3, v_set = 1 pu                                       alpha = v_set^2/eta = 3
#   sg     M_i as the vsm, D = 1, R = 0.5 rad/s per pu, T_g = 0.5 s      alpha = D + 1/R = 3
# (the governor carries two thirds of the machine's share). Network (K = 8 all-to-all), base
# powers (0.6, -0.3, -0.3) and the PI gains (Kp 8/4/3, Ki 4/2/1, tau 1) are the paper's for
# every family. The mixed fleet is nodes 1-4 = vsm, droop, dvoc, sg with these parameters on
# a ring with a chord (scenarios/families/mixed4.json), equal gains Kp 4, Ki 2, tau 1 on every
# node, so that the washout's static share Kp + Ki tau is equal too.
#
# Three cases per family and controller (all at t = 3 s):
#   step  the paper's disturbance: dP = 2 pu at node 1, balanced (power moves between nodes,
#         the frequency returns to 0): who rings, how the PI suppresses it
#   loss  the same step unbalanced ("balanced": false): the frequency settles at
#         Omega = dP / sum(alpha) (+ sum(Kp + Ki tau) with PI): the steady deviation of droop
#         (and of every law with this alpha: equal sharing means an equal Omega)
#   ref   no power step; omega_ref steps 0 -> 0.1 rad/s: dVOC follows it in its primary law
#         at once; the others see it only through the PI (natural: not at all)
# The scenarios use dt = 5 ms, not the paper's 1 ms: the algebraic laws (droop with tau_f = 0,
# dvoc) exchange every RK4 stage (four rounds per step), and 30 runs at 1 ms would take several
# minutes. On these modes RK4 at 5 ms is within 4e-9 rad/s of 1 ms in omega; peaks and
# steady errors agree to the digits shown, settling times to the step (the vsm step case gives
# the paper run's 0.1470 rad/s, 5.58 s and 13 crossings; its PI settling is 2.04 s, not 2.05).
#
# Exit status: 0 ok, 1 a run failed or a DDS run differs from the reference, 2 usage error or
# setup failed.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
OUT=${VSM_OUT:-$repo/out/families}
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
DOMAIN=${VSM_DOMAIN:-0}
JOBS=2 T_END="" TAU_F="" quick=0 build=1
readonly QUICK_T_END=6
readonly EV_T=3.0 EV_NODE=1 EV_DP=2.0 REF_DW=0.1
readonly FLEETS=(vsm droop dvoc sg mixed4) FAMILIES=(vsm droop dvoc sg) CASES=(step loss ref)
readonly CTRLS=(natural pi)
prog=families.sh

usage() {
  cat <<EOF
usage: $prog [--out DIR] [--domain D] [--jobs N] [--t-end S] [--tau-f S] [--quick] [--build DIR] [--no-build]
Droop, VSM, dVOC and a synchronous machine (and a mixed fleet) on the paper's network with
equal steady-state power sharing, natural and with PI reference tracking, over DDS, each run
checked bit for bit against the in-process reference. Cases (at t = $EV_T s): step (the paper's
dP = $EV_DP at node $EV_NODE, balanced), loss (the same step unbalanced), ref (omega_ref 0 -> $REF_DW rad/s).
  --out DIR    results directory (default \$VSM_OUT or repo/out/families; now $OUT)
  --domain D   DDS domain of the first job slot (default \$VSM_DOMAIN or 0; now $DOMAIN)
  --jobs N     runs at once, 1..8, slot k on domain D + k (default $JOBS: on two cores the
               start-up of one run overlaps the lockstep of the other)
  --t-end S    simulated time of every run, s, > $EV_T (default: the scenarios' 15)
  --quick      --t-end $QUICK_T_END: a short check of the key properties (the test uses it)
  --tau-f S    droop power-measurement filter, s, >= 0 (default 0: the paper's algebraic law;
               tau_f > 0 makes droop a VSM with M = tau_f / mp)
  --build DIR  where the binaries are (default \$VSM_BUILD_DIR or repo/build; now $BUILD_DIR)
  --no-build   use the binaries as they are (no package check, no build)
  -h, --help   this text
Results: DIR/results.md (tables, also printed), DIR/results.csv (one row per run),
DIR/scenarios/*.json (what ran), DIR/runs/FLEET/CASE_CTRL (trajectory.csv, coi.csv,
summary.json, logs/), DIR/reference/FLEET/CASE_CTRL, DIR/figures/*.png (per fleet: omega and
theta_rel, three cases, natural solid and PI dashed; overlay_omega.png: node 1 of every family).
Exit status: 0 ok, 1 a run failed or differs from the reference, 2 usage error or setup failed.
EOF
}
# shellcheck source=launch_scripts/vsm_lib.sh
source "$here/vsm_lib.sh"
die_usage() { vsm_err "$* (see --help)"; exit 2; }
die_setup() { vsm_err "$@"; exit 2; }
while [[ $# -gt 0 ]]; do
  case $1 in
    --out | --domain | --jobs | --t-end | --tau-f | --build)
      vsm_has_value "$@" || die_usage "$1 needs a value"
      case $1 in
        --out) OUT=$2 ;;
        --domain) DOMAIN=$2 ;;
        --jobs) JOBS=$2 ;;
        --t-end) T_END=$2 ;;
        --tau-f) TAU_F=$2 ;;
        --build) BUILD_DIR=$2 ;;
      esac
      shift 2 ;;
    --quick) quick=1; shift ;;
    --no-build) build=0; shift ;;
    -h | --help) usage; exit 0 ;;
    *) die_usage "unknown argument $1" ;;
  esac
done
if ((quick)); then
  [[ -z $T_END ]] || die_usage "--quick and --t-end exclude each other"
  T_END=$QUICK_T_END
fi
if [[ -n $T_END ]] && ! { vsm_is_num "$T_END" && awk -v t="$T_END" -v e="$EV_T" 'BEGIN { exit !(t > e && t <= 1e5) }'; }; then
  die_usage "--t-end must be a number > $EV_T s, the time of the events, and <= 1e5 (got '$T_END')"
fi
if [[ -n $TAU_F ]] && ! { vsm_is_num "$TAU_F" && awk -v t="$TAU_F" 'BEGIN { exit !(t <= 1e3) }'; }; then
  die_usage "--tau-f must be a number >= 0 and <= 1000 s (got '$TAU_F')"
fi
if ! [[ $JOBS =~ ^[0-9]+$ ]] || ((10#$JOBS < 1 || 10#$JOBS > 8)); then
  die_usage "--jobs must be an integer in [1, 8] (got '$JOBS')"
fi
JOBS=$((10#$JOBS))
if ! [[ $DOMAIN =~ ^[0-9]+$ ]] || ((10#$DOMAIN + JOBS - 1 > 229)); then
  die_usage "--domain must be an integer in [0, $((230 - JOBS))] with --jobs $JOBS (got '$DOMAIN')"
fi
DOMAIN=$((10#$DOMAIN))

if ((build)); then
  # shellcheck source=launch_scripts/deps.sh
  source "$here/deps.sh"
  vsm_install_deps || exit 2
  echo "$prog: building in $BUILD_DIR" >&2
  vsm_build "$repo" "$BUILD_DIR" || die_setup "build failed (run cmake --build $BUILD_DIR to see why)"
fi
for b in vsm-scenario vsm-coordinator vsm-node vsm-reference vsm-json vsm-metrics; do
  [[ -x $BUILD_DIR/$b ]] || die_setup "$BUILD_DIR/$b not found: build first (cmake --build $BUILD_DIR)"
done
command -v gnuplot >/dev/null 2>&1 || die_setup "gnuplot is not installed (apt-get install gnuplot-nox)"
export VSM_BUILD_DIR=$BUILD_DIR
B=$BUILD_DIR
if ! mkdir -p -- "$OUT/scenarios" 2>/dev/null || ! [[ -w $OUT/scenarios ]]; then
  die_setup "cannot create $OUT/scenarios (--out $OUT): not writable"
fi
OUT=$(cd -- "$OUT" && pwd)

# --- scenarios -------------------------------------------------------------------------------
# the droop nodes (array indices) of each fleet, for --tau-f
declare -A DROOP_IDX=([droop]="0 1 2" [mixed4]="1")
declare -A CTRL_KEY=([natural]=none [pi]=pi_washout)
for fleet in "${FLEETS[@]}"; do
  for case in "${CASES[@]}"; do
    for ctrl in "${CTRLS[@]}"; do
      set_args=(--set "name=families-$fleet-$case-$ctrl" --set "controller=${CTRL_KEY[$ctrl]}")
      case $case in
        loss) set_args+=(--set "disturbances=[{\"t\": $EV_T, \"node\": $EV_NODE, \"dP\": $EV_DP, \"balanced\": false}]") ;;
        ref) set_args+=(--set "disturbances=[]" --set "omega_ref=[{\"t\": $EV_T, \"value\": $REF_DW}]") ;;
      esac
      [[ -z $T_END ]] || set_args+=(--set "t_end=$T_END")
      if [[ -n $TAU_F ]]; then
        for i in ${DROOP_IDX[$fleet]:-}; do set_args+=(--set "nodes.$i.tau_f=$TAU_F"); done
      fi
      "$B/vsm-scenario" "$repo/scenarios/families/$fleet.json" "${set_args[@]}" \
        --out "$OUT/scenarios/${fleet}_${case}_$ctrl.json" ||
        die_setup "could not derive the $fleet $case $ctrl scenario from scenarios/families/$fleet.json"
    done
  done
done

# --- metrics (read as each run finishes, while the next one runs) ----------------------------
# From summary.json and vsm-metrics (computed in C from the run's trajectory.csv and coi.csv),
# read with vsm-json: settling to the final state (seconds from EV_T until every node's
# |omega - omega(t_end)| stays within 2 % of its largest value after EV_T; 0 when nothing moved
# by more than 1e-9 rad/s; null: not by t_end), following the reference (seconds from EV_T until
# the COI frequency stays within 5 % of REF_DW; null: never by t_end), the zero crossings summed
# over the nodes, the mixed fleet's steady shares.
x4() { awk -v v="$1" 'BEGIN { printf "%.4f\n", v }'; }
SUMMARY_KEYS=(status peak_abs_omega settling_time tracking_error omega_ref_final max_abs_theta_rel
  synchronous_frequency.final wall_seconds 'nodes.*.zero_crossings')
# f4: %.4f, no "-0.0000"; null as a dash
f4() { awk -v v="$1" 'BEGIN { if (v == "null" || v == "") { print "–"; exit } x = sprintf("%.4f", v); if (x == "-0.0000") x = "0.0000"; print x }'; }
f2() { awk -v v="$1" 'BEGIN { if (v == "null" || v == "") print "not settled"; else printf "%.2f\n", v }'; }

# --- runs ------------------------------------------------------------------------------------
# Up to JOBS runs at once, run_scenario.sh in job slot k on DDS domain DOMAIN + k (vsm_lib.sh's
# scheduler). On any exit the runs still going are stopped (vsm_jobs_stop: TERM asks each
# run_scenario.sh to stop its run, a second TERM and then KILL; only the PIDs started here and
# those they recorded in their pids files).
declare -A task_run=() SAME=()
vsm_jobs_init "$JOBS"
# shellcheck disable=SC2317  # invoked through the EXIT trap
cleanup() {
  trap '' INT TERM
  vsm_jobs_stop
  wait 2>/dev/null || true
}
trap cleanup EXIT
trap 'echo "$prog: interrupted; stopping the runs" >&2; exit 130' INT TERM

queue=()
for fleet in "${FLEETS[@]}"; do
  for case in "${CASES[@]}"; do
    for ctrl in "${CTRLS[@]}"; do queue+=("${fleet}_${case}_$ctrl"); done
  done
done
n_runs=${#queue[@]}
echo "$prog: $n_runs runs over DDS (t_end ${T_END:-15} s), $JOBS at a time on domains $DOMAIN-$((DOMAIN + JOBS - 1)), each against vsm-reference" >&2
failed=() differ=()
t_start=$SECONDS k=0
declare -A ROW=() CSVROW=()
# row RUN: its line of results.csv and its cells of results.md (from summary.json, trajectory.csv
# and coi.csv of the DDS run)
row() {
  local run=$1 fleet=${1%%_*} rest=${1#*_} case ctrl dds sf zc=0 z fr=null follow="" m=() v=()
  case=${rest%_*} ctrl=${rest#*_} dds=$OUT/runs/$fleet/$rest
  if [[ ${SAME[$run]} == failed ]]; then
    CSVROW[$run]="$fleet,$case,$ctrl,failed,,,,,,,,,,failed,"
    ROW[$run]="| run failed | – | – | – | – |$([[ $case != ref ]] || echo " – |") failed |"
    return
  fi
  # summary.json: v[0..8] = SUMMARY_KEYS, null where missing; zc: the crossings summed
  mapfile -t v < <("$B/vsm-json" --default null "$dds/summary.json" "${SUMMARY_KEYS[@]}" 2>/dev/null)
  ((${#v[@]} == ${#SUMMARY_KEYS[@]})) || v=(null null null null null null null null "")
  for z in ${v[8]}; do [[ ! $z =~ ^[0-9]+$ ]] || zc=$((zc + z)); done
  mapfile -t m < <("$B/vsm-metrics" "$dds" --t0 "$EV_T" --ref-step "$REF_DW" 2>/dev/null |
    "$B/vsm-json" --default null - settling_final.still settling_final.seconds follow_ref.seconds 2>/dev/null)
  ((${#m[@]} == 3)) || m=(false null null)
  if [[ ${m[0]} == true ]]; then sf=0; elif [[ ${m[1]} == null ]]; then sf=null; else sf=$(x4 "${m[1]}"); fi
  if [[ $case == ref && ${m[2]} != null ]]; then fr=$(x4 "${m[2]}"); fi
  CSVROW[$run]="$fleet,$case,$ctrl,${v[0]},${v[1]},${v[2]},$sf,${v[3]},${v[4]},${v[5]},$zc,$fr,${v[6]},${SAME[$run]},${v[7]}"
  [[ $case != ref ]] || follow=" $(if [[ $fr == null ]]; then echo never; else printf '%.2f' "$fr"; fi) |"
  ROW[$run]="| $(f4 "${v[1]}") | $(f2 "$sf") | $(f4 "${v[3]}") | $(f4 "${v[5]}") | $zc |$follow ${SAME[$run]} |"
}
# finish RUN STATUS: the reference run and the bit-for-bit comparison of a finished DDS run
finish() {
  local run=$1 rc=$2 fleet=${1%%_*} rest=${1#*_} sc dds ref
  sc=$OUT/scenarios/$run.json dds=$OUT/runs/$fleet/$rest ref=$OUT/reference/$fleet/$rest
  if ((rc != 0)); then
    failed+=("$run") SAME[$run]=failed
    echo "$prog: error: the DDS run $run failed (status $rc; logs in $dds/logs)" >&2
  elif ! "$B/vsm-reference" "$sc" --out "$ref" --quiet >/dev/null; then
    failed+=("$run") SAME[$run]=failed
    echo "$prog: error: vsm-reference failed on $sc" >&2
  elif cmp -s "$dds/trajectory.csv" "$ref/trajectory.csv" && cmp -s "$dds/coi.csv" "$ref/coi.csv"; then
    SAME[$run]=identical
  else
    differ+=("$run") SAME[$run]=DIFFER
    echo "$prog: error: FAIL: the DDS run $run differs from vsm-reference: $(cmp "$dds/trajectory.csv" "$ref/trajectory.csv" 2>&1 | head -n 1)" >&2
  fi
  row "$run"
}
while ((${#queue[@]})) || vsm_jobs_running; do
  while ((${#queue[@]})) && vsm_jobs_free; do
    run=${queue[0]}
    queue=("${queue[@]:1}")
    k=$((k + 1))
    dds=$OUT/runs/${run/_//}
    mkdir -p "$dds"
    echo "$prog: [$k/$n_runs] ${run//_/ } (domain $((DOMAIN + VSM_SLOT)))" >&2
    vsm_jobs_start "$dds" "$dds/run_scenario.log" "$here/run_scenario.sh" "$OUT/scenarios/$run.json" \
      --out "$dds" --domain $((DOMAIN + VSM_SLOT)) --build "$B" --quiet
    task_run[$VSM_JOB_PID]=$run
  done
  vsm_jobs_wait || { vsm_err "lost track of the running runs"; exit 1; }
  run=${task_run[$VSM_JOB_PID]}
  unset "task_run[$VSM_JOB_PID]"
  finish "$run" "$VSM_JOB_RC"
done
echo "$prog: runs done in $((SECONDS - t_start)) s" >&2

csv=$OUT/results.csv
echo "fleet,case,controller,status,peak_abs_omega,settling_time,settling_final,tracking_error,omega_ref_final,max_abs_theta_rel,zero_crossings,t_follow_ref,synchronous_frequency_final,dds_vs_reference,wall_seconds" >"$csv"
for fleet in "${FLEETS[@]}"; do
  for case in "${CASES[@]}"; do
    for ctrl in "${CTRLS[@]}"; do echo "${CSVROW[${fleet}_${case}_$ctrl]}" >>"$csv"; done
  done
done

# mixed fleet: each unit's steady share of the unbalanced step, Delta(P - p_e) = alpha_i Omega
# (vsm-metrics --share), as "a / b / c / d"
share() {
  "$B/vsm-metrics" "$1" --share "$EV_NODE:$EV_DP" | "$B/vsm-json" - 'share.*.value' |
    awk '{ for (k = 1; k <= NF; k++) printf "%s%.4f", (k > 1 ? " / " : ""), $k; print "" }'
}

declare -A CASE_TITLE=(
  [step]="step: the paper's disturbance, dP = $EV_DP pu at node $EV_NODE, t = $EV_T s, balanced"
  [loss]="loss: the same step unbalanced (\"balanced\": false): steady frequency error"
  [ref]="ref: omega_ref steps 0 -> $REF_DW rad/s at t = $EV_T s, no power step")
md=$OUT/results.md
{
  echo "# Grid-forming families on the paper's network ($prog)"
  echo
  echo "Run of $(date -u '+%Y-%m-%d %H:%M UTC') on $(hostname): t_end ${T_END:-15} s, dt 5 ms, droop tau_f ${TAU_F:-0} s."
  echo "Every node's steady sensitivity alpha = 3 (vsm D; droop 1/mp; dvoc v_set^2/eta; sg D + 1/R)."
  echo "Peak |ω| over all nodes after t = $EV_T s; settling: 2 % band around each node's final ω;"
  echo "steady error: summary.json tracking_error = ω_COI(t_end) − omega_ref(t_end); zero crossings"
  echo "summed over the nodes; DDS vs reference: cmp of trajectory.csv and coi.csv."
  for case in "${CASES[@]}"; do
    echo
    echo "### ${CASE_TITLE[$case]}"
    echo
    if [[ $case == ref ]]; then
      echo "| family | controller | peak \|ω\| (rad/s) | settling (s) | steady error (rad/s) | max \|θ_rel\| (rad) | zero crossings | COI ω within 5 % of the step (s) | DDS vs reference |"
      echo "|---|---|---|---|---|---|---|---|---|"
    else
      echo "| family | controller | peak \|ω\| (rad/s) | settling (s) | steady error (rad/s) | max \|θ_rel\| (rad) | zero crossings | DDS vs reference |"
      echo "|---|---|---|---|---|---|---|---|"
    fi
    for fleet in "${FLEETS[@]}"; do
      for ctrl in "${CTRLS[@]}"; do
        name=$fleet
        [[ $fleet != mixed4 ]] || name="mixed (4 nodes)"
        echo "| $name | $ctrl ${ROW[${fleet}_${case}_$ctrl]}"
      done
    done
  done
  echo
  if [[ ${SAME[mixed4_loss_natural]} != failed && ${SAME[mixed4_loss_pi]} != failed ]]; then
    echo "Mixed fleet, loss: each unit's steady share Δ(P − p_e) of the $EV_DP pu step (vsm / droop / dvoc / sg):"
    echo "natural $(share "$OUT/runs/mixed4/loss_natural"), PI $(share "$OUT/runs/mixed4/loss_pi") pu."
  fi
} >"$md"
cat "$md"

# --- figures ---------------------------------------------------------------------------------
F=$OUT/figures
mkdir -p "$F"
if gnuplot -e 'set terminal' 2>&1 | grep -w pngcairo >/dev/null; then
  term='pngcairo enhanced font "DejaVu Sans,10"'
else
  term='png enhanced'
fi
colours=("#0072B2" "#D55E00" "#009E73" "#CC79A7")
declare -A PANEL=([step]="balanced step dP = $EV_DP at node $EV_NODE" [loss]="unbalanced step dP = $EV_DP at node $EV_NODE"
  [ref]="ω_ref step 0 → $REF_DW rad/s")
declare -A NODE_NAMES=([mixed4]="vsm droop dvoc sg")
fig_status=0
# gp_head FILE SIZE: the common preamble
gp_head() {
  printf 'set encoding utf8\nset terminal %s size %s\nset output "%s"\n' "$term" "$2" "$1"
  printf 'set datafile separator ","\nset grid lc rgb "#c4c4c4" dt 3\nset key outside right top samplen 2.5\n'
  printf 'set xlabel "Time t (s)"\nset xzeroaxis lc rgb "#909090"\nset autoscale xfix\nset offsets 0, 0, graph 0.06, graph 0.06\n'
}
# fleet_figure FLEET COLUMN YLABEL NAME: three panels (cases), every node, natural solid, PI dashed
fleet_figure() {
  local fleet=$1 col=$2 ylab=$3 name=$4 case ctrl sep n i lab dt
  n=$("$B/vsm-json" "$OUT/runs/$fleet/step_natural/summary.json" n_nodes 2>/dev/null || echo 3)
  read -r -a types <<<"${NODE_NAMES[$fleet]:-}"
  {
    gp_head "$F/${fleet}_$name.png" "1000,1150"
    printf 'set multiplot layout 3,1 title "%s: natural (solid) and PI reference tracking (dashed)" font ",12"\n' "$fleet"
    printf 'set ylabel "%s"\n' "$ylab"
    for case in "${CASES[@]}"; do
      printf 'set title "%s" noenhanced\n' "${PANEL[$case]}"
      sep="plot "
      for ctrl in "${CTRLS[@]}"; do
        dt=1
        [[ $ctrl == natural ]] || dt="(10,6)"
        for ((i = 0; i < n; i++)); do
          lab="node $((i + 1))"
          [[ -z ${types[i]:-} ]] || lab="$lab (${types[i]})"
          printf '%s"%s" skip 1 every %d::%d using 1:%d with lines lw 2 dt %s lc rgb "%s" title "%s %s"' \
            "$sep" "$OUT/runs/$fleet/${case}_$ctrl/trajectory.csv" "$n" "$i" "$col" "$dt" \
            "${colours[i % ${#colours[@]}]}" "$lab" "$ctrl"
          sep=", \\"$'\n'"  "
        done
      done
      printf '\n'
    done
    printf 'unset multiplot\n'
  } >"$F/${fleet}_$name.gp"
  if ! gnuplot "$F/${fleet}_$name.gp" >"$F/${fleet}_$name.log" 2>&1 || ! [[ -s $F/${fleet}_$name.png ]]; then
    echo "$prog: error: gnuplot failed for ${fleet}_$name.png: $(tail -n 1 "$F/${fleet}_$name.log")" >&2
    fig_status=1
  else
    rm -f "$F/${fleet}_$name.gp" "$F/${fleet}_$name.log"
  fi
}
# overlay: node 1's omega of every family, a panel per case and controller
overlay_figure() {
  local case ctrl sep f idx lw title
  {
    gp_head "$F/overlay_omega.png" "1300,1150"
    printf 'set multiplot layout 3,2 title "Node 1 frequency of every family (equal sharing, alpha = 3 per node)" font ",12"\n'
    printf 'set ylabel "ω_1 (rad/s)"\n'
    for case in "${CASES[@]}"; do
      for ctrl in "${CTRLS[@]}"; do
        printf 'set title "%s, %s" noenhanced\n' "${PANEL[$case]}" "$ctrl"
        sep="plot " idx=0
        for f in "${FAMILIES[@]}"; do
          # droop and dvoc coincide where omega_ref = 0 (same alpha, both first order): droop
          # is drawn wide underneath
          lw=2 title=$f
          [[ $f != droop ]] || lw=6 title="droop (wide: under dvoc where ω_ref = 0)"
          printf '%s"%s" skip 1 every 3::0 using 1:4 with lines lw %d lc rgb "%s" title "%s"' \
            "$sep" "$OUT/runs/$f/${case}_$ctrl/trajectory.csv" "$lw" "${colours[idx]}" "$title"
          sep=", \\"$'\n'"  " idx=$((idx + 1))
        done
        printf '\n'
      done
    done
    printf 'unset multiplot\n'
  } >"$F/overlay_omega.gp"
  if ! gnuplot "$F/overlay_omega.gp" >"$F/overlay_omega.log" 2>&1 || ! [[ -s $F/overlay_omega.png ]]; then
    echo "$prog: error: gnuplot failed for overlay_omega.png: $(tail -n 1 "$F/overlay_omega.log")" >&2
    fig_status=1
  else
    rm -f "$F/overlay_omega.gp" "$F/overlay_omega.log"
  fi
}
if ((${#failed[@]} == 0)); then
  for fleet in "${FLEETS[@]}"; do
    fleet_figure "$fleet" 4 "ω (rad/s)" omega
    fleet_figure "$fleet" 5 "θ_{rel} (rad)" theta_rel
  done
  overlay_figure
  pngs=("$F"/*.png)
  echo "$prog: ${#pngs[@]} figures in $F" >&2
else
  echo "$prog: no figures: some runs failed" >&2
fi

status=0
if ((${#failed[@]})); then
  echo "$prog: error: ${#failed[@]} run(s) failed: ${failed[*]}" >&2
  status=1
fi
if ((${#differ[@]})); then
  echo "$prog: error: FAIL: ${#differ[@]} DDS run(s) differ from vsm-reference: ${differ[*]}" >&2
  status=1
fi
((fig_status == 0)) || status=1
echo "$prog: results in $OUT (results.md, results.csv); $((SECONDS - t_start)) s in all" >&2
exit "$status"
