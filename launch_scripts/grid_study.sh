# shellcheck shell=bash disable=SC2034,SC2154  # sourced: the study sets prog, OUT, KP, ... and B
# grid_study.sh: what the MATPOWER grid studies (ieee39.sh, ieee118.sh) share, sourced after
# vsm_lib.sh: their flags, the set-up, and the report (the metrics table of a natural and a PI
# run, each checked against vsm-reference). The study sets prog, here, repo, BUILD_DIR, OUT, KP,
# KI, TAU, DOMAIN, T_END, DIST_T and build before study_args, defines usage, and may define
# study_flag FLAG (0: it took FLAG) for a flag of its own and, for the table, inter_area CASE
# and least CASE (the mode cells).

die_usage() { vsm_err "$@"; echo "$prog: see --help" >&2; exit 2; }

# study_args "$@": --out, --kp, --ki, --tau, --domain, --t-end, --no-build, --help, checked.
study_args() {
  while [[ $# -gt 0 ]]; do
    case $1 in
      --out | --kp | --ki | --tau | --domain | --t-end)
        vsm_has_value "$@" || die_usage "$1 needs a value"
        case $1 in
          --out) OUT=$2 ;;
          --kp) KP=$2 ;;
          --ki) KI=$2 ;;
          --tau) TAU=$2 ;;
          --domain) DOMAIN=$2 ;;
          --t-end) T_END=$2 ;;
        esac
        shift 2 ;;
      --no-build) build=0; shift ;;
      -h | --help) usage; exit 0 ;;
      *)
        if declare -F study_flag >/dev/null && study_flag "$1"; then shift; else die_usage "unknown argument $1"; fi ;;
    esac
  done
  local v
  for v in "--kp:$KP" "--ki:$KI" "--tau:$TAU" "--t-end:$T_END"; do
    vsm_is_num "${v#*:}" || die_usage "${v%%:*} must be a non-negative number (got '${v#*:}')"
  done
  awk -v t="$TAU" 'BEGIN { exit !(t > 0) }' || die_usage "--tau must be > 0 (got '$TAU')"
  awk -v t="$T_END" -v d="$DIST_T" 'BEGIN { exit !(t > d) }' ||
    die_usage "--t-end must be > $DIST_T s, the disturbance time (got '$T_END')"
  if ! [[ $DOMAIN =~ ^[0-9]+$ ]] || ((DOMAIN > 229)); then die_usage "--domain must be an integer in [0, 229] (got '$DOMAIN')"; fi
}

# study_setup BIN...: build (unless --no-build), check that the binaries are there, set B.
study_setup() {
  if ((build)); then
    # shellcheck source=launch_scripts/deps.sh
    source "$here/deps.sh"
    vsm_install_deps || exit 2
    echo "$prog: building in $BUILD_DIR" >&2
    vsm_build "$repo" "$BUILD_DIR" || { echo "$prog: error: build failed (run cmake --build $BUILD_DIR to see why)" >&2; exit 2; }
  fi
  local b
  for b in "$@"; do
    [[ -x $BUILD_DIR/$b ]] || { echo "$prog: error: $BUILD_DIR/$b not found: build first (cmake --build $BUILD_DIR)" >&2; exit 2; }
  done
  export VSM_BUILD_DIR=$BUILD_DIR
  B=$BUILD_DIR
}

