#!/usr/bin/env bash
# Across "machines" with one command: three network namespaces (hosts) joined by a bridge in a
# fourth, and run_scenario.sh --hosts FILE (issue 22). A 150-node ring (50 nodes a host, more
# than one host's 118) starts 5 times of 5 (its start-up printed; bench/multihost.sh measures
# the 10 s target) and equals vsm-reference at tolerance 0,
# the traffic crossing the bridge; all processes of one host killed mid-run abort the run,
# which names that host and its nodes, and nothing is left on any host; bad hosts files
# (a wrong field count, a duplicate name, too few slots) exit 2 naming FILE:LINE with nothing
# started.
#
# DDS traffic never leaves this machine: launch_scripts/netns_hosts.sh creates both ends of
# every veth pair inside the test's own namespaces (named with this PID, on a 10.231.x subnet
# no namespace here uses), addresses exist only there and no namespace has a default route.
# The test checks that, that the root namespace never got any of our interfaces, addresses or
# routes, and that every namespace is gone afterwards (removed on any exit by the trap).
# Exit status 77 (skip) if network namespaces, veth pairs or bridges cannot be created here.
# shellcheck source-path=SCRIPTDIR source=lib.sh disable=SC1091
source "$(dirname "$0")/lib.sh"
NH=$SRC/launch_scripts/netns_hosts.sh
RS=$SRC/launch_scripts/run_scenario.sh
P=vsm-mhx-$$
HOSTS=3
RUNS=5
# The sanitized pass (VSM_TIMEOUT_SCALE=3) runs it 5 times too: the processes' DDS lease is
# scaled with VSM_TIMEOUT_SCALE (transport/vsm_bus.h), so 151 ASan processes on two cores that
# starve one another for a second or two are slow, not lost (with the lease fixed at 1.5 s
# they were, once in CI: a waiting node declared lost, a node's first State never delivered)
# start-up (launch to clock start) is printed, not asserted: a wall time depends on the
# machine's load (a CI run beside another test took 11.6 s once); issue 22's target of 10 s is
# measured by bench/multihost.sh

# Stop what we started (by PID), then remove our namespaces, then lib.sh's cleanup.
# shellcheck disable=SC2317  # invoked through the EXIT trap
mh_cleanup() {
  stop_pids "${BG_PIDS[@]}"
  wait 2>/dev/null || true
  BG_PIDS=()
  "$NH" down --prefix "$P" >/dev/null 2>&1 || true
  ip netns delete "$P-probe" 2>/dev/null || true
  _cleanup
}
trap mh_cleanup EXIT

skip() {
  echo "skipped: $*"
  exit 77
}
# The interfaces of the namespace this test runs in ("root"), one per line.
root_links() { ip -o link show | awk -F': ' '{ sub(/@.*/, "", $2); print $2 }' | sort; }
# Every IPv4 address of every namespace and of the root one.
all_addrs() {
  ip -4 -o addr show 2>/dev/null
  local n
  for n in $(ip netns list 2>/dev/null | awk '{print $1}'); do ip -n "$n" -4 -o addr show 2>/dev/null || true; done
}
# The processes running on our hosts (their namespaces), one PID per line.
on_hosts() {
  local h
  for ((h = 1; h <= HOSTS; h++)); do ip netns pids "$P-h$h" 2>/dev/null || true; done
}

# --- can we do this here at all? -----------------------------------------------------------
command -v ip >/dev/null || skip "the ip command (iproute2) is not installed"
((EUID == 0)) || skip "creating network namespaces needs root (running as uid $EUID)"
if ! err=$(ip netns add "$P-probe" 2>&1); then skip "cannot create a network namespace here: $err"; fi
if ! err=$(ip -n "$P-probe" link add vsmprobe0 type veth peer name vsmprobe1 2>&1); then
  skip "cannot create a veth pair inside a network namespace: $err"
fi
if ! err=$(ip -n "$P-probe" link add vsmprobebr type bridge 2>&1); then
  skip "cannot create a bridge inside a network namespace: $err"
fi
ip netns delete "$P-probe"

# a /24 nobody here uses (netns_hosts.sh's default is 10.231.77)
SUBNET=""
used=$(all_addrs)
for c in $(seq 181 199); do
  if ! grep -qF " 10.231.$c." <<<"$used"; then SUBNET=10.231.$c; break; fi
