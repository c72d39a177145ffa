#!/usr/bin/env python3
"""The browser half of test_web.sh: drives headless Chromium through chromedriver's WebDriver
HTTP interface (stdlib only) against a live vsm-web page. It waits for the live run on the page,
opens 20 more pages of it in 4 more browsers,
clicks the power step and the stop, reads the answers the page shows, waits for the end and the
summary, compares what the page plots with trajectory.csv, saves a screenshot and reads the
console. Prints "ok: ..." / "FAIL: ..." lines and "ACK: <answer>" for the shell; exit 1 on any
failure.
  web_browser.py DRIVER_URL PAGE_URL RUN_DIR SCREENSHOT.png"""
import base64
import csv
import json
import sys
import time
import urllib.request

driver, page, run_dir, shot = sys.argv[1:5]
fails = 0
N_BROWSERS, N_TABS = 4, 5 # 20 more pages


def check(what, cond):
    global fails
    print(("ok: " if cond else "FAIL: ") + what, flush=True)
    if not cond:
        fails += 1
    return cond


def call(method, path, body=None, timeout=60):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request(driver + path, data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=timeout) as r:
        return json.loads(r.read())["value"]


def js(script, *args):
    return call("POST", f"/session/{sid}/execute/sync", {"script": script, "args": list(args)})


def wait_in(session, what, script, seconds=60):
    """Until the page's script returns something true (a deadline, never a fixed sleep)."""
    end = time.time() + seconds
    while time.time() < end:
        v = call("POST", f"/session/{session}/execute/sync", {"script": script, "args": []})
        if v:
            return v
        time.sleep(0.1)
    check(f"{what} (within {seconds} s)", False)
    return None


def wait(what, script, seconds=60):
    return wait_in(sid, what, script, seconds)


def click(css):
    el = call("POST", f"/session/{sid}/element", {"using": "css selector", "value": css})
    call("POST", f"/session/{sid}/element/{list(el.values())[0]}/click", {})


caps = {"capabilities": {"alwaysMatch": {
    "browserName": "chrome",
    "goog:chromeOptions": {"binary": "/usr/bin/chromium",
                           "args": ["--headless=new", "--no-sandbox", "--disable-gpu",
                                    "--disable-dev-shm-usage", "--window-size=1000,1700"]},
    "goog:loggingPrefs": {"browser": "ALL"}}}}
