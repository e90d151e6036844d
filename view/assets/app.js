// The page: a replay of an episode log (slider, steps, jump to failure) or a live run
// (frames over a WebSocket, STOP). Read-only but for STOP.
"use strict";
const $ = (id) => document.getElementById(id);
const TOKEN = new URLSearchParams(location.search).get("token");
const HEADERS = TOKEN ? { "X-Tendtree-Token": TOKEN } : {};

function summary(v) {
  const s = typeof v === "string" ? v : JSON.stringify(v);
  return s === undefined ? "" : (s.length > 160 ? s.slice(0, 160) + "…" : s);
}

function renderBlackboard(entries, cursorTick) {
  // entries: key -> {value, client, t, i, op}
  const body = $("bb").tBodies[0];
  const keys = Object.keys(entries).sort();
  const rows = [];
  for (const k of keys) {
    const e = entries[k];
    if (e.op === "UNSET") continue;
    rows.push(`<tr data-key="${k}" class="${cursorTick !== undefined && e.i === cursorTick ? "fresh" : ""}">` +
      `<td>${esc(k)}</td><td class="value">${esc(summary(e.value))}</td><td>${esc(e.client || "")}</td>` +
      `<td>${Number(e.t).toFixed(3)}</td><td>${e.i}</td></tr>`);
  }
  body.innerHTML = rows.join("");
  $("bb-count").textContent = `(${rows.length} keys)`;
}

function esc(s) {
  return String(s).replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
}

function showFailure(f, failures, go) {
  if (!f) { $("failure").hidden = true; return; }
  $("failure").hidden = false;
  $("failure-tick").textContent = f.i;
  $("failure-node").textContent = f.path || f.name || "(no failing leaf)";
  $("failure-reason").textContent = f.reason || f.message || "";
  const list = $("failure-list");
  list.textContent = "";
  if (failures && failures.length > 1) {
    list.append("leaf failures: ");
    failures.forEach((x, k) => {
      const a = document.createElement("a");
      a.textContent = `${x.path.split(" > ").pop()} (tick ${x.i})`;
      a.title = x.message;
      a.onclick = () => go(x.i);
      if (k) list.append(", ");
      list.append(a);
    });
  }
}

// ---------------------------------------------------------------------------- replay
function lowerBound(arr, x, key) { // last index with key(arr[k]) <= x, -1 if none
  let lo = 0, hi = arr.length - 1, ans = -1;
  while (lo <= hi) { const m = (lo + hi) >> 1; if (key(arr[m]) <= x) { ans = m; lo = m + 1; } else hi = m - 1; }
  return ans;
}

class Replay {
  constructor(doc) {
    this.doc = doc;
    this.tree = new TT.Tree($("tree"), doc.nodes);
    $("node-count").textContent = `(${doc.nodes.length} nodes)`;
    // statuses after each status record
    const cur = doc.nodes.map(() => "I");
    this.snaps = doc.status.map(([i, t, changed]) => {
      for (const [k, s] of Object.entries(changed)) cur[Number(k)] = TT.STATUS_LETTER[s];
      return { i, s: cur.join("") };
    });
    this.changeTicks = this.snaps.map((s) => s.i);
    this.tickT = doc.tick_t; // [[i, t], ...] sorted by i
    this.cursor = 0;
    const last = Math.max(0, doc.ticks - 1);
    const slider = $("slider");
    slider.max = String(last);
    slider.addEventListener("input", () => this.go(Number(slider.value)));
    $("btn-first").onclick = () => this.go(0);
    $("btn-last").onclick = () => this.go(last);
    $("btn-prev-tick").onclick = () => this.go(this.cursor - 1);
    $("btn-next-tick").onclick = () => this.go(this.cursor + 1);
    $("btn-prev-change").onclick = () => {
      const k = lowerBound(this.changeTicks, this.cursor - 1, (x) => x);
      this.go(k >= 0 ? this.changeTicks[k] : 0);
    };
    $("btn-next-change").onclick = () => {
      const next = this.changeTicks.find((x) => x > this.cursor);
      this.go(next === undefined ? last : next);
    };
    if (doc.failure) {
      $("btn-failure").disabled = false;
      $("btn-failure").onclick = () => this.go(doc.failure.i);
    }
    $("run-status").textContent = doc.outcome + (doc.reason ? ": " + doc.reason : "");
    $("run-status").className = "run-status " + doc.outcome;
    this.plots = [];
    const plotsEl = $("plots");
    const pick = (t) => this.go(this.tickAt(t));
    for (const [name, s] of Object.entries(doc.streams)) {
      if (!s.plotted) continue;
      const cols = name.endsWith("wrench") ? [0, 1, 2] : s.columns.map((_, k) => k);
      const p = new TT.Plot(plotsEl, `${name} [${s.unit}]`, cols.map((k) => s.columns[k]), pick);
      p.setData(s.t, s.v.map((row) => cols.map((k) => row[k])));
      this.plots.push(p);
    }
    if (doc.steps.length) {
      const t = doc.steps.map((s) => s[1]);
      const p = new TT.Plot(plotsEl, "RRRL decisions", ["action", "alpha"], pick);
      p.setData(t, doc.steps.map((s) => [num(s[2], "action"), num(s[2], "alpha")]));
      const q = new TT.Plot(plotsEl, "RRRL state [N]", ["fx", "fy", "fz"], pick);
      q.setData(t, doc.steps.map((s) => stateOf(s[2])));
      this.plots.push(p, q);
    }
    const t0 = this.timeAt(0), t1 = this.timeAt(last);
    for (const p of this.plots) p.range = [t0, t1 > t0 ? t1 : t0 + 1];
    this.go(0);
  }