done
[[ -n $SUBNET ]] || skip "every subnet 10.231.181..199 is in use here"
root_before=$(root_links)

# --- the hosts ------------------------------------------------------------------------------
check "3 hosts + a bridge namespace come up on $SUBNET.0/24" "$NH" up --prefix "$P" --hosts "$HOSTS" --subnet "$SUBNET"
have=$("$NH" list --prefix "$P" | sort | tr '\n' ' ')
check "namespaces $P-br, -h1..-h3 exist (got: $have)" test "$have" = "$P-br $P-h1 $P-h2 $P-h3 "
for ((h = 1; h <= HOSTS; h++)); do
  ns=$P-h$h
  links=$(ip -n "$ns" -o link show | awk -F': ' '{ sub(/@.*/, "", $2); printf "%s ", $2 }')
  check "host $h has only lo and veth-h$h (got: $links)" test "$links" = "lo veth-h$h "
  addrs=$(ip -n "$ns" -4 -o addr show | awk '{ printf "%s ", $4 }')
  check "host $h has only 127.0.0.1/8 and $SUBNET.$h/24 (got: $addrs)" test "$addrs" = "127.0.0.1/8 $SUBNET.$h/24 "
  routes=$(ip -n "$ns" -4 route show table all | grep -v -e '^local ' -e '^broadcast ' || true)
  check "host $h routes only $SUBNET.0/24, no default route (got: $routes)" \
    test "$(awk '{ print $1, $2, $3 }' <<<"$routes")" = "$SUBNET.0/24 dev veth-h$h"
done

HF=$TMP/hosts.txt
{
  echo "# three namespace hosts: NAME ADDRESS SLOTS EXEC..."
  for ((h = 1; h <= HOSTS; h++)); do
    echo "h$h $SUBNET.$h 50 ip netns exec $P-h$h"
    echo
  done
} >"$HF"
# --- the 150-node ring, 5 times ------------------------------------------------------------
SCN=$TMP/ring150.json
"$SRC/scenarios/make_network.sh" --topology ring --nodes 150 --steps 200 --out "$SCN"
"$BIN/vsm-reference" "$SCN" --out "$TMP/ref" --quiet
rx0=() tx0=()
for ((h = 1; h <= HOSTS; h++)); do
  rx0[h]=$(ip netns exec "$P-br" cat "/sys/class/net/p-h$h/statistics/rx_packets")
  tx0[h]=$(ip netns exec "$P-br" cat "/sys/class/net/p-h$h/statistics/tx_packets")
done
sus=""
for ((r = 1; r <= RUNS; r++)); do
  d=$TMP/run$r rc=0
  "$RS" "$SCN" --hosts "$HF" --out "$d" --quiet >"$TMP/run$r.log" 2>&1 || rc=$?
  check "ring150 run $r: run_scenario.sh --hosts exits 0 (got $rc: $(tail -n 3 "$TMP/run$r.log" | tr '\n' ' '))" test "$rc" = 0
  su=$(jget "$d/summary.json" startup_seconds 2>/dev/null || echo none)
  sus+=" $su"
  check "ring150 run $r: the clock started (launch to clock start: $su s)" test "$su" != none
  check "ring150 run $r: equals vsm-reference at tolerance 0" \
    "$BIN/vsm-compare" "$d/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0
  check "ring150 run $r: no process left (pids file)" none_alive "$d/pids"
  left=$(on_hosts | tr '\n' ' ')
  check "ring150 run $r: nothing left on any host (got: '$left')" test -z "$left"
done
echo "ring150 start-up over $RUNS runs (s):$sus"
d=$TMP/run1
# the placement: 50 nodes a host, each host one arc of the ring, the coordinator on h1
for ((h = 1; h <= HOSTS; h++)); do
  procs=$(awk -v h="h$h" '$1 == h { print NF - 2 }' "$d/logs/run_scenario.hosts")
  want=$((h == 1 ? 51 : 50))
  check "host h$h ran $want processes (got $procs)" test "$procs" = "$want"
