#!/usr/bin/env bash
# ieee39.sh: the IEEE 39-bus (New England) study. Installs and builds what is missing, imports
# cases/case39.m with vsm-grid, and runs the natural response against reference-tracking PI
# (washout) as real DDS co-simulations (coordinator + 10 node processes, run_scenario.sh), each
# checked bit for bit against the in-process reference; then writes the report table and the
# figures.
#   launch_scripts/ieee39.sh [--out DIR] [--kp X] [--ki Y] [--tau Z] [--domain D] [--t-end S]
#                            [--no-build]
#
# Disturbance: at t = 1 s the machine on bus 38 loses 5 pu (500 MW of its 830 MW), unbalanced
# ("balanced": false), so the total generation falls and the centre-of-inertia (COI) frequency
# falls with it. A balanced step would only redistribute power (COI frequency unchanged); the
# loss of a unit is what frequency nadir, RoCoF and reference tracking are about. The machine
# keeps its inertia (the classical model steps P_m), as when one of a plant's units trips.
#
# PI gains, uniform on all 10 machines (no per-machine scaling with M): Kp = 0.5 pu s/rad,
# Ki = 0.5 pu/rad, tau = 1 s. Each machine has D = 50/w_R = 0.133 pu s/rad and
# M = 2H/w_R = 0.13..0.24 pu s^2/rad (bus 39, the rest of the interconnection: 2.65).
# Kp = 0.5 is a 5 % droop on about 1000 MVA, the size of these units; the washout adds
# Ki tau = 0.5 more in steady state, so the static damping per machine goes from 0.13 to 1.13.
# Small-signal (vsm-analyze at the post-disturbance point): the inter-area mode (bus 39 against
# the rest, 0.61 Hz) goes from damping ratio 0.065 to 0.34, the local modes (1.0-1.5 Hz) from
# 0.04-0.07 to >= 0.20; the fastest PI pole is about -2.1 1/s, far from stiff at dt = 1 ms.
# Doubling all three gains (1, 1, 1) leaves the inter-area mode at 0.33 and takes the local
# modes to 0.32, for twice the control power of every unit.
# Exit status: 0 ok, 1 a run or check failed, 2 usage error or setup failed.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
OUT=${VSM_OUT:-$repo/out/ieee39}
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
DOMAIN=${VSM_DOMAIN:-0}
KP=0.5 KI=0.5 TAU=1.0 T_END=20
build=1
readonly DIST_T=1.0 DIST_NODE=38 DIST_DP=-5.0
prog=ieee39.sh

