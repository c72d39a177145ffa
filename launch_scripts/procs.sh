# shellcheck shell=bash
# procs.sh: stopping the processes a script started (sourced by run_scenario.sh, the
# benchmark and the integration tests). Only the PIDs given are touched, never by name.

# vsm_default_grace: run_scenario.sh's default VSM_GRACE, 5 s times $VSM_TIMEOUT_SCALE rounded up
# (the DDS lease, by which the others notice a dead process, scales with it too; a bad scale is
# the binaries' usage error, and 5 s meanwhile)
vsm_default_grace() {
  local s=${VSM_TIMEOUT_SCALE:-1}
  [[ $s =~ ^[0-9]+([.][0-9]+)?$ ]] || s=1
  awk -v s="$s" 'BEGIN { g = 5 * s; printf "%d\n", (g == int(g) ? g : int(g) + 1) }'
}
# vsm_nap SECONDS: a pause that forks nothing, for the launchers' polling loops: a timed read
# on a pipe nobody writes (made on first use, its name unlinked at once). A `sleep` there is a
# fork and an exec 20 times a second, 6 % of both cores in a 54-node run (bench/README.md). A
# trapped signal ends the pause early, as it ends a sleep. Without a pipe (mkfifo failed), sleep.
vsm_nap_fd=""
vsm_nap() {
  if [[ -z $vsm_nap_fd ]]; then
    local f
    f=$(mktemp -u "${TMPDIR:-/tmp}/vsm-nap.XXXXXX") || f=""
    if [[ -n $f ]] && mkfifo -m 600 "$f" 2>/dev/null && exec {vsm_nap_fd}<>"$f"; then
      rm -f "$f"
    else
      vsm_nap_fd=none
      [[ -z $f ]] || rm -f "$f"
    fi
  fi
  if [[ $vsm_nap_fd == none ]]; then
    sleep "$1" || true
  else
    read -r -t "$1" -u "$vsm_nap_fd" _ || true # no redirection: a trap run during it inherits it
  fi
}
# vsm_stop_pids SECONDS PID...: TERM each live PID (and CONT, so a stopped one can act on it),
# give them SECONDS to exit, then KILL whatever is left.
vsm_stop_pids() {
  local grace=$1 p alive=()
  shift
  for p in "$@"; do
    if kill -0 "$p" 2>/dev/null; then
      alive+=("$p")
      kill -TERM "$p" 2>/dev/null || true
      kill -CONT "$p" 2>/dev/null || true
    fi
  done
  ((${#alive[@]})) || return 0
  local i any
  for ((i = 0; i < grace * 10; i++)); do
    any=0
    for p in "${alive[@]}"; do kill -0 "$p" 2>/dev/null && any=1; done
    ((any)) || return 0
    sleep 0.1
  done
  for p in "${alive[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
}
