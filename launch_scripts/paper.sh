#!/usr/bin/env bash
# paper.sh: the main job. Installs and builds what is missing, runs the paper's two cases
# (natural and reference-tracking PI with washout) as real DDS co-simulations, checks them
# against the in-process reference, draws the four figures (and the overlay), and prints the
# power-sharing tables and the key metrics next to the paper's claims.
#   launch_scripts/paper.sh [--out DIR]
# Exit status: 0 ok, 1 a run or check failed, 2 usage error or setup failed.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
OUT=${VSM_OUT:-$repo/out/paper}
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
prog=paper.sh

usage() {
  cat <<EOF
usage: $prog [--out DIR]
Run the paper's natural and PI cases over DDS, compare with the in-process reference, plot.
  --out DIR   results directory (default \$VSM_OUT or repo/out/paper; now $OUT)
  -h, --help  this text
Settings: VSM_BUILD_DIR (now $BUILD_DIR), VSM_DOMAIN (DDS domain, default 0).
Results: DIR/natural, DIR/pi (trajectory.csv, summary.json, power_sharing.txt, logs/),
DIR/reference/{natural,pi}, DIR/figures/*.png, DIR/report.txt (tables, DDS-vs-reference check,
the paper's claims next to ours, least-damped mode and critical coupling delay).
EOF
}
while [[ $# -gt 0 ]]; do
  case $1 in
    --out)
      [[ $# -ge 2 && -n $2 ]] || { echo "$prog: error: --out needs a value" >&2; exit 2; }
      OUT=$2; shift 2 ;;
    -h | --help) usage; exit 0 ;;
    *) echo "$prog: error: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
done

# shellcheck source=launch_scripts/deps.sh
source "$here/deps.sh"
vsm_install_deps || exit 2
echo "$prog: building in $BUILD_DIR" >&2
vsm_build "$repo" "$BUILD_DIR" || { echo "$prog: error: build failed (run cmake --build $BUILD_DIR to see why)" >&2; exit 2; }
export VSM_BUILD_DIR=$BUILD_DIR

mkdir -p "$OUT"
status=0
for case in natural pi; do
  echo "$prog: running the $case case over DDS" >&2
  "$here/run_scenario.sh" "$repo/scenarios/paper_$case.json" --out "$OUT/$case" --quiet || status=1
  "$BUILD_DIR/vsm-reference" "$repo/scenarios/paper_$case.json" --out "$OUT/reference/$case" --quiet || status=1
done
((status == 0)) || { echo "$prog: error: a run failed; see $OUT/*/logs" >&2; exit 1; }

{
  for case in natural pi; do
    cat "$OUT/$case/power_sharing.txt"
    echo
  done
  for case in natural pi; do
    printf 'DDS run vs in-process reference (%s): ' "$case"
    "$BUILD_DIR/vsm-compare" "$OUT/$case/trajectory.csv" "$OUT/reference/$case/trajectory.csv" --tol 1e-9 | tr '\n' ' ' || true
    echo
  done
  echo
  "$BUILD_DIR/vsm-report" "$OUT/natural" "$OUT/pi"
  echo
  for case in natural pi; do
    echo "Small-signal analysis at the post-disturbance equilibrium ($case):"
    "$BUILD_DIR/vsm-analyze" "$repo/scenarios/paper_$case.json" --max-delay 2 | grep -E "^(least damped|critical)" || true
  done
} | tee "$OUT/report.txt"
if grep -q FAIL "$OUT/report.txt"; then status=1; fi

"$here/plot_figures.sh" --natural "$OUT/natural" --pi "$OUT/pi" --out "$OUT/figures" || status=1
echo "$prog: figures in $OUT/figures:" >&2
ls "$OUT/figures" >&2 || true
exit "$status"
