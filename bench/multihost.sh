#!/usr/bin/env bash
# bench/multihost.sh: a 150-node ring on three network-namespace hosts (run_scenario.sh --hosts)
# against a 118-node ring on one host (run_scenario.sh as usual), interleaved in the same run:
# start-up (launch to clock start, summary.json's startup_seconds) and per step (wall_seconds /
# steps). The namespaces share this machine's cores, so there is no speed-up to expect: the
# figure shows what the discovery layout across hosts and the placement cost.
#   bench/multihost.sh [--runs N] [--steps S] [--domain D]
# Needs root (network namespaces). Writes bench/results/multihost.csv; prints a table.
# Exit status: 0 ok, 1 a run failed, 2 usage error or no namespaces here.
set -euo pipefail
prog=multihost.sh
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
repo=${here%/*}
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
runs=3 steps=2000 domain=${VSM_DOMAIN:-91}
while [[ $# -gt 0 ]]; do
  case $1 in
    --runs) runs=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --domain) domain=$2; shift 2 ;;
    -h | --help) sed -n 2,9p "$0"; exit 0 ;;
    *) echo "$prog: error: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
((EUID == 0)) || { echo "$prog: error: needs root (network namespaces)" >&2; exit 2; }
P=vsm-bmh-$$ SUBNET=10.231.$((200 + $$ % 50))
tmp=$(mktemp -d "${TMPDIR:-/tmp}/vsm-bench-mh.XXXXXX")
# shellcheck disable=SC2317  # the EXIT trap
cleanup() { "$repo/launch_scripts/netns_hosts.sh" down --prefix "$P" >/dev/null 2>&1 || true; rm -rf "$tmp"; }
trap cleanup EXIT
"$repo/launch_scripts/netns_hosts.sh" up --prefix "$P" --hosts 3 --subnet "$SUBNET" || exit 2
for h in 1 2 3; do echo "h$h $SUBNET.$h 50 ip netns exec $P-h$h"; done >"$tmp/hosts.txt"
"$repo/scenarios/make_network.sh" --topology ring --nodes 150 --steps "$steps" --out "$tmp/r150.json"
"$repo/scenarios/make_network.sh" --topology ring --nodes 118 --steps "$steps" --out "$tmp/r118.json"
mkdir -p "$here/results"
csv=$here/results/multihost.csv
echo "case,run,startup_s,us_per_step" >"$csv"
one() { # CASE RUN ARGS...
  local c=$1 r=$2 d=$tmp/$1-$2
  shift 2
  VSM_DOMAIN=$domain "$repo/launch_scripts/run_scenario.sh" "$@" --out "$d" --quiet >"$d.log" 2>&1 ||
    { echo "$prog: error: $c run $r failed: $(tail -n 3 "$d.log")" >&2; exit 1; }
  awk -v c="$c" -v r="$r" -v su="$("$BUILD_DIR/vsm-json" "$d/summary.json" startup_seconds)" \
    -v w="$("$BUILD_DIR/vsm-json" "$d/summary.json" wall_seconds)" -v s="$steps" \
    'BEGIN { printf "%s,%d,%.2f,%.0f\n", c, r, su, 1e6 * w / s }' >>"$csv"
}
for ((r = 1; r <= runs; r++)); do
  one ring118-1host "$r" "$tmp/r118.json"
  one ring118-1host-unpinned "$r" "$tmp/r118.json" --pin off
  one ring150-3hosts "$r" "$tmp/r150.json" --hosts "$tmp/hosts.txt"
done
echo "# $(nproc) cores, $steps steps, $(date -u +%Y-%m-%dT%H:%MZ), $(git -C "$repo" rev-parse --short HEAD 2>/dev/null || echo '?'), load $(cut -d' ' -f1-3 /proc/loadavg)" >>"$csv"
column -s, -t <(grep -v '^#' "$csv")
tail -1 "$csv"