usage() {
  cat <<EOF
usage: $prog [--out DIR] [--kp X] [--ki Y] [--tau Z] [--domain D] [--t-end S] [--no-build]
IEEE 39-bus: natural vs reference-tracking PI over DDS after a loss of ${DIST_DP#-} pu of
generation at bus $DIST_NODE (t = $DIST_T s, unbalanced), checked against the in-process reference.
  --out DIR    results directory (default \$VSM_OUT or repo/out/ieee39; now $OUT)
  --kp X       PI proportional gain on every machine, pu s/rad (default $KP)
  --ki Y       PI integral gain on every machine, pu/rad (default $KI)
  --tau Z      washout time constant on every machine, s (default $TAU)
  --domain D   DDS domain (default \$VSM_DOMAIN or 0; now $DOMAIN)
  --t-end S    simulated time, s, > $DIST_T (default $T_END)
  --no-build   use the binaries in VSM_BUILD_DIR as they are (no package check, no build)
  -h, --help   this text
Settings: VSM_BUILD_DIR (now $BUILD_DIR).
Results: DIR/scenarios/{natural,pi}.json, DIR/natural, DIR/pi (trajectory.csv, coi.csv,
summary.json, logs/, pids), DIR/reference/{natural,pi}, DIR/report.txt (DDS-vs-reference
check, the metrics table, small-signal modes), DIR/figures/*.png.
Exit status: 0 ok, 1 a run or check failed, 2 usage error or setup failed.
EOF
}
# shellcheck source=launch_scripts/vsm_lib.sh
source "$here/vsm_lib.sh"
# shellcheck source=launch_scripts/grid_study.sh
source "$here/grid_study.sh"
study_args "$@"
study_setup vsm-grid vsm-scenario vsm-coordinator vsm-node vsm-reference vsm-compare vsm-analyze vsm-json vsm-metrics

if ! mkdir -p "$OUT/scenarios" 2>/dev/null || ! [[ -w $OUT/scenarios ]]; then echo "$prog: error: cannot create $OUT/scenarios (--out $OUT)" >&2; exit 2; fi
dist="[{\"t\": $DIST_T, \"node\": $DIST_NODE, \"dP\": $DIST_DP, \"balanced\": false}]"
for case in natural pi; do
  ctrl=(--controller none)
  [[ $case == natural ]] || ctrl=(--controller pi_washout --kp "$KP" --ki "$KI" --tau "$TAU")
  "$B/vsm-grid" "$repo/cases/case39.m" --out "$OUT/scenarios/grid_$case.json" --name "ieee39-$case" \
    --t-end "$T_END" "${ctrl[@]}" -q || { echo "$prog: error: vsm-grid refused the $case case (flags above)" >&2; exit 2; }
  "$B/vsm-scenario" "$OUT/scenarios/grid_$case.json" --set "disturbances=$dist" --out "$OUT/scenarios/$case.json" ||
    { echo "$prog: error: could not add the disturbance to the $case scenario" >&2; exit 2; }
  rm -f "$OUT/scenarios/grid_$case.json"
done

status=0
for case in natural pi; do
  echo "$prog: running the $case case over DDS (11 processes, domain $DOMAIN)" >&2
  "$here/run_scenario.sh" "$OUT/scenarios/$case.json" --out "$OUT/$case" --domain "$DOMAIN" --quiet || status=1
  "$B/vsm-reference" "$OUT/scenarios/$case.json" --out "$OUT/reference/$case" --quiet || status=1
done
((status == 0)) || { echo "$prog: error: a run failed; see $OUT/*/logs" >&2; exit 1; }

# --- report ----------------------------------------------------------------------------------
# small-signal modes at the post-disturbance point: the table in scenarios/CASE.modes.txt, the
# values from vsm-analyze --json. The inter-area mode: the least damped oscillatory mode below
# 0.8 Hz (bus 39, the rest of the interconnection, against the New England machines; the local
# modes are at 0.9-1.5 Hz).
declare -A MODES=()
for case in natural pi; do
  "$B/vsm-analyze" "$OUT/scenarios/$case.json" >"$OUT/scenarios/$case.modes.txt" 2>&1 || status=1
  MODES[$case]=$("$B/vsm-analyze" "$OUT/scenarios/$case.json" --json --least-damped-below 0.8 2>/dev/null |
    "$B/vsm-json" --default null - least_damped_below.damping least_damped_below.freq_hz \
      least_damped.damping least_damped.freq_hz 2>/dev/null | tr '\n' ' ') || true
done
# mode_cell DAMPING HZ: "0.066 (0.607 Hz)", or "–" without such a mode; both rounded first as
# vsm-analyze's table prints them (DIGITS decimals), as this report has always shown them
mode_cell() {
  awk -v z="$1" -v f="$2" -v d="$3" 'BEGIN { if (z == "null" || z == "") { print "–"; exit }
    z = sprintf("%." d "f", z) + 0; f = sprintf("%." d "f", f) + 0; printf "%.3f (%.3f Hz)\n", z, f }'
}
inter_area() { local m; read -r -a m <<<"${MODES[$1]}"; mode_cell "${m[0]:-}" "${m[1]:-}" 5; }
least() { local m; read -r -a m <<<"${MODES[$1]}"; [[ -z ${m[2]:-} ]] || mode_cell "${m[2]}" "${m[3]}" 4; }

N=$OUT/natural P=$OUT/pi
{
  study_compare
  echo
  echo "IEEE 39-bus, loss of ${DIST_DP#-} pu generation at bus $DIST_NODE at t = $DIST_T s (unbalanced), t_end = $T_END s"
  echo "PI washout on every machine: Kp = $KP pu s/rad, Ki = $KI pu/rad, tau = $TAU s"
  echo
  study_table "$N" "$P"
} | tee "$OUT/report.txt"
study_check_report "$OUT/report.txt" || status=1

# --- figures ---------------------------------------------------------------------------------
F=$OUT/figures
mkdir -p "$F"
for case in natural pi; do
  "$here/plot_figures.sh" --run "$OUT/$case" --out "$F/$case" --disturbance-time "$DIST_T" >/dev/null || status=1
  for q in omega theta_rel; do mv -f "$F/$case/$q.png" "$F/${case}_$q.png" 2>/dev/null || status=1; done
  rmdir "$F/$case" 2>/dev/null || true
done
if "$here/plot_figures.sh" --natural "$N" --pi "$P" --out "$F/pair" --disturbance-time "$DIST_T" >/dev/null; then
  for q in omega theta_rel; do mv -f "$F/pair/fig3_compare_$q.png" "$F/compare_$q.png" || status=1; done
else
  status=1
fi
rm -rf "$F/pair"
if gnuplot -e 'set terminal' 2>&1 | grep -w pngcairo >/dev/null; then
  term='set terminal pngcairo size 900,560 enhanced font "DejaVu Sans,11"'
else
  term='set terminal png size 900,560 enhanced'
fi
gnuplot >"$F/coi_frequency.log" 2>&1 <<EOF || status=1
set encoding utf8
$term
set output '$F/coi_frequency.png'
set datafile separator ','
set title "IEEE 39-bus: COI frequency after the loss of ${DIST_DP#-} pu at bus $DIST_NODE — natural vs PI" noenhanced
set xlabel 'Time t (s)'
set ylabel 'COI frequency deviation ω_{COI} (rad/s)'
set y2label 'Δf_{COI} (Hz)'
set link y2 via y/(2*pi) inverse y*2*pi
set y2tics format '%.2f'
set ytics nomirror
set grid xtics ytics lc rgb "#c4c4c4" lw 1 dt 3
set key right top
set border 11 lw 1.2
set autoscale xfixmin
set autoscale xfixmax
set offsets 0, 0, graph 0.06, graph 0.06
set xzeroaxis lt 1 lc rgb "#909090" lw 1
set arrow 1 from first $DIST_T, graph 0 to first $DIST_T, graph 1 nohead dt 3 lw 1.5 lc rgb "#606060" back
plot '$N/coi.csv' skip 1 using 1:2 with lines lw 2 lc rgb "#0072B2" title 'natural', \
     '$P/coi.csv' skip 1 using 1:2 with lines lw 2 lc rgb "#D55E00" dt (14,7) title 'PI (Kp $KP, Ki $KI, τ $TAU)', \
     '+' using ($(jv "$N" nadir.t)):($(jv "$N" nadir.value)) every ::0::0 with points pt 7 ps 1.3 lc rgb "#0072B2" title 'nadir', \
     '+' using ($(jv "$P" nadir.t)):($(jv "$P" nadir.value)) every ::0::0 with points pt 7 ps 1.3 lc rgb "#D55E00" notitle
EOF
[[ -s $F/coi_frequency.png ]] || { echo "$prog: error: coi_frequency.png not drawn: $(tail -n 1 "$F/coi_frequency.log")" >&2; status=1; }
echo "$prog: figures in $F:" >&2
ls "$F" >&2 || true
exit "$status"
