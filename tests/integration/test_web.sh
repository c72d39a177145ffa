#!/usr/bin/env bash
# vsm-web in a real browser: a paced open-ended run watched by vsm-web, the page loaded in
# headless Chromium (chromedriver, WebDriver over HTTP): the run live on the page, a power step
# clicked and acked on the page and in events.csv, a refusal shown verbatim, the run stopped
# from the page, the summary and the output files shown, what the page plots (its own data and
# the JSON endpoint) equal to trajectory.csv, no console error, a screenshot kept in the build
# directory. A client that stops reading, 20 browser tabs and 20 stream clients at once change
# nothing: the run is bit-identical to vsm-reference replaying its events. Usage errors exit 2 with one line.
source "$(dirname "$0")/lib.sh"
RS=$SRC/launch_scripts/run_scenario.sh
WEB=$BIN/vsm-web
# ports of this test: from the domain, so that two suites side by side do not collide
port=${VSM_WEB_PORT:-$((18100 + VSM_DOMAIN % 50 * 2))}
dport=$((port + 1))

# 1. usage errors: one line, exit 2 (no browser needed)
usage_err() { # usage_err DESCRIPTION EXPECTED_TEXT ARGS...
  local what=$1 want=$2 rc=0 msg
  shift 2
  msg=$(timeout 20 "$WEB" "$@" 2>&1) || rc=$?
  check "$what: exit 2 (got $rc)" test "$rc" = 2
  check "$what: one line ($(wc -l <<<"$msg"))" test "$(wc -l <<<"$msg")" = 1
  check "$what: says why: $msg" contains "$msg" "$want"
}
usage_err "an unknown flag" "vsm-web: error:" --bogus
usage_err "a bad --listen" "--listen must be ADDR:PORT" --listen 127.0.0.1:0
usage_err "a bad --domain" "vsm-web: error:" --domain x
usage_err "a non-loopback address without --allow-remote" "not a loopback address" --listen 0.0.0.0:$port
"$WEB" --listen 127.0.0.1:$port --read-only >"$TMP/holder.out" 2>&1 &
holder=$!
BG_PIDS+=("$holder")
wait_log "$TMP/holder.out" "open http://127.0.0.1:$port/" 30 || fail "the first vsm-web did not start"
usage_err "a port that is taken" "cannot listen there: Address already in use" --listen 127.0.0.1:$port
# --read-only: no request goes through (and the page hides its controls: /api/run's read_only)
ro=$(curl -s -X POST -H 'X-Vsm-Request: 1' -w ' %{http_code}' "http://127.0.0.1:$port/api/run/5e9/request?kind=stop")
check "--read-only refuses a request (HTTP 403): $ro" contains "$ro" "read-only: no controls\"} 403"
stop_pids "$holder"
wait "$holder" 2>/dev/null || true

# 2. the browser: Debian's chromium and chromium-driver (launch_scripts/test.sh installs them)
if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then
  echo "SKIP: no chromium/chromedriver (apt-get install chromium chromium-driver; launch_scripts/test.sh installs them)"
  finish || exit 1
  exit 77
fi

# 3. a paced open-ended run, vsm-web started first (it follows the run when it appears)
base=$TMP/quiet.json
"$BIN/vsm-scenario" "$SRC/tests/data/scenarios/short_pi.json" --set 'disturbances=[]' --set name='"quiet"' --set output_interval=0.05 \
  --out "$base"
"$WEB" --listen 127.0.0.1:$port --run 7e6b >"$TMP/web.out" 2>"$TMP/web.err" &
web=$!
BG_PIDS+=("$web")
check "vsm-web prints the URL" wait_log "$TMP/web.out" "^vsm-web: open http://127.0.0.1:$port/ \(domain $VSM_DOMAIN\)$" 30
"$RS" "$base" --out "$TMP/live" --run 7e6b --realtime 1.0 --t-end inf --quiet >"$TMP/live.out" 2>&1 &
run_pid=$!
BG_PIDS+=("$run_pid")
check "the run's clock starts" wait_clock "$TMP/live"
# a client that connects and stops reading (SIGSTOP: its socket fills, vsm-web's thread for it
# waits, nothing else does), and 20 clients at once
curl -sN "http://127.0.0.1:$port/api/stream" >/dev/null 2>&1 &
stalled=$!
BG_PIDS+=("$stalled")
kill -STOP "$stalled"
many=()
for ((k = 0; k < 20; k++)); do
  curl -sN "http://127.0.0.1:$port/api/stream" >"$TMP/client-$k.sse" 2>/dev/null &
  many+=($!)
  BG_PIDS+=($!)
done

# 4. the page in headless Chromium; chromedriver in its own process group (Chromium's
# processes are its children): the whole group ends with it. Its temporary files (Chromium's
# profile and singleton socket directories) go to the test's own directory, removed with it.
TMPDIR=$TMP setsid chromedriver --port=$dport >"$TMP/chromedriver.log" 2>&1 &
cdp=$!
BG_PIDS+=("$cdp")
BG_GROUPS+=("$cdp") # a test that is ended early (ctest's timeout, a signal) ends Chromium too
for ((i = 0; i < 300; i++)); do
  curl -sf "http://127.0.0.1:$dport/status" >/dev/null 2>&1 && break
  sleep 0.1
