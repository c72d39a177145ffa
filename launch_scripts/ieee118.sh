#!/usr/bin/env bash
# ieee118.sh: the IEEE 118-bus study. Installs and builds what is missing, imports
# cases/case118.m with vsm-grid (--solve-pf: the case's stored solution has a 1.3 pu mismatch;
# --dyn-rule nishikawa-motter: the case has no machine data), and runs the natural response
# against reference-tracking PI (washout) as real DDS co-simulations (coordinator + 54 node
# processes, all-to-all, run_scenario.sh), each checked bit for bit against the in-process
# reference; then writes the report table and figures made for 54 machines.
#   launch_scripts/ieee118.sh [--out DIR] [--kp X] [--ki Y] [--tau Z] [--domain D] [--t-end S]
#                             [--no-build] [--reference-only]
#
# Machine data: the default estimates of Nishikawa & Motter (New J. Phys. 17 015012, 2015),
# from each unit's Pg in MW after the power flow: x'_d = min(1, 92.8 |Pg|^-1.3) pu,
# H = max(0.1, 0.04 |Pg|) s, D = 50 pu, 60 Hz. 35 of the 54 units are at Pg = 0 (synchronous
# condensers in the case): x'_d = 1 pu and H = 0.1 s, M = 5.3e-4 pu s^2/rad.
#
# Disturbance: at t = 0.1 s the unit on bus 89, the largest (607 MW, H = 24.3 s), loses 2 pu
# (200 MW, a third of its output, 4.6 % of the 4375 MW generated), unbalanced ("balanced":
# false), so the total generation falls and the centre-of-inertia (COI) frequency falls with
# it. The largest unit is the credible worst single loss; 2 pu rather than its whole output
# keeps the unit in the network (the classical model steps P_m and keeps the machine's
# inertia, as when one of a plant's units trips) and the post-disturbance equilibrium well
# inside the coupling's reach. The step is early (0.1 s) so that a short run (--t-end 0.3, the
# test) covers it; the network starts at its equilibrium, so nothing happens before it.
#
# PI gains, uniform on all 54 machines as in ieee39.sh (no scaling with M): Kp = 0.5 pu s/rad,
# Ki = 0.5 pu/rad, tau = 1 s. Small-signal (vsm-analyze at the post-disturbance point): the
# least damped mode (2.34 Hz, the units on buses 80 and 69) goes from damping ratio 0.052 to
# 0.21. The fastest pole is then -(D + Kp)/M = -1190 1/s on the H = 0.1 s units, inside RK4's
# stability region at dt = 1 ms (|lambda dt| = 1.2 < 2.78).
# Exit status: 0 ok, 1 a run or check failed, 2 usage error or setup failed.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
OUT=${VSM_OUT:-$repo/out/ieee118}
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
DOMAIN=${VSM_DOMAIN:-0}
KP=0.5 KI=0.5 TAU=1.0 T_END=20
build=1 ref_only=0
readonly DIST_T=0.1 DIST_NODE=89 DIST_DP=-2.0 DYN_RULE=nishikawa-motter N_TOP=6
prog=ieee118.sh

