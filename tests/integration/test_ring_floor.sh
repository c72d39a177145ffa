#!/usr/bin/env bash
# vsm-ring-floor (bench/ring_floor.c), the benchmark of a ring's bare message pattern: it runs
# over plain UDP and over vsmsync's DDS transport and finishes every round (a lost or
# out-of-step message would stall or fail it), refuses bad flags with exit 2 naming the flag,
# and leaves no process behind, also when it is killed. It asserts nothing about time.
source "$(dirname "$0")/lib.sh"
F=$BIN/vsm-ring-floor

for t in udp dds; do
  out=$("$F" --nodes 8 --rounds 300 --transport $t --domain "$VSM_DOMAIN" 2>&1) && rc=0 || rc=$?
  check "$t: 8 processes finish 300 rounds (exit $rc)" test "$rc" = 0
  check "$t: prints the figures" contains "$out" "transport $t nodes 8 hops 2 rounds 300:"
  check "$t: and the CPU per process and round" contains "$out" "us CPU per process and round"
done
out=$("$F" --nodes 12 --hops 3 --rounds 100 --transport dds --domain "$VSM_DOMAIN" 2>&1) && rc=0 || rc=$?
check "dds, 3 hops: 12 processes finish (exit $rc)" test "$rc" = 0

# bad flags: exit 2, one line naming the flag
for args in "--nodes 2" "--nodes 8 --hops 4" "--nodes 8 --rounds 0" "--nodes 8 --transport tcp" \
  "--nodes x" "--nodes 8 --bogus 1" "--nodes 8 --domain 999"; do
  # shellcheck disable=SC2086  # the flags are meant to split
  out=$("$F" $args 2>&1) && rc=0 || rc=$?
  check "'$args' is refused with exit 2 (got $rc)" test "$rc" = 2
  check "'$args': the error names the flag" grep -q 'error: --' <<<"$out"
done

# killed: its processes go with it
"$F" --nodes 8 --rounds 100000000 --transport udp --domain "$VSM_DOMAIN" >"$TMP/long.out" 2>&1 &
parent=$!
BG_PIDS+=("$parent")
kids=""
for ((i = 0; i < 50; i++)); do
  kids=$(pgrep -P "$parent" | tr '\n' ' ' || true)
  [[ $(wc -w <<<"$kids") -ge 8 ]] && break
  sleep 0.1
done
check "killed: 8 processes were running (${kids:-none})" test "$(wc -w <<<"$kids")" -ge 8
kill -TERM "$parent"
wait "$parent" 2>/dev/null || true
alive=""
for ((i = 0; i < 50; i++)); do
  alive=""
  for k in $kids; do kill -0 "$k" 2>/dev/null && alive+="$k "; done
  [[ -z $alive ]] && break
  sleep 0.1
done
check "killed: none of its processes is left (${alive:-none alive})" test -z "$alive"

finish
