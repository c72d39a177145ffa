# shellcheck shell=bash disable=SC2034,SC2154  # sourced: $prog is the caller's, VSM_JOB_* are read by it
# vsm_lib.sh: what the study scripts (families.sh, ieee39.sh, delay_sweep.sh) share, sourced
# after they set $prog: messages, flag and number checks, and the job scheduler that runs up to
# N runs at once, each in its own slot (a slot k is a DDS domain base + k for the caller). The
# scheduler touches only the PIDs it started and the PIDs those recorded in their pids files.

# shellcheck source=launch_scripts/procs.sh
source "$(dirname "${BASH_SOURCE[0]}")/procs.sh"

# --- messages and checks ---------------------------------------------------------------------
vsm_err() { echo "$prog: error: $*" >&2; }
vsm_note() { echo "$prog: $*" >&2; }
vsm_warn() { echo "$prog: warning: $*" >&2; }
# vsm_has_value "$@": the option $1 has a value $2 (present, not empty, not another --flag)
vsm_has_value() { [[ $# -ge 2 && -n $2 && $2 != --* ]]; }
# vsm_is_num V: a non-negative decimal number, optionally with a leading + and an exponent
vsm_is_num() { [[ $1 =~ ^[+]?([0-9]+[.]?[0-9]*|[.][0-9]+)([eE][-+]?[0-9]+)?$ ]]; }

# --- the job scheduler -----------------------------------------------------------------------
# vsm_jobs_init N; then, while there is work or vsm_jobs_running: while vsm_jobs_free, start
# one with vsm_jobs_start (its slot is VSM_SLOT, set by vsm_jobs_free); vsm_jobs_wait for the
# next to finish (VSM_JOB_PID, VSM_JOB_RC, VSM_JOB_DIR; its slot is free again). The caller
# keys what it knows of a job by VSM_JOB_PID, and calls vsm_jobs_stop from its EXIT trap.
declare -A VSM_JOB_SLOT=() VSM_JOB_RUNDIR=()
VSM_FREE_SLOTS=()
vsm_jobs_init() {
  local k
  VSM_FREE_SLOTS=()
  for ((k = 0; k < $1; k++)); do VSM_FREE_SLOTS+=("$k"); done
}
# vsm_jobs_free: true if a slot is free; VSM_SLOT is the one vsm_jobs_start will take
vsm_jobs_free() {
  ((${#VSM_FREE_SLOTS[@]})) || return 1
  VSM_SLOT=${VSM_FREE_SLOTS[0]}
}
vsm_jobs_running() { ((${#VSM_JOB_SLOT[@]})); }
# vsm_jobs_start RUNDIR LOG CMD...: CMD in the background in slot VSM_SLOT, stdout and stderr
# to LOG; RUNDIR/pids lists the processes it starts (for vsm_jobs_stop). Sets VSM_JOB_PID.
vsm_jobs_start() {
  local dir=$1 log=$2
  shift 2
  VSM_FREE_SLOTS=("${VSM_FREE_SLOTS[@]:1}")
  "$@" >"$log" 2>&1 &
  VSM_JOB_PID=$!
  VSM_JOB_SLOT[$VSM_JOB_PID]=$VSM_SLOT VSM_JOB_RUNDIR[$VSM_JOB_PID]=$dir
}
# vsm_jobs_wait: until a job ends; VSM_JOB_PID, VSM_JOB_RC (its exit status), VSM_JOB_DIR.
# Returns 1 if no job could be waited for.
vsm_jobs_wait() {
  VSM_JOB_PID="" VSM_JOB_RC=0
  wait -n -p VSM_JOB_PID "${!VSM_JOB_SLOT[@]}" || VSM_JOB_RC=$?
  [[ -n $VSM_JOB_PID ]] || return 1
  VSM_FREE_SLOTS+=("${VSM_JOB_SLOT[$VSM_JOB_PID]}")
  VSM_JOB_DIR=${VSM_JOB_RUNDIR[$VSM_JOB_PID]}
  unset "VSM_JOB_SLOT[$VSM_JOB_PID]" "VSM_JOB_RUNDIR[$VSM_JOB_PID]"
}
# vsm_jobs_stop: stop the jobs still running. TERM asks each run_scenario.sh to stop its run
# (its coordinator aborts and the nodes follow); a second TERM after 5 s makes it stop its
# processes (TERM, then KILL after 3 s); 5 s later KILL it and whatever is left of the PIDs in
# its pids file.
# shellcheck disable=SC2317  # invoked through the callers' EXIT traps
vsm_jobs_stop() {
  local p q alive=()
  for p in "${!VSM_JOB_SLOT[@]}"; do
    if kill -0 "$p" 2>/dev/null; then
      alive+=("$p")
      kill -TERM "$p" 2>/dev/null || true
      kill -CONT "$p" 2>/dev/null || true # a stopped one can act on it
    fi
  done
  ((${#alive[@]})) || return 0
  if ! vsm_wait_gone 50 "${alive[@]}"; then
    for p in "${alive[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
    vsm_wait_gone 50 "${alive[@]}" || true
  fi
  for p in "${alive[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  for p in "${alive[@]}"; do
    [[ -f ${VSM_JOB_RUNDIR[$p]}/pids ]] || continue
    while read -r _ q; do # "NAME PID" lines
      if [[ $q =~ ^[0-9]+$ ]]; then kill -KILL "$q" 2>/dev/null || true; fi
    done <"${VSM_JOB_RUNDIR[$p]}/pids"
  done
}
# vsm_wait_gone TENTHS PID...: until none of the PIDs is alive, at most TENTHS/10 s
# shellcheck disable=SC2317  # invoked through vsm_jobs_stop
vsm_wait_gone() {
  local n=$1 p any
  shift
  for ((; n > 0; n--)); do
    any=0
    for p in "$@"; do kill -0 "$p" 2>/dev/null && any=1; done
    ((any)) || return 0
    sleep 0.1
  done
  return 1
}
