// ehas-hil scope page: the WebSocket's messages (see src/scope/link.rs) into uPlot charts and
// tables. Per actuator: position (and the stiff reference's in shadow mode), velocity, both
// chamber pressures, current; the plant's status counters and latency; the active faults.
"use strict";

const KEEP_S = 60;             // longest time window kept in memory, s
const REDRAW_MS = 200;         // charts are redrawn at most this often
const $ = (id) => document.getElementById(id);

const state = {
  paused: false, zoomed: false, windowS: 10, frames: 0, lastTick: null,
  actuators: [],               // {name, mode, el, data: {t, pos, vel, ph, pr, cur, lag}, charts}
  bitNames: [], status: null, latency: { t: [], w: [], c: [], r: [] },
  connections: 0, connected: false, dirty: false,
};
window.scopeState = state;     // for tests and for the curious

function el(tag, attrs, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

function chart(parent, title, series, yLabel, width) {
  const opts = {
    title, width, height: 170,
    scales: { x: { time: false } },
    series: [{ label: "t (s)" }].concat(series.map(([label, stroke]) => ({ label, stroke, width: 1.3 }))),
    axes: [{ label: "simulated time, s" }, { label: yLabel, size: 60 }],
    cursor: { drag: { x: true, y: false } },
    legend: { live: true },
    hooks: { setSelect: [(u) => { if (u.select.width > 2) setZoomed(true); }] },
  };
  const holder = el("div");
  parent.appendChild(holder);
  const u = new uPlot(opts, [[]].concat(series.map(() => [])), holder);
  holder.addEventListener("dblclick", () => setZoomed(false));
  return u;
}

function emptyData() { return { t: [], pos: [], vel: [], ph: [], pr: [], cur: [], lag: [], st: [], sp: [], rp: [], dp: [] }; }

function buildActuators(desc) {
  const root = $("actuators");
  root.textContent = "";
  state.bitNames = desc.fault_bit_names || [];
  state.actuators = desc.actuators.map((a, i) => {
    const sec = el("section", { id: "act-" + i, "data-name": a.name });
    const h = el("h2", {}, a.name + " ");
    h.appendChild(el("small", {}, a.mode + " mode"));
    sec.appendChild(h);
    const info = el("div", { class: "note" });
    info.appendChild(el("span", {}, "faults: "));
    info.appendChild(el("span", { id: "faults-" + i, class: "none" }, "none"));
    info.appendChild(el("span", {}, " | commands rejected "));
    info.appendChild(el("b", { id: "rejected-" + i }, "0"));
    info.appendChild(el("span", {}, " | position "));
    info.appendChild(el("b", { id: "pos-" + i }, "-"));
    info.appendChild(el("span", {}, " mm | points "));
    info.appendChild(el("b", { id: "points-" + i }, "0"));
    sec.appendChild(info);
    const grid = el("div", { class: "charts" });
    sec.appendChild(grid);
    root.appendChild(sec);
    const w = Math.max(300, Math.floor((root.clientWidth - 60) / 2));
    const shadow = a.mode === "shadow";
    const charts = {
      pos: chart(grid, "position", [["position mm", "#1f5fbf"]], "mm", w),
      vel: chart(grid, "velocity", [["velocity mm/s", "#7a3fb0"]], "mm/s", w),
      p: chart(grid, "chamber pressures", [["head MPa", "#c0392b"], ["rod MPa", "#16a085"]], "MPa", w),
      cur: chart(grid, "current", [["applied mA", "#d35400"], ["valve (lagged) mA", "#555"]], "mA", w),
    };
    if (shadow) {
      charts.sh = chart(grid, "shadow: simplified against reference",
        [["simplified mm", "#1f5fbf"], ["reference mm", "#b03060"]], "mm", w);
      charts.dp = chart(grid, "shadow: simplified - reference", [["difference um", "#333"]], "um", w);
    }
    return { name: a.name, mode: a.mode, data: emptyData(), charts, shadow };
  });
}

function trim(d, keys, tkey) {
  const t = d[tkey];
  if (!t.length) return;
  const cut = t[t.length - 1] - KEEP_S;
  let n = 0;
  while (n < t.length && t[n] < cut) n++;
  if (n > 0) for (const k of keys) d[k].splice(0, n);
}

function onFeedback(m) {
  state.frames += 1;
  if (m.tick.length) state.lastTick = m.tick[m.tick.length - 1];
  m.actuators.forEach((a, i) => {
    const act = state.actuators[i];
    if (!act) return;
    const d = act.data;
    d.t.push(...m.t_s);
    d.pos.push(...a.position_m.map((x) => x * 1e3));
    d.vel.push(...a.velocity_m_s.map((x) => x * 1e3));
    d.ph.push(...a.p_head_pa.map((x) => x * 1e-6));
    d.pr.push(...a.p_rod_pa.map((x) => x * 1e-6));
    d.cur.push(...a.current_applied_ma);
    d.lag.push(...a.lagged_current_ma);
    trim(d, ["t", "pos", "vel", "ph", "pr", "cur", "lag"], "t");
    showFaults(i, BigInt(a.fault_mask));
    $("rejected-" + i).textContent = a.commands_rejected;
    if (d.pos.length) $("pos-" + i).textContent = d.pos[d.pos.length - 1].toFixed(3);
    $("points-" + i).textContent = d.t.length;
  });
  for (const s of m.shadow) {
    const act = state.actuators[s.index];
    if (!act) continue;
    const d = act.data;
    d.st.push(...m.shadow_t_s);
    d.sp.push(...s.simplified_position_m.map((x) => x * 1e3));
    d.rp.push(...s.reference_position_m.map((x) => x * 1e3));
    d.dp.push(...s.position_diff_m.map((x) => x * 1e6));
    trim(d, ["st", "sp", "rp", "dp"], "st");
  }
  $("last-tick").textContent = state.lastTick === null ? "-" : state.lastTick;
  state.dirty = true;
}

function showFaults(i, mask) {
  const box = $("faults-" + i);
  const names = [];
  for (let b = 0n; b < 64n; b++) if ((mask >> b) & 1n) names.push(state.bitNames[Number(b)] || "bit " + b);
  const key = names.join(",");
  if (box.dataset.key === key) return;
  box.dataset.key = key;
  box.textContent = "";
  box.className = names.length ? "" : "none";
  if (!names.length) box.textContent = "none";
  for (const n of names) box.appendChild(el("span", { class: "fault" }, n));
}

const STATUS_ROWS = [
  ["ticks", "ticks"], ["commands applied", "commands_received"],
  ["commands rejected", "commands_rejected"], ["misses: late wake-up", "misses_late_wakeup"],
  ["misses: compute overrun", "misses_compute_overrun"], ["misses: late response", "misses_late_response"],
  ["watchdog trips", "watchdog_trips"], ["records dropped", "records_dropped"],
  ["fault changes applied", "fault_changes_applied"], ["fault changes rejected", "fault_changes_rejected"],
];
const LATENCY_ROWS = [["wake-up", "wakeup"], ["compute", "compute"], ["response", "response"]];

function table(id, rows) {
  const t = $(id);
  t.textContent = "";
  for (const r of rows) {
    const tr = el("tr");
    for (const [text, cls, cid] of r) {
      const td = el("td", cls ? { class: cls } : {}, text);
      if (cid) td.id = cid;
      tr.appendChild(td);
    }
    t.appendChild(tr);
  }
}

function onStatus(s) {
  state.status = s;
  table("status-table", STATUS_ROWS.map(([label, key]) => [[label], [String(s[key]), "v", "st-" + key]]));
  const us = (ns) => (ns / 1000).toFixed(1);
  table("latency-table", [[["", "", ""], ["p99", "v"], ["max", "v"]]].concat(LATENCY_ROWS.map(([label, key]) =>
    [[label], [us(s[key + "_p99_ns"]), "v", "lat-" + key + "-p99"], [us(s[key + "_max_ns"]), "v", "lat-" + key + "-max"]])));
  const L = state.latency;
  L.t.push(s.ticks / 1000); L.w.push(s.wakeup_p99_ns / 1000); L.c.push(s.compute_p99_ns / 1000); L.r.push(s.response_p99_ns / 1000);
  if (L.t.length > 3600) for (const k of ["t", "w", "c", "r"]) L[k].shift();
  if (state.latencyChart) state.latencyChart.setData([L.t, L.w, L.c, L.r]);
}

function onLink(m) {
  state.connected = m.connected;
  state.connections = m.connections;
  const l = $("link");
  l.textContent = m.detail;
  l.className = m.connected ? "up" : "";
  $("connections").textContent = m.connections;
}

function redraw() {
  if (!state.dirty || state.paused || state.zoomed) return;
  state.dirty = false;
  for (const a of state.actuators) {
    const d = a.data;
    if (!d.t.length) continue;
    const from = d.t[d.t.length - 1] - state.windowS;
    let i = 0;
    while (i < d.t.length && d.t[i] < from) i++;
    const s = (k) => d[k].slice(i);
    a.charts.pos.setData([s("t"), s("pos")]);
    a.charts.vel.setData([s("t"), s("vel")]);
    a.charts.p.setData([s("t"), s("ph"), s("pr")]);
    a.charts.cur.setData([s("t"), s("cur"), s("lag")]);
    if (a.shadow && d.st.length) {
      let j = 0;
      while (j < d.st.length && d.st[j] < from) j++;
      const z = (k) => d[k].slice(j);
      a.charts.sh.setData([z("st"), z("sp"), z("rp")]);
      a.charts.dp.setData([z("st"), z("dp")]);
    }
  }
}

function setZoomed(z) { state.zoomed = z; followState(); if (!z) state.dirty = true; }
function followState() {
  $("follow-state").textContent = state.paused ? "paused" : state.zoomed ? "zoomed (double-click a chart to follow again)" : "following";
  $("pause").textContent = state.paused ? "resume" : "pause";
}

async function faultRequest(op) {
  const res = $("fault-result");
  res.className = "note";
  res.textContent = "sending...";
  try {
    const r = await fetch("/api/faults", {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ op, text: $("fault-text").value }),
    });
    const a = await r.json();
    res.textContent = a.message;
    res.className = a.ok ? "good" : "bad";
  } catch (e) {
    res.textContent = "error: " + e;
    res.className = "bad";
  }
}