sid = call("POST", "/session", caps, timeout=120)["sessionId"]
others = []
try:
    call("POST", f"/session/{sid}/url", {"url": page})
    check("the page shows the run live (status running, frames arriving)",
          wait("the live run on the page",
               "return document.body.dataset.state === 'running' && Number(document.body.dataset.frames) > 20"))
    check("the controls are shown", js("return !document.getElementById('controls').hidden"))
    # 20 more pages on the run at once: N_BROWSERS more Chromiums (sessions) of N_TABS tabs
    # each, every one the live page with its own stream, open through the step and the stop
    # (test_web.sh checks that the run is bit-identical to the reference anyway). Not 20 tabs
    # of one browser: Chromium holds at most 6 connections to one host over HTTP/1.1, and every
    # page keeps one open for its stream, so a 7th tab of one browser never loads (README).
    main = call("GET", f"/session/{sid}/window")
    t_open = time.time()
    for b in range(N_BROWSERS):
        o = call("POST", "/session", caps, timeout=120)["sessionId"]
        hs = [call("GET", f"/session/{o}/window")]
        call("POST", f"/session/{o}/url", {"url": page})
        for k in range(N_TABS - 1):
            h = call("POST", f"/session/{o}/window/new", {"type": "tab"})["handle"]
            call("POST", f"/session/{o}/window", {"handle": h})
            call("POST", f"/session/{o}/url", {"url": page})
            hs.append(h)
        others.append((o, hs))
    live = 0
    for o, hs in others:
        for h in hs:
            call("POST", f"/session/{o}/window", {"handle": h})
            if wait_in(o, "a tab's live page", "return Number(document.body.dataset.frames) > 0", 60):
                live += 1
    check(f"{N_BROWSERS * N_TABS} more pages ({N_BROWSERS} browsers of {N_TABS} tabs) show the "
          f"run live at once ({live} do; opened in {time.time() - t_open:.1f} s)",
          live == N_BROWSERS * N_TABS)
    check("run info: node types and exchange shown",
          js("return document.getElementById('i-laws').textContent") == "vsm 3"
          and js("return document.getElementById('i-exchange').textContent") != "–")
    # the power step: node 1 (the first), dP 0.5, balanced, now
    js("document.getElementById('c-dp').value = '0.5'; document.getElementById('c-node').value = '1';")
    click("#btn-dp")
    ack = wait("the coordinator's answer to the power step on the page",
               "const t = document.getElementById('answer').textContent;"
               "return t.startsWith('applied') || t.includes('error') ? t : null")
    print("ACK: " + (ack or ""), flush=True)
    check(f"the page shows the coordinator's ack verbatim: {ack}",
          bool(ack) and ack.startswith("applied to run") and "node 1 dP=+0.500, balanced" in ack)
    # a refusal is shown verbatim too
    js("document.getElementById('c-node').appendChild(new Option('9', '9'));"
       "document.getElementById('c-node').value = '9';")
    click("#btn-dp")
    rej = wait("the refusal on the page",
               "const t = document.getElementById('answer').textContent;"
               "return t.includes('rejected') ? t : null")
    check(f"the page shows the refusal verbatim: {rej}",
          bool(rej) and "node 9 is not in the run (nodes 1, 2, 3)" in rej)
    # let the step show on the page, then stop the run from the page
    step = int(ack.split("(step ")[1].split(")")[0]) if ack and "(step " in ack else 0
    wait("the page past the step", f"return Number(document.body.dataset.t) > {step * 0.001 + 0.3}")
    click("#btn-stop")
    stop = wait("the answer to the stop",
                "const t = document.getElementById('answer').textContent;"
                "return t.includes('stops at') || t.includes('error') ? t : null")
    check(f"the stop is acked on the page: {stop}", bool(stop) and "the run stops at" in stop)
    check("the page shows the end", wait("the end on the page",
                                         "return document.body.dataset.state === 'ended'"))
    check("the summary and the output files are shown",
          wait("the summary", "return !document.getElementById('summary-box').hidden && "
               "document.querySelectorAll('#files a').length >= 3"))
    links = js("return [...document.querySelectorAll('#files a')].map(a => a.getAttribute('href'))")
    check(f"the files include trajectory.csv and summary.json ({links})",
          "/files/trajectory.csv" in links and "/files/summary.json" in links)
    # what the page plots: every frame it holds equals trajectory.csv's row at that time
    rows = {}
    with open(run_dir + "/trajectory.csv") as f:
        for r in csv.DictReader(f):
            rows[(float(r["t"]), int(r["node"]))] = r
    times = sorted({t for (t, _) in rows})
    check("the page has the run's last row", wait(
        "the last row on the page", "return recent.length > 0 && "
        f"recent[recent.length - 1].t >= {times[-1]!r}", 20))
    frames = js("return recent.map(f => [f.t, f.omega, f.theta_rel, f.u])")
    ids = js("return info.node_ids")
    bad = 0
    for t, om, th, u in frames:
        for k, node in enumerate(ids):
            r = rows.get((t, node))
            if (r is None or float(r["omega"]) != om[k] or float(r["theta_rel"]) != th[k]
                    or float(r["u"]) != u[k]):
                bad += 1
    check(f"the page plots {len(frames)} frames, equal to trajectory.csv's rows at those times "
          f"({bad} differ)", len(frames) > 100 and bad == 0)
    # the page keeps the last 3000 frames (RECENT_MAX): the whole run when it is shorter (the
    # usual case at 50 ms a row); a run the browsers held up past 150 s has only its end there
    keep = min(len(times), 3000)
    check(f"the page holds the run's last {keep} rows ({len(frames)} frames, "
          f"t = {frames[0][0] if frames else None} to {frames[-1][0] if frames else None})",
          len(frames) == keep and frames[0][0] == times[-keep] and frames[-1][0] == times[-1])
    png = call("GET", f"/session/{sid}/screenshot")
    with open(shot, "wb") as f:
        f.write(base64.b64decode(png))
    check(f"screenshot saved ({shot})", len(png) > 1000)
    errors = []
    for o, hs in [(sid, [main])] + others: # every page's console
        for h in hs:
            call("POST", f"/session/{o}/window", {"handle": h})
            logs = call("POST", f"/session/{o}/se/log", {"type": "browser"})
            errors += [e["message"] for e in logs if e.get("level") in ("SEVERE", "ERROR")]
    check(f"the browser console shows no error on any of the {1 + N_BROWSERS * N_TABS} pages "
          f"{errors}", not errors)
finally:
    for o, _ in others:
        call("DELETE", f"/session/{o}")
    call("DELETE", f"/session/{sid}")
sys.exit(1 if fails else 0)
