#!/usr/bin/env bash
# Across "machines": three network namespaces (hosts 10.231.77.1..3) joined by a bridge in a
# fourth, the coordinator and node 1 on host 1, nodes 2 and 3 on hosts 2 and 3, each process
# with its own host's Cyclone config (its interface, unicast peers, no multicast). The run
# must succeed and give exactly the single-process reference trajectory.
#
# DDS traffic never leaves this machine: launch_scripts/netns_hosts.sh creates both ends of
# every veth pair inside the test's own namespaces (named with this PID), addresses exist only
# there and no namespace has a default route. The test checks that, that every process really
# ran in its host's namespace, that the traffic crossed the bridge, that the root namespace
# never got any of our interfaces, addresses or routes, and that every namespace is gone
# afterwards.
# Exit status 77 (skip) if network namespaces, veth pairs or bridges cannot be created here.
# shellcheck source-path=SCRIPTDIR source=lib.sh disable=SC1091
source "$(dirname "$0")/lib.sh"
NH=$SRC/launch_scripts/netns_hosts.sh
SCN=$SRC/tests/data/scenarios/short_pi.json
P=vsm-mh-$$
SUBNET=10.231.77
HOSTS=3
DEADLINE=45 # seconds for the whole distributed run
RUN=$(printf '%x' $((0x10000000 + ($$ & 0xfffffff))))

pids=() names=() hostof=()
timer=""
# Stop what we started (by PID, only those not yet reaped), then remove our namespaces, then
# the usual cleanup of lib.sh.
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

root_before=$(root_links)

# --- the hosts ------------------------------------------------------------------------------
check "3 hosts + a bridge namespace come up" "$NH" up --prefix "$P" --hosts "$HOSTS"
have=$("$NH" list --prefix "$P" | sort | tr '\n' ' ')
check "namespaces $P-br, -h1..-h3 exist (got: $have)" test "$have" = "$P-br $P-h1 $P-h2 $P-h3 "
peers=$SUBNET.1
for ((h = 2; h <= HOSTS; h++)); do peers+=,$SUBNET.$h; done
for ((h = 1; h <= HOSTS; h++)); do
  ns=$P-h$h
  links=$(ip -n "$ns" -o link show | awk -F': ' '{ sub(/@.*/, "", $2); printf "%s ", $2 }')
  check "host $h has only lo and veth-h$h (got: $links)" test "$links" = "lo veth-h$h "
  addrs=$(ip -n "$ns" -4 -o addr show | awk '{ printf "%s ", $4 }')
  check "host $h has only 127.0.0.1/8 and $SUBNET.$h/24 (got: $addrs)" test "$addrs" = "127.0.0.1/8 $SUBNET.$h/24 "
  routes=$(ip -n "$ns" -4 route show table all | grep -v -e '^local ' -e '^broadcast ' || true)
  check "host $h routes only $SUBNET.0/24, no default route (got: $routes)" \
    test "$(awk '{ print $1, $2, $3 }' <<<"$routes")" = "$SUBNET.0/24 dev veth-h$h"
  "$NH" config --interface "veth-h$h" --peers "$peers" >"$TMP/host-$h.xml"
done
brlinks=$(ip -n "$P-br" -o link show | awk -F': ' '{ sub(/@.*/, "", $2); print $2 }' | sort | tr '\n' ' ')
check "the bridge namespace has only lo, br0, p-h1..3 (got: $brlinks)" test "$brlinks" = "br0 lo p-h1 p-h2 p-h3 "
check "the bridge namespace has no IPv4 address but 127.0.0.1" \
  test "$(ip -n "$P-br" -4 -o addr show | awk '{ printf "%s ", $4 }')" = "127.0.0.1/8 "
check "host 1's config names veth-h1, multicast off, the 3 peers" \
  bash -c "grep -q 'NetworkInterface name=\"veth-h1\"' '$TMP/host-1.xml' &&
           grep -q '<AllowMulticast>false</AllowMulticast>' '$TMP/host-1.xml' &&
           test \"\$(grep -c '<Peer address=\"$SUBNET\\.[123]\"/>' '$TMP/host-1.xml')\" = 3"

