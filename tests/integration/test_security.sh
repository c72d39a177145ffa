#!/usr/bin/env bash
# DDS Security (docs/security.md): make_credentials.sh makes a CA, identities, signed governance
# and permissions; run_scenario.sh --secure gives the plain run's trajectory bit for bit; a
# participant without credentials, or with credentials from another CA, can neither join, read
# (RunInfo, Status, State: its State reader never matches, so the run names no such foreign
# endpoint, while a plain run names the same reader, and a secure run one with a node's
# identity) nor inject, while the injector identity can inject and stop, and the relay of a
# relayed run works under its own identity, and vsm-web --secure reads as the monitor and
# injects as the injector; the monitor identity can watch but not read States or inject; on the wire (a capture on lo) the
# scenario name and the run partition appear in a plain run's traffic and not in a secure one's.
source "$(dirname "$0")/lib.sh"
unset CYCLONEDDS_URI # "plain" below means the compiled-in loopback config
RS=$SRC/launch_scripts/run_scenario.sh
MC=$SRC/launch_scripts/make_credentials.sh
PROBE=$BIN/security_probe
sc=$SRC/tests/data/scenarios/short_pi.json
D=$VSM_DOMAIN
A=$TMP/creds # the run's credentials
O=$TMP/other # the same identities from another CA
uri() { echo "file://$1/cyclonedds.xml"; }
[[ -x $PROBE ]] || { fail "$PROBE not built (cmake --build $BIN)"; finish; }

# 1. credentials
check "make_credentials.sh exits 0" "$MC" "$A" --scenario "$sc"
check "a second CA's credentials (another dir)" "$MC" "$O" --scenario "$sc"
# The outsider's CA grants its "monitor" everything, as anyone with a CA of their own can.
rogue=$O/monitor/permissions.xml
osubj=$(openssl x509 -in "$O/monitor/cert.pem" -noout -subject -nameopt RFC2253 | sed 's/^subject=//')
cat >"$rogue" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds><permissions><grant name="rogue"><subject_name>$osubj</subject_name>
<validity><not_before>2000-01-01T00:00:00</not_before><not_after>2100-01-01T00:00:00</not_after></validity>
<allow_rule><domains><id_range><min>0</min><max>230</max></id_range></domains>
<publish><topics><topic>*</topic></topics><partitions><partition>*</partition></partitions></publish>
<subscribe><topics><topic>*</topic></topics><partitions><partition>*</partition></partitions></subscribe>
</allow_rule><default>DENY</default></grant></permissions></dds>
EOF
check "the outsider signs its own permissions" openssl smime -sign -text -in "$rogue" -out "${rogue%.xml}.p7s" \
  -signer "$O/ca/ca.pem" -inkey "$O/ca/ca.key"
missing=""
for f in ca/ca.pem ca/ca.key governance.xml governance.p7s; do [[ -s $A/$f ]] || missing+=" $f"; done
for n in coordinator injector monitor node-1 node-2 node-3; do
  for f in key.pem cert.pem permissions.xml permissions.p7s cyclonedds.xml; do [[ -s $A/$n/$f ]] || missing+=" $n/$f"; done
done
check "every file is there (missing:${missing:- none})" test -z "$missing"
rc=0; "$MC" "$A" --scenario "$sc" >/dev/null 2>&1 || rc=$?
check "existing credentials are not overwritten without --force (exit 2, got $rc)" test "$rc" = 2
check "private keys are private" test "$(stat -c %a "$A/ca/ca.key") $(stat -c %a "$A/node-1/key.pem")" = "600 600"
check "node-1's certificate is signed by the CA" openssl verify -CAfile "$A/ca/ca.pem" "$A/node-1/cert.pem"
check "another CA's certificate is not" bash -c "! openssl verify -CAfile '$A/ca/ca.pem' '$O/node-1/cert.pem' >/dev/null 2>&1"
check "the permissions are signed by the CA" \
  openssl smime -verify -text -in "$A/injector/permissions.p7s" -CAfile "$A/ca/ca.pem" -out /dev/null
subj=$(openssl x509 -in "$A/node-2/cert.pem" -noout -subject -nameopt RFC2253 | sed 's/^subject=//')
check "the grant names the certificate's subject ($subj)" grep -qF "<subject_name>$subj</subject_name>" "$A/node-2/permissions.xml"
check "the secure config keeps the loopback settings" \
  bash -c "grep -q '<NetworkInterface name=\"lo\"/>' '$A/monitor/cyclonedds.xml' && grep -q '<AllowMulticast>false' '$A/monitor/cyclonedds.xml' && grep -q '<Peer address=\"127.0.0.1\"/>' '$A/monitor/cyclonedds.xml'"
