#!/usr/bin/env bash
# run_scenario.sh: one distributed vsmsync run. Validates the scenario, starts the coordinator
# and one vsm-node process per generator (N from the scenario), one log per process under
# DIR/logs, and waits for all of them. Cleans up on any exit (TERM, then KILL, only for the
# PIDs it started) and exits 0 only if every process exited 0.
#
#   launch_scripts/run_scenario.sh SCENARIO.json [--out DIR] [options]
#
# Exit status: 0 ok, 1 a process failed, 2 usage error or invalid scenario.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
DOMAIN=${VSM_DOMAIN:-0}
GRACE=${VSM_GRACE:-5}
prog=run_scenario.sh
# shellcheck source=launch_scripts/procs.sh
source "$here/procs.sh"

usage() {
  cat <<EOF
usage: $prog SCENARIO.json [--out DIR] [options]
Run SCENARIO as a distributed co-simulation: a coordinator plus one vsm-node per generator.
  --out DIR            output directory (default out/<scenario file name>)
  --domain D           DDS domain id (default \$VSM_DOMAIN or 0; now $DOMAIN)
  --run ID             run id, 1-8 hex digits (default random)
  --build DIR          where the binaries are (default \$VSM_BUILD_DIR or repo/build; now $BUILD_DIR)
  --start-timeout S    coordinator/node start deadline in seconds (default 30)
  --step-timeout S     coordinator step timeout in seconds (default 5 x \$VSM_TIMEOUT_SCALE)
  --realtime F         pace the run at F x wall time (1 = real time; default: as fast as possible)
  --t-end T|inf        end at T s instead of the scenario's t_end; inf runs until Ctrl-C (or
                       SIGTERM, or vsm-inject --stop) and then writes all outputs
  --replay EVENTS.csv  apply a recorded run's events instead of the scenario's disturbances
  --nodes-first        start the nodes before the coordinator (default: coordinator first)
  --stagger S          sleep S seconds between process starts (default 0)
  --secure DIR         DDS Security: each process runs with its own identity from DIR (made by
                       make_credentials.sh), CYCLONEDDS_URI=file://DIR/<name>/cyclonedds.xml
  --quiet              do not print the power-sharing table
  -h, --help           this text