done
shot=$BIN/test_web-screenshot.png
rm -f "$shot"
rc=0
python3 "$SRC/tests/integration/web_browser.py" "http://127.0.0.1:$dport" "http://127.0.0.1:$port/" \
  "$TMP/live" "$shot" >"$TMP/browser.out" 2>&1 || rc=$?
sed 's/^/  browser: /' "$TMP/browser.out"
check "the browser checks pass (exit $rc)" test "$rc" = 0
kill -TERM -- -"$cdp" 2>/dev/null || true
for ((i = 0; i < 100; i++)); do
  kill -0 -- -"$cdp" 2>/dev/null || break
  sleep 0.1
done
kill -KILL -- -"$cdp" 2>/dev/null || true
check "chromedriver and Chromium are gone" bash -c "! kill -0 -- -$cdp 2>/dev/null"
ack=$(sed -n 's/^ACK: //p' "$TMP/browser.out")
step=$(sed -n 's/.*(step \([0-9]*\)).*/\1/p' <<<"$ack")

rc=0; wait "$run_pid" || rc=$?
check "the run stopped from the page exits 0 (got $rc)" test "$rc" = 0
check "events.csv has the page's power step at the acked step ($step)" \
  grep -q "^$step,.*,dP,1,0.5,true,vsm-inject" "$TMP/live/events.csv"
check "events.csv has the page's stop" grep -q ",stop,.*vsm-inject" "$TMP/live/events.csv"

# 5. the JSON endpoint: every frame equals trajectory.csv's rows at that time, digit for digit
python3 - "http://127.0.0.1:$port/api/run/00007e6b/samples?view=recent&max=3000" "$TMP/live/trajectory.csv" \
  >"$TMP/endpoint.out" 2>&1 <<'PY'
import csv, json, sys, urllib.request
d = json.load(urllib.request.urlopen(sys.argv[1], timeout=30))
info = json.load(urllib.request.urlopen(sys.argv[1].split("/samples")[0], timeout=30))
rows = {}
with open(sys.argv[2]) as f:
    for r in csv.DictReader(f):
        rows[(r["t"], r["node"])] = r
bad = 0
for fr in d["frames"]:
    t = "%.17g" % fr["t"]
    for k, node in enumerate(info["node_ids"]):
        r = rows.get((t, str(node)))
        for key in ("omega", "theta_rel", "u"):
            if r is None or "%.17g" % fr[key][k] != r[key]:
                bad += 1
# the endpoint keeps the last 3000 frames: the whole run, unless the browsers held it up past
# 150 s (a loaded sanitized build once did); then its last 3000 rows, up to the last one
times = sorted({float(t) for (t, _) in rows})
keep = min(len(times), 3000)
fts = [fr["t"] for fr in d["frames"]]
last = len(fts) == keep and fts[0] == times[-keep] and fts[-1] == times[-1]
print(len(d["frames"]), keep, bad, "yes" if last else "no")
PY
read -r n_frames n_keep n_bad n_last <"$TMP/endpoint.out" || true
check "the JSON endpoint holds the run's last $n_keep rows ($n_frames frames)" test "${n_last:-x}" = yes
check "and each equals trajectory.csv at %.17g ($n_bad differ)" test "${n_bad:-x}" = 0
for ((k = 0; k < 20; k++)); do grep -q "^event: frames" "$TMP/client-$k.sse" || break; done
check "the 20 clients received the stream (first $k of 20 have frames)" test "$k" = 20

# 6. nothing changed the run: bit-identical to the in-process solver replaying its events
"$BIN/vsm-reference" "$base" --replay "$TMP/live/events.csv" --out "$TMP/ref" --quiet
check "run watched by the page, 20 more tabs, a stalled client and 20 clients == vsm-reference (tol 0)" \
  "$BIN/vsm-compare" "$TMP/live/trajectory.csv" "$TMP/ref/trajectory.csv" --tol 0
check "vsm-web is still serving" curl -sf "http://127.0.0.1:$port/api/runs" -o /dev/null
check "it serves the run's trajectory.csv as it is" cmp <(curl -sf "http://127.0.0.1:$port/files/trajectory.csv") "$TMP/live/trajectory.csv"
code=$(curl -s -o /dev/null -w '%{http_code}' "http://127.0.0.1:$port/files/pids")
check "but no file that is not an output (pids: HTTP $code)" test "$code" = 404
code=$(curl -s -o /dev/null -w '%{http_code}' "http://127.0.0.1:$port/files/..%2Fquiet.json")
check "nor outside the run's directory (HTTP $code)" test "$code" = 404
{ kill -KILL "$stalled" && wait "$stalled"; } 2>/dev/null || true
stop_pids "$web" "${many[@]}"
rc=0; wait "$web" || rc=$?
check "vsm-web ends with exit 0 on SIGTERM (got $rc)" test "$rc" = 0
[[ -s $shot ]] && echo "screenshot: $shot"
finish