rc=0; msg=$("$RS" "$sc" --out "$TMP/x" --secure "$TMP/nowhere" --quiet 2>&1) || rc=$?
check "--secure without credentials is a usage error (exit 2, got $rc): $msg" test "$rc" = 2

# Capture domain D's loopback traffic while "$@" runs; $1 = capture file. Sets cap_rc (3: raw
# sockets not permitted).
captured() {
  local cap=$1 pid
  shift
  rm -f "$cap.ready"
  "$PROBE" capture --domain "$D" --out "$cap" --ready "$cap.ready" --seconds 120 >"$cap.out" 2>&1 &
  pid=$!
  BG_PIDS+=("$pid")
  for _ in $(seq 600); do # the capture's socket listens (or it failed), at most 60 s
    if [[ -e $cap.ready ]] || ! kill -0 "$pid" 2>/dev/null; then break; fi
    sleep 0.1
  done
  [[ -e $cap.ready ]] || ! kill -0 "$pid" 2>/dev/null || fail "the capture of $cap was not ready within 60 s"
  local rc=0
  "$@" || rc=$?
  kill -TERM "$pid" 2>/dev/null || true
  cap_rc=0; wait "$pid" || cap_rc=$?
  return "$rc"
}

# 2. plain run (with a probe reading it: the probe's positive control) and secure run, captured.
# The plain run is open-ended and stopped (cleanly, SIGTERM) once the probe has read every topic
# and the coordinator has named the probe's State reader: a node learns of a probe that started
# before it only from the probe's next periodic discovery message, so a fixed wait before a
# short run raced it (issue 20). Both runs are compared with vsm-reference instead of each other.
plain_run() {
  local rs_pid rc=0 i
  "$PROBE" listen --domain "$D" --run 5e1 --seconds 120 --until-data >"$TMP/probe-plain.out" 2>"$TMP/probe-plain.err" &
  pp=$!
  BG_PIDS+=("$pp")
  "$RS" "$sc" --out "$TMP/plain" --run 5e1 --quiet --t-end inf >"$TMP/plain.out" 2>&1 &
  rs_pid=$!
  BG_PIDS+=("$rs_pid")
  for ((i = 0; i < 600; i++)); do # the events the checks need, at most 60 s
    if grep -qs "have data" "$TMP/probe-plain.err" &&
      grep -qs 'foreign reader on vsm_state' "$TMP/plain/logs/coordinator.log"; then
      break
    fi
    kill -0 "$rs_pid" 2>/dev/null || break
    sleep 0.1
  done
  kill -TERM "$rs_pid" 2>/dev/null || true
  wait "$rs_pid" || rc=$?
  kill -TERM "$pp" 2>/dev/null || true
  wait "$pp" || true
  return "$rc"
}
check "plain run exits 0 (stopped once the probe read it)" captured "$TMP/plain.cap" plain_run
plain_cap_rc=$cap_rc
check "a plain probe reads a plain run: $(tr '\n' ' ' <"$TMP/probe-plain.out")" \
  test "$(awk '$2 > 0' "$TMP/probe-plain.out" | wc -l)" = 3
check "and the plain run names the probe's State reader a foreign endpoint" \
  contains "$(jget "$TMP/plain/summary.json" foreign_endpoints)" '"topic":"vsm_state","kind":"reader"'
check "secure run exits 0" captured "$TMP/secure.cap" "$RS" "$sc" --out "$TMP/secure" --run 5e2 --quiet --secure "$A"
secure_cap_rc=$cap_rc
"$BIN/vsm-reference" "$sc" --out "$TMP/ref" --quiet >/dev/null 2>&1
check "secure run == vsm-reference, bit for bit" cmp "$TMP/ref/trajectory.csv" "$TMP/secure/trajectory.csv"
check "secure run: summary status ok" test "$(jget "$TMP/secure/summary.json" status)" = ok
check "no process left behind" none_alive "$TMP/secure/pids"
check "secure run: the coordinator (forked by the spawner) ran as the coordinator identity" \
  grep -qs "^coordinator"$'\t'".*CYCLONEDDS_URI=file://$A/coordinator/cyclonedds.xml" "$TMP/secure/logs/.spawn"
