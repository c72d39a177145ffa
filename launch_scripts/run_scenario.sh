#!/usr/bin/env bash
# run_scenario.sh: one distributed vsmsync run. Validates the scenario, starts the coordinator
# and one vsm-node process per generator (N from the scenario), one log per process under
# DIR/logs, and waits for all of them. Cleans up on any exit (TERM, then KILL, only for the
# PIDs it started) and exits 0 only if every process exited 0.
#
# The children run in their own sessions (setsid), so a terminal's Ctrl-C or hang-up and a
# signal to this script's process group reach only this script, which decides: the first
# INT/TERM/HUP is forwarded to the coordinator as SIGTERM (a clean stop of an open-ended run,
# an abort otherwise), the second likewise (an abort), the third stops everything at once.
# What the user did is written to DIR/logs/run_scenario.signal first, so that the
# coordinator's reason names it.
#
#   launch_scripts/run_scenario.sh SCENARIO.json [--out DIR] [options]
#
# Exit status: 0 ok, 1 a process failed, 2 usage error or invalid scenario, 128+N (130 INT,
# 143 TERM, 129 HUP) if a signal ended the run and not every process succeeded.
set -euo pipefail

self=${BASH_SOURCE[0]}
[[ $self == */* ]] || self=./$self
here=$(cd "${self%/*}" && pwd)
repo=${here%/*}
BUILD_DIR=${VSM_BUILD_DIR:-$repo/build}
DOMAIN=${VSM_DOMAIN:-0}
PIN=${VSM_PIN:-on}
SPAWN=${VSM_SPAWN:-fork}
BRIDGE=${VSM_BRIDGE:-auto}
# a run of at least this many nodes is bridged by default (--bridge auto; docs/protocol.md,
# section 2, "Bridged runs")
BRIDGE_MIN_NODES=80
SPLIT=${VSM_RELAY_SPLIT:-auto}
# a bridged run through the relay of at least this many nodes splits its relay (--relay-split
# auto; relay/vsm_relay_half.h)
SPLIT_MIN_NODES=100
prog=run_scenario.sh
# shellcheck source=launch_scripts/procs.sh
source "$here/procs.sh"
GRACE=${VSM_GRACE:-$(vsm_default_grace)} # 5 s times $VSM_TIMEOUT_SCALE (procs.sh)

usage() {
  cat <<EOF
usage: $prog SCENARIO.json [--out DIR] [options]
Run SCENARIO as a distributed co-simulation: a coordinator plus one vsm-node per generator.
  --out DIR            output directory (default out/<scenario file name>); refused (exit 2)
                       while another run writes into it (DIR/.vsm-run.lock), or if its name
                       has a tab or a newline
  --domain D           DDS domain id (default \$VSM_DOMAIN or 0; now $DOMAIN)
  --run ID             run id: a non-zero hex number of at most 8 digits (default random);
                       refused if another coordinator on the domain already has it
  --build DIR          where the binaries are (default \$VSM_BUILD_DIR or repo/build; now $BUILD_DIR)
  --start-timeout S    coordinator/node start deadline in seconds (default 30)
  --step-timeout S     coordinator step timeout in seconds (default 5 x \$VSM_TIMEOUT_SCALE)
  --realtime F         pace the run at F x wall time (1 = real time; default: as fast as possible)
  --t-end T|inf        end at T s instead of the scenario's t_end; inf runs until Ctrl-C (or
                       SIGTERM, or vsm-inject --stop) and then writes all outputs
  --replay EVENTS.csv  apply a recorded run's events instead of the scenario's disturbances
  --nodes-first        start the nodes before the coordinator (default: coordinator first)
  --stagger S          sleep S seconds between process starts (default 0; 0 or 0.0: no sleep)
  --pin on|off         on (default, or \$VSM_PIN): pin each node to one of this script's CPUs,
                       neighbours together (the coupling graph cut into equal blocks of at
                       least 2 nodes, one per CPU: fewer cross-CPU wake-ups, 25-35 % faster
                       steps on 2 cores); off: let the kernel place them. The coordinator is
                       never pinned
  --spawn fork|exec    fork (default, or \$VSM_SPAWN): one vsm-node process starts every node,
                       the relay and the coordinator by fork(), each in its own session, so
                       they share its loaded libraries' pages (25-43 % faster steps for 64
                       nodes on 2 cores, faster start-up, a coordinator of 9.0 MB instead of
                       13.6 for 54 nodes; nodes/vsm_spawn.h); exec: one exec per process (also
                       what --stagger > 0 uses)
  --bridge auto|on|off auto (default, or \$VSM_BRIDGE): runs of $BRIDGE_MIN_NODES nodes or more are bridged:
                       the relay carries the handshake and the clock between the coordinator
                       and the nodes, so that only the relay discovers every node (at 118
                       nodes the coordinator's memory was mostly its proxies of theirs); on:
                       every run, off: none. Only with the shipped DDS configuration's
                       discovery layout (not with CYCLONEDDS_URI or --secure); a run without
                       a relay gets one that only bridges (docs/protocol.md, section 2)
  --relay-split auto|on|off  auto (default, or \$VSM_RELAY_SPLIT): a bridged run of
                       $SPLIT_MIN_NODES nodes or more whose exchange goes through the relay runs
                       the relay in two processes, each discovering half the nodes (at 118 nodes
                       all-to-all one relay's proxies of every node came to 9.2-9.8 MB); on:
                       every bridged run through a relay, off: none (docs/protocol.md, section 2)
  --secure DIR         DDS Security: each process runs with its own identity from DIR (made by
                       make_credentials.sh), CYCLONEDDS_URI=file://DIR/<name>/cyclonedds.xml
  --force-size         run even if the outputs are estimated above 10 GB (refused otherwise)
  --hosts FILE         run across hosts: FILE has one line per host, NAME ADDRESS SLOTS
                       EXEC... (the rest of the line is the command prefix that runs a program
                       there: 'ip netns exec vsm-h1', 'ssh -o BatchMode=yes h2', 'srun -N1 -n1
                       -w h3'); the nodes are placed in contiguous blocks of the coupling graph,
                       each host's share in proportion to its SLOTS (at most 118 a host), one
                       spawner per host forks them; errors name FILE:LINE (exit 2). Nodes are
                       not pinned; --secure, --stagger, --spawn exec do not apply
                       (docs/multihost.md, launch_scripts/vsm_hosts.sh)
  --coordinator-host NAME  with --hosts: the host of the coordinator and of a dense run's relay
                       (default the file's first host)
  --quiet              print neither the power-sharing table nor the progress display
  -h, --help           this text
Outputs: DIR/trajectory.csv, DIR/coi.csv, DIR/summary.json, DIR/events.csv, DIR/power_sharing.txt,
DIR/logs/*.log (each one's first line names the process and its pid), DIR/pids (the processes
this script started, one "NAME PID" line each: coordinator, relay, node-ID, spawner).
Signals: the first Ctrl-C (SIGINT), SIGTERM or SIGHUP asks the coordinator to stop (cleanly,
with every output written, for an open-ended run; an abort otherwise); a second one aborts the
run; a third stops every process at once. The processes it starts do not get the terminal's
signals themselves. Settings: VSM_BUILD_DIR, VSM_DOMAIN, VSM_GRACE (seconds to let the others
finish after a failure before they are stopped; now $GRACE), VSM_DDS_HEARTBEAT_MS (the DDS
writers' heartbeat interval in ms, 20-10000, instead of Cyclone's 100 ms: 2000 makes long
runs of many nodes somewhat faster and their start-up 1-2 s slower; docs/protocol.md).
Exit status: 0 every process succeeded, 1 some process failed, 2 usage error or invalid
scenario, 128+N (130 SIGINT, 143 SIGTERM, 129 SIGHUP) when a signal ended a run that did not
succeed.
EOF
}

die_usage() {
  echo "$prog: error: $*" >&2
  echo "$prog: see --help" >&2
  exit 2
}

need_value() { [[ $# -ge 2 && -n $2 && $2 != --* ]] || die_usage "option $1 needs a value"; }

scenario="" out="" run="" quiet=0 nodes_first=0 stagger=0 secure="" hosts_file="" coordinator_host=""
coord_flags=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --out) need_value "$@"; out=$2; shift 2 ;;
    --domain) need_value "$@"; DOMAIN=$2; shift 2 ;;
    --run) need_value "$@"; run=$2; shift 2 ;;
    --build) need_value "$@"; BUILD_DIR=$2; shift 2 ;;
    --start-timeout) need_value "$@"; coord_flags+=(--start-timeout "$2"); start_timeout=$2; shift 2 ;;
    --step-timeout) need_value "$@"; coord_flags+=(--step-timeout "$2"); shift 2 ;;
    --realtime) need_value "$@"; coord_flags+=(--realtime "$2"); shift 2 ;;
    --t-end) need_value "$@"; coord_flags+=(--t-end "$2"); shift 2 ;;
    --replay) need_value "$@"; coord_flags+=(--replay "$2"); shift 2 ;;
    --nodes-first) nodes_first=1; shift ;;
    --stagger) need_value "$@"; stagger=$2; shift 2 ;;
    --pin) need_value "$@"; PIN=$2; shift 2 ;;
    --spawn) need_value "$@"; SPAWN=$2; shift 2 ;;
    --bridge) need_value "$@"; BRIDGE=$2; shift 2 ;;
    --relay-split) need_value "$@"; SPLIT=$2; shift 2 ;;
    --secure) need_value "$@"; secure=$2; shift 2 ;;
    --quiet) quiet=1; shift ;;
    --hosts) need_value "$@"; hosts_file=$2; shift 2 ;;
    --coordinator-host) need_value "$@"; coordinator_host=$2; shift 2 ;;
    --force-size) coord_flags+=(--force-size); shift ;;
    -h | --help) usage; exit 0 ;;
    -*) die_usage "unknown option $1" ;;
    *)
      [[ -z $scenario ]] || die_usage "only one SCENARIO.json may be given (got '$scenario' and '$1')"
      scenario=$1; shift ;;
  esac
done
[[ -n $scenario ]] || die_usage "missing SCENARIO.json"
if ! [[ $DOMAIN =~ ^[0-9]+$ ]] || ((DOMAIN > 229)); then die_usage "--domain must be an integer in [0, 229] (got '$DOMAIN')"; fi
[[ $stagger =~ ^[0-9]+([.][0-9]+)?$ ]] || die_usage "--stagger must be a number of seconds (got '$stagger')"
[[ ! $stagger =~ ^0+([.]0+)?$ ]] || stagger=0 # 0.0 is 0: no sleep, and the nodes are forked
[[ $GRACE =~ ^[0-9]+$ ]] || die_usage "VSM_GRACE must be a whole number of seconds (got '$GRACE')"
[[ $PIN == on || $PIN == off ]] || die_usage "--pin must be on or off (got '$PIN'; VSM_PIN sets the default)"
[[ $SPAWN == fork || $SPAWN == exec ]] || die_usage "--spawn must be fork or exec (got '$SPAWN'; VSM_SPAWN sets the default)"
[[ $BRIDGE == auto || $BRIDGE == on || $BRIDGE == off ]] || die_usage "--bridge must be auto, on or off (got '$BRIDGE'; VSM_BRIDGE sets the default)"
[[ $SPLIT == auto || $SPLIT == on || $SPLIT == off ]] || die_usage "--relay-split must be auto, on or off (got '$SPLIT'; VSM_RELAY_SPLIT sets the default)"
if [[ -n $run ]] && { ! [[ $run =~ ^[0-9a-fA-F]{1,8}$ ]] || ((16#$run == 0)); }; then
  die_usage "--run must be a non-zero hex number of at most 8 digits (got '$run')"
fi
for b in vsm-coordinator vsm-node vsm-relay vsm-ports; do
  [[ -x $BUILD_DIR/$b ]] || { echo "$prog: error: $BUILD_DIR/$b not found: build first (cmake -S . -B build && cmake --build build)" >&2; exit 2; }
done
[[ -r $scenario ]] || { echo "$prog: error: $scenario: cannot read scenario file" >&2; exit 2; }
progress=()
if ((quiet)); then coord_flags+=(--quiet); elif [[ -t 2 ]]; then progress=(--progress-fd 3); fi
# Signals (README, "Signals and run_scenario.sh"); the run across hosts (vsm_hosts.sh) takes
# the same, with its own cleanup (cleanup_fn) and its own left/coord_pid
interrupts=0 coord_pid="" coord_spawned=0 spawner_pid="" first_sig="" cleanup_fn=cleanup
# End as killed by SIG (after the cleanup), so that a calling shell or script sees the
# interruption (status 128+N) and stops too, as it would for any program a Ctrl-C ended.
# shellcheck disable=SC2317  # invoked from the traps and at the end
die_by_signal() {
  "$cleanup_fn"
  trap - EXIT INT TERM HUP
  kill -s "$1" $$
  exit $((128 + $(kill -l "$1"))) # not reached unless SIG is ignored
}
# shellcheck disable=SC2317  # invoked through the INT/TERM/HUP traps
on_signal() {
  local sig=$1 nth=""
  interrupts=$((interrupts + 1))
  [[ -n $first_sig ]] || first_sig=$sig
  ((interrupts == 2)) && nth="a second "
  if ((interrupts <= 2)) && [[ -n $coord_pid && -n ${left[$coord_pid]:-} ]]; then
    # tell the coordinator what happened, then ask it to stop (its reason quotes the note)
    echo "${nth}SIG$sig to $prog (pid $$), forwarded as SIGTERM" >"$note" 2>/dev/null || true
    if ((interrupts == 1)); then
      echo "$prog: SIG$sig: asking the coordinator of run $run to stop (a second signal aborts)" >&2
    else
      echo "$prog: ${nth}SIG$sig: asking the coordinator of run $run to abort (a third stops everything)" >&2
    fi
    if ((coord_spawned)); then # forked: its spawner signals it (SIGUSR2: SIGTERM to it alone)
      kill -USR2 "$spawner_pid" 2>/dev/null || true
    else
      kill -TERM "$coord_pid" 2>/dev/null || true
    fi
  else
    echo "$prog: SIG$sig: stopping run $run now" >&2
    die_by_signal "$sig"
  fi
}
# --hosts FILE: the run across hosts is launch_scripts/vsm_hosts.sh's (it exits)
[[ -n $hosts_file || -z $coordinator_host ]] || die_usage "--coordinator-host only goes with --hosts"
if [[ -n $hosts_file ]]; then
  # shellcheck source=launch_scripts/vsm_hosts.sh
  source "$here/vsm_hosts.sh"
  vsm_hosts_run "$hosts_file" "$coordinator_host"
fi

# CPU placement: the CPUs this script may use (its affinity, e.g. under taskset), when there
# are at least two; the layout then gives each node a slot, its block of the coupling graph
cpus=()
if [[ $PIN == on ]]; then
  allowed=""
  while read -r key val; do [[ $key != Cpus_allowed_list: ]] || allowed=$val; done </proc/self/status || true
  IFS=, read -ra ranges <<<"$allowed"
  for r in "${ranges[@]}"; do
    if [[ $r =~ ^([0-9]+)-([0-9]+)$ ]]; then
      for ((c = BASH_REMATCH[1]; c <= BASH_REMATCH[2]; c++)); do cpus+=("$c"); done
    elif [[ $r =~ ^[0-9]+$ ]]; then
      cpus+=("$r")
    fi
  done
  ((${#cpus[@]} >= 2)) || cpus=()
fi
# Validate before anything starts, every flag the processes will get included (the
# coordinator checks its own and the nodes' --start-timeout, and the DDS settings they take
# from the environment, VSM_DDS_HEARTBEAT_MS); it prints the node ids, each with
# its position, its CPU slot when placing, and its neighbours' positions (the discovery layout
# below).
layout=$("$BUILD_DIR/vsm-coordinator" --dds-layout "$scenario" --domain "$DOMAIN" ${run:+--run "$run"} \
  ${cpus[0]:+--cpus "${#cpus[@]}"} "${coord_flags[@]}") || exit 2
# read in this shell: every external command here is a fork and an exec before the run starts
# (a dense run's relay comes last: "relay POS [-] PEERS", docs/protocol.md section 3)
ids="" n_nodes=0 relay_pos="" relay_nbs=""
declare -A node_slot=() node_cpu=() node_pos=() node_nbs=()
while read -r id pos a b; do
  [[ -n $id ]] || continue
  if [[ $id == relay ]]; then
    relay_pos=$pos relay_nbs=${b:-$a}
    continue
  fi
  if ((${#cpus[@]})); then node_slot[$id]=$a node_nbs[$id]=${b:-}; else node_nbs[$id]=${a:-}; fi
  node_pos[$id]=$pos ids+="${ids:+ }$id" n_nodes=$((n_nodes + 1))
done <<<"$layout"
# --secure DIR: every process gets its identity's config; env execs the binary (same PID).
senv=()
if [[ -n $secure ]]; then
  [[ -d $secure ]] || die_usage "--secure: no directory $secure"
  secure=$(cd "$secure" && pwd)
  for name in coordinator ${relay_pos:+relay} $ids; do
    [[ $name == coordinator || $name == relay ]] || name=node-$name
    [[ -r $secure/$name/cyclonedds.xml ]] ||
      { echo "$prog: error: $secure/$name/cyclonedds.xml missing: run make_credentials.sh $secure --scenario $scenario" >&2; exit 2; }
  done
fi
identity() { if [[ -n $secure ]]; then senv=("CYCLONEDDS_URI=file://$secure/$1/cyclonedds.xml"); fi; }
drawn=0
if [[ -z $run ]]; then
  if [[ -n ${SRANDOM:-} ]]; then # bash 5.1 and later: from the kernel's random source
    printf -v run '%08x' "$SRANDOM"
  else
    run=$(od -An -N4 -tx4 /dev/urandom | tr -d ' \n')
  fi
  [[ $run != 00000000 ]] || run=1
  drawn=1 # the coordinator need not probe for it (docs/protocol.md, section 7)
fi
# block b runs on CPU (b + run id) mod C of the allowed ones: runs of fewer blocks than CPUs
# (a large machine, concurrent runs) start at different CPUs
if ((${#cpus[@]})); then
  for id in "${!node_slot[@]}"; do
    node_cpu[$id]=${cpus[$(((node_slot[$id] + 16#$run) % ${#cpus[@]}))]}
  done
fi
[[ -n $out ]] || out=out/$(basename "$scenario" .json)
# the nodes' log paths go to the spawner in TAB-separated lines (and every output's name into
# line-oriented logs): refused here, before anything starts, as vsm-coordinator refuses it
case $out in
  *$'\t'* | *$'\n'*)
    echo "$prog: error: --out must not contain a tab or a newline (got '${out//[$'\t\n']/?}')" >&2
    exit 2 ;;
esac
if ! mkdir -p "$out/logs" 2>/dev/null || ! [[ -w $out/logs ]]; then
  echo "$prog: error: cannot create the output directory $out/logs (--out $out)" >&2
  exit 2
fi
# The directory is this run's from here on (core/vsm_outlock.h): one that another run still
# writes into is refused before anything in it is touched. The lock is on this open file; the
# coordinator gets the descriptor ($VSM_OUT_LOCK_FD) and so holds it as long as it writes,
# even if this script dies; no other child keeps it (the node spawner that forks the
# coordinator closes it once it has).
if ! exec {out_fd}<>"$out/.vsm-run.lock"; then
  echo "$prog: error: cannot open $out/.vsm-run.lock (--out $out)" >&2
  exit 2
fi
if command -v flock >/dev/null; then
  if ! flock -n "$out_fd"; then
    declare -A holder=([run]="?" [program]="?" [pid]="?" [host]="?")
    while read -r k v; do [[ -z $k ]] || holder[$k]=$v; done <"$out/.vsm-run.lock" || true
    who="run ${holder[run]} (${holder[program]} pid ${holder[pid]}${holder[domain]:+, domain ${holder[domain]}}, host ${holder[host]}${holder[launcher]:+, started by run_scenario.sh pid ${holder[launcher]}})"
    echo "$prog: error: --out $out: the directory is in use by $who; its files are left alone: choose another --out or end that run" >&2
    exit 2
  fi
  printf 'run %s\nprogram %s\npid %s\nhost %s\ndomain %s\n' "$run" "$prog" "$$" "${HOSTNAME:-?}" "$DOMAIN" >"$out/.vsm-run.lock" || true
fi
note=$out/logs/run_scenario.signal
rm -f "$out/trajectory.csv" "$out/coi.csv" "$out/summary.json" "$out/events.csv" "$out/power_sharing.txt" "$out"/logs/*.log "$note" \
  "$out/pids" "$out/logs/.spawn" "$out/logs/.spawned" "$out/logs/.coordinator.args"
# an earlier run's node statuses: its PIDs may be this run's nodes' (and were read as theirs)
rm -rf "$out/logs/.status"
# Each child in its own session: the terminal's and the process group's signals reach only this
# script. Without job control a background child is never a group leader, so setsid does not
# fork and $! is the program's PID.
detach=()
if command -v setsid >/dev/null && [[ $- != *m* ]]; then detach=(setsid); fi

# Discovery layout (docs/protocol.md, section 9): with the shipped configuration every process
# gets a fixed participant index in a block of free indices at the top of the domain's range
# (tools started by hand take the lowest free ones), and discovers only the processes it talks
# to: a node its coordinator and neighbours, the coordinator every node. That is O(N k)
# discovery pairs instead of O(N^2), which is what lets 100+ nodes start on two cores.
# A user's own CYCLONEDDS_URI (or --secure) keeps Cyclone's own discovery.
base=""
n_procs=$((n_nodes + 1)) # the coordinator and the nodes, and the relay if the run has one
# a bridged run (--bridge): the relay carries the handshake and the clock, so only it
# discovers the nodes; a run whose exchange is direct gets a relay that only bridges
bridge=0 bridge_relay=0 half_ids="" half_peers=""
if [[ -z ${CYCLONEDDS_URI:-} && -z $secure ]] &&
  [[ $BRIDGE == on || ($BRIDGE == auto && n_nodes -ge BRIDGE_MIN_NODES) ]]; then
  bridge=1
  if [[ -z $relay_pos ]]; then
    bridge_relay=1 relay_pos=$((n_nodes + 1)) relay_nbs=""
    for ((p = 1; p <= n_nodes; p++)); do relay_nbs+="${relay_nbs:+,}$p"; done
  fi
fi
[[ -z $relay_pos ]] || n_procs=$((n_procs + 1))
# launchers on one domain choose their blocks one at a time, each holding the lock until its
# processes have bound their ports (a process whose index is taken anyway falls back to a free
# one and full discovery: slower, same result). Children never inherit the lock's descriptor.
exec {lock_fd}>>"${TMPDIR:-/tmp}/vsmsync-domain-$DOMAIN.lock" || exec {lock_fd}>/dev/null
if [[ -z ${CYCLONEDDS_URI:-} && -z $secure ]]; then
  if command -v flock >/dev/null && ! flock -w 60 "$lock_fd"; then
    echo "$prog: warning: another launcher held the domain $DOMAIN lock for 60 s; going on" >&2
  fi
  # the highest block of free indices (vsm-ports: the port mapping and the kernel's table)
  base=$("$BUILD_DIR/vsm-ports" --domain "$DOMAIN" --free "$n_procs") || base=""
  if [[ -z $base ]] && ((bridge_relay)); then
    # no room for a relay that would only bridge (at 118 nodes it takes the last index, and a
    # tool may hold one): the run goes unbridged rather than without its layout
    bridge=0 bridge_relay=0 relay_pos="" relay_nbs="" n_procs=$((n_procs - 1))
    base=$("$BUILD_DIR/vsm-ports" --domain "$DOMAIN" --free "$n_procs") || base=""
    [[ -z $base ]] || echo "$prog: warning: no block of $((n_procs + 1)) free participant indices on domain $DOMAIN for a bridged run (a tool or another run holds one): not bridged" >&2
  fi
  [[ -n $base ]] || echo "$prog: warning: no block of $n_procs free participant indices on domain $DOMAIN; every process discovers every other one (slower start)" >&2
fi
[[ -n $base ]] || bridge=0 # no layout: everybody discovers everybody, and a bridge would double it
declare -A dds_index=() dds_peers=()
if [[ -n $base ]]; then
  for id in $ids; do
    peers=$base nbs=${node_nbs[$id]}
    ((!bridge)) || peers=$((base + relay_pos)) # the relay and its neighbours, not the coordinator
    for p in ${nbs//,/ }; do peers+=",$((base + p))"; done
    dds_index[$id]=$((base + ${node_pos[$id]})) dds_peers[$id]=$peers
  done
  # the coordinator sends discovery to every index: its nodes, and tools (vsm-monitor,
  # vsm-inject) whenever they started; nodes answer it, tools answer it. Bridged, to every
  # index below the run's block (where tools are: they take the lowest free ones) and to the
  # relay, never to a node
  dds_index[coordinator]=$base dds_peers[coordinator]='*'
  if ((bridge)); then
    peers=$((base + relay_pos))
    for ((p = 0; p < base; p++)); do peers+=",$p"; done
    dds_peers[coordinator]=$peers
  fi
  if [[ -n $relay_pos ]]; then
    peers=$base
    for p in ${relay_nbs//,/ }; do peers+=",$((base + p))"; done
    dds_index[relay]=$((base + relay_pos)) dds_peers[relay]=$peers
  fi
  # the relay in two processes (--relay-split): the nodes of the second half of the positions
  # are its second half's, which has no index and reaches out to them; their only peer is
  # themselves (Cyclone gives a participant without peers every index of the host)
  if ((bridge && !bridge_relay)) && [[ -n $relay_pos ]] &&
    [[ $SPLIT == on || ($SPLIT == auto && n_nodes -ge SPLIT_MIN_NODES) ]] && ((n_nodes >= 2)); then
    half_ids="" half_peers="" peers=$base
    for id in $ids; do
      if ((${node_pos[$id]} > n_nodes / 2)); then
        half_ids+="${half_ids:+,}$id" half_peers+="${half_peers:+,}${dds_index[$id]}" dds_peers[$id]=${dds_index[$id]}
      else
        peers+=",${dds_index[$id]}"
      fi
    done
    dds_peers[relay]=$peers
  elif [[ $SPLIT == on ]]; then
    echo "$prog: warning: --relay-split on: this run's relay is not split (only a bridged run whose exchange goes through the relay is)" >&2
  fi
fi
# layout_env ID: lenv=(the environment of one process: its discovery layout), set in this
# shell (a $(...) per process is a fork each, 119 of them in a large run)
lenv=()
layout_env() {
  lenv=()
  if [[ -n $base ]]; then
    lenv=("VSM_DDS_INDEX=${dds_index[$1]}" "VSM_DDS_PEERS=${dds_peers[$1]}")
    ((!bridge)) || [[ $1 != coordinator ]] || lenv+=("VSM_DDS_BRIDGE=1")
    [[ -z $half_ids || $1 != relay ]] || lenv+=("VSM_RELAY_HALF_IDS=$half_ids" "VSM_RELAY_HALF_PEERS=$half_peers")
  fi
}

pids=() names=()
declare -A left # started and not yet reaped: the only PIDs that are certainly still ours
declare -A forked=() # nodes forked by the spawner (--spawn fork): their PIDs are its to signal
# shellcheck disable=SC2317  # invoked through the EXIT trap
cleanup() {
  local p ours=()
  # forked nodes are stopped by their spawner (it forwards TERM, then KILLs); once it has
  # reaped one, that PID may be anybody's
  for p in "${!left[@]}"; do [[ -n ${forked[$p]:-} ]] || ours+=("$p"); done
  vsm_stop_pids 3 "${ours[@]}"
  wait 2>/dev/null || true
}
trap cleanup EXIT
trap 'on_signal INT' INT
trap 'on_signal TERM' TERM
trap 'on_signal HUP' HUP

pause() { [[ $stagger == 0 ]] || sleep "$stagger" || true; } # --stagger between starts

# with --spawn fork the spawner forks the coordinator too (its memory: nodes/vsm_spawn.h)
[[ $SPAWN != fork || $stagger != 0 ]] || coord_spawned=1
# the coordinator's arguments, whoever starts it
coord_args=("$scenario" --out "$out" --run "$run" --domain "$DOMAIN" --signal-note "$note"
  "${coord_flags[@]}" "${progress[@]}")
start_coordinator() {
  ((!coord_spawned)) || return 0
  identity coordinator
  layout_env coordinator
  "${detach[@]}" env "${lenv[@]}" "${senv[@]}" VSM_RUN_DRAWN=$drawn VSM_LAUNCHER_PID=$$ \
    VSM_OUT_LOCK_FD="$out_fd" "$BUILD_DIR/vsm-coordinator" "${coord_args[@]}" \
    3>&2 >"$out/power_sharing.txt" 2>"$out/logs/coordinator.log" {lock_fd}>&- &
  coord_pid=$!
  pids+=("$coord_pid") names+=(coordinator)
  left[$coord_pid]=$((${#pids[@]} - 1))
}
# the relay of a dense run (vsm-relay): started after the coordinator, supervised like it (with
# --spawn fork the spawner forks it beside the nodes instead: its memory, nodes/vsm_spawn.h)
relay_spawned=0
[[ -z $relay_pos || $SPAWN != fork || $stagger != 0 ]] || relay_spawned=1 # see start_nodes
start_relay() {
  [[ -n $relay_pos ]] && ((!relay_spawned)) || return 0
  identity relay
  layout_env relay
  "${detach[@]}" env "${lenv[@]}" "${senv[@]}" "$BUILD_DIR/vsm-relay" --run "$run" --domain "$DOMAIN" \
    ${start_timeout:+--start-timeout "$start_timeout"} >"$out/logs/relay.log" 2>&1 {lock_fd}>&- {out_fd}>&- &
  pids+=($!) names+=(relay)
  left[$!]=$((${#pids[@]} - 1))
}
# --spawn fork: one `vsm-node --spawn` forks every node, the relay of a dense run and the
# coordinator (nodes/vsm_spawn.h); its "ID PID" lines give their PIDs, and each one's exit
# status appears as logs/.status/PID
spawn_nodes() {
  local id spec=$out/logs/.spawn status_dir=$out/logs/.status line e nid npid spawned=() n_spawn=$n_nodes
  local order="$ids${relay_pos:+ relay}" cmd
  mkdir -p "$status_dir"
  [[ -z $relay_pos ]] || n_spawn=$((n_spawn + 1))
  if ((coord_spawned)); then
    printf '%s\0' "${coord_args[@]}" >"$out/logs/.coordinator.args"
    if ((nodes_first)); then order+=" coordinator"; else order="coordinator $order"; fi
    n_spawn=$((n_spawn + 1))
  fi
  for id in $order; do
    if [[ $id == coordinator ]]; then # it alone keeps the output lock and the progress descriptor
      identity coordinator
      layout_env coordinator
      line="coordinator"$'\t-\t'"$out/logs/coordinator.log"$'\t>'"$out/power_sharing.txt"
      line+=$'\t@'"$out/logs/.coordinator.args"$'\t&'"$out_fd"$'\t&3'
      lenv+=("VSM_RUN_DRAWN=$drawn" "VSM_OUT_LOCK_FD=$out_fd")
    elif [[ $id == relay ]]; then
      identity relay
      layout_env relay
      line="relay"$'\t-\t'"$out/logs/relay.log"
    else
      identity "node-$id"
      layout_env "$id"
      line="$id"$'\t'"${node_cpu[$id]:--}"$'\t'"$out/logs/node-$id.log"
    fi
    for e in "${lenv[@]}" "${senv[@]}"; do line+=$'\t'"$e"; done
    printf '%s\n' "$line"
  done >"$spec"
  cmd=("${detach[@]}" env VSM_LAUNCHER_PID=$$ "$BUILD_DIR/vsm-node" --spawn "$spec" "$status_dir" --run "$run"
    --domain "$DOMAIN" ${start_timeout:+--start-timeout "$start_timeout"})
  if ((coord_spawned)); then # the output lock and, as descriptor 3, our stderr for its progress
    "${cmd[@]}" 3>&2 >"$out/logs/.spawned" 2>"$out/logs/spawner.log" {lock_fd}>&- &
  else
    "${cmd[@]}" >"$out/logs/.spawned" 2>"$out/logs/spawner.log" {lock_fd}>&- {out_fd}>&- &
  fi
  local sp=$! t_end=$((SECONDS + 10 + n_nodes / 10))
  spawner_pid=$sp
  left[$sp]=-1 # stopped by the EXIT trap from now on; its place in pids comes after its nodes
  while :; do
    [[ ! -f $out/logs/.spawned ]] || mapfile -t spawned <"$out/logs/.spawned"
    ((${#spawned[@]} < n_spawn)) || break
    if ! kill -0 "$sp" 2>/dev/null || ((SECONDS >= t_end)); then
      echo "$prog: error: the node spawner (pid $sp) started ${#spawned[@]} of $n_spawn processes; see $out/logs/spawner.log" >&2
      break
    fi
    vsm_nap 0.01
  done
  for line in "${spawned[@]}"; do
    nid=${line%% *} npid=${line#* }
    [[ $nid == relay || $nid == coordinator ]] || nid=node-$nid
    [[ $nid != coordinator ]] || coord_pid=$npid
    pids+=("$npid") names+=("$nid")
    left[$npid]=$((${#pids[@]} - 1))
    forked[$npid]=1
  done
  pids+=("$sp") names+=(spawner)
  left[$sp]=$((${#pids[@]} - 1))
}
start_nodes() {
  local id first=1
  if [[ $SPAWN == fork && $stagger == 0 ]]; then
    spawn_nodes
    return
  fi
  for id in $ids; do
    ((first)) || pause
    first=0
    identity "node-$id"
    layout_env "$id"
    "${detach[@]}" env "${lenv[@]}" "${senv[@]}" "$BUILD_DIR/vsm-node" --id "$id" --run "$run" --domain "$DOMAIN" \
      ${node_cpu[$id]:+--cpu "${node_cpu[$id]}"} ${start_timeout:+--start-timeout "$start_timeout"} >"$out/logs/node-$id.log" 2>&1 {lock_fd}>&- {out_fd}>&- &
    pids+=($!) names+=("node-$id")
    left[$!]=$((${#pids[@]} - 1))
  done
}
# start-up (launch to clock start) is measured from here: summary.json's startup_seconds
VSM_LAUNCH_TIME=${EPOCHREALTIME:-$(date +%s.%N)}
VSM_LAUNCH_TIME=${VSM_LAUNCH_TIME/[!0-9]/.} # EPOCHREALTIME has the locale's decimal point
export VSM_LAUNCH_TIME
if ((nodes_first)); then
  start_nodes; pause; start_relay; pause; start_coordinator
else
  start_coordinator; pause; start_relay; pause; start_nodes
fi
# "NAME PID" per process, in start order: coordinator, relay, node-ID..., spawner
for ((k = 0; k < ${#pids[@]}; k++)); do printf '%s %s\n' "${names[k]}" "${pids[k]}"; done >"$out/pids"
# hand the domain lock on once our block is bound (or after a while: a failed start is
# reported below, and a later launcher then just sees what is bound)
if [[ -n $base ]]; then
  want=$n_procs t_lock=$((SECONDS + 10 + n_nodes / 10))
  while ((SECONDS < t_lock)); do
    got=$("$BUILD_DIR/vsm-ports" --domain "$DOMAIN" --bound "$base" "$n_procs") ||
      got=0 # a Ctrl-C kills it too: the trap, not set -e, decides
    ((got < want)) || break
    dead=0 # a process that already exited will never bind: stop waiting
    for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null || dead=1; done
    ((dead == 0)) || break
    vsm_nap 0.05
  done
fi
flock -u "$lock_fd" 2>/dev/null || true
exec {lock_fd}>&-

# Supervise: collect every exit status; after the first failure give the others GRACE seconds
# to notice (the protocol makes them exit on their own), then the EXIT trap stops them. A poll
# with kill -0, then `wait PID` for the status of a known child (bash keeps it), is robust where
# `wait -n` can miss a child that was already reaped. The pause is vsm_nap's timed read, not a
# `sleep` (a fork and an exec 20 times a second: 6 % of both cores in a 54-node run). No CHLD
# trap: one with a `read -t` wait crashed bash 5.2 once in some 30 runs.
# A failed process's last log lines; the nodes and the relay that failed are said after the
# loop: each one's lines when at most three failed, else one line per exit status with the node
# ids as ranges (the cause is the coordinator's reason, said once; each process's detail stays
# in its log).
say_failed() {
  local log=$out/logs/$1.log
  echo "$prog: error: $1 (pid $2) exited with status $3; last lines of $log:" >&2
  tail -n 3 "$log" | sed 's/^/  /' >&2
}
say_failed_nodes() {
  local k rc id list first prev n
  if ((${#node_fail_detail[@]} <= 3 * 3)); then
    for ((k = 0; k < ${#node_fail_detail[@]}; k += 3)); do
      say_failed "${node_fail_detail[k]}" "${node_fail_detail[k + 1]}" "${node_fail_detail[k + 2]}"
    done
    return 0
  fi
  for rc in "${!node_fail[@]}"; do
    list="" first="" prev="" n=0
    [[ ${node_fail[$rc]} != *relay* ]] || list=relay n=1
    for id in $(tr ' ' '\n' <<<"${node_fail[$rc]// relay/}" | sort -n) ""; do
      if [[ -n $id && -n $prev ]] && ((id == prev + 1)); then prev=$id n=$((n + 1)); continue; fi
      if [[ -n $first ]]; then
        list+="${list:+, }node-$first"
        [[ $prev == "$first" ]] || list+="..node-$prev"
      fi
      [[ -n $id ]] && first=$id prev=$id n=$((n + 1))
    done
    echo "$prog: error: $list ($n processes) exited with status $rc: see $out/logs/" >&2
  done
}
declare -A node_fail=()
node_fail_detail=()
status=0 fail_deadline=""
while ((${#left[@]})); do
  for p in "${!left[@]}"; do
    if [[ -n ${forked[$p]:-} && -f $out/logs/.status/$p ]]; then
      : # reaped by its spawner (its PID may be reused from now on)
    else
      kill -0 "$p" 2>/dev/null && continue
    fi
    rc=0
    if [[ -n ${forked[$p]:-} ]]; then # a forked node: its spawner writes the status once reaped
      for ((w = 0; w < 100; w++)); do [[ -f $out/logs/.status/$p ]] && break; vsm_nap 0.02; done
      read -r rc 2>/dev/null <"$out/logs/.status/$p" || rc=1 # no status: its spawner died first
    else
      wait "$p" 2>/dev/null || rc=$?
    fi
    name=${names[${left[$p]}]}
    unset "left[$p]"
    if ((rc != 0)); then
      if [[ $name == node-* || $name == relay ]]; then # said after the loop, together: one
        node_fail[$rc]+=" ${name#node-}" # node's failure is usually the others' and the coordinator's
        node_fail_detail+=("$name" "$p" "$rc")
      else
        say_failed "$name" "$p" "$rc"
      fi
      if ((status == 0)); then
        status=1
        fail_deadline=$((SECONDS + GRACE))
      fi
      if [[ $p == "$coord_pid" ]] && ((rc == 2)); then
        status=2 fail_deadline=$SECONDS # refused (e.g. its run id is in use): nothing to wait for
      fi
    fi
  done
  ((${#left[@]})) || break
  if [[ -n $fail_deadline ]] && ((SECONDS >= fail_deadline)); then
    ((status == 2)) || echo "$prog: error: processes still running ${GRACE}s after a failure; stopping them" >&2
    break
  fi
  vsm_nap 0.05 # a Ctrl-C ends this pause too; the trap, not set -e, decides
done
((${#left[@]} == 0 || status != 0)) || status=1
((${#node_fail_detail[@]} == 0)) || say_failed_nodes

if ((status == 0)); then
  ((quiet)) || cat "$out/power_sharing.txt"
  echo "$prog: run $run ok: outputs in $out" >&2
else
  echo "$prog: run $run failed: see $out/logs/" >&2
  [[ -z $first_sig ]] || ((status != 1)) || die_by_signal "$first_sig"
fi
exit "$status"
