#!/usr/bin/env bash
# bench_paper.sh: how fast is the distributed paper run, and what does it cost compared with
# the in-process reference and with one DDS round trip on this machine? Prints figures only:
# nothing here asserts a speed, and a slow machine never makes it fail. See bench/README.md.
#
#   bench/bench_paper.sh [--runs N] [--scenario FILE] [--domain D]
#
# Exit status: 0 figures printed, 1 a measurement could not be taken (a run failed, ddsperf
# reported nothing), 2 usage error or something missing (binaries, ddsperf, scenario).
set -euo pipefail
export LC_ALL=C # '.' as the decimal point in EPOCHREALTIME, awk and printf

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
# shellcheck source=launch_scripts/procs.sh
source "$repo/launch_scripts/procs.sh"
prog=bench_paper.sh
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
runs=5
scenario=$repo/scenarios/paper_pi.json
domain=150
ping_secs=5 # duration of each ddsperf ping; the first 1 s report is dropped as warm-up
results=$here/results/latest.txt
loopback=$repo/launch_scripts/cyclonedds-loopback.xml

usage() {
  cat <<EOF
usage: $prog [--runs N] [--scenario FILE] [--domain D]
Benchmark the distributed vsmsync run against the in-process reference and the DDS round trip.
  --runs N         distributed and reference runs to take the median/min over (default 5)
  --scenario FILE  scenario to run (default scenarios/paper_pi.json)
  --domain D       DDS domain id for the runs and for ddsperf (default 150)
  -h, --help       this text
Measures: (1) end-to-end wall time of launch_scripts/run_scenario.sh (start-up and discovery
included) and the coordinator's lockstep time (summary.json wall_seconds) per step;
(2) vsm-reference on the same scenario; (3) the DDS round trip by ddsperf ping/pong
(${ping_secs} s each, listener and waitset triggering); (4) ratios between them.
Prints a table and writes it to bench/results/latest.txt. All DDS traffic uses
CYCLONEDDS_URI=file://launch_scripts/cyclonedds-loopback.xml (loopback only).
Settings: VSM_BUILD_DIR (now $BUILD_DIR). A full run takes about 10 s plus 6-9 s per run here.
Exit status: 0 ok, 1 a measurement could not be taken, 2 usage error or missing prerequisite.
EOF
}

die_usage() {
  echo "$prog: error: $*" >&2
  echo "$prog: see --help" >&2
  exit 2
}
need_value() { [[ $# -ge 2 && -n $2 && $2 != --* ]] || die_usage "option $1 needs a value"; }

while [[ $# -gt 0 ]]; do
  case $1 in
    --runs) need_value "$@"; runs=$2; shift 2 ;;
    --scenario) need_value "$@"; scenario=$2; shift 2 ;;
    --domain) need_value "$@"; domain=$2; shift 2 ;;
    -h | --help) usage; exit 0 ;;
    *) die_usage "unknown argument $1" ;;
  esac
