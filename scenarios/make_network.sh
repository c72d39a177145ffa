#!/usr/bin/env bash
# make_network.sh: write a synthetic N-generator scenario (a ring or all-to-all network of
# paper-like VSMs) for scale tests and benchmarks.
#   scenarios/make_network.sh --topology ring|all --nodes N [--steps S] [--dt H]
#       [--controller none|pi_washout] [--K K] [--name NAME] [--out FILE]
# Node i has M = 2 + 0.1 (i-1 mod 24), D = 2, P = +0.2 (odd i) / -0.2 (even i), with the last
# node taking the balance for odd N; Kp 4, Ki 2, tau 1. A balanced step dP = 1 at node 1 at
# a quarter of the run. Output interval: 10 steps. Exit 2 on a usage error.
set -euo pipefail
prog=make_network.sh
usage() { sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "$prog: error: $*" >&2; exit 2; }
topo=ring n="" steps=2000 dt=0.001 ctrl=pi_washout K=6.0 name="" out=""
while [[ $# -gt 0 ]]; do
  case $1 in
    --topology) topo=${2:-}; shift 2 || die "--topology needs a value" ;;
    --nodes) n=${2:-}; shift 2 || die "--nodes needs a value" ;;
    --steps) steps=${2:-}; shift 2 || die "--steps needs a value" ;;
    --dt) dt=${2:-}; shift 2 || die "--dt needs a value" ;;
    --controller) ctrl=${2:-}; shift 2 || die "--controller needs a value" ;;
    --K) K=${2:-}; shift 2 || die "--K needs a value" ;;
    --name) name=${2:-}; shift 2 || die "--name needs a value" ;;
    --out) out=${2:-}; shift 2 || die "--out needs a value" ;;
    -h | --help) usage; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
[[ $topo == ring || $topo == all ]] || die "--topology must be ring or all (got '$topo')"
[[ $n =~ ^[0-9]+$ ]] && ((n >= 3)) || die "--nodes must be an integer >= 3 (got '$n')"
[[ $steps =~ ^[0-9]+$ ]] && ((steps >= 4)) || die "--steps must be an integer >= 4 (got '$steps')"
[[ $ctrl == none || $ctrl == pi_washout ]] || die "--controller must be none or pi_washout (got '$ctrl')"
[[ -n $name ]] || name=$topo$n
gen() {
  awk -v n="$n" -v steps="$steps" -v dt="$dt" -v ctrl="$ctrl" -v K="$K" -v name="$name" -v topo="$topo" '
  BEGIN {
    printf "{\"name\": \"%s\", \"dt\": %s, \"t_end\": %.9g, \"output_interval\": %.9g,\n", name, dt, steps * dt, 10 * dt
    printf " \"controller\": \"%s\",\n \"nodes\": [\n", ctrl
    sum = 0
    for (i = 1; i <= n; i++) {
      p = (i % 2) ? 0.2 : -0.2
      if (i == n) p = -sum
      sum += p
      printf "  {\"id\": %d, \"M\": %.1f, \"D\": 2.0, \"P\": %.1f, \"Kp\": 4.0, \"Ki\": 2.0, \"tau\": 1.0}%s\n", i, 2 + 0.1 * ((i - 1) % 24), p, i < n ? "," : ""
    }
    printf " ],\n"
    if (topo == "all") {
      printf " \"coupling\": {\"all_to_all\": %s},\n", K
    } else {
      printf " \"coupling\": {\"edges\": [\n"
      for (i = 1; i <= n; i++) printf "  {\"i\": %d, \"j\": %d, \"K\": %s}%s\n", i, i % n + 1, K, i < n ? "," : ""
      printf " ]},\n"
    }
    printf " \"disturbances\": [{\"t\": %.9g, \"node\": 1, \"dP\": 1.0}]}\n", int(steps / 4) * dt
  }'
}
if [[ -n $out ]]; then gen >"$out"; else gen; fi
