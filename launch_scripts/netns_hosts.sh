#!/usr/bin/env bash
# netns_hosts.sh: pretend to be several machines on one. Creates N network namespaces
# ("hosts") joined by a bridge that lives in one more namespace, writes the Cyclone DDS
# configuration each host's processes need, and removes it all again. Nothing is created or
# changed in the root namespace: the veth pairs are created directly inside the namespaces,
# addresses (10.231.77.1 .. 10.231.77.N, /24, or --subnet's) exist only there, and no namespace has a
# default route, so DDS traffic cannot leave the machine.
#
#   launch_scripts/netns_hosts.sh up --prefix P [--hosts N] [--subnet A.B.C]
#                                  namespaces P-h1..P-hN and P-br
#   launch_scripts/netns_hosts.sh down --prefix P             remove them (idempotent)
#   launch_scripts/netns_hosts.sh list --prefix P             the ones that exist
#   launch_scripts/netns_hosts.sh config --interface IF --peers A,B,.. [--lease T]
#                                  print a unicast Cyclone config (also for real machines)
#
# Host i: namespace P-hi, interface veth-hi, address 10.231.77.i. Run a process on it with
#   CYCLONEDDS_URI=file:///path/host-i.xml ip netns exec P-hi build/vsm-node --id I --run R
# (ip netns exec execs the command, so its PID is the process's PID).
# Needs root (CAP_SYS_ADMIN and CAP_NET_ADMIN). Exit status: 0 ok, 1 failed, 2 usage error.
set -euo pipefail

prog=netns_hosts.sh
SUBNET=10.231.77

usage() {
  cat <<EOF
usage: $prog up --prefix P [--hosts N] [--subnet A.B.C]
       $prog down --prefix P
       $prog list --prefix P
       $prog config --interface IF --peers ADDR[,ADDR...] [--lease T]
up      create namespaces P-h1..P-hN (N = 2..50, default 3), each with lo up and interface
        veth-hI = $SUBNET.I/24 (--subnet A.B.C: A.B.C.I), all joined by bridge br0 in
        namespace P-br. Refuses if any of them already exists; on a failure removes what it
        created.
down    remove the namespaces P-h* and P-br (only those; their interfaces go with them).
        Stop the processes running in them first.
list    print the existing namespaces of prefix P, one per line.
config  print a Cyclone DDS configuration for one host: interface IF, multicast off,
        unicast discovery to the given peers (list every host, including this one),
        ParticipantIndex auto, MaxAutoParticipantIndex 119, lease T (default 1.5s).
P: letters, digits, '.', '_', '-' (e.g. vsm-\$\$). Exit status: 0 ok, 1 failed, 2 usage error.
EOF
}
die_usage() {
  echo "$prog: error: $*" >&2
  echo "$prog: see --help" >&2
  exit 2
}
die() {
  echo "$prog: error: $*" >&2
  exit 1
}
need_value() { [[ $# -ge 2 && -n $2 && $2 != --* ]] || die_usage "option $1 needs a value"; }

[[ $# -ge 1 ]] || die_usage "missing command (up, down, list or config)"
cmd=$1
shift
case $cmd in
  -h | --help) usage; exit 0 ;;
  up | down | list | config) ;;
  *) die_usage "unknown command '$cmd' (up, down, list or config)" ;;
esac

prefix="" hosts=3 iface="" peers="" lease=1.5s
while [[ $# -gt 0 ]]; do
  case $1 in
    --prefix) need_value "$@"; prefix=$2; shift 2 ;;
    --hosts) need_value "$@"; hosts=$2; shift 2 ;;
    --interface) need_value "$@"; iface=$2; shift 2 ;;
    --peers) need_value "$@"; peers=$2; shift 2 ;;
    --lease) need_value "$@"; lease=$2; shift 2 ;;
    --subnet) need_value "$@"; SUBNET=$2; shift 2 ;;
    -h | --help) usage; exit 0 ;;
    *) die_usage "unknown argument '$1'" ;;
  esac
done

if [[ $cmd == config ]]; then
  [[ $iface =~ ^[A-Za-z0-9_.:-]{1,15}$ ]] || die_usage "--interface needs an interface name (got '$iface')"
  [[ -n $peers ]] || die_usage "--peers needs at least one address"
  [[ $lease =~ ^[0-9]+([.][0-9]+)?(s|ms)?$ ]] || die_usage "--lease must be a duration like 1.5s (got '$lease')"
  IFS=, read -r -a plist <<<"$peers"
  for a in "${plist[@]}"; do
    [[ $a =~ ^[A-Za-z0-9.:-]+$ ]] || die_usage "--peers: not an address or host name: '$a'"
  done
  echo '<?xml version="1.0" encoding="UTF-8"?>'
  echo "<!-- vsmsync multi-host Cyclone DDS configuration: interface $iface, unicast discovery. -->"
  echo '<CycloneDDS xmlns="https://cdds.io/config">'
  echo '  <Domain Id="any">'
  echo '    <General>'
  echo "      <Interfaces><NetworkInterface name=\"$iface\"/></Interfaces>"
  echo '      <AllowMulticast>false</AllowMulticast>'
  echo '    </General>'
  echo '    <Discovery>'
  echo '      <ParticipantIndex>auto</ParticipantIndex>'
  echo '      <MaxAutoParticipantIndex>119</MaxAutoParticipantIndex>'
  echo '      <Peers>'
  for a in "${plist[@]}"; do echo "        <Peer address=\"$a\"/>"; done
  echo '      </Peers>'
  echo "      <LeaseDuration>$lease</LeaseDuration>"
  echo '    </Discovery>'
  echo '  </Domain>'
  echo '</CycloneDDS>'
  exit 0
