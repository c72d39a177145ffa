# shellcheck shell=bash disable=SC2034  # sourced: SRC, BIN, ... are used by the tests
# lib.sh: shared helpers for the integration tests (sourced). Each test runs the real launch
# scripts against the built binaries on its own DDS domain (VSM_DOMAIN, set per test by ctest),
# in its own temporary directory, and leaves no process behind.
set -euo pipefail
SRC=${VSM_SOURCE_DIR:?run through ctest (VSM_SOURCE_DIR unset)}
export VSM_BUILD_DIR=${VSM_BUILD_DIR:?run through ctest (VSM_BUILD_DIR unset)}
export VSM_DOMAIN=${VSM_DOMAIN:-42}
BIN=$VSM_BUILD_DIR
TEST_NAME=$(basename "$0" .sh)
TMP=$(mktemp -d "${TMPDIR:-/tmp}/vsm-$TEST_NAME.XXXXXX")
FAILS=0 PASSES=0
BG_PIDS=()
BG_GROUPS=() # process groups the test started (setsid): ended whole, with their children
# The DDS participant lease the binaries run with (transport/vsm_bus.h: the shipped 1.5 s times
# $VSM_TIMEOUT_SCALE), and `lease_times K [PLUS]`: K leases plus PLUS seconds, for the bounds and
# stalls that are measured in leases.
LEASE=$(awk -v s="${VSM_TIMEOUT_SCALE:-1}" 'BEGIN { print 1.5 * s }')
lease_times() { awk -v l="$LEASE" -v k="$1" -v p="${2:-0}" 'BEGIN { t = k * l + p; print (t == int(t) ? t : sprintf("%.1f", t)) }'; }

# shellcheck source=launch_scripts/procs.sh
source "$SRC/launch_scripts/procs.sh"
GRACE=$(vsm_default_grace) # run_scenario.sh's grace after a failure, before it stops the rest
stop_pids() { vsm_stop_pids 2 "$@"; } # only PIDs the test started
# shellcheck disable=SC2317  # invoked through the EXIT trap
_cleanup() {
  local g i
  for g in "${BG_GROUPS[@]}"; do kill -TERM -- "-$g" 2>/dev/null || true; done
  stop_pids "${BG_PIDS[@]}"
  for g in "${BG_GROUPS[@]}"; do
    for ((i = 0; i < 50; i++)); do
      kill -0 -- "-$g" 2>/dev/null || break
      sleep 0.1
    done
    kill -KILL -- "-$g" 2>/dev/null || true
  done
  wait 2>/dev/null || true
  if ((FAILS)); then echo "$TEST_NAME: kept $TMP for inspection"; else rm -rf "$TMP"; fi
}
trap _cleanup EXIT

