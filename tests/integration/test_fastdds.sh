#!/usr/bin/env bash
# A real foreign DDS client (issue 12): eProsima Fast DDS 2.x with the project's own IDL (types
# from fastddsgen at build time) and a loopback-only, multicast-free transport
# (tests/foreign/fastdds_profile.sh).
#  1. A Fast DDS reader of vsm_trace beside a live run gets trajectory.csv's rows bit for bit
#     from the first step, and sees the run's participants by name. A second one, stopped
#     (SIGSTOP), neither stops nor changes the run, and neither counts as a foreign endpoint.
#  2. Readers on a lockstep topic (vsm_state), a Fast DDS one and a Cyclone one, both stopped,
#     are named at once in the coordinator's log and in summary.json's foreign_endpoints, and
#     the run goes on.
# Installs libfastrtps-dev and fastddsgen (Debian) when missing, and skips (77) saying why when
# it cannot (VSM_NO_INSTALL=1: never install).
source "$(dirname "$0")/lib.sh"
unset CYCLONEDDS_URI FASTRTPS_DEFAULT_PROFILES_FILE # the compiled-in loopback config; our profile only
RS=$SRC/launch_scripts/run_scenario.sh
sc=$SRC/tests/data/scenarios/short_pi.json
D=$VSM_DOMAIN
sorted() { { head -1 "$1"; tail -n +2 "$1" | sort -t, -k1,1g -k2,2n; }; }
wait_for() { # wait_for SECONDS FILE PATTERN: the file has a line matching PATTERN
  local i
  for ((i = 0; i < $1 * 20; i++)); do
    grep -qs -- "$3" "$2" && return 0
    sleep 0.05
  done
  return 1
}

# 0. Fast DDS and the reader: built with the project if Fast DDS was there at configure time,
# else installed (deps.sh's installer, with this test's packages) and built here
READER=$BIN/fastdds_trace_reader
if [[ ! -x $READER ]]; then
  # shellcheck source=launch_scripts/deps.sh
  source "$SRC/launch_scripts/deps.sh"
  VSM_PACKAGES=(libfastrtps-dev fastddsgen)
  missing=$(vsm_missing_packages)
  if [[ -n $missing ]]; then
    if [[ -n ${VSM_NO_INSTALL:-} ]]; then
      echo "skip: Fast DDS is not installed ($missing missing) and VSM_NO_INSTALL is set"
      exit 77
    fi
    if ! vsm_install_deps >"$TMP/install.log" 2>&1; then
      echo "skip: Fast DDS cannot be installed: $(tail -n 3 "$TMP/install.log" | tr '\n' ' ')"
      exit 77
    fi
  fi
  READER=$BIN/foreign/fastdds_trace_reader
  check "the Fast DDS reader builds (cmake -S tests/foreign -B $BIN/foreign)" bash -c \
    'cmake -S "$1/tests/foreign" -B "$2/foreign" -DCMAKE_BUILD_TYPE=Release >"$3" 2>&1 &&
     cmake --build "$2/foreign" -j2 >>"$3" 2>&1' _ "$SRC" "$BIN" "$TMP/build.log"
  [[ -x $READER ]] || { tail -n 20 "$TMP/build.log"; finish; }
fi
cd "$TMP" # Fast DDS also reads ./DEFAULT_FASTRTPS_PROFILES.xml: there is none here
"$SRC/tests/foreign/fastdds_profile.sh" "$D" >"$TMP/fastdds.xml"
FD=("$READER" --profile "$TMP/fastdds.xml" --domain "$D" --seconds 60)

# 1. the trace topic: a live reader and a stopped one
"${FD[@]}" --run f0dd >"$TMP/trace.csv" 2>"$TMP/trace.err" &
rd=$!
"${FD[@]}" --run f0dd --name fastdds_stopped_reader >"$TMP/stopped.csv" 2>"$TMP/stopped.err" &
st=$!
BG_PIDS+=("$rd" "$st")
# the run's rows (2.5 s, 251 per node) fit the trace history (256 per node), and in slow
# motion (5 s) the readers' discovery has time to finish before its end: they get every row
# from t = 0 whenever they match (the run starts in a fraction of a second)
"$BIN/vsm-scenario" "$sc" --set t_end=2.5 --out "$TMP/short.json"
"$RS" "$TMP/short.json" --out "$TMP/live" --run f0dd --domain "$D" --realtime 0.5 --quiet >"$TMP/live.out" 2>&1 &
run=$!
BG_PIDS+=("$run")
check "the stopped reader got the first trace row before it stopped" wait_for 30 "$TMP/stopped.csv" '^0,'
kill -STOP "$st"
rc=0; wait "$run" || rc=$?
check "with a stopped Fast DDS trace reader the run exits 0 (got $rc)" test "$rc" = 0
check "and its summary says ok" test "$(jget "$TMP/live/summary.json" status)" = ok
"$BIN/vsm-reference" "$TMP/short.json" --out "$TMP/ref" --quiet
check "and it equals the in-process solver exactly" \
  "$BIN/vsm-compare" "$TMP/live/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0