  timeAt(i) {
    const a = this.tickT;
    if (!a.length) return 0;
    const k = lowerBound(a, i, (x) => x[0]);
    if (k < 0) return a[0][1];
    if (k >= a.length - 1 || a[k][0] === i) return a[k][1] + (k >= a.length - 1 && a.length > 1 ? (i - a[k][0]) * this.period() : 0);
    const [i0, t0] = a[k], [i1, t1] = a[k + 1];
    return t0 + (t1 - t0) * (i - i0) / (i1 - i0);
  }

  period() {
    const a = this.tickT;
    return a.length > 1 ? (a[a.length - 1][1] - a[0][1]) / Math.max(1, a[a.length - 1][0] - a[0][0]) : 0;
  }

  tickAt(t) {
    const a = this.tickT;
    let lo = 0, hi = Math.max(0, this.doc.ticks - 1);
    while (lo < hi) { const m = (lo + hi) >> 1; if (this.timeAt(m) < t) lo = m + 1; else hi = m; }
    return lo;
  }

  go(i) {
    const last = Math.max(0, this.doc.ticks - 1);
    i = Math.max(0, Math.min(last, Math.round(i)));
    this.cursor = i;
    $("slider").value = String(i);
    const k = lowerBound(this.snaps, i, (s) => s.i);
    const statuses = k >= 0 ? this.snaps[k].s : this.doc.nodes.map(() => "I").join("");
    const feedback = {};
    for (const f of this.doc.failures) if (f.i <= i && statuses[f.node] === "F") feedback[f.node] = f.message;
    const fail = this.doc.failure;
    const failing = fail && fail.node !== null && i >= fail.i ? fail.node : undefined;
    this.tree.setStatus(statuses, feedback, failing);
    const bb = {};
    for (const [bi, bt, key, client, op, value] of this.doc.bb) {
      if (bi > i) break;
      bb[key] = { i: bi, t: bt, client, op, value };
    }
    renderBlackboard(bb, i);
    const t = this.timeAt(i);
    $("clock").textContent = t.toFixed(3);
    $("tick").textContent = String(i);
    showFailure(fail && i >= fail.i ? fail : null, this.doc.failures, (x) => this.go(x));
    for (const p of this.plots) { p.cursor = t; p.draw(); }
  }
}

function stateOf(rec) { // the first three components of a decision's state (the force)
  const st = rec && Array.isArray(rec.state) ? rec.state : [];
  return [0, 1, 2].map((k) => (typeof st[k] === "number" ? st[k] : null));
}

function num(rec, key) {
  if (!rec || typeof rec !== "object") return null;
  const v = rec[key];
  return typeof v === "number" ? v : null;
}

