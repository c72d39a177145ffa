#!/usr/bin/env bash
# scale.sh: how vsmsync scales with the number of generators, as ratios against a DDS round
# trip measured in the same run. For each network (rings of N = 3 .. 118, all-to-all up to 32)
# it runs launch_scripts/run_scenario.sh and records start-up (launch to clock start), lockstep
# microseconds per step, round trips per step (ddsperf's listener round trip, measured before
# and after the runs), CPU seconds per step (all node processes, lockstep and start-up) and the
# largest node RSS. Writes bench/results/scale.csv and scale.png (microseconds per step
# against N x k with the fitted growth law) and prints the table. Prints figures only: it never
# fails because something is slow (exit 1: a run or ddsperf failed; 2: usage, missing tools).
#
#   bench/scale.sh [--quick] [--long] [--exchange auto|direct|relay] [--domain D] [--out DIR]
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
prog=scale.sh
domain=90 out=$here/results quick=0 long=0 plot_only=0 exchange=auto
usage() {
  cat <<EOF
usage: $prog [--quick] [--long] [--domain D] [--out DIR]
Scale benchmark: rings of N = 3, 8, 16, 24, 32, 64, 118, all-to-all of N = 3, 8, 10, 16, 24,
32, 54, 118 and the IEEE 118-bus grid (54 machines, cases/case118.m), each one distributed run,
against ddsperf's listener round trip in the same run.
  --quick      rings up to 24 and all-to-all up to 10 only
  --exchange E the scenarios' "exchange": auto (default: the relay for the dense ones), direct
               (no relay), relay (always): an A/B of the relay
  --long       also a 10^6-step open run of the paper case: node RSS at its end against a
               short run's (memory growth with run length)
  --domain D   DDS domain (default $domain; D and D+1 are used)
  --out DIR    where scale.csv, scale.png and the run directories go (default bench/results)
  --plot-only  draw scale.png again from DIR/scale.csv, run nothing
Settings: VSM_BUILD_DIR (now $BUILD_DIR). Takes about 4 minutes on 2 cores (--quick: 1).
EOF
}
while [[ $# -gt 0 ]]; do
  case $1 in
    --quick) quick=1; shift ;;
    --long) long=1; shift ;;
    --plot-only) plot_only=1; shift ;;
    --domain) domain=${2:?--domain needs a value}; shift 2 ;;
    --exchange) exchange=${2:?--exchange needs a value}; shift 2 ;;
    --out) out=${2:?--out needs a value}; shift 2 ;;
    -h | --help) usage; exit 0 ;;
    *) echo "$prog: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ $exchange == auto || $exchange == direct || $exchange == relay ]] ||
  { echo "$prog: error: --exchange must be auto, direct or relay (got '$exchange')" >&2; exit 2; }
if ! [[ $domain =~ ^[0-9]+$ ]] || ((domain > 228)); then echo "$prog: error: --domain must be in [0, 228] (got '$domain')" >&2; exit 2; fi
command -v ddsperf >/dev/null || { echo "$prog: error: ddsperf not found (apt-get install cyclonedds-tools)" >&2; exit 2; }
command -v gnuplot >/dev/null || { echo "$prog: error: gnuplot not found (apt-get install gnuplot-nox)" >&2; exit 2; }
[[ -x $BUILD_DIR/vsm-node ]] || { echo "$prog: error: $BUILD_DIR/vsm-node not found: build first" >&2; exit 2; }
mkdir -p "$out/scale"
# shellcheck source=launch_scripts/procs.sh
source "$repo/launch_scripts/procs.sh"
bg=()
trap 'vsm_stop_pids 2 "${bg[@]}"' EXIT

# shellcheck source=bench/lib.sh
source "$here/lib.sh"
rtt() { out=$out/scale vsm_bench_rtt "$1"; } # ddsperf's round trip, logs in $out/scale