# the same scenario through the relay (forked by the nodes' spawner) under its own identity
"$BIN/vsm-scenario" "$sc" --set exchange=relay --out "$TMP/relayed.json"
check "secure relayed run exits 0" "$RS" "$TMP/relayed.json" --out "$TMP/secure-relay" --run 5e4 --quiet --secure "$A"
check "secure relayed run: through the relay" contains "$(jget "$TMP/secure-relay/summary.json" exchange)" ", relay"
check "secure relayed run == vsm-reference, bit for bit" cmp "$TMP/ref/trajectory.csv" "$TMP/secure-relay/trajectory.csv"
check "secure relayed run: the relay ran as the relay identity" grep -qs "^relay.*CYCLONEDDS_URI=file://$A/relay/cyclonedds.xml" "$TMP/secure-relay/logs/.spawn"
check "secure relayed run: nothing left behind" none_alive "$TMP/secure-relay/pids"

# 4. the wire: what a plain run shows, a secure run does not
if ((plain_cap_rc == 3 || secure_cap_rc == 3)); then
  echo "skip: no AF_PACKET capture (needs root or CAP_NET_RAW): $(cat "$TMP/plain.cap.out")"
else
  check "captures ok (plain: $(cat "$TMP/plain.cap.out"); secure: $(cat "$TMP/secure.cap.out"))" \
    test "$plain_cap_rc $secure_cap_rc" = "0 0"
  n() { grep -a -c -F -- "$1" "$2" || true; }
  check "plain capture shows the scenario name ($(n short-pi "$TMP/plain.cap") times; $(cat "$TMP/plain.cap.out"))" \
    test "$(n short-pi "$TMP/plain.cap")" -gt 0
  check "and the run partition" test "$(n vsm.run.000005e1 "$TMP/plain.cap")" -gt 0
  check "the secure capture holds the secure run's traffic (handshakes: $(n DDS:Auth:PKI-DH "$TMP/secure.cap"))" \
    test "$(n DDS:Auth:PKI-DH "$TMP/secure.cap")" -gt 0 -a "$(stat -c %s "$TMP/secure.cap")" -gt 1000000
  check "secure capture: no scenario name" test "$(n short-pi "$TMP/secure.cap")" = 0
  check "secure capture: no run partition" test "$(n vsm.run.000005e2 "$TMP/secure.cap")" = 0
fi

# 3. a paced secure run: outsiders (no credentials, another CA) against the run's identities
"$RS" "$sc" --out "$TMP/paced" --run 5e3 --realtime 1 --t-end 30 --quiet --secure "$A" >"$TMP/paced.out" 2>&1 &
run_pid=$!
BG_PIDS+=("$run_pid")
CYCLONEDDS_URI=$(uri "$A/monitor") "$BIN/vsm-monitor" --domain "$D" --run 5e3 --csv --timeout 10 \
  >"$TMP/monitor.csv" 2>"$TMP/monitor.err" &
