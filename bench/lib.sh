# shellcheck shell=bash disable=SC2154  # repo, out, domain, bg: set by the sourcing benchmark
# bench/lib.sh: what the benchmarks share (sourced). Needs $repo, $out and $domain set, and an
# array bg=() of PIDs to stop on exit.

# vsm_bench_rtt NAME: ddsperf's listener round trip in us (the median of its per-second p50
# reports after the first, times two), on loopback with the shipped configuration, on domain
# $domain + 1; the log goes to $out/ddsperf-NAME.log
vsm_bench_rtt() {
  local log=$out/ddsperf-$1.log pong rc=0
  CYCLONEDDS_URI=file://$repo/launch_scripts/cyclonedds-loopback.xml ddsperf -i "$((domain + 1))" -D 9 pong listener >/dev/null 2>&1 &
  pong=$!
  bg+=("$pong")
  sleep 0.3 # pong's discovery: a warm-up second is dropped from ping's reports anyway
  CYCLONEDDS_URI=file://$repo/launch_scripts/cyclonedds-loopback.xml ddsperf -i "$((domain + 1))" -D 5 ping listener >"$log" 2>&1 || rc=$?
  kill -TERM "$pong" 2>/dev/null || true
  wait "$pong" 2>/dev/null || true
  ((rc == 0)) || { echo "${prog:-bench}: error: ddsperf ping failed; see $log" >&2; exit 1; }
  local v
  v=$(awk '/ 50% / { for (i = 1; i < NF; i++) if ($i == "50%") { v = $(i + 1); sub(/us$/, "", v); if (n++) print 2 * v } }' "$log" |
    sort -g | awk '{ a[n++] = $1 } END { if (n) print a[int((n - 1) / 2)] }')
  [[ -n $v ]] || { echo "${prog:-bench}: error: no ddsperf report in $log" >&2; exit 1; }
  echo "$v"
}