pass() { PASSES=$((PASSES + 1)); echo "ok: $*"; }
fail() { FAILS=$((FAILS + 1)); echo "FAIL: $*"; }
check() { # check "description" command...
  local what=$1
  shift
  if "$@"; then pass "$what"; else fail "$what"; fi
}
jget() { "$BIN/vsm-json" "$1" "$2"; }
# Numeric checks refuse anything that is not a number (an empty value from a missing key must
# fail the check, not compare as 0).
_num() {
  local v
  for v in "$@"; do
    [[ $v =~ ^[-+]?([0-9]+[.]?[0-9]*|[.][0-9]+)([eE][-+]?[0-9]+)?$ ]] || { echo "  not a number: '$v'"; return 1; }
  done
}
# approx VALUE EXPECTED TOL: |VALUE - EXPECTED| <= TOL
approx() { _num "$1" "$2" "$3" && awk -v a="$1" -v b="$2" -v t="$3" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(d <= t) }'; }
# lt A B: A < B
lt() { _num "$1" "$2" && awk -v a="$1" -v b="$2" 'BEGIN { exit !(a < b) }'; }
abs_lt() { _num "$1" "$2" && awk -v a="$1" -v b="$2" 'BEGIN { if (a < 0) a = -a; exit !(a < b) }'; }
# no process from a run's pid file ("NAME PID" lines) is still alive. A zombie is not: it has
# ended and waits only to be reaped (a process killed with its parent is reparented to init,
# which reaps it a moment later; kill -0 still finds it until then).
alive() {
  kill -0 "$1" 2>/dev/null || return 1
  local st
  st=$(sed -n 's/^[0-9]* (.*) \([A-Za-z]\) .*/\1/p' "/proc/$1/stat" 2>/dev/null) || true
  [[ -n $st && $st != Z && $st != X ]]
}
none_alive() {
  local name p
  while read -r name p; do
    if alive "$p"; then echo "  $name (pid $p) still alive"; return 1; fi
  done <"$1"
  return 0
}
# pid_of RUNDIR NAME: the PID of one process of a run (coordinator, relay, spawner, node-ID),
# from its pids file; empty if there is none
pid_of() { awk -v n="$2" '$1 == n { print $2; exit }' "$1/pids" 2>/dev/null || true; }
# run_pids RUNDIR: every PID of a run's pids file, one per line
run_pids() { awk '{ print $2 }' "$1/pids" 2>/dev/null || true; }
# wait_clock RUNDIR [SECONDS]: until the run's coordinator says the clock started (default at
# most 60 s): "mid-run" must not become "during start-up" on a loaded, sanitized build
wait_clock() {
  local i
  for ((i = 0; i < ${2:-60} * 10; i++)); do
    grep -qs "the clock starts" "$1/logs/coordinator.log" && return 0
    sleep 0.1
  done
  return 1
}
# wait_rows RUNDIR [SECONDS] [T]: until the run's trajectory.csv has a data row (with t > T s if
# given: the run is past T): the lockstep clock runs and the coordinator has recorded steps of
# every node ("mid-run"), at most SECONDS (default 60). A row, not the file's size: the header
# alone must not count (the file is written in blocks: a row whose fields are not all there yet
# does not count either)
wait_rows() {
  local i
  for ((i = 0; i < ${2:-60} * 10; i++)); do
    # shellcheck disable=SC2016  # $1 is awk's first field
    awk -F, -v t="${3:--1}" 'NR > 1 && NF >= 9 && $1 > t { f = 1; exit } END { exit !f }' \
      "$1/trajectory.csv" 2>/dev/null && return 0
    sleep 0.1
  done
  echo "  $1/trajectory.csv has no row${3:+ past t = $3 s} after ${2:-60} s"
  return 1
}
# wait_log FILE ERE [SECONDS]: until a line of FILE (a log) matches ERE, at most SECONDS
# (default 60)
wait_log() {
  local i
  for ((i = 0; i < ${3:-60} * 10; i++)); do
    grep -qsE -- "$2" "$1" && return 0
    sleep 0.1
  done
  echo "  no line matching '$2' in $1 after ${3:-60} s"
  return 1
}
# output contains a fixed string
# a2a N T_END [EXCHANGE]: an all-to-all network of N nodes, PI, a balanced step at 0.1 s, with
# "exchange" set if given (make_network.sh's generator is for rings)
a2a() {
  local n=$1 i p nodes=""
  for ((i = 1; i <= n; i++)); do
    p=0.5
    ((i % 2)) || p=-0.5
    ((n % 2 == 0 || i < n)) || p=0
    nodes+="${nodes:+,}{\"id\":$i,\"M\":1.$((i % 5)),\"D\":1.$((i % 3)),\"P\":$p,\"Kp\":2,\"Ki\":1,\"tau\":1}"
  done
  printf '{"name":"a2a%s","dt":0.001,"t_end":%s,"output_interval":0.01,"controller":"pi_washout",%s"nodes":[%s],"coupling":{"all_to_all":2},"disturbances":[{"t":0.1,"node":1,"dP":0.5,"balanced":true}]}\n' \
    "$n" "$2" "${3:+\"exchange\":\"$3\",}" "$nodes"
}
# same_as_reference SCENARIO RUNDIR: the run's trajectory.csv and coi.csv are vsm-reference's,
# byte for byte
same_as_reference() {
  "$BIN/vsm-reference" "$1" --out "$2.ref" --quiet >/dev/null 2>&1 &&
    cmp -s "$2/trajectory.csv" "$2.ref/trajectory.csv" && cmp -s "$2/coi.csv" "$2.ref/coi.csv"
}
contains() { grep -qF -- "$2" <<<"$1"; }
finish() {
  echo "$PASSES passed, $FAILS failed"
  ((FAILS == 0))
}