mon=$!
BG_PIDS+=("$mon")
# the probes must listen while the lockstep runs: wait for the clock (a secure start-up under a
# sanitizer takes seconds), at most 60 s; a check (nothing here needs more than that: each
# probe and tool below waits for what it reads with a deadline of its own)
check "the paced secure run's clock runs" wait_clock "$TMP/paced"
bg() { # bg NAME [VAR=VALUE...] CMD...: run in the background, output to $TMP/NAME.out
  local name=$1
  shift
  env "$@" >"$TMP/$name.out" 2>&1 &
  BG_PIDS+=($!)
  eval "pid_$name=\$!"
}
bg inj_plain "$BIN/vsm-inject" --domain "$D" --run 5e3 --node 1 --dp 1.5 --timeout 3
bg inj_other CYCLONEDDS_URI="$(uri "$O/monitor")" "$BIN/vsm-inject" --domain "$D" --run 5e3 --node 1 --dp 1.25 --timeout 3
bg inj_mon CYCLONEDDS_URI="$(uri "$A/monitor")" "$BIN/vsm-inject" --domain "$D" --run 5e3 --node 1 --dp 0.75 --timeout 3
bg node_plain "$BIN/vsm-node" --domain "$D" --id 1 --start-timeout 3
bg node_other CYCLONEDDS_URI="$(uri "$O/node-1")" "$BIN/vsm-node" --domain "$D" --id 1 --start-timeout 3
# the probes listen until the ones with the run's identities have data and the coordinator has
# named the node identity's State reader (a secure discovery under a sanitizer takes seconds,
# and the coordinator's own handshake with that probe can finish after the nodes'), at most
# 20 s; the outsiders' listen as long. Then all four are stopped and print what they read.
bg probe_plain "$PROBE" listen --domain "$D" --run 5e3 --seconds 25
bg probe_other CYCLONEDDS_URI="$(uri "$O/monitor")" "$PROBE" listen --domain "$D" --run 5e3 --seconds 25
bg probe_mon CYCLONEDDS_URI="$(uri "$A/monitor")" "$PROBE" listen --domain "$D" --run 5e3 --seconds 25 --until-data
bg probe_node CYCLONEDDS_URI="$(uri "$A/node-1")" "$PROBE" listen --domain "$D" --run 5e3 --seconds 25 --until-data
# 10 s to find the run, times VSM_TIMEOUT_SCALE (ten secure processes start their handshakes
# at once here; a sanitized build beside other tests needs longer), within the 30 s run
tmo=$(awk -v s="${VSM_TIMEOUT_SCALE:-1}" 'BEGIN { t = 10 * s; print (t > 25 ? 25 : t) }')
bg inj_ok CYCLONEDDS_URI="$(uri "$A/injector")" "$BIN/vsm-inject" --domain "$D" --run 5e3 --node 2 --dp 0.5 --timeout "$tmo"
status_of() { local v="pid_$1"; rc=0; wait "${!v}" || rc=$?; } # sets rc
out() { grep -v '^[0-9.]* \[' "$TMP/$1.out" | tail -n 1; } # the tool's last line, not Cyclone's
status_of inj_plain
check "inject without credentials fails (exit 1, got $rc): $(out inj_plain)" test "$rc" = 1
check "(it cannot find the run)" grep -q "no running coordinator of run 000005e3" "$TMP/inj_plain.out"
status_of inj_other
check "inject by an outsider (another CA, all permissions) fails (exit 1, got $rc): $(out inj_other)" test "$rc" = 1
check "(its certificate is refused)" grep -q "Certificate not valid" "$TMP/inj_other.out"
status_of inj_mon
check "inject with the monitor identity fails (exit 1, got $rc): $(out inj_mon)" test "$rc" = 1
check "(no Request writer for it)" grep -q "cannot open DDS domain" "$TMP/inj_mon.out"
status_of node_plain
check "a node without credentials cannot join (exit 1, got $rc): $(out node_plain)" test "$rc" = 1
check "(no coordinator's configuration)" grep -q "waiting for a coordinator's configuration" "$TMP/node_plain.out"
status_of node_other
check "a node with another CA's identity cannot join (exit 1, got $rc): $(out node_other)" test "$rc" = 1
check "(no coordinator's configuration)" grep -q "waiting for a coordinator's configuration" "$TMP/node_other.out"
for ((i = 0; i < 200; i++)); do
  grep -q 'have data' "$TMP/probe_mon.out" && grep -q 'have data' "$TMP/probe_node.out" &&
    grep -q 'foreign reader on vsm_state' "$TMP/paced/logs/coordinator.log" 2>/dev/null && break
  sleep 0.1
done
kill -TERM "$pid_probe_mon" "$pid_probe_node" "$pid_probe_plain" "$pid_probe_other" 2>/dev/null || true
for p in probe_mon probe_node probe_plain probe_other; do status_of "$p"; done
got() { awk -v t="$2" '$1 == t { print $2 }' "$TMP/$1.out"; }
check "a probe without credentials reads nothing: $(grep ^vsm_ "$TMP/probe_plain.out" | tr '\n' ' ')" \
  test "$(got probe_plain vsm_run) $(got probe_plain vsm_status) $(got probe_plain vsm_state)" = "0 0 0"
check "a probe by the outsider reads nothing: $(grep ^vsm_ "$TMP/probe_other.out" | tr '\n' ' ')" \
  test "$(got probe_other vsm_run) $(got probe_other vsm_status) $(got probe_other vsm_state)" = "0 0 0"
check "the monitor identity reads RunInfo and Status: $(grep ^vsm_ "$TMP/probe_mon.out" | tr '\n' ' ')" \
  test "$(got probe_mon vsm_run)" -gt 0 -a "$(got probe_mon vsm_status)" -gt 0