Outputs: DIR/trajectory.csv, DIR/coi.csv, DIR/summary.json, DIR/events.csv, DIR/power_sharing.txt,
DIR/logs/*.log, DIR/pids (the PIDs this script started). The first Ctrl-C asks the coordinator
to stop (cleanly for an open-ended run, an abort otherwise); a second one stops everything. Settings: VSM_BUILD_DIR, VSM_DOMAIN, VSM_GRACE
(seconds to let the others finish after a failure before they are stopped; now $GRACE).
Exit status: 0 every process succeeded, 1 some process failed, 2 usage error or invalid scenario.
EOF
}

die_usage() {
  echo "$prog: error: $*" >&2
  echo "$prog: see --help" >&2
  exit 2
}

need_value() { [[ $# -ge 2 && -n $2 && $2 != --* ]] || die_usage "option $1 needs a value"; }

scenario="" out="" run="" quiet=0 nodes_first=0 stagger=0 secure=""
coord_flags=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --out) need_value "$@"; out=$2; shift 2 ;;
    --domain) need_value "$@"; DOMAIN=$2; shift 2 ;;
    --run) need_value "$@"; run=$2; shift 2 ;;
    --build) need_value "$@"; BUILD_DIR=$2; shift 2 ;;
    --start-timeout) need_value "$@"; coord_flags+=(--start-timeout "$2"); start_timeout=$2; shift 2 ;;
    --step-timeout) need_value "$@"; coord_flags+=(--step-timeout "$2"); shift 2 ;;
    --realtime) need_value "$@"; coord_flags+=(--realtime "$2"); shift 2 ;;
    --t-end) need_value "$@"; coord_flags+=(--t-end "$2"); shift 2 ;;
    --replay) need_value "$@"; coord_flags+=(--replay "$2"); shift 2 ;;
    --nodes-first) nodes_first=1; shift ;;
    --stagger) need_value "$@"; stagger=$2; shift 2 ;;
    --secure) need_value "$@"; secure=$2; shift 2 ;;
    --quiet) quiet=1; shift ;;
    -h | --help) usage; exit 0 ;;
    -*) die_usage "unknown option $1" ;;
    *)
      [[ -z $scenario ]] || die_usage "only one SCENARIO.json may be given (got '$scenario' and '$1')"
      scenario=$1; shift ;;
  esac
done
[[ -n $scenario ]] || die_usage "missing SCENARIO.json"
if ! [[ $DOMAIN =~ ^[0-9]+$ ]] || ((DOMAIN > 229)); then die_usage "--domain must be an integer in [0, 229] (got '$DOMAIN')"; fi
[[ $stagger =~ ^[0-9]+([.][0-9]+)?$ ]] || die_usage "--stagger must be a number of seconds (got '$stagger')"
[[ $GRACE =~ ^[0-9]+$ ]] || die_usage "VSM_GRACE must be a whole number of seconds (got '$GRACE')"
for b in vsm-coordinator vsm-node; do
  [[ -x $BUILD_DIR/$b ]] || { echo "$prog: error: $BUILD_DIR/$b not found: build first (cmake -S . -B build && cmake --build build)" >&2; exit 2; }
done
[[ -r $scenario ]] || { echo "$prog: error: $scenario: cannot read scenario file" >&2; exit 2; }
if ((quiet)); then coord_flags+=(--quiet); elif [[ -t 2 ]]; then coord_flags+=(--progress); fi

# Validate before anything starts; the coordinator prints the node ids.
ids=$("$BUILD_DIR/vsm-coordinator" --check "$scenario" "${coord_flags[@]}") || exit 2
# --secure DIR: every process gets its identity's config; env execs the binary (same PID).
senv=()
if [[ -n $secure ]]; then
  [[ -d $secure ]] || die_usage "--secure: no directory $secure"
  secure=$(cd "$secure" && pwd)
  for name in coordinator $ids; do
    [[ $name == coordinator ]] || name=node-$name
    [[ -r $secure/$name/cyclonedds.xml ]] ||
      { echo "$prog: error: $secure/$name/cyclonedds.xml missing: run make_credentials.sh $secure --scenario $scenario" >&2; exit 2; }
  done
fi
identity() { if [[ -n $secure ]]; then senv=(env "CYCLONEDDS_URI=file://$secure/$1/cyclonedds.xml"); fi; }
if [[ -z $run ]]; then
  run=$(od -An -N4 -tx4 /dev/urandom | tr -d ' \n')
  [[ $run != 00000000 ]] || run=1
fi
[[ -n $out ]] || out=out/$(basename "$scenario" .json)
mkdir -p "$out/logs"
rm -f "$out/trajectory.csv" "$out/coi.csv" "$out/summary.json" "$out/events.csv" "$out/power_sharing.txt" "$out"/logs/*.log

pids=() names=()
declare -A left # started and not yet reaped: the only PIDs that are certainly still ours
# shellcheck disable=SC2317  # invoked through the EXIT trap
cleanup() {
  vsm_stop_pids 3 "${!left[@]}"
  wait 2>/dev/null || true
}
trap cleanup EXIT
interrupts=0 coord_pid=""
# shellcheck disable=SC2317  # invoked through the INT/TERM trap
on_interrupt() {
  interrupts=$((interrupts + 1))
  if ((interrupts == 1)) && [[ -n $coord_pid ]]; then
    echo "$prog: interrupted: asking the coordinator of run $run to stop (again to stop everything)" >&2
    kill -TERM "$coord_pid" 2>/dev/null || true
  else
    echo "$prog: interrupted; stopping run $run" >&2
    exit 130
  fi
}
trap on_interrupt INT TERM

start_coordinator() {
  identity coordinator
  "${senv[@]}" "$BUILD_DIR/vsm-coordinator" "$scenario" --out "$out" --run "$run" --domain "$DOMAIN" \
    "${coord_flags[@]}" >"$out/power_sharing.txt" 2>"$out/logs/coordinator.log" &
  coord_pid=$!
  pids+=("$coord_pid") names+=(coordinator)
  left[$coord_pid]=$((${#pids[@]} - 1))
}
start_nodes() {
  local id first=1
  for id in $ids; do
    ((first)) || sleep "$stagger"
    first=0
    identity "node-$id"
    "${senv[@]}" "$BUILD_DIR/vsm-node" --id "$id" --run "$run" --domain "$DOMAIN" \
      ${start_timeout:+--start-timeout "$start_timeout"} >"$out/logs/node-$id.log" 2>&1 &
    pids+=($!) names+=("node-$id")
    left[$!]=$((${#pids[@]} - 1))
  done
}
if ((nodes_first)); then
  start_nodes; sleep "$stagger"; start_coordinator
else
  start_coordinator; sleep "$stagger"; start_nodes
fi
printf '%s\n' "${pids[@]}" >"$out/pids"

# Supervise: collect every exit status; after the first failure give the others GRACE seconds
# to notice (the protocol makes them exit on their own), then the EXIT trap stops them. A poll
# with kill -0, then `wait PID` for the status of a known child (bash keeps it), is robust where
# `wait -n` can miss a child that was already reaped.
status=0 fail_deadline=""
while ((${#left[@]})); do
  for p in "${!left[@]}"; do
    kill -0 "$p" 2>/dev/null && continue
    rc=0
    wait "$p" 2>/dev/null || rc=$?
    name=${names[${left[$p]}]}
    unset "left[$p]"
    if ((rc != 0)); then
      log=$out/logs/$name.log
      echo "$prog: error: $name (pid $p) exited with status $rc; last lines of $log:" >&2
      tail -n 3 "$log" | sed 's/^/  /' >&2
      if ((status == 0)); then
        status=1
        fail_deadline=$((SECONDS + GRACE))
      fi
    fi
  done
  ((${#left[@]})) || break
  if [[ -n $fail_deadline ]] && ((SECONDS >= fail_deadline)); then
    echo "$prog: error: processes still running ${GRACE}s after a failure; stopping them" >&2
    break
  fi
  sleep 0.05
done
((${#left[@]} == 0)) || status=1

if ((status == 0)); then
  ((quiet)) || cat "$out/power_sharing.txt"
  echo "$prog: run $run ok: outputs in $out" >&2
else
  echo "$prog: run $run failed: see $out/logs/" >&2
fi
exit "$status"