fi

[[ -n $prefix ]] || die_usage "--prefix is required"
[[ $prefix =~ ^[A-Za-z0-9_.-]{1,40}$ ]] || die_usage "--prefix: letters, digits, '.', '_', '-' only, at most 40 (got '$prefix')"
command -v ip >/dev/null || die "the 'ip' command (iproute2) is not installed"

# The namespaces of this prefix that exist now.
ours() {
  local n
  ip netns list 2>/dev/null | awk '{print $1}' | while read -r n; do
    if [[ $n == "$prefix-br" || $n =~ ^"$prefix"-h[0-9]+$ ]]; then echo "$n"; fi
  done
}

down() {
  local n rc=0
  for n in $(ours); do ip netns delete "$n" || rc=1; done
  return "$rc"
}

case $cmd in
  list) ours; exit 0 ;;
  down) down || die "could not remove every namespace of prefix $prefix"; exit 0 ;;
esac

# up
if ! [[ $hosts =~ ^[0-9]+$ ]] || ((hosts < 2 || hosts > 50)); then die_usage "--hosts must be 2..50 (got '$hosts')"; fi
if ! [[ $SUBNET =~ ^10\.([0-9]{1,3})\.([0-9]{1,3})$ ]] || ((BASH_REMATCH[1] > 255 || BASH_REMATCH[2] > 255)); then
  die_usage "--subnet must be a private 10.B.C (a /24 of the 10/8 block; got '$SUBNET')"
fi
[[ -z $(ours) ]] || die "namespaces of prefix $prefix already exist: $(ours | tr '\n' ' ')(run: $prog down --prefix $prefix)"
if [[ $(id -u) != 0 ]]; then die "must run as root to create network namespaces"; fi

br=$prefix-br
# shellcheck disable=SC2317  # invoked through the ERR trap
rollback() {
  echo "$prog: error: setting up the hosts of prefix $prefix failed; removing them" >&2
  down || true
  exit 1
}
trap rollback ERR
nsq() { ip netns exec "$1" sysctl -q -w "$2" >/dev/null 2>&1 || true; }

ip netns add "$br"
ip -n "$br" link set lo up
nsq "$br" net.ipv6.conf.all.disable_ipv6=1
nsq "$br" net.ipv6.conf.default.disable_ipv6=1
ip -n "$br" link add br0 type bridge
ip -n "$br" link set br0 up
for ((i = 1; i <= hosts; i++)); do
  h=$prefix-h$i
  ip netns add "$h"
  ip -n "$h" link set lo up
  # No IPv6 (no link-local chatter, no second address family for DDS to pick).
  nsq "$h" net.ipv6.conf.all.disable_ipv6=1
  nsq "$h" net.ipv6.conf.default.disable_ipv6=1
  # Both ends are created inside our namespaces: p-hI in the bridge's, veth-hI in the host's.
  ip -n "$br" link add "p-h$i" type veth peer name "veth-h$i" netns "$h"
  ip -n "$br" link set "p-h$i" master br0
  ip -n "$br" link set "p-h$i" up
  ip -n "$h" addr add "$SUBNET.$i/24" dev "veth-h$i"
  ip -n "$h" link set "veth-h$i" up
done
# Permanent neighbour entries: no ARP round trip delays (or drops) the first DDS packets.
declare -a mac
for ((i = 1; i <= hosts; i++)); do
  mac[i]=$(ip netns exec "$prefix-h$i" cat "/sys/class/net/veth-h$i/address")
done
for ((i = 1; i <= hosts; i++)); do
  for ((j = 1; j <= hosts; j++)); do
    ((i == j)) || ip -n "$prefix-h$i" neigh replace "$SUBNET.$j" lladdr "${mac[j]}" nud permanent dev "veth-h$i"
  done
done
trap - ERR

# Wait until every host sees the bridge (carrier up), at most 5 s.
for ((t = 0; t < 50; t++)); do
  ready=1
  for ((i = 1; i <= hosts; i++)); do
    state=$(ip -n "$prefix-h$i" -o link show "veth-h$i")
    [[ $state == *LOWER_UP* ]] || ready=0
  done
  ((ready)) && break
  sleep 0.1
done
echo "$prog: hosts $prefix-h1..$prefix-h$hosts up ($SUBNET.1..$SUBNET.$hosts, bridge in $br)" >&2