rc=0; wait "$rd" || rc=$?
check "the Fast DDS reader saw the run end and exits 0 (got $rc): $(tail -n 1 "$TMP/trace.err")" test "$rc" = 0
check "its header is trajectory.csv's" test "$(head -1 "$TMP/trace.csv")" = "$(head -1 "$TMP/live/trajectory.csv")"
sorted "$TMP/trace.csv" >"$TMP/trace.sorted"
check "Fast DDS got every row of trajectory.csv from t = 0, bit for bit ($(grep -c . "$TMP/trace.sorted") lines)" \
  cmp "$TMP/trace.sorted" "$TMP/live/trajectory.csv"
names=""
for who in "vsm-coordinator run 0000f0dd" "vsm-node 1 run 0000f0dd" "vsm-node 2 run 0000f0dd" "vsm-node 3 run 0000f0dd"; do
  grep -qxF "participant $who" "$TMP/trace.err" || names+=" '$who'"
done
check "Fast DDS sees the run's participants by name (missing:${names:- none})" test -z "$names"
check "trace readers are not foreign endpoints" test "$(jget "$TMP/live/summary.json" foreign_endpoints)" = "[]"
stop_pids "$st"
check "the stopped reader ends when told to" bash -c "! kill -0 $st 2>/dev/null"
check "no process left behind" none_alive "$TMP/live/pids"
echo "wall: $(jget "$TMP/live/summary.json" wall_seconds) s of lockstep with a stopped trace reader"

# 2. readers on a lockstep topic: Fast DDS and Cyclone, both stopped once they read
"${FD[@]}" --run 5eed --topic state --name fastdds_state_reader >"$TMP/state.out" 2>"$TMP/state.err" &
fs=$!
"$BIN/security_probe" listen --domain "$D" --run 5eed --seconds 60 >"$TMP/probe.out" 2>&1 &
cp=$!
BG_PIDS+=("$fs" "$cp")
"$RS" "$sc" --out "$TMP/snoop" --run 5eed --domain "$D" --realtime 1 --quiet >"$TMP/snoop.out" 2>&1 & # 4 s: time to match
run=$!
BG_PIDS+=("$run")
check "the Fast DDS state reader matched the nodes and read" wait_for 30 "$TMP/state.err" "first vsm_state sample"
# the coordinator names each reader once its discovery reaches it (the nodes may have found the
# reader a moment earlier: a reader stopped before that would expire unnoticed by it)
check "the coordinator names the Fast DDS reader while it reads" \
  wait_for 30 "$TMP/snoop/logs/coordinator.log" 'foreign reader on vsm_state .* of participant "fastdds_state_reader"'
for ((i = 0; i < 600; i++)); do # and the Cyclone one
  (($(grep -c 'foreign reader on vsm_state' "$TMP/snoop/logs/coordinator.log" 2>/dev/null || true) >= 2)) && break
  sleep 0.05
done
kill -STOP "$fs" "$cp"
rc=0; wait "$run" || rc=$?
check "with stopped readers on vsm_state the run goes on: exit 0 (got $rc)" test "$rc" = 0
log=$TMP/snoop/logs/coordinator.log
fe=$(jget "$TMP/snoop/summary.json" foreign_endpoints)
check "summary.json names the Fast DDS reader: $fe" \
  contains "$fe" '{"topic":"vsm_state","kind":"reader","participant":"fastdds_state_reader"'
check "and the Cyclone one (no name: its GUID)" \
  bash -c '[[ $1 =~ \{\"topic\":\"vsm_state\",\"kind\":\"reader\",\"participant\":\"[0-9a-f]{8}(:[0-9a-f]{8}){3}\" ]]' _ "$fe"
check "two foreign endpoints, no more" test "$(jget "$TMP/snoop/summary.json" foreign_endpoints.2.topic 2>/dev/null || echo none)" = none
check "the log has one warning for each" test "$(grep -c 'warning: foreign reader on vsm_state' "$log")" = 2
check "it names the Fast DDS participant" grep -q 'foreign reader on vsm_state (partition "vsm.run.00005eed.\*") of participant "fastdds_state_reader"' "$log"
# noticed while the run goes on: both warnings come before the run's end (the readers were
# there first; on a loaded machine their discovery may finish after the clock started, so the
# clock start is not the mark)
done_at=$(grep -n "steps done in" "$log" | head -1 | cut -d: -f1)
last=$(grep -n "warning: foreign reader" "$log" | tail -1 | cut -d: -f1)
check "noticed during the run: before its end (lines $last < ${done_at:-none})" test "${last:-9999}" -lt "${done_at:-0}"
stop_pids "$fs" "$cp"
check "no process left behind" none_alive "$TMP/snoop/pids"
echo "wall: $(jget "$TMP/snoop/summary.json" wall_seconds) s of lockstep with stopped readers on vsm_state"
finish