# --- the distributed run --------------------------------------------------------------------
mkdir -p "$TMP/logs" "$TMP/dist"
# start NAME HOST COMMAND...: run COMMAND on HOST with that host's Cyclone config. ip netns
# exec execs COMMAND, so $! is COMMAND's own PID.
start() {
  local name=$1 host=$2
  shift 2
  CYCLONEDDS_URI=file://$TMP/host-$host.xml ip netns exec "$P-h$host" "$@" >"$TMP/logs/$name.log" 2>&1 &
  pids+=($!) names+=("$name") hostof+=("$host")
  BG_PIDS+=($!)
}
ids=$("$BIN/vsm-coordinator" --check "$SCN")
t0=$SECONDS
start coordinator 1 "$BIN/vsm-coordinator" "$SCN" --out "$TMP/dist" --run "$RUN" \
  --domain "$VSM_DOMAIN" --start-timeout 30 --quiet
k=0
for id in $ids; do
  start "node-$id" $((k % HOSTS + 1)) "$BIN/vsm-node" --id "$id" --run "$RUN" \
    --domain "$VSM_DOMAIN" --start-timeout 30
  k=$((k + 1))
done
check "one process per node plus the coordinator (${#pids[@]})" test "${#pids[@]}" = 4

# Every process lives in its host's namespace (so do all its sockets). Until ip netns exec
# has switched, the process is still in ours: retry for up to 3 s.
for i in "${!pids[@]}"; do
  got=""
  for _ in $(seq 30); do
    got=$(ip netns identify "${pids[$i]}" 2>/dev/null || true)
    [[ $got != "$P-h${hostof[$i]}" ]] || break
    sleep 0.1
  done
  check "${names[$i]} (pid ${pids[$i]}) runs in $P-h${hostof[$i]} (got: '$got')" test "$got" = "$P-h${hostof[$i]}"
done

# Wait for all of them, at most DEADLINE seconds.
sleep "$DEADLINE" &
timer=$!
BG_PIDS+=("$timer")
declare -A rcs left
for i in "${!pids[@]}"; do left[${pids[$i]}]=$i; done
while ((${#left[@]})); do
  done_pid="" rc=0
  wait -n -p done_pid "${!left[@]}" "$timer" || rc=$?
  [[ -n $done_pid ]] || break
  if [[ $done_pid == "$timer" ]]; then
    timer=""
    break
  fi
  rcs[${left[$done_pid]}]=$rc
  unset "left[$done_pid]"
done
elapsed=$((SECONDS - t0))
if [[ -n $timer ]]; then kill "$timer" 2>/dev/null || true; wait "$timer" 2>/dev/null || true; fi
check "all processes finished within ${DEADLINE}s (took ${elapsed}s; still running: ${!left[*]})" test "${#left[@]}" = 0
for i in "${!pids[@]}"; do
  rc=${rcs[$i]:-none}
  if [[ $rc == 0 ]]; then
    pass "${names[$i]} on host ${hostof[$i]} exits 0"
  else
    fail "${names[$i]} on host ${hostof[$i]} exits 0 (got $rc); last lines of its log:"
    tail -n 5 "$TMP/logs/${names[$i]}.log" | sed 's/^/  /'
  fi
done
# Stop anything left over (only after a failure), so the namespaces can go.
for p in "${!left[@]}"; do kill -KILL "$p" 2>/dev/null || true; wait "$p" 2>/dev/null || true; done
BG_PIDS=()

# --- the result -----------------------------------------------------------------------------
check "summary.json says status ok" test "$(jget "$TMP/dist/summary.json" status 2>/dev/null)" = ok
"$BIN/vsm-reference" "$SCN" --out "$TMP/ref" --quiet
check "the 3-host trajectory equals the single-process reference exactly" \
  "$BIN/vsm-compare" "$TMP/dist/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0

# The traffic went over the virtual wire: every bridge port carried packets both ways.
for ((h = 1; h <= HOSTS; h++)); do
  rx=$(ip netns exec "$P-br" cat "/sys/class/net/p-h$h/statistics/rx_packets")
  tx=$(ip netns exec "$P-br" cat "/sys/class/net/p-h$h/statistics/tx_packets")
  check "host $h sent and received over the bridge (rx $rx, tx $tx packets)" \
    test "$rx" -gt 1000 -a "$tx" -gt 1000
done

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
