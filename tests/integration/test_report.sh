#!/usr/bin/env bash
# vsm-report reads each summary.json whole, whatever its size: a summary over 1 MiB (the
# paper's PI run behind 2 MB of leading blanks, still valid JSON) gives the same report as the
# original (a static 1 MiB buffer once cut it, and the report refused it as not a summary).
source "$(dirname "$0")/lib.sh"

for s in natural pi; do
  rc=0
  "$BIN/vsm-reference" "$SRC/scenarios/paper_$s.json" --out "$TMP/$s" --quiet >/dev/null 2>&1 || rc=$?
  check "vsm-reference paper_$s exits 0 (got $rc)" test "$rc" = 0
done
mkdir -p "$TMP/big"
{ printf '%*s' 2000000 ''; cat "$TMP/pi/summary.json"; } >"$TMP/big/summary.json"
check "the padded summary is over 1 MiB" test "$(wc -c <"$TMP/big/summary.json")" -gt 1048576

rc=0; "$BIN/vsm-report" "$TMP/natural" "$TMP/pi" >"$TMP/small.txt" 2>"$TMP/small.err" || rc=$?
check "vsm-report on the runs exits 0 (got $rc: $(cat "$TMP/small.err"))" test "$rc" = 0
rc=0; "$BIN/vsm-report" "$TMP/natural" "$TMP/big" >"$TMP/big.txt" 2>"$TMP/big.err" || rc=$?
check "vsm-report on the >1 MiB summary exits 0 (got $rc: $(cat "$TMP/big.err"))" test "$rc" = 0
check "the >1 MiB summary gives the same report" cmp -s "$TMP/small.txt" "$TMP/big.txt"

rc=0; msg=$("$BIN/vsm-report" "$TMP/natural" "$TMP/none" 2>&1) || rc=$?
check "missing summary: exit 2, named ($msg)" test "$rc" = 2 -a "$msg" = "vsm-report: error: $TMP/none/summary.json: cannot read"
finish