done
if ! [[ $runs =~ ^[0-9]{1,3}$ ]] || ((10#$runs < 1 || 10#$runs > 100)); then die_usage "--runs must be an integer in [1, 100] (got '$runs')"; fi
if ! [[ $domain =~ ^[0-9]{1,3}$ ]] || ((10#$domain > 229)); then die_usage "--domain must be an integer in [0, 229] (got '$domain')"; fi
runs=$((10#$runs)) domain=$((10#$domain))
[[ -r $scenario ]] || { echo "$prog: error: $scenario: cannot read scenario file" >&2; exit 2; }
for b in vsm-coordinator vsm-node vsm-reference; do
  [[ -x $BUILD_DIR/$b ]] || { echo "$prog: error: $BUILD_DIR/$b not found: build first (cmake -S . -B build && cmake --build build)" >&2; exit 2; }
done
command -v ddsperf >/dev/null || { echo "$prog: error: ddsperf not found (Debian/Ubuntu: apt-get install cyclonedds-tools)" >&2; exit 2; }
[[ -r $loopback ]] || { echo "$prog: error: $loopback not found" >&2; exit 2; }
# Every DDS participant started from here (vsmsync binaries and ddsperf) stays on loopback.
export CYCLONEDDS_URI=file://$loopback

load_before=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo '?')
work=$(mktemp -d "${TMPDIR:-/tmp}/vsm-bench.XXXXXX")
keep_work=0
pids=() # every background process this script started

# shellcheck disable=SC2317  # invoked through the EXIT trap
cleanup() {
  vsm_stop_pids 5 "${pids[@]}" # run_scenario.sh needs up to 3 s to stop its own children
  wait 2>/dev/null || true
  if ((keep_work)); then echo "$prog: logs kept in $work" >&2; else rm -rf "$work"; fi
}
trap cleanup EXIT
trap 'echo "$prog: interrupted" >&2; exit 130' INT TERM

fail() { # a measurement could not be taken
  echo "$prog: error: $*" >&2
  keep_work=1
  exit 1
}
note() { echo "$prog: $*" >&2; }

# Start a command in the background with its output in $1, remember its PID, wait for it;
# returns its status. (The redirection is on the command only, so messages from the traps
# still reach our stderr.)
run_bg() {
  local log=$1
  shift
  "$@" >"$log" 2>&1 &
  local p=$!
  pids+=("$p")
  local rc=0
  wait "$p" || rc=$?
  return "$rc"
}

# Run a command in the background with its output in $1, set `elapsed` to its wall time in
# seconds; returns its status. (Not in a subshell, so cleanup knows the PID.)
elapsed=""
timed() {
  local log=$1 t0 t1 rc=0
  shift
  t0=$EPOCHREALTIME
  run_bg "$log" "$@" || rc=$?
  t1=$EPOCHREALTIME
  elapsed=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.6f\n", b - a }')
  return "$rc"
}

# median / min of the numbers given as arguments
median() { printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { if (NR % 2) print v[(NR + 1) / 2]; else print (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
minimum() { printf '%s\n' "$@" | sort -g | head -n 1; }
calc() { awk "BEGIN { printf \"$1\n\", $2 }"; } # calc FORMAT EXPRESSION

# A number field of summary.json (written by vsm-coordinator / vsm-reference, one key a line).
json_num() { sed -n "s/^[[:space:]]*\"$1\":[[:space:]]*\\([-0-9.eE+]*\\),\\{0,1\\}[[:space:]]*\$/\\1/p" "$2" | head -n 1; }
json_str() { sed -n "s/^[[:space:]]*\"$1\":[[:space:]]*\"\\([^\"]*\\)\".*/\\1/p" "$2" | head -n 1; }

steps_of() { # steps, checked against status ok
  local s
  [[ $(json_str status "$1") == ok ]] || return 1
  s=$(json_num steps "$1")
  [[ -n $s ]] || return 1
  echo "$s"
}

# ---- 2. in-process reference ---------------------------------------------------------------
ref_wall=() ref_step=()
note "reference: $runs runs of vsm-reference"
for i in $(seq "$runs"); do
  d=$work/ref-$i
  timed "$work/ref-$i.log" "$BUILD_DIR/vsm-reference" "$scenario" --out "$d" --quiet ||
    fail "vsm-reference failed (run $i); see $work/ref-$i.log"
  steps=$(steps_of "$d/summary.json") || fail "vsm-reference run $i: no usable $d/summary.json"
  ws=$(json_num wall_seconds "$d/summary.json")
  ref_wall+=("$elapsed")
  ref_step+=("$(calc %.6f "$ws / $steps * 1e6")")
done
ref_steps=$steps

# ---- 3. DDS round trip by ddsperf ping/pong -------------------------------------------------
# ddsperf's ping latency is (receive time - ping send time) / 2, i.e. half the round trip; the
# round trip is twice that. Cross-check: in ping-pong mode there is one ping in flight, so
# round trips per second (cnt) give the round trip as 1e6 / cnt us.
ping_pong() { # MODE (listener|waitset): sets rtt_p50 rtt_p90 rtt_rate (us)
  local mode=$1 pong_pid rc=0 log=$work/ping-$1.log
  ddsperf -i "$domain" -D $((ping_secs + 5)) pong "$mode" >"$work/pong-$mode.log" 2>&1 &
  pong_pid=$!
  pids+=("$pong_pid")
  run_bg "$log" ddsperf -i "$domain" -D "$ping_secs" ping "$mode" || rc=$?
  kill -TERM "$pong_pid" 2>/dev/null || true
  wait "$pong_pid" 2>/dev/null || true
  ((rc == 0)) || fail "ddsperf ping $mode exited with status $rc; see $log"
  # One line per 1 s report: half-RTT p50, half-RTT p90, round trips in that second.
  local rows p50=() p90=() cnt=() a b c
  rows=$(awk '/ size [0-9]+ mean .* 50% .* cnt [0-9]+/ {
           for (i = 1; i < NF; i++) { if ($i == "50%") a = $(i + 1); if ($i == "90%") b = $(i + 1); if ($i == "cnt") c = $(i + 1) }
           sub(/us$/, "", a); sub(/us$/, "", b); print a, b, c }' "$log")
  [[ -n $rows ]] || fail "ddsperf ping $mode gave no latency report; see $log"
  while read -r a b c; do p50+=("$a") p90+=("$b") cnt+=("$c"); done <<<"$rows"
  if ((${#p50[@]} > 1)); then # drop the first report: discovery and warm-up
    p50=("${p50[@]:1}") p90=("${p90[@]:1}") cnt=("${cnt[@]:1}")
  fi
  rtt_p50=$(calc %.3f "2 * $(median "${p50[@]}")")
  rtt_p90=$(calc %.3f "2 * $(median "${p90[@]}")")
  rtt_rate=$(calc %.3f "1e6 / $(median "${cnt[@]}")")
}
note "ddsperf: ping/pong, ${ping_secs} s listener + ${ping_secs} s waitset, domain $domain"
ping_pong listener
rtt_l=$rtt_p50 rtt90_l=$rtt_p90 rttc_l=$rtt_rate
ping_pong waitset
rtt_w=$rtt_p50 rtt90_w=$rtt_p90 rttc_w=$rtt_rate

# ---- 1. distributed run, end to end ---------------------------------------------------------
e2e=() lock=() lock_step=() coord_s=()
note "distributed: $runs runs of run_scenario.sh (domain $domain)"
for i in $(seq "$runs"); do
  d=$work/dist-$i
  timed "$work/dist-$i.log" env VSM_BUILD_DIR="$BUILD_DIR" \
    "$repo/launch_scripts/run_scenario.sh" "$scenario" --out "$d" --domain "$domain" --quiet ||
    fail "distributed run $i failed; see $work/dist-$i.log and $d/logs/"
  steps=$(steps_of "$d/summary.json") || fail "distributed run $i: no usable $d/summary.json"
  ws=$(json_num wall_seconds "$d/summary.json")
  cs=$(sed -n 's/.* steps done in \([0-9.]*\) s.*/\1/p' "$d/logs/coordinator.log" | tail -n 1)
  e2e+=("$elapsed") lock+=("$ws") coord_s+=("${cs:-?}")
  lock_step+=("$(calc %.6f "$ws / $steps * 1e6")")
  note "  run $i: end-to-end $(calc %.3f "$elapsed") s, lockstep $(calc %.3f "$ws") s"
done
[[ $steps == "$ref_steps" ]] || note "warning: reference did $ref_steps steps, distributed $steps"

# ---- 4. figures -----------------------------------------------------------------------------
e2e_med=$(median "${e2e[@]}") e2e_min=$(minimum "${e2e[@]}")
lock_med=$(median "${lock[@]}") lock_min=$(minimum "${lock[@]}")
step_med=$(median "${lock_step[@]}") step_min=$(minimum "${lock_step[@]}")
ref_med=$(median "${ref_wall[@]}") ref_step_med=$(median "${ref_step[@]}")
target=$(awk -v t="$e2e_med" 'BEGIN { print (t < 2.0) ? "met" : "not met" }')
name=$(json_str scenario "$work/dist-1/summary.json")
nodes=$(json_num n_nodes "$work/dist-1/summary.json")
# An exchange round (State, then Stage) is every node publishing and waiting for the others:
# ideally one one-way hop, RTT/2. Two rounds a step: the lockstep can not beat steps x RTT.
floor_w=$(calc %.6f "$steps * $rtt_w / 1e6") floor_l=$(calc %.6f "$steps * $rtt_l / 1e6")
load_after=$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo '?')

table() {
  printf 'vsmsync benchmark: %s (%s), %s nodes, %s steps; %s runs; %s, %s cores; %s\n' \
    "$name" "${scenario#"$repo"/}" "$nodes" "$steps" "$runs" "$(uname -n)" "$(nproc)" "$(date '+%Y-%m-%d %H:%M:%S')"
  printf 'load average before/after: %s / %s (other work on the machine inflates every figure)\n' "$load_before" "$load_after"
  printf '%-44s %12s %12s\n' "" median min
  printf '%-44s %10.3f s %10.3f s\n' "1 distributed, end to end (run_scenario.sh)" "$e2e_med" "$e2e_min"
  printf '%-44s %10.3f s %10.3f s\n' "  lockstep (coordinator wall_seconds)" "$lock_med" "$lock_min"
  printf '%-44s %10.3f s\n' "  start-up+discovery+teardown (e2e - lock)" "$(calc %.6f "$e2e_med - $lock_med")"
  printf '%-44s %9.1f us %9.1f us\n' "  per step (wall_seconds / steps)" "$step_med" "$step_min"
  printf '%-44s %10.3f s\n' "2 reference (vsm-reference), process" "$ref_med"
  printf '%-44s %9.2f us\n' "  per step (wall_seconds / steps)" "$ref_step_med"
  printf '%-44s %9.1f us   (p90 %.1f, 1e6/rate %.1f)\n' "3 DDS round trip, ddsperf waitset, p50" "$rtt_w" "$rtt90_w" "$rttc_w"
  printf '%-44s %9.1f us   (p90 %.1f, 1e6/rate %.1f)\n' "  DDS round trip, ddsperf listener, p50" "$rtt_l" "$rtt90_l" "$rttc_l"
  printf '%-44s %10.2f      (ideal 1: 2 exchange rounds x 1 one-way hop)\n' "4 step / round trip (waitset)" \
    "$(calc %.6f "$step_med / $rtt_w")"
  printf '%-44s %10.2f\n' "  step / round trip (listener)" "$(calc %.6f "$step_med / $rtt_l")"
  printf '%-44s %10.3f s    (listener %.3f s)\n' "  lockstep floor: steps x RTT (waitset)" "$floor_w" "$floor_l"
  printf '%-44s %10.0fx     (end to end / process: %.0fx)\n' "  distributed / reference, per step" \
    "$(calc %.6f "$step_med / $ref_step_med")" "$(calc %.6f "$e2e_med / $ref_med")"
  printf 'target 2 s: %s (end-to-end median %.3f s; waitset floor + start-up %.3f s)\n' "$target" "$e2e_med" \
    "$(calc %.6f "$floor_w + $e2e_med - $lock_med")"
}

mkdir -p "$(dirname "$results")"
{
  table
  echo
  echo "per run: end-to-end s: ${e2e[*]}"
  echo "per run: lockstep s (summary.json): ${lock[*]}"
  echo "per run: coordinator.log 'steps done in' s: ${coord_s[*]}"
  echo "per run: reference process s: ${ref_wall[*]}"
  echo "command: bench/$prog --runs $runs --scenario ${scenario#"$repo"/} --domain $domain"
  echo "revision: $(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo unknown)$(git -C "$repo" diff --quiet HEAD 2>/dev/null || echo ' (uncommitted changes)')"
} >"$results"
table
note "written $results"
