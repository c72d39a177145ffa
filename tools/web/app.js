// vsm-web's page: plain JavaScript on <canvas>, no framework, nothing from the network but
// vsm-web itself. Data: GET /api/runs, /api/run/ID, /api/run/ID/samples; the live stream
// /api/stream (server-sent events: info, runs, frames); controls POST /api/run/ID/request.
"use strict";
const $ = (id) => document.getElementById(id);
const RECENT_MAX = 3000, WHOLE_MAX = 1500, TOP = 5;
const COLOURS = ["#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b"];
let run = null, info = null, recent = [], whole = [], stride = 1, es = null, dirty = true;
let layout = null, lastSeq = -1;

function fmt(v, d) { return v === null || v === undefined ? "–" : Number(v).toFixed(d); }

async function getJSON(url, opts) {
  const r = await fetch(url, opts);
  return r.json();
}

function showRuns(list) {
  const sel = $("runs");
  const keep = sel.value;
  sel.textContent = "";
  for (const r of list.runs || []) {
    const o = document.createElement("option");
    o.value = r.run;
    o.textContent = r.run + " " + r.scenario + " (" + r.n_nodes + " nodes, " + r.state + ")";
    sel.appendChild(o);
  }
  sel.value = list.following || keep;
}

function showInfo(i) {
  const first = !info || info.n_nodes !== i.n_nodes || (info.node_ids || []).length !== (i.node_ids || []).length;
  info = i;
  $("title-run").textContent = i.run + " " + i.scenario;
  $("i-run").textContent = i.run;
  $("i-scenario").textContent = i.scenario;
  $("i-n").textContent = i.n_nodes;
  $("i-laws").textContent = i.laws || "–";
  $("i-controller").textContent = i.controller || "–";
  $("i-exchange").textContent = i.exchange || "–";
  $("i-t").textContent = fmt(i.t, 3) + " s" + (i.steps >= 0 ? " of " + fmt(i.steps * i.dt, 3) + " s" : " (open-ended)");
  $("i-rate").textContent = fmt(i.rate, 0) + " steps/s";
  $("i-state").textContent = i.state;
  $("i-host").textContent = "pid " + i.pid + " on " + i.host;
  $("i-out").textContent = i.out_dir;
  document.body.dataset.state = i.state;
  document.body.dataset.run = i.run;
  $("controls").hidden = i.read_only || i.state === "ended";
  if (first) {
    const sel = $("c-node");
    sel.textContent = "";
    for (const id of i.node_ids || []) {
      const o = document.createElement("option");
      o.value = id;
      o.textContent = id;
      sel.appendChild(o);
    }
    layout = null;
  }
  if (i.summary) showSummary(i);
  dirty = true;
}

function showSummary(i) {
  const box = $("summary-box");
  if (!box.hidden) return;
  const tab = $("summary");
  tab.textContent = "";
  for (const [k, v] of Object.entries(i.summary)) {
    if (v !== null && typeof v === "object") continue;
    const tr = document.createElement("tr");
    const th = document.createElement("th");
    const td = document.createElement("td");
    th.textContent = k;
    td.textContent = typeof v === "number" ? String(v) : String(v);
    tr.appendChild(th);
    tr.appendChild(td);
    tab.appendChild(tr);
  }
  const files = $("files");
  files.textContent = "";
  for (const f of i.files || []) {
    const a = document.createElement("a");
    a.href = "/files/" + encodeURIComponent(f);
    a.textContent = f;
    files.appendChild(a);
    files.appendChild(document.createTextNode(" "));
  }
  box.hidden = false;
}

function addFrames(fr) {
  for (const f of fr) {
    if (f.seq <= lastSeq) continue;
    lastSeq = f.seq;
    recent.push(f);
    if (f.seq % stride === 0 && (!whole.length || f.seq > whole[whole.length - 1].seq)) whole.push(f);
    if (whole.length > WHOLE_MAX) { // keep every other one, double the stride (as vsm-web)
      stride *= 2;
      whole = whole.filter((w) => w.seq % stride === 0);
    }
  }
  if (recent.length > RECENT_MAX) recent.splice(0, recent.length - RECENT_MAX);
  document.body.dataset.frames = String(lastSeq + 1);
  if (recent.length) document.body.dataset.t = String(recent[recent.length - 1].t);
  dirty = true;
}