# --- the report ------------------------------------------------------------------------------
jv() { "$B/vsm-json" "$1/summary.json" "$2" 2>/dev/null || echo "?"; }
# fmt VALUE [DIGITS]: a number as %.4f (or %.Ng), null as "–"
fmt() { awk -v v="$1" -v f="${2:-%.4f}" 'BEGIN { if (v == "null" || v == "?") print "–"; else printf f "\n", v }'; }
hz() { awk -v v="$1" 'BEGIN { if (v == "null" || v == "?") print "–"; else printf "%.4f rad/s (%.4f Hz)\n", v, v / (2 * atan2(0, -1)) }'; }
# settling to the final state: seconds after the disturbance until max_i |omega_i - omega_i(t_end)|
# stays within 2 % of its largest value (vsm-metrics, from trajectory.csv, so to its output
# interval)
settle_final() {
  local sf=()
  mapfile -t sf < <("$B/vsm-metrics" "$1" --t0 "$DIST_T" | "$B/vsm-json" - settling_final.settled settling_final.seconds)
  if [[ ${sf[0]:-} != true ]]; then echo "not settled by t_end"; else fmt "${sf[1]}" %.2f; fi
}
settle0() { local s; s=$(jv "$1" settling_time); if [[ $s == null ]]; then echo "not settled"; else fmt "$s" %.2f; fi; }

# study_compare: each DDS run against its reference run (OUT/CASE and OUT/reference/CASE)
study_compare() {
  local case
  for case in natural pi; do
    printf 'DDS run vs in-process reference (%s), trajectory.csv: ' "$case"
    "$B/vsm-compare" "$OUT/$case/trajectory.csv" "$OUT/reference/$case/trajectory.csv" --tol 0 | tr '\n' ' ' || true
    echo
    printf 'DDS run vs in-process reference (%s), coi.csv: ' "$case"
    if cmp -s "$OUT/$case/coi.csv" "$OUT/reference/$case/coi.csv"; then echo "identical"; else echo "FAIL: differ"; fi
  done
}

# study_table N P: the metrics table of the natural run N and the PI run P
study_table() {
  local N=$1 P=$2
  echo "| metric | natural | PI |"
  echo "|---|---|---|"
  row() { echo "| $1 | $2 | $3 |"; }
  row "peak ω deviation, any machine (rad/s)" "$(fmt "$(jv "$N" peak_abs_omega)") at $(fmt "$(jv "$N" t_peak)" %.2f) s" \
    "$(fmt "$(jv "$P" peak_abs_omega)") at $(fmt "$(jv "$P" t_peak)" %.2f) s"
  row "settling, 2 % band around ω = 0 (s)" "$(settle0 "$N")" "$(settle0 "$P")"
  row "settling, 2 % band around the final ω (s)" "$(settle_final "$N")" "$(settle_final "$P")"
  row "COI frequency nadir" "$(hz "$(jv "$N" nadir.value)")" "$(hz "$(jv "$P" nadir.value)")"
  row "time of the nadir (s)" "$(fmt "$(jv "$N" nadir.t)" %.2f)" "$(fmt "$(jv "$P" nadir.t)" %.2f)"
  row "max RoCoF magnitude (rad/s²)" "$(fmt "$(jv "$N" rocof_max)") at $(fmt "$(jv "$N" t_rocof_max)" %.2f) s" \
    "$(fmt "$(jv "$P" rocof_max)") at $(fmt "$(jv "$P" t_rocof_max)" %.2f) s"
  row "final COI frequency" "$(hz "$(jv "$N" omega_coi_final)")" "$(hz "$(jv "$P" omega_coi_final)")"
  row "max θ_rel magnitude (rad)" "$(fmt "$(jv "$N" max_abs_theta_rel)")" "$(fmt "$(jv "$P" max_abs_theta_rel)")"
  row "inter-area mode: damping ratio (small-signal)" "$(inter_area natural)" "$(inter_area pi)"
  row "least damped mode: damping ratio" "$(least natural)" "$(least pi)"
  row "status" "$(jv "$N" status)" "$(jv "$P" status)"
}

# study_check_report REPORT: 1 (and says so) if a DDS run of the study differs from the
# in-process reference (a FAIL in REPORT's comparison lines)
study_check_report() {
  if grep -q FAIL "$1"; then
    echo "$prog: error: a DDS run differs from the in-process reference (see $1)" >&2
    return 1
  fi
}
