#!/usr/bin/env bash
# relay_ab.sh: the relay against the direct exchange, interleaved. For each all-to-all size N
# it runs the same scenario (make_network.sh, PI, 2000 steps at dt = 1 ms) alternately with
# "exchange": "direct" and "relay", PAIRS times, and prints per N the median microseconds per
# step of each, as round trips (ddsperf's listener round trip, measured before and after), and
# their ratio, plus start-up and the largest RSS of any process. Every run is also checked
# against vsm-reference (cmp of trajectory.csv): a difference fails the benchmark. Prints
# figures only (exit 1: a run or a check failed; 2: usage, missing tools).
#
#   bench/relay_ab.sh [--sizes 4,6,10,20,32,54] [--pairs 3] [--steps 2000] [--domain D] [--out DIR]
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=$(dirname "$here")
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
prog=relay_ab.sh
sizes=4,6,10,20,32,54 pairs=3 steps=2000 domain=94 out=$here/results/relay_ab
usage() {
  sed -n '2,10p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
}
while [[ $# -gt 0 ]]; do
  case $1 in
    --sizes) sizes=${2:?--sizes needs a value}; shift 2 ;;
    --pairs) pairs=${2:?--pairs needs a value}; shift 2 ;;
    --steps) steps=${2:?--steps needs a value}; shift 2 ;;
    --domain) domain=${2:?--domain needs a value}; shift 2 ;;
    --out) out=${2:?--out needs a value}; shift 2 ;;
    -h | --help) usage; exit 0 ;;
    *) echo "$prog: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
[[ $sizes =~ ^[0-9]+(,[0-9]+)*$ ]] || { echo "$prog: error: --sizes must be a list of node counts (got '$sizes')" >&2; exit 2; }
[[ $pairs =~ ^[1-9][0-9]*$ ]] || { echo "$prog: error: --pairs must be a positive integer (got '$pairs')" >&2; exit 2; }
[[ $steps =~ ^[1-9][0-9]*$ ]] || { echo "$prog: error: --steps must be a positive integer (got '$steps')" >&2; exit 2; }
if ! [[ $domain =~ ^[0-9]+$ ]] || ((domain > 228)); then echo "$prog: error: --domain must be in [0, 228] (got '$domain')" >&2; exit 2; fi
command -v ddsperf >/dev/null || { echo "$prog: error: ddsperf not found (apt-get install cyclonedds-tools)" >&2; exit 2; }
[[ -x $BUILD_DIR/vsm-relay ]] || { echo "$prog: error: $BUILD_DIR/vsm-relay not found: build first" >&2; exit 2; }
mkdir -p "$out"
# shellcheck source=launch_scripts/procs.sh
source "$repo/launch_scripts/procs.sh"
# shellcheck source=bench/lib.sh
source "$here/lib.sh"
bg=()
trap 'vsm_stop_pids 2 "${bg[@]}"' EXIT

median() { sort -g | awk '{ a[n++] = $1 } END { if (n) print a[int((n - 1) / 2)] }'; }
echo "$prog: ddsperf listener round trip ..." >&2
rtt0=$(vsm_bench_rtt before)
csv=$out/relay_ab.csv
echo "n,pair,exchange,us_per_step,startup_s,rss_mb_max" >"$csv"
for n in ${sizes//,/ }; do
  base=$out/all$n
  "$repo/scenarios/make_network.sh" --topology all --nodes "$n" --steps "$steps" --out "$base.json"
  "$BUILD_DIR/vsm-reference" "$base.json" --out "$base.ref" --quiet >/dev/null
  for ((p = 1; p <= pairs; p++)); do
    for ex in direct relay; do
      "$BUILD_DIR/vsm-scenario" "$base.json" --set exchange="$ex" --out "$base.$ex.json"
      dir=$base.$ex.$p
      echo "$prog: all-to-all $n, $ex, pair $p ..." >&2
      if ! VSM_DOMAIN=$domain "$repo/launch_scripts/run_scenario.sh" "$base.$ex.json" --out "$dir" --quiet >"$dir.log" 2>&1; then
        echo "$prog: error: the run failed; see $dir.log" >&2
        exit 1
      fi
      cmp -s "$dir/trajectory.csv" "$base.ref/trajectory.csv" ||
        { echo "$prog: error: $dir/trajectory.csv differs from vsm-reference" >&2; exit 1; }
      wall=$("$BUILD_DIR/vsm-json" "$dir/summary.json" wall_seconds)
      su=$("$BUILD_DIR/vsm-json" "$dir/summary.json" startup_seconds)
      rss=$(awk '/max RSS/ { for (i = 1; i <= NF; i++) if ($i == "RSS" && $(i + 1) > m) m = $(i + 1) } END { print m + 0 }' "$dir"/logs/*.log)
      awk -v n="$n" -v p="$p" -v x="$ex" -v w="$wall" -v st="$steps" -v su="$su" -v r="$rss" \
        'BEGIN { printf "%d,%d,%s,%.1f,%.3f,%.1f\n", n, p, x, 1e6 * w / st, su, r }' >>"$csv"
    done
  done
done
rtt1=$(vsm_bench_rtt after)
rtt=$(printf '%s\n%s\n' "$rtt0" "$rtt1" | awk '{ s += $1 } END { print s / NR }')
echo "# ddsperf listener round trip: $rtt0 us before, $rtt1 us after ($(date -u +%Y-%m-%dT%H:%MZ), $(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo '?'))" >>"$csv"
printf '%-5s %12s %12s %10s %10s %7s %12s %12s %9s %9s\n' N direct_us relay_us direct_RT relay_RT ratio direct_start relay_start direct_MB relay_MB
for n in ${sizes//,/ }; do
  d=$(awk -F, -v n="$n" '$1 == n && $3 == "direct" { print $4 }' "$csv" | median)
  r=$(awk -F, -v n="$n" '$1 == n && $3 == "relay" { print $4 }' "$csv" | median)
  ds=$(awk -F, -v n="$n" '$1 == n && $3 == "direct" { print $5 }' "$csv" | median)
  rs=$(awk -F, -v n="$n" '$1 == n && $3 == "relay" { print $5 }' "$csv" | median)
  dm=$(awk -F, -v n="$n" '$1 == n && $3 == "direct" { print $6 }' "$csv" | sort -g | tail -1)
  rm_=$(awk -F, -v n="$n" '$1 == n && $3 == "relay" { print $6 }' "$csv" | sort -g | tail -1)
  awk -v n="$n" -v d="$d" -v r="$r" -v t="$rtt" -v ds="$ds" -v rs="$rs" -v dm="$dm" -v rm="$rm_" \
    'BEGIN { printf "%-5d %12.1f %12.1f %10.1f %10.1f %7.2f %12.2f %12.2f %9.1f %9.1f\n", n, d, r, d / t, r / t, d / r, ds, rs, dm, rm }'
done
echo "RTT ${rtt} us (before $rtt0, after $rtt1); medians of $pairs interleaved pairs; $csv"