async function load() {
  if (es) { es.close(); es = null; }
  const runs = await getJSON("/api/runs");
  showRuns(runs);
  run = runs.following;
  recent = []; whole = []; stride = 1; lastSeq = -1; info = null;
  $("summary-box").hidden = true;
  if (!run) { $("conn").textContent = "no run on domain " + runs.domain + " yet"; setTimeout(load, 1000); return; }
  showInfo(await getJSON("/api/run/" + run));
  const w = await getJSON("/api/run/" + run + "/samples?view=whole");
  const r = await getJSON("/api/run/" + run + "/samples?view=recent");
  stride = w.stride;
  whole = w.frames;
  addFrames(r.frames);
  es = new EventSource("/api/stream?from=" + (lastSeq + 1));
  es.addEventListener("info", (e) => showInfo(JSON.parse(e.data)));
  es.addEventListener("runs", (e) => showRuns(JSON.parse(e.data)));
  es.addEventListener("frames", (e) => addFrames(JSON.parse(e.data)));
  es.addEventListener("run", () => load());
  es.onopen = () => { $("conn").textContent = "live"; };
  es.onerror = () => { $("conn").textContent = "reconnecting"; };
}

// --- plots ---------------------------------------------------------------------------------

// The nodes that swing most in these frames (largest range of omega - COI): drawn in colour.
function topSwingers(frames, key) {
  const n = info ? (info.node_ids || []).length : 0;
  const lo = new Array(n).fill(Infinity), hi = new Array(n).fill(-Infinity);
  for (const f of frames)
    for (let i = 0; i < n; i++) {
      const v = f[key][i] - (key === "omega" ? f.coi : 0);
      if (v < lo[i]) lo[i] = v;
      if (v > hi[i]) hi[i] = v;
    }
  return [...Array(n).keys()].sort((a, b) => (hi[b] - lo[b]) - (hi[a] - lo[a])).slice(0, TOP);
}

function plot(canvas, frames, key, opts) {
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height, L = 60, R = 10, T = 8, B = 22;
  ctx.clearRect(0, 0, W, H);
  if (!frames.length || !info) return [];
  const n = frames[0][key].length;
  let t0 = frames[0].t, t1 = frames[frames.length - 1].t;
  if (opts.window && t1 - t0 < opts.window) t0 = Math.max(0, t1 - opts.window);
  if (t1 <= t0) t1 = t0 + 1e-9;
  let lo = Infinity, hi = -Infinity;
  for (const f of frames) {
    for (let i = 0; i < n; i++) { const v = f[key][i]; if (v < lo) lo = v; if (v > hi) hi = v; }
    if (opts.coi) { if (f.coi < lo) lo = f.coi; if (f.coi > hi) hi = f.coi; }
  }
  if (!(hi > lo)) { hi = lo + 1e-6; lo -= 1e-6; }
  const pad = (hi - lo) * 0.05; lo -= pad; hi += pad;
  const X = (t) => L + (t - t0) / (t1 - t0) * (W - L - R);
  const Y = (v) => T + (hi - v) / (hi - lo) * (H - T - B);
  ctx.strokeStyle = "#ccc"; ctx.fillStyle = "#555"; ctx.font = "11px sans-serif"; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.moveTo(L, T); ctx.lineTo(L, H - B); ctx.lineTo(W - R, H - B); ctx.stroke();
  for (let k = 0; k <= 4; k++) {
    const v = lo + (hi - lo) * k / 4;
    ctx.fillText(v.toPrecision(3), 2, Y(v) + 4);
    const t = t0 + (t1 - t0) * k / 4;
    ctx.fillText(t.toFixed(2) + " s", X(t) - 14, H - 6);
  }
  const top = topSwingers(frames, key);
  const line = (get, colour, width) => {
    ctx.strokeStyle = colour; ctx.lineWidth = width; ctx.beginPath();
    frames.forEach((f, k) => { const x = X(f.t), y = Y(get(f)); if (k) ctx.lineTo(x, y); else ctx.moveTo(x, y); });
    ctx.stroke();
  };
  for (let i = 0; i < n; i++) if (!top.includes(i)) line((f) => f[key][i], "rgba(120,120,120,0.25)", 1);
  top.forEach((i, k) => line((f) => f[key][i], COLOURS[k % COLOURS.length], 1.6));
  if (opts.coi) line((f) => f.coi, "#000", 2.2);
  return top;
}

