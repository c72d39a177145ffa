#!/usr/bin/env bash
# Run identity and up-front validation (issue 9): a second coordinator with a run id that is
# already announced on the domain refuses to start (exit 2, naming the other's pid and host)
# and the running run is not touched; bad flags are refused before anything starts (exit 2);
# an output directory that cannot be made and a run whose outputs would be far too large are
# refused up front.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
SC=$SRC/tests/data/scenarios/short_pi.json

# 1. the same --run twice: the second once the first's coordinator has announced it (a fixed
# 0.3 s stood in for that)
"$RS" "$SC" --run abcd1234 --t-end 5 --realtime 1 --out "$TMP/first" --quiet >"$TMP/first.out" 2>&1 &
first=$!
BG_PIDS+=("$first")
check "the first run's coordinator has announced the id" wait_log "$TMP/first/logs/coordinator.log" "waiting for nodes"
rc=0; "$RS" "$SC" --run abcd1234 --out "$TMP/second" --quiet >"$TMP/second.out" 2>&1 || rc=$?
check "the second run with the same id exits 2 (got $rc)" test "$rc" = 2
msg=$(cat "$TMP/second/logs/coordinator.log")
check "the second coordinator names the first: $msg" \
  grep -qE "error: --run abcd1234 is already in use on domain $VSM_DOMAIN by vsm-coordinator pid [0-9]+ on host $(hostname)" <<<"$msg"
check "and it wrote no summary" test ! -e "$TMP/second/summary.json"
# the first run still takes requests; a tiny value is printed in full (%g, as many digits as
# it takes to read back the same number), not as +0.000
rc=0; ack=$("$BIN/vsm-inject" --run abcd1234 --omega-ref 0.00001 --timeout 3 2>&1) || rc=$?
check "the first run answers (exit $rc): $ack" contains "$ack" "omega_ref=+1e-05 rad/s"
rc=0; wait "$first" || rc=$?
check "the first run is not touched: exit 0 (got $rc)" test "$rc" = 0
check "status ok" test "$(jget "$TMP/first/summary.json" status)" = ok
check "no process left (first)" none_alive "$TMP/first/pids"
check "trajectory.csv has no -0" bash -c "[[ -s '$TMP/first/trajectory.csv' ]] && ! grep -qE '(^|,)-0(,|\$)' '$TMP/first/trajectory.csv'"
check "no process left (second)" none_alive "$TMP/second/pids"

# 1b. two coordinators claim one id at the same moment: they agree which yields. The one
# launched later (VSM_LAUNCH_TIME) exits 2 naming the other; the other waits for its nodes
now=$(date +%s.%N) # the later launch is started first: the launch decides, not the order
VSM_LAUNCH_TIME=$now "$BIN/vsm-coordinator" "$SC" --run beef --out "$TMP/late" --start-timeout 4 \
  >/dev/null 2>"$TMP/late.err" &
late=$!
VSM_LAUNCH_TIME=$(awk -v t="$now" 'BEGIN { printf "%.6f", t - 1 }') "$BIN/vsm-coordinator" "$SC" \
  --run beef --out "$TMP/early" --start-timeout 4 >/dev/null 2>"$TMP/early.err" &
early=$!
BG_PIDS+=("$early" "$late")
rc=0; wait "$late" || rc=$?
check "at the same moment: the later launch exits 2 (got $rc)" test "$rc" = 2
check "naming the earlier one: $(grep error: "$TMP/late.err")" \
  grep -qE "error: --run 0000beef is already in use on domain $VSM_DOMAIN by vsm-coordinator pid $early on host" "$TMP/late.err"
rc=0; wait "$early" || rc=$?
check "the earlier one kept the id and waited for its nodes (exit 1, got $rc): $(grep error: "$TMP/early.err")" \
  grep -q "start deadline passed" "$TMP/early.err"
check "(it says nothing of the other)" bash -c "[[ -e '$TMP/early.err' ]] && ! grep -q 'already in use' '$TMP/early.err'"