usage() {
  cat <<EOF
usage: $prog [--out DIR] [--kp X] [--ki Y] [--tau Z] [--domain D] [--t-end S] [--no-build]
             [--reference-only]
IEEE 118-bus (54 machines, data from the $DYN_RULE rule): natural vs reference-tracking PI
over DDS after a loss of ${DIST_DP#-} pu of generation at bus $DIST_NODE (t = $DIST_T s,
unbalanced), checked against the in-process reference.
  --out DIR    results directory (default \$VSM_OUT or repo/out/ieee118; now $OUT)
  --kp X       PI proportional gain on every machine, pu s/rad (default $KP)
  --ki Y       PI integral gain on every machine, pu/rad (default $KI)
  --tau Z      washout time constant on every machine, s (default $TAU)
  --domain D   DDS domain (default \$VSM_DOMAIN or 0; now $DOMAIN)
  --t-end S    simulated time, s, > $DIST_T (default $T_END; about 18 ms of wall time per
               step and run with 54 all-to-all nodes today: 20 s is about 12 min for both)
  --no-build   use the binaries in VSM_BUILD_DIR as they are (no package check, no build)
  --reference-only  no DDS runs: the report and figures from vsm-reference alone (which the
               DDS runs equal bit for bit; seconds instead of minutes), said so in the report
  -h, --help   this text
Settings: VSM_BUILD_DIR (now $BUILD_DIR).
Results: DIR/scenarios/{natural,pi}.json, DIR/natural, DIR/pi (trajectory.csv, coi.csv,
summary.json, logs/, pids), DIR/reference/{natural,pi}, DIR/report.txt (DDS-vs-reference
check, the metrics table, small-signal modes), DIR/figures/*.png: coi_frequency (natural vs
PI), {natural,pi}_omega_heatmap (omega by machine over time), {natural,pi}_top_omega (the
$N_TOP machines that swing most against the COI, as lines).
Exit status: 0 ok, 1 a run or check failed, 2 usage error or setup failed.
EOF
}
# shellcheck source=launch_scripts/vsm_lib.sh
source "$here/vsm_lib.sh"
# shellcheck source=launch_scripts/grid_study.sh
source "$here/grid_study.sh"
study_flag() { [[ $1 == --reference-only ]] && ref_only=1; }
study_args "$@"
study_setup vsm-grid vsm-scenario vsm-coordinator vsm-node vsm-relay vsm-reference vsm-compare vsm-analyze vsm-json vsm-metrics

if ! mkdir -p "$OUT/scenarios" 2>/dev/null || ! [[ -w $OUT/scenarios ]]; then echo "$prog: error: cannot create $OUT/scenarios (--out $OUT)" >&2; exit 2; fi
dist="[{\"t\": $DIST_T, \"node\": $DIST_NODE, \"dP\": $DIST_DP, \"balanced\": false}]"
for case in natural pi; do
  ctrl=(--controller none)
  [[ $case == natural ]] || ctrl=(--controller pi_washout --kp "$KP" --ki "$KI" --tau "$TAU")
  # the scenario's name says where the machine data came from
  "$B/vsm-grid" "$repo/cases/case118.m" --out "$OUT/scenarios/grid_$case.json" --name "ieee118-$case-$DYN_RULE" \
    --dyn-rule "$DYN_RULE" --solve-pf --t-end "$T_END" "${ctrl[@]}" -q ||
    { echo "$prog: error: vsm-grid refused the $case case (flags above)" >&2; exit 2; }
  "$B/vsm-scenario" "$OUT/scenarios/grid_$case.json" --set "disturbances=$dist" --out "$OUT/scenarios/$case.json" ||
    { echo "$prog: error: could not add the disturbance to the $case scenario" >&2; exit 2; }
  rm -f "$OUT/scenarios/grid_$case.json"
done

status=0
for case in natural pi; do
  if ((!ref_only)); then
    echo "$prog: running the $case case over DDS (coordinator, 54 nodes and the relay, domain $DOMAIN)" >&2
    "$here/run_scenario.sh" "$OUT/scenarios/$case.json" --out "$OUT/$case" --domain "$DOMAIN" --quiet || status=1
  fi
  "$B/vsm-reference" "$OUT/scenarios/$case.json" --out "$OUT/reference/$case" --quiet || status=1
done
((status == 0)) || { echo "$prog: error: a run failed; see $OUT/*/logs" >&2; exit 1; }

# --- report ----------------------------------------------------------------------------------
# small-signal modes at the post-disturbance point (vsm-analyze --json; the critical-delay
# search is skipped: its cost is the cube of the 108-162 states, minutes here). One line per
# oscillatory mode: im damping freq_hz largest-participation
for case in natural pi; do
  m=$OUT/scenarios/$case.modes.json
  "$B/vsm-analyze" "$OUT/scenarios/$case.json" --json --no-critical-delay >"$m" 2>"$OUT/scenarios/$case.modes.log" || status=1
  # one vsm-json call per column, every mode at once
  read -r -a ims <<<"$("$B/vsm-json" "$m" 'modes.*.im' 2>/dev/null)" || true
  read -r -a dzs <<<"$("$B/vsm-json" "$m" 'modes.*.damping' 2>/dev/null)" || true
  read -r -a fzs <<<"$("$B/vsm-json" "$m" 'modes.*.freq_hz' 2>/dev/null)" || true
  read -r -a pzs <<<"$("$B/vsm-json" "$m" 'modes.*.dominant.0.participation' 2>/dev/null)" || true
  for k in "${!ims[@]}"; do echo "${ims[k]} ${dzs[k]:-} ${fzs[k]:-} ${pzs[k]:-0}"; done |
    awk '$1 > 0' >"$OUT/scenarios/$case.osc.txt"
done
# inter-area mode: the slowest oscillatory mode. In this network it is the one mode in which
# no machine takes a large part (the largest participation is 4 % natural, 9 % PI, against
# 14-48 % for every local mode): the whole system swings, area against area.
inter_area() {
  sort -g -k3 "$OUT/scenarios/$1.osc.txt" | awk 'NR == 1 { printf "%.3f (%.3f Hz; largest participation %.0f %%)\n", $2, $3, 100 * $4 }
    END { if (NR == 0) print "–" }'
}
least() {
  local ld=() v
  mapfile -t ld < <("$B/vsm-json" --default null "$OUT/scenarios/$1.modes.json" least_damped.damping \
    least_damped.freq_hz least_damped.dominant.0.node 2>/dev/null)
  for v in 0 1 2; do ld[v]=${ld[v]:-null}; done
  awk -v z="${ld[0]}" -v f="${ld[1]}" -v s="${ld[2]}" \
    'BEGIN { if (z == "null") print "–"; else printf "%.3f (%.3f Hz; bus %s takes part most)\n", z, f, s }'
}

# the runs the report and figures read
run_dir() { if ((ref_only)); then echo "$OUT/reference/$1"; else echo "$OUT/$1"; fi; }
N=$(run_dir natural) P=$(run_dir pi)
{
  ((!ref_only)) || echo "DDS runs skipped (--reference-only): every number below is from vsm-reference"
  ((ref_only)) || study_compare
  echo
  echo "IEEE 118-bus (54 machines; x'_d, H, D from the $DYN_RULE rule on the solved Pg),"
  echo "loss of ${DIST_DP#-} pu generation at bus $DIST_NODE at t = $DIST_T s (unbalanced), t_end = $T_END s"
  echo "PI washout on every machine: Kp = $KP pu s/rad, Ki = $KI pu/rad, tau = $TAU s"
  echo
  study_table "$N" "$P"
} | tee "$OUT/report.txt"
study_check_report "$OUT/report.txt" || status=1

# --- figures ---------------------------------------------------------------------------------
# 54 machines: one line each is unreadable. Instead the COI frequency (natural vs PI), a heat
# map of omega by machine over time, and the N_TOP machines that swing most against the COI.
F=$OUT/figures
mkdir -p "$F"
if gnuplot -e 'set terminal' 2>&1 | grep -w pngcairo >/dev/null; then
  term='set terminal pngcairo size 1000,600 enhanced font "DejaVu Sans,11"'
else
  term='set terminal png size 1000,600 enhanced'
fi
common="set encoding utf8
$term
set datafile separator ','
set grid xtics ytics lc rgb '#c4c4c4' lw 1 dt 3
set border 3 lw 1.2
set xtics nomirror
set ytics nomirror
set autoscale xfixmin
set autoscale xfixmax"
plot_fig() { # plot_fig NAME: gnuplot script on stdin
  gnuplot >"$F/$1.log" 2>&1 || true
  if [[ -s $F/$1.png ]]; then rm -f "$F/$1.log"; else echo "$prog: error: $1.png not drawn: $(tail -n 1 "$F/$1.log")" >&2; status=1; fi
}

plot_fig coi_frequency <<EOF
$common
set output '$F/coi_frequency.png'
set title "IEEE 118-bus: COI frequency after the loss of ${DIST_DP#-} pu at bus $DIST_NODE — natural vs PI" noenhanced
set xlabel 'Time t (s)'
set ylabel 'COI frequency deviation ω_{COI} (rad/s)'
set y2label 'Δf_{COI} (Hz)'
set border 11 lw 1.2
set link y2 via y/(2*pi) inverse y*2*pi
set y2tics format '%.3f'
set key right top
set offsets 0, 0, graph 0.06, graph 0.06
set xzeroaxis lt 1 lc rgb "#909090" lw 1
set arrow 1 from first $DIST_T, graph 0 to first $DIST_T, graph 1 nohead dt 3 lw 1.5 lc rgb "#606060" back
plot '$N/coi.csv' skip 1 using 1:2 with lines lw 2 lc rgb "#0072B2" title 'natural', \
     '$P/coi.csv' skip 1 using 1:2 with lines lw 2 lc rgb "#D55E00" dt (14,7) title 'PI (Kp $KP, Ki $KI, τ $TAU)', \
     '+' using ($(jv "$N" nadir.t)):($(jv "$N" nadir.value)) every ::0::0 with points pt 7 ps 1.3 lc rgb "#0072B2" title 'nadir', \
     '+' using ($(jv "$P" nadir.t)):($(jv "$P" nadir.value)) every ::0::0 with points pt 7 ps 1.3 lc rgb "#D55E00" notitle
EOF

# machines in bus order, row k of the heat map (0-based); the colour range is shared by both
# runs so that natural and PI compare by colour
ids=$(awk -F, 'NR > 1 && !seen[$2]++ { print $2 }' "$N/trajectory.csv" | sort -n)
nm=$(wc -l <<<"$ids")
ytics=$(awk 'NR % 6 == 1 { printf "%s\"%s\" %d", (n++ ? ", " : ""), $1, NR - 1 }' <<<"$ids")
wmax=$(awk -F, 'FNR > 1 { v = $4 + 0; if (v < 0) v = -v; if (v > m) m = v } END { printf "%.6g\n", (m > 0) ? m : 1 }' "$N/trajectory.csv" "$P/trajectory.csv")
# the swings are over within seconds: these figures show the first 5 s after the step
xmax=$(awk -v t="$T_END" -v d="$DIST_T" 'BEGIN { print (t < d + 5) ? t : d + 5 }')
dto=$(awk -F, 'NR > 1 && $1 != "0" { print $1; exit }' "$N/trajectory.csv") # output interval
for case in natural pi; do
  # a matrix: row k = machine k in bus order, column j = the output sample at t = j dto (a
  # regular grid by construction, as "with image" needs)
  awk -F, -v list="$ids" 'BEGIN { n = split(list, a, "\n"); for (k = 1; k <= n; k++) row[a[k]] = k }
    NR > 1 { if (NR == 2 || $1 != t) { j++; t = $1 } w[row[$2], j] = $4 }
    END { for (k = 1; k <= n; k++) { for (i = 1; i <= j; i++) printf "%s%s", (i > 1 ? " " : ""), w[k, i]; print "" } }' \
    "$(run_dir "$case")/trajectory.csv" >"$F/${case}_omega_matrix.dat"
  label=$([[ $case == natural ]] && echo natural || echo "PI (Kp $KP, Ki $KI, τ $TAU)")
  plot_fig "${case}_omega_heatmap" <<EOF
$common
set datafile separator whitespace
set output '$F/${case}_omega_heatmap.png'
set title "IEEE 118-bus, $label: ω of the $nm machines after the loss of ${DIST_DP#-} pu at bus $DIST_NODE (first $xmax s)" noenhanced
set xlabel 'Time t (s)'
set xrange [0:$xmax]
set ylabel 'machine (bus number)'
set ytics ($ytics)
set grid noytics
set yrange [-0.5:$nm - 0.5]
set cblabel 'ω (rad/s)'
set cbrange [-$wmax:$wmax]
set palette defined (0 "#2166AC", 0.5 "#F7F7F7", 1 "#B2182B")
plot '$F/${case}_omega_matrix.dat' matrix using (\$1 * $dto):2:3 with image notitle
EOF
  rm -f "$F/${case}_omega_matrix.dat"
done

# the machines that swing most: largest max |omega_i - omega_COI| after the disturbance in the
# natural run (the same machines in both figures)
top=$(awk -F, -v td="$DIST_T" 'FNR == 1 { f++; next }
    f == 1 { c[$1] = $2; next }
    $1 >= td { d = $4 - c[$1]; if (d < 0) d = -d; if (d > m[$2]) m[$2] = d }
    END { for (i in m) print m[i], i }' "$N/coi.csv" "$N/trajectory.csv" | sort -g -r | head -n "$N_TOP" | awk '{ print $2 }')
for case in natural pi; do
  label=$([[ $case == natural ]] && echo natural || echo "PI (Kp $KP, Ki $KI, τ $TAU)")
  R=$(run_dir "$case")
  # one block per machine (t,omega), in the order of $top, for "index"
  awk -F, -v list="$top" 'BEGIN { n = split(list, a, "\n"); for (k = 1; k <= n; k++) pos[a[k]] = k }
    NR > 1 && ($2 in pos) { b[pos[$2]] = b[pos[$2]] $1 "," $4 "\n" }
    END { for (k = 1; k <= n; k++) printf "%s\n\n", b[k] }' "$R/trajectory.csv" >"$F/${case}_top.dat"
  plots="'$R/coi.csv' skip 1 using 1:2 with lines lw 3 lc rgb 'black' title 'COI'"
  k=0
  for id in $top; do
    plots+=", '$F/${case}_top.dat' index $k using 1:2 with lines lw 1.6 lt $((k + 1)) title 'bus $id'"
    k=$((k + 1))
  done
  plot_fig "${case}_top_omega" <<EOF
$common
set output '$F/${case}_top_omega.png'
set title "IEEE 118-bus, $label: the $N_TOP machines that swing most against the COI (first $xmax s)" noenhanced
set xlabel 'Time t (s)'
set xrange [0:$xmax]
set ylabel 'ω (rad/s)'
set key right top
set offsets 0, 0, graph 0.06, graph 0.06
set arrow 1 from first $DIST_T, graph 0 to first $DIST_T, graph 1 nohead dt 3 lw 1.5 lc rgb "#606060" back
plot $plots
EOF
  rm -f "$F/${case}_top.dat"
done
echo "$prog: figures in $F:" >&2
ls "$F" >&2 || true
exit "$status"