// A force-directed layout of the network, computed once (Fruchterman-Reingold, deterministic).
function computeLayout(n, edges) {
  const p = [];
  for (let i = 0; i < n; i++) { const a = 2 * Math.PI * i / n; p.push([Math.cos(a), Math.sin(a)]); }
  if (!edges.length) return p;
  const k = Math.sqrt(4 / n);
  for (let it = 0, temp = 0.2; it < 300; it++, temp *= 0.985) {
    const d = p.map(() => [0, 0]);
    for (let i = 0; i < n; i++)
      for (let j = i + 1; j < n; j++) {
        let dx = p[i][0] - p[j][0], dy = p[i][1] - p[j][1];
        const r = Math.max(Math.hypot(dx, dy), 1e-3), f = k * k / r;
        dx /= r; dy /= r;
        d[i][0] += dx * f; d[i][1] += dy * f; d[j][0] -= dx * f; d[j][1] -= dy * f;
      }
    for (const [i, j] of edges) {
      let dx = p[i][0] - p[j][0], dy = p[i][1] - p[j][1];
      const r = Math.max(Math.hypot(dx, dy), 1e-3), f = r * r / k;
      dx /= r; dy /= r;
      d[i][0] -= dx * f; d[i][1] -= dy * f; d[j][0] += dx * f; d[j][1] += dy * f;
    }
    for (let i = 0; i < n; i++) {
      const m = Math.max(Math.hypot(d[i][0], d[i][1]), 1e-9), s = Math.min(m, temp) / m;
      p[i][0] += d[i][0] * s; p[i][1] += d[i][1] * s;
    }
  }
  return p;
}