// ---------------------------------------------------------------------------- live
class Live {
  constructor() {
    this.tree = null;
    this.plots = {};
    this.ended = false;
    $("stop").hidden = false;
    $("dropped-box").hidden = false;
    $("stop").onclick = () => this.stop();
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    const q = TOKEN ? "?token=" + encodeURIComponent(TOKEN) : "";
    this.ws = new WebSocket(`${proto}//${location.host}/ws${q}`);
    this.ws.onmessage = (e) => this.on(JSON.parse(e.data));
    this.ws.onclose = () => { if (!this.ended) $("run-status").textContent = "disconnected"; };
    this.drawPending = false;
  }

  on(m) {
    if (m.type === "hello") {
      $("title").textContent = m.title || "";
      if (m.nodes && m.nodes.length) {
        this.tree = new TT.Tree($("tree"), m.nodes);
        $("node-count").textContent = `(${m.nodes.length} nodes)`;
      }
    } else if (m.type === "tick") {
      this.frame(m);
    } else if (m.type === "end") {
      this.ended = true;
      $("stop").disabled = true;
      $("run-status").textContent = m.status + (m.reason ? ": " + m.reason : "");
      $("run-status").className = "run-status " + m.status;
      $("dropped").textContent = String(m.dropped);
      document.body.dataset.ended = m.status;
    }
  }

  frame(m) {
    if (!this.ended) { $("run-status").textContent = "RUNNING"; $("run-status").className = "run-status"; }
    $("clock").textContent = Number(m.t).toFixed(3);
    $("tick").textContent = String(m.i);
    $("dropped").textContent = String(m.dropped);
    if (this.tree) {
      let failing;
      const fb = {};
      for (const [k, msg] of Object.entries(m.feedback || {})) fb[Number(k)] = msg;
      this.tree.setStatus(m.status, fb, failing);
    }
    renderBlackboard(m.bb || {});
    for (const [name, rows] of Object.entries(m.samples || {})) this.addSamples(name, rows);
    if (m.camera) {
      $("camera-panel").hidden = false;
      $("camera").src = "data:image/jpeg;base64," + m.camera;
    }
    for (const p of Object.values(this.plots)) p.cursor = m.t;
    if (!this.drawPending) {
      this.drawPending = true;
      requestAnimationFrame(() => { this.drawPending = false; for (const p of Object.values(this.plots)) p.draw(); });
    }
  }

  addSamples(name, rows) {
    const SPEC = {
      wrench: ["wrench [N]", ["fx", "fy", "fz"], (r) => [r[0], r[1], r[2], r[3]]],
      holder_wrench: ["holder_wrench [N]", ["fx", "fy", "fz"], (r) => [r[0], r[1], r[2], r[3]]],
      ibvs_error_px: ["ibvs_error_px [px]", ["rms"], (r) => r],
      step: ["RRRL decisions", ["action", "alpha"], (r) => [r[0], num(r[1], "action"), num(r[1], "alpha")]],
      step_state: ["RRRL state [N]", ["fx", "fy", "fz"], (r) => [r[0], ...stateOf(r[1])]],
    };
    if (name === "step") this.addSamples("step_state", rows);
    const spec = SPEC[name];
    if (!spec) return;
    if (!this.plots[name]) this.plots[name] = new TT.Plot($("plots"), spec[0], spec[1], null);
    this.plots[name].append(rows.map(spec[2]), 30);
  }

  async stop() {
    $("stop").disabled = true;
    const r = await fetch("/api/stop", { method: "POST", headers: { ...HEADERS, "X-Tendtree-Stop": "1" } });
    $("run-status").textContent = r.ok ? "stopping…" : "stop refused: " + r.status;
  }
}

// ---------------------------------------------------------------------------- start
(async function main() {
  const s = await (await fetch("/api/session", { headers: HEADERS })).json();
  $("mode").textContent = s.mode;
  $("mode").className = "badge " + s.mode;
  $("title").textContent = s.title || "";
  document.title = `tendtree view: ${s.title || s.mode}`;
  if (s.mode === "replay") {
    $("controls").hidden = false;
    const doc = await (await fetch("/api/replay", { headers: HEADERS })).json();
    window.replay = new Replay(doc);
  } else {
    window.live = new Live();
  }
  document.body.dataset.ready = "1";
})();