# the figure: us per step against N x k (remote deliveries per exchange round), with the
# least-squares power law a (N k)^b
plot() {
  local rtt_note
  rtt_note=$(sed -n 's/^# ddsperf listener round trip: \([0-9.]*\) us before.*/\1/p' "$csv")
  gnuplot <<EOF 2>"$out/scale/gnuplot.log" || echo "$prog: warning: gnuplot failed; see $out/scale/gnuplot.log" >&2
set datafile separator ","
set terminal pngcairo size 900,600 noenhanced
set output "$out/scale.png"
set logscale xy
set xlabel "N x k (neighbour samples per exchange round)"
set ylabel "lockstep time per step (us)"
set title "vsmsync scale: ring and all-to-all, dt = 1 ms, PI (ddsperf listener RTT ${rtt_note} us)"
set grid
set fit logfile "$out/fit.log"
fr(x) = ar * x**br
fa(x) = aa * x**ba
ar = 50; br = 1; aa = 50; ba = 1
fit fr(x) "< grep '^ring' $csv" using (\$2*\$3):6 via ar, br
fit fa(x) "< grep '^all' $csv" using (\$2*\$3):6 via aa, ba
set key top left
plot "< grep '^ring' $csv" using (\$2*\$3):6 with points pt 7 ps 1.3 title "ring", \
     fr(x) with lines lw 2 title sprintf("ring fit: %.1f (N k)^{%.2f} us", ar, br), \
     "< grep '^all' $csv" using (\$2*\$3):6 with points pt 5 ps 1.3 title "all-to-all", \
     fa(x) with lines lw 2 title sprintf("all-to-all fit: %.1f (N k)^{%.2f} us", aa, ba)
EOF
}
csv=$out/scale.csv
if ((plot_only)); then
  [[ -r $csv ]] || { echo "$prog: error: no $csv to plot" >&2; exit 2; }
  plot
  exit 0