function drawNet(canvas) {
  const ctx = canvas.getContext("2d");
  const W = canvas.width, H = canvas.height;
  ctx.clearRect(0, 0, W, H);
  if (!info || !(info.node_ids || []).length) return;
  const ids = info.node_ids, n = ids.length;
  if (!layout) layout = computeLayout(n, info.edges || []);
  let x0 = Infinity, x1 = -Infinity, y0 = Infinity, y1 = -Infinity;
  for (const [x, y] of layout) { x0 = Math.min(x0, x); x1 = Math.max(x1, x); y0 = Math.min(y0, y); y1 = Math.max(y1, y); }
  const sc = Math.min((W - 40) / Math.max(x1 - x0, 1e-9), (H - 40) / Math.max(y1 - y0, 1e-9));
  const ox = (W - sc * (x1 - x0)) / 2, oy = (H - sc * (y1 - y0)) / 2; // one scale: no stretching
  const sx = (x) => ox + (x - x0) * sc;
  const sy = (y) => oy + (y - y0) * sc;
  ctx.strokeStyle = "rgba(80,80,80,0.35)"; ctx.lineWidth = 1;
  for (const [i, j] of info.edges || []) {
    ctx.beginPath(); ctx.moveTo(sx(layout[i][0]), sy(layout[i][1])); ctx.lineTo(sx(layout[j][0]), sy(layout[j][1])); ctx.stroke();
  }
  const f = recent.length ? recent[recent.length - 1] : null;
  let scale = 1e-9;
  // the colour is omega - omega_COI: who runs ahead of the grid's mean, who lags
  if (f) for (let i = 0; i < n; i++) scale = Math.max(scale, Math.abs(f.omega[i] - f.coi));
  $("net-scale").textContent = f ? "(ω − ω_COI: blue −" + scale.toPrecision(3) + " … white 0 … red +" + scale.toPrecision(3) + " rad/s; ω_COI = " + f.coi.toPrecision(4) + " rad/s at t = " + f.t.toFixed(3) + " s)" : "";
  ctx.font = "10px sans-serif"; ctx.textAlign = "center";
  for (let i = 0; i < n; i++) {
    const v = f ? (f.omega[i] - f.coi) / scale : 0;
    const a = Math.round(255 * (1 - Math.min(Math.abs(v), 1)));
    ctx.fillStyle = v >= 0 ? "rgb(255," + a + "," + a + ")" : "rgb(" + a + "," + a + ",255)";
    ctx.strokeStyle = "#333";
    ctx.beginPath(); ctx.arc(sx(layout[i][0]), sy(layout[i][1]), n > 60 ? 5 : 8, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    if (n <= 60) { ctx.fillStyle = "#000"; ctx.fillText(String(ids[i]), sx(layout[i][0]), sy(layout[i][1]) - 10); }
  }
  ctx.textAlign = "start";
}

function draw() {
  if (!dirty) return;
  dirty = false;
  const win = Number($("window").value);
  const t1 = recent.length ? recent[recent.length - 1].t : 0;
  const shown = recent.filter((f) => f.t >= t1 - win);
  const top = plot($("p-omega"), shown, "omega", { window: win, coi: true });
  plot($("p-whole"), whole.concat(recent.length && whole.length && recent[recent.length - 1].seq > whole[whole.length - 1].seq ? [recent[recent.length - 1]] : []), "omega", { coi: true });
  plot($("p-theta"), shown, "theta_rel", { window: win });
  plot($("p-u"), shown, "u", { window: win });
  drawNet($("p-net"));
  const lg = $("legend");
  lg.textContent = "";
  const add = (text, colour) => { const s = document.createElement("span"); s.style.color = colour; s.textContent = text; lg.appendChild(s); };
  add("— COI", "#000");
  if (info) top.forEach((i, k) => add("— node " + info.node_ids[i] + " (swings most)", COLOURS[k % COLOURS.length]));
  add("— the other nodes", "#999");
}

// --- controls ------------------------------------------------------------------------------

async function request(params) {
  const when = document.querySelector("input[name=when]:checked").value;
  if (when !== "now") params[when] = $("c-when").value;
  const q = new URLSearchParams(params).toString();
  const ans = $("answer");
  ans.className = "answer";
  ans.textContent = "asking the coordinator …";
  try {
    const r = await getJSON("/api/run/" + run + "/request?" + q, { method: "POST", headers: { "X-Vsm-Request": "1" } });
    const text = r.answer !== undefined ? r.answer : r.error;
    ans.textContent = text;
    ans.className = "answer " + (r.applied ? "ok" : "err");
    const li = document.createElement("li");
    li.textContent = text;
    $("answers").prepend(li);
  } catch (e) {
    ans.textContent = "vsm-web did not answer: " + e;
    ans.className = "answer err";
  }
}

$("btn-dp").addEventListener("click", () => {
  const p = { kind: "dp", node: $("c-node").value, dp: $("c-dp").value, balanced: $("c-balanced").checked ? "1" : "0" };
  if ($("c-duration").value) p.duration = $("c-duration").value;
  request(p);
});
$("btn-wref").addEventListener("click", () => request({ kind: "omega_ref", omega_ref: $("c-wref").value }));
$("btn-stop").addEventListener("click", () => request({ kind: "stop" }));
$("btn-follow").addEventListener("click", async () => {
  const r = $("runs").value;
  if (!r) return;
  await getJSON("/api/follow?run=" + r, { method: "POST", headers: { "X-Vsm-Request": "1" } });
});
$("window").addEventListener("change", () => { dirty = true; });

setInterval(draw, 250);
load();