# 1c. an id the launcher drew at random is not probed (VSM_RUN_DRAWN=1): a coordinator that
# has it is found by the check that runs until the clock starts, with its own message
"$BIN/vsm-coordinator" "$SC" --run cafe --out "$TMP/holder" --start-timeout 6 >/dev/null 2>"$TMP/holder.err" &
holder=$!
BG_PIDS+=("$holder")
check "the holder has announced the id" wait_log "$TMP/holder.err" "waiting for nodes" 10
rc=0; VSM_RUN_DRAWN=1 "$BIN/vsm-coordinator" "$SC" --run cafe --out "$TMP/drawn" --start-timeout 4 --verbose \
  >/dev/null 2>"$TMP/drawn.err" || rc=$?
check "a drawn id in use: exit 2 (got $rc)" test "$rc" = 2
check "it says so: $(grep error: "$TMP/drawn.err")" grep -qE \
  "error: run id 0000cafe, drawn at random by the launcher, is already in use on domain $VSM_DOMAIN by vsm-coordinator pid $holder on host .*: start the run again" "$TMP/drawn.err"
check "(not probed: $(grep 'run id check' "$TMP/drawn.err"))" grep -qE "run id check: .* in 0\.0[0-9] s" "$TMP/drawn.err"
check "and wrote no summary" test ! -e "$TMP/drawn/summary.json"
kill -TERM "$holder" 2>/dev/null || true
wait "$holder" 2>/dev/null || true

# 2. flags validated before anything starts: exit 2, nothing started
for bad in "--run xyz" "--run 0" "--run 123456789" "--start-timeout 0" "--step-timeout x" "--realtime -1" "--t-end nope" "--replay $TMP/none.csv"; do
  # shellcheck disable=SC2086  # the flag and its value
  rc=0; msg=$("$RS" "$SC" $bad --out "$TMP/bad" 2>&1) || rc=$?
  check "$bad: exit 2 (got $rc)" test "$rc" = 2
  check "$bad: nothing started" test ! -e "$TMP/bad/pids"
  check "$bad: one error line: $msg" test "$(grep -c 'error:' <<<"$msg")" = 1
done
rc=0; msg=$("$RS" "$SC" --run xyz 2>&1) || rc=$?
check "the run id rule is stated: $msg" contains "$msg" "run_scenario.sh: error: --run must be a non-zero hex number of at most 8 digits (got 'xyz')"
rc=0; msg=$("$BIN/vsm-coordinator" "$SC" --run 0 2>&1) || rc=$?
check "the coordinator states it too (exit $rc): $msg" contains "$msg" "--run must be a non-zero hex number of at most 8 digits (got '0')"

# 3. an output directory that cannot be created: one prefixed line
: >"$TMP/file"
rc=0; msg=$("$RS" "$SC" --out "$TMP/file/sub" 2>&1) || rc=$?
check "--out under a file: exit 2 (got $rc)" test "$rc" = 2
check "one line: $msg" test "$msg" = "run_scenario.sh: error: cannot create the output directory $TMP/file/sub/logs (--out $TMP/file/sub)"

# 4. far too large outputs are refused with the estimate, unless --force-size
"$BIN/vsm-scenario" "$SRC/scenarios/paper_pi.json" --set t_end=1e7 --out "$TMP/huge.json"
rc=0; msg=$("$RS" "$TMP/huge.json" --out "$TMP/huge" 2>&1) || rc=$?
check "t_end 1e7 s: refused (exit 2, got $rc)" test "$rc" = 2
check "with the estimate: $msg" contains "$msg" "the outputs would take about 480 GB"
check "nothing started" test ! -e "$TMP/huge/pids"
rc=0; "$BIN/vsm-coordinator" --check "$TMP/huge.json" --force-size >/dev/null || rc=$?
check "--force-size accepts it (exit $rc)" test "$rc" = 0
rc=0; msg=$("$BIN/vsm-reference" "$TMP/huge.json" --out "$TMP/huge-ref" 2>&1) || rc=$?
check "vsm-reference refuses it too (exit $rc): $msg" contains "$msg" "vsm-reference: error: $TMP/huge.json: the outputs would take about 480 GB"

# 5. vsm-inject states its real bound
rc=0; msg=$("$BIN/vsm-inject" --node 1 --dp 1e308 2>&1) || rc=$?
check "--dp 1e308: exit 2 (got $rc)" test "$rc" = 2
check "the bound is stated: $msg" contains "$msg" "--dp must be a number of pu in [-1e300, 1e300] (got '1e308')"
check "and in --help" grep -qF "|X| <= 1e300" <<<"$("$BIN/vsm-inject" --help)"
finish
