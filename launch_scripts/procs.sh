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