check "but may not read States" test "$(got probe_mon vsm_state)" = refused
check "a probe with a node's identity may read States: $(grep ^vsm_ "$TMP/probe_node.out" | tr '\n' ' ')" \
  test "$(got probe_node vsm_state)" -gt 0
status_of inj_ok
check "inject with the injector identity is applied (exit 0, got $rc): $(out inj_ok)" test "$rc" = 0
rc=0; msg=$(CYCLONEDDS_URI=$(uri "$A/injector") "$BIN/vsm-inject" --domain "$D" --run 5e3 --stop --timeout "$tmo" 2>&1) || rc=$?
check "and can stop the run (exit 0, got $rc): ${msg##*$'\n'}" test "$rc" = 0
rc=0; wait "$run_pid" || rc=$?
check "the paced secure run exits 0 (got $rc)" test "$rc" = 0
rc=0; wait "$mon" || rc=$?
check "vsm-monitor with the monitor identity streamed the run (exit $rc, $(($(wc -l <"$TMP/monitor.csv") - 1)) rows)" \
  test "$rc" = 0 -a "$(wc -l <"$TMP/monitor.csv")" -gt 3
ev=$TMP/paced/events.csv
check "events.csv: the injector's step, nobody else's" \
  test "$(grep -c ',vsm-inject pid' "$ev")" = 2 -a "$(grep -c ',dP,2,0.5,true,vsm-inject pid' "$ev")" = 1
check "the secure paced run replays bit for bit in process" \
  "$BIN/vsm-reference" "$sc" --replay "$ev" --out "$TMP/replay" --quiet
check "(compare)" cmp "$TMP/paced/trajectory.csv" "$TMP/replay/trajectory.csv"
fe=$(jget "$TMP/paced/summary.json" foreign_endpoints)
check "the node identity's State reader is a foreign endpoint, the outsiders' never matched: $fe" \
  bash -c '[[ $1 =~ ^\[\{\"topic\":\"vsm_state\",\"kind\":\"reader\",[^]{}]*\}\]$ ]]' _ "$fe"
check "no process left behind" none_alive "$TMP/paced/pids"

# 5. vsm-web --secure: it reads the run as the monitor identity, and a page's request goes
# through vsm-inject as the injector identity
rc=0; msg=$("$BIN/vsm-web" --secure "$TMP/nowhere" 2>&1) || rc=$?
check "vsm-web --secure without credentials: exit 2, one line (got $rc): $msg" test "$rc:$(wc -l <<<"$msg")" = 2:1
wport=$((18100 + D % 50 * 2))
"$RS" "$sc" --out "$TMP/webrun" --run 5e6 --realtime 1 --t-end 30 --quiet --secure "$A" >"$TMP/webrun.out" 2>&1 &
run_pid=$!
BG_PIDS+=("$run_pid")
"$BIN/vsm-web" --secure "$A" --domain "$D" --run 5e6 --listen "127.0.0.1:$wport" >"$TMP/web.out" 2>&1 &
web=$!
BG_PIDS+=("$web")
check "vsm-web --secure starts" wait_log "$TMP/web.out" "open http://127.0.0.1:$wport/" 30
check "the secure run's clock runs (vsm-web beside it)" wait_clock "$TMP/webrun"
api=http://127.0.0.1:$wport/api/run/000005e6
frames=0
for ((i = 0; i < 600; i++)); do # a secure handshake under a sanitizer takes seconds: 60 s at most
  frames=$(curl -sf "$api" | "$BIN/vsm-json" - frames 2>/dev/null) || frames=0
  ((frames > 0)) && break
  sleep 0.1
done
check "vsm-web --secure reads the run's trace as the monitor ($frames frames)" test "$frames" -gt 0
post() { curl -sf -X POST -H 'X-Vsm-Request: 1' "$api/request?$1"; }
ans=$(post "kind=dp&node=2&dp=0.5") || ans=""
check "a power step from vsm-web --secure is applied: $ans" contains "$ans" '"applied":true'
ans=$(post "kind=stop") || ans=""
check "and a stop: $ans" contains "$ans" '"applied":true'
rc=0; wait "$run_pid" || rc=$?
check "the run stopped through vsm-web exits 0 (got $rc)" test "$rc" = 0
check "events.csv: vsm-web's step, through vsm-inject" grep -q ',dP,2,0.5,true,vsm-inject pid' "$TMP/webrun/events.csv"
stop_pids "$web"
wait "$web" 2>/dev/null || true
check "no process left behind (vsm-web's run)" none_alive "$TMP/webrun/pids"
finish