function connect() {
  const ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    if (m.type === "feedback") onFeedback(m);
    else if (m.type === "status") onStatus(m);
    else if (m.type === "link") onLink(m);
    else if (m.type === "description") buildActuators(m);
  };
  ws.onclose = () => {
    onLink({ connected: false, detail: "scope server unreachable: retrying", connections: state.connections });
    setTimeout(connect, 1000);
  };
}

function init() {
  $("pause").onclick = () => { state.paused = !state.paused; state.dirty = true; followState(); };
  $("window").onchange = (e) => { state.windowS = Number(e.target.value); state.dirty = true; };
  $("fault-apply").onclick = () => faultRequest("apply");
  $("fault-clear").onclick = () => faultRequest("clear");
  const L = state.latency;
  state.latencyChart = new uPlot({
    title: "p99 over the run", width: 300, height: 170, scales: { x: { time: false } },
    series: [{ label: "t (s)" }, { label: "wake-up", stroke: "#1f5fbf" }, { label: "compute", stroke: "#d35400" },
      { label: "response", stroke: "#16a085" }],
    axes: [{ label: "plant time, s" }, { label: "us", size: 50 }],
  }, [L.t, L.w, L.c, L.r], $("latency-chart"));
  followState();
  setInterval(redraw, REDRAW_MS);
  connect();
}
init();