done
# shellcheck disable=SC2016  # awk's fields
check "the coordinator ran on h1" awk '$1 == "h1" && $3 == "coordinator" { f = 1 } END { exit !f }' "$d/logs/run_scenario.hosts"
arcs=$(awk 'NR > 1 { for (i = 3; i <= NF; i++) if ($i != "coordinator") host[$i] = $1 }
  END { c = 0; for (i = 1; i <= 150; i++) { j = i % 150 + 1; if (host[i] != host[j]) c++ }; print c }' "$d/logs/run_scenario.hosts")
check "each host holds one arc: 3 ring edges cross hosts (got $arcs)" test "$arcs" = 3
# each process's configuration: its host's interface, its peers by address and index
n_cfg=$(grep -c 'VSM_DDS_ADDRESS=' "$d/logs/.spawn-h2")
check "h2's 50 nodes get VSM_DDS_ADDRESS=$SUBNET.2 (got $n_cfg lines)" test "$(grep -c "VSM_DDS_ADDRESS=$SUBNET.2	" "$d/logs/.spawn-h2")" = 50
check "h2's nodes name the coordinator by h1's address ($SUBNET.1:INDEX)" \
  test "$(grep -cE "VSM_DDS_PEERS=$SUBNET\.1:[0-9]+" "$d/logs/.spawn-h2")" = 50
# the traffic went over the virtual wire: every bridge port carried packets both ways
for ((h = 1; h <= HOSTS; h++)); do
  rx=$(($(ip netns exec "$P-br" cat "/sys/class/net/p-h$h/statistics/rx_packets") - rx0[h]))
  tx=$(($(ip netns exec "$P-br" cat "/sys/class/net/p-h$h/statistics/tx_packets") - tx0[h]))
  check "host $h sent and received over the bridge (rx $rx, tx $tx packets)" test "$rx" -gt 1000 -a "$tx" -gt 1000
done

# --- all processes of one host killed mid-run -------------------------------------------------
d=$TMP/kill rc=0
"$RS" "$SCN" --hosts "$HF" --out "$d" --quiet --t-end 60 >"$TMP/kill.log" 2>&1 &
launcher=$!
BG_PIDS+=("$launcher")
check "kill run: the clock starts" wait_clock "$d" 60
check "kill run: mid-run (rows past t = 0.05 s)" wait_rows "$d" 30 0.05
victims=$(ip netns pids "$P-h2" | tr '\n' ' ')
check "kill run: h2 runs 51 processes (its spawner and 50 nodes; got $(wc -w <<<"$victims"))" test "$(wc -w <<<"$victims")" = 51
# only the processes in our own namespace h2, all of which our launcher started. The spawner
# first: a node killed before it would be reaped by it and get a status (PIDs wrap, so the
# list's order is not the start order); once its SIGKILL is sent it runs no more code
spawner=""
for v in $victims; do
  pp=$(awk '/^PPid:/ { print $2 }' "/proc/$v/status" 2>/dev/null || true)
  [[ " $victims " == *" $pp "* ]] || spawner=$v # its parent is outside h2 (ip netns exec)
done
check "kill run: h2's spawner found (pid ${spawner:-none})" test -n "$spawner"
[[ -z $spawner ]] || kill -KILL "$spawner" 2>/dev/null || true
# shellcheck disable=SC2086
kill -KILL $victims 2>/dev/null || true
t0=$SECONDS
wait "$launcher" || rc=$?
BG_PIDS=()
check "kill run: the launcher exits 1 (got $rc) within 30 s (took $((SECONDS - t0)) s)" test "$rc" = 1 -a $((SECONDS - t0)) -le 30
h2nodes=$(awk '$1 == "h2" { for (i = 3; i <= NF; i++) print $i }' "$d/logs/run_scenario.hosts" | sort -n)
range="node-$(head -1 <<<"$h2nodes")..node-$(tail -1 <<<"$h2nodes")"
check "kill run: the error names host h2 and its nodes ($range)" \
  grep -qE "host h2 \($SUBNET\.2\) lost: .*killed by SIGKILL; 50 of its processes ended without a status: $range" "$TMP/kill.log"
check "kill run: the coordinator aborted (summary status aborted)" test "$(jget "$d/summary.json" status 2>/dev/null)" = aborted
check "kill run: no process left (pids file)" none_alive "$d/pids"
left=$(on_hosts | tr '\n' ' ')
check "kill run: nothing left on any host (got: '$left')" test -z "$left"

# --- SIGTERM to the launcher: forwarded to the coordinator, which stops the run (as on one host)
d=$TMP/term rc=0
"$RS" "$SCN" --hosts "$HF" --out "$d" --quiet --t-end inf >"$TMP/term.log" 2>&1 &
launcher=$!
BG_PIDS+=("$launcher")
check "term run: mid-run (rows past t = 0.05 s)" wait_rows "$d" 60 0.05
kill -TERM "$launcher" 2>/dev/null || true
wait "$launcher" || rc=$?
BG_PIDS=()
check "term run: SIGTERM to the launcher, open-ended: exit 0 (got $rc)" test "$rc" = 0
check "term run: the launcher says so" grep -q "SIGTERM: asking the coordinator of run" "$TMP/term.log"
check "term run: the reason names the signal" contains "$(jget "$d/summary.json" reason 2>/dev/null)" "SIGTERM to run_scenario.sh (pid $launcher)"
check "term run: no process left (pids file)" none_alive "$d/pids"
left=$(on_hosts | tr '\n' ' ')
check "term run: nothing left on any host (got: '$left')" test -z "$left"

# --- bad hosts files: exit 2 naming FILE:LINE, nothing started ---------------------------------
bad() { # bad NAME WANT_LINE PATTERN: the file $TMP/NAME.txt is refused
  local f=$TMP/$1.txt rc=0 msg
  msg=$("$RS" "$SCN" --hosts "$f" --out "$TMP/out-$1" --quiet 2>&1) || rc=$?
  # shellcheck disable=SC2016  # the inner shell's arguments
  check "$1: exit 2 naming $f:$2 (got $rc: $msg)" bash -c '[[ $1 == 2 ]] && grep -qE -- "$2" <<<"$3"' _ "$rc" "$f:$2: $3" "$msg"
  check "$1: nothing started (no output directory)" test ! -e "$TMP/out-$1"
}
printf 'h1 %s.1 50 ip netns exec %s-h1\nh2 %s.2 50\nh3 %s.3 50 ip netns exec %s-h3\n' "$SUBNET" "$P" "$SUBNET" "$SUBNET" "$P" >"$TMP/fields.txt"
bad fields 2 "want NAME ADDRESS SLOTS EXEC.*got 3"
printf '# hosts\nh1 %s.1 50 ip netns exec %s-h1\n\nh2 %s.2 50 ip netns exec %s-h2\nh1 %s.3 50 ip netns exec %s-h3\n' "$SUBNET" "$P" "$SUBNET" "$P" "$SUBNET" "$P" >"$TMP/duplicate.txt"
bad duplicate 5 "duplicate host name 'h1' \(already on line 2\)"
printf 'h1 %s.1 50 ip netns exec %s-h1\nh2 %s.2 50 ip netns exec %s-h2\nh3 %s.3 40 ip netns exec %s-h3 # small\n' "$SUBNET" "$P" "$SUBNET" "$P" "$SUBNET" "$P" >"$TMP/slots.txt"
bad slots 3 "too few slots: the 3 hosts hold 140 nodes \(h1 50 \+ h2 50 \+ h3 40\), the scenario .* has 150"
left=$(on_hosts | tr '\n' ' ')
check "bad files: nothing ran on any host (got: '$left')" test -z "$left"

# --- teardown -------------------------------------------------------------------------------
check "the namespaces are removed" "$NH" down --prefix "$P"
left_ns=$(ip netns list | awk -v p="$P-" 'index($1, p) == 1 { printf "%s ", $1 }')
check "ip netns list shows none of them (got: '$left_ns')" test -z "$left_ns"
# The root namespace never had any of our interfaces, addresses or routes. (Other software
# may add interfaces there meanwhile, e.g. a container runtime, so only ours are looked for.)
new_links=$(comm -13 <(echo "$root_before") <(root_links) | tr '\n' ' ')
ours_in_root=$(grep -oE '(^| )(veth-h[0-9]+|p-h[0-9]+|vsmprobe[a-z0-9]*)( |$)' <<<" $new_links " || true)
check "no interface of ours appeared in the root namespace (new there: '$new_links')" test -z "$ours_in_root"
check "no $SUBNET.x address or route in the root namespace" \
  bash -c "! { ip -4 -o addr show; ip -4 route show table all; ip -4 neigh show; } | grep -qF '$SUBNET.'"
finish