fi
echo "$prog: ddsperf listener round trip ..." >&2
rtt0=$(rtt before)
configs=("ring 3" "ring 8" "ring 16" "ring 24" "all 3" "all 8" "all 10")
((quick)) || configs+=("ring 32" "ring 64" "ring 118" "all 16" "all 24" "all 32" "all 54" "all 118" "ieee118 54")
csv=$out/scale.csv
echo "topology,n,k,steps,startup_s,us_per_step,rtt_us,round_trips_per_step,cpu_s_per_step,node_rss_mb_max,exchange,relay_rss_mb,coordinator_rss_mb,spawner_rss_mb,largest_child_rss_mb" >"$csv"
for cfg in "${configs[@]}"; do
  read -r topo n <<<"$cfg"
  k=$([[ $topo == ring ]] && echo 2 || echo $((n - 1)))
  # enough steps for a stable figure, within a few seconds per run
  steps=$((n * k <= 64 ? 4000 : 1000))
  name=$topo$n dir=$out/scale/$topo$n
  if [[ $topo == ieee118 ]]; then # the IEEE 118-bus grid: 54 machines, all coupled (ieee118.sh's PI case)
    name=ieee118 dir=$out/scale/ieee118
    "$BUILD_DIR/vsm-grid" "$repo/cases/case118.m" --out "$out/scale/$name.json" --dyn-rule nishikawa-motter --solve-pf \
      --controller pi_washout --kp 0.5 --ki 0.5 --tau 1 --t-end "$(awk -v s="$steps" 'BEGIN { print s / 1000 }')" -q
  else
    "$repo/scenarios/make_network.sh" --topology "$topo" --nodes "$n" --steps "$steps" --out "$out/scale/$name.json"
  fi
  "$BUILD_DIR/vsm-scenario" "$out/scale/$name.json" --set exchange="$exchange" --out "$out/scale/$name.x.json"
  mv -f "$out/scale/$name.x.json" "$out/scale/$name.json"
  echo "$prog: $name ($steps steps) ..." >&2
  if ! VSM_DOMAIN=$domain "$repo/launch_scripts/run_scenario.sh" "$out/scale/$name.json" --out "$dir" --quiet >"$dir.log" 2>&1; then
    echo "$prog: error: the $name run failed; see $dir.log and $dir/logs" >&2
    exit 1
  fi
  su=$("$BUILD_DIR/vsm-json" "$dir/summary.json" startup_seconds)
  wall=$("$BUILD_DIR/vsm-json" "$dir/summary.json" wall_seconds)
  ex=$("$BUILD_DIR/vsm-json" "$dir/summary.json" exchange)
  ex=${ex//,/} # "one-round, relay": no comma in a CSV field
  relay_log=""
  [[ ! -f $dir/logs/relay.log ]] || relay_log=$dir/logs/relay.log
  # per node (and the relay): "...; max RSS X MB; CPU U s user + S s system; ..." (the first "CPU")
  # (a split relay's line also says its second half's "max RSS": the larger counts)
  read -r cpu rss < <(awk '/max RSS/ { u = ""; for (i = 1; i <= NF; i++) { if ($i == "RSS" && $(i + 1) + 0 > rmax) rmax = $(i + 1) + 0; if ($i == "CPU" && u == "") { u = $(i + 1); s = $(i + 5) } }
                                   cpu += u + s }
                            END { printf "%.6f %.1f\n", cpu, rmax }' "$dir"/logs/node-*.log ${relay_log:+"$relay_log"})
  # the relay's and the coordinator's own (empty: no relay)
  mrss() { awk '/max RSS/ { r = ""; for (i = 1; i <= NF; i++) if ($i == "RSS" && (r == "" || $(i + 1) + 0 > r + 0)) r = $(i + 1) } END { print r }' "$@"; }
  rrss=$([[ -z $relay_log ]] || mrss "$relay_log") crss=$(mrss "$dir/logs/coordinator.log")
  srss=$([[ ! -f $dir/logs/spawner.log ]] || mrss "$dir/logs/spawner.log") # the forking process
  # the spawner's word on its children (wait4: a child's whole life, its exit included)
  lrss=$([[ ! -f $dir/logs/spawner.log ]] || awk '/the largest child/ { r = $NF == "MB" ? $(NF - 1) : "" } END { print r }' "$dir/logs/spawner.log")
  awk -v t="$topo" -v n="$n" -v k="$k" -v st="$steps" -v su="$su" -v w="$wall" -v r="$rtt0" -v c="$cpu" -v m="$rss" -v x="$ex" \
    -v rr="$rrss" -v cr="$crss" -v sr="$srss" -v lr="$lrss" \
    'BEGIN { us = 1e6 * w / st; printf "%s,%d,%d,%d,%.3f,%.1f,%.1f,%.1f,%.6f,%.1f,%s,%s,%s,%s,%s\n", t, n, k, st, su, us, r, us / r, c / st, m, x, rr, cr, sr, lr }' >>"$csv"
done
if ((long)); then
  echo "$prog: 10^6-step open run (paper case) ..." >&2
  for steps in 2000 1000000; do
    dir=$out/scale/long$steps
    VSM_DOMAIN=$domain "$repo/launch_scripts/run_scenario.sh" "$repo/scenarios/paper_pi.json" --t-end "$(awk -v s="$steps" 'BEGIN { print s / 1000 }')" \
      --force-size --out "$dir" --quiet >"$dir.log" 2>&1 || { echo "$prog: error: the long run failed; see $dir.log" >&2; exit 1; }
    echo "long run of $steps steps: node RSS $(awk '/max RSS/ { for (i = 1; i <= NF; i++) if ($i == "RSS") printf "%s ", $(i + 1) }' "$dir"/logs/node-*.log)MB"
  done >"$out/scale_long.txt"
fi
rtt1=$(rtt after)
echo "# ddsperf listener round trip: ${rtt0} us before, ${rtt1} us after the runs ($(date -u +%Y-%m-%dT%H:%MZ), $(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo '?'))" >>"$csv"

plot
column -s, -t <(grep -v '^#' "$csv")
tail -1 "$csv"
((long)) && cat "$out/scale_long.txt"
echo "$prog: wrote $csv and $out/scale.png" >&2
