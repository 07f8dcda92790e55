// kbcrane view page: speaks the Foxglove WebSocket protocol to kbcrane view's server, subscribes
// to its JSON page channel (/kbcrane_view/page, about 30 Hz) and draws it. No library, no CDN.
// Protocol: text frames are JSON ops (serverInfo, advertise, unadvertise); binary frames with
// opcode 1 are message data: uint8 op, uint32 subscription id, uint64 log time (little endian),
// then the payload (here JSON text).
"use strict";

const NAMES = ["slew", "main", "knuckle"];
const COLORS = ["#d62728", "#1f77b4", "#2ca02c"];
const HISTORY_S = 20;
const plot = { t: [], e: [[], [], []], u: [[], [], []] };
let ws = null;
let pageChannel = null;
let config = { ws_port: 8765, commands: false, page_topic: "/kbcrane_view/page" };
let lastFrame = null;

function $(id) { return document.getElementById(id); }

function fmt(v, digits) { return v === null || v === undefined ? "-" : v.toFixed(digits); }

function connect() {
  const url = "ws://" + (location.hostname || "127.0.0.1") + ":" + config.ws_port;
  $("ws-url").textContent = url;
  ws = new WebSocket(url, ["foxglove.sdk.v1", "foxglove.websocket.v1"]);
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { setConn("connected", true); };
  ws.onclose = () => { setConn("disconnected", false); pageChannel = null; setTimeout(connect, 1000); };
  ws.onerror = () => { setConn("error", false); };
  ws.onmessage = (ev) => {
    if (typeof ev.data === "string") { onControl(JSON.parse(ev.data)); return; }
    const view = new DataView(ev.data);
    if (view.getUint8(0) !== 1) return;  // only message data
    const sub = view.getUint32(1, true);
    if (sub !== 1) return;
    const text = new TextDecoder().decode(new Uint8Array(ev.data, 13));
    onFrame(JSON.parse(text));
  };
}

function setConn(text, ok) {
  const el = $("conn");
  el.textContent = text;
  el.className = "badge " + (ok ? "ok" : "bad");
}

function onControl(msg) {
  if (msg.op === "advertise") {
    for (const ch of msg.channels) {
      if (ch.topic === config.page_topic && pageChannel === null) {
        pageChannel = ch.id;
        ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 1, channelId: ch.id }] }));
      }
    }
  } else if (msg.op === "unadvertise" && msg.channelIds.includes(pageChannel)) {
    pageChannel = null;
  }
}

let paths = { trail: { side: [], top: [] }, plan: { side: [], top: [] } };

function onFrame(s) {
  // the trail and plan come with every 15th frame: keep the last ones between
  if (s.trail) paths = { trail: s.trail, plan: s.plan };
  lastFrame = s;
  NAMES.forEach((n, i) => {
    $("pos-" + n).textContent = s.position ? fmt(s.position[i], 4) : "-";
    $("ref-" + n).textContent = s.setpoint ? fmt(s.setpoint[i], 4) : "-";
    $("err-" + n).textContent = s.error ? fmt(s.error[i], 4) : "-";
    $("u-" + n).textContent = s.u ? fmt(s.u[i], 3) : "-";
  });
  const st = s.status;
  const status = $("status");
  status.textContent = st ? st.state : "-";
  status.className = "badge " + (st ? st.state : "");
  $("status-detail").textContent = st
    ? "goal " + st.goal_id + (st.segment_count ? ", segment " + (st.segment + 1) + "/" + st.segment_count : "")
      + ", " + st.elapsed.toFixed(1) + "/" + st.planned.toFixed(1) + " s" + (st.message ? ": " + st.message : "")
    : "";
  $("tool").textContent = s.tool ? "(" + s.tool.map((v) => v.toFixed(2)).join(", ") + ")" : "-";
  $("valve-state").textContent = s.valve_state || "-";
  $("state-age").textContent = s.state_age === null ? "-" : s.state_age.toFixed(2);
  $("commands").hidden = !s.commands;
  const diag = $("diagnostics");
  diag.replaceChildren(...(s.diagnostics || []).map((d) => {
    const li = document.createElement("li");
    li.className = d.level;
    li.textContent = d.level + " " + d.name + (d.message ? ": " + d.message : "");
    return li;
  }));
  // plots: slew error in mrad, cylinder errors in mm
  const now = performance.now() / 1000;
  plot.t.push(now);
  for (let i = 0; i < 3; i++) {
    plot.e[i].push(s.error && s.error[i] !== null ? s.error[i] * 1000 : NaN);
    plot.u[i].push(s.u && s.u[i] !== null ? s.u[i] : NaN);
  }
  while (plot.t.length && plot.t[0] < now - HISTORY_S) {
    plot.t.shift();
    for (let i = 0; i < 3; i++) { plot.e[i].shift(); plot.u[i].shift(); }
  }
  requestAnimationFrame(draw);
}

// -- drawing -----------------------------------------------------------------------------
function mapper(canvas, xmin, xmax, ymin, ymax) {
  const pad = 20;
  const sx = (canvas.width - 2 * pad) / (xmax - xmin);
  const sy = (canvas.height - 2 * pad) / (ymax - ymin);
  const k = Math.min(sx, sy);  // same scale both ways: the crane keeps its shape
  return (p) => [pad + (p[0] - xmin) * k, canvas.height - pad - (p[1] - ymin) * k];
}

const BODY = {
  column: ["#e09a1a", 9], main_boom: ["#f0a500", 7], knuckle_boom: ["#f0a500", 6],
  main_cylinder: ["#777", 4], knuckle_cylinder: ["#777", 3], rope: ["#222", 1],
};

function polyline(ctx, map, pts, color, width, dash) {
  if (!pts || pts.length < 2) return;
  ctx.strokeStyle = color; ctx.lineWidth = width; ctx.setLineDash(dash || []);
  ctx.beginPath();
  pts.forEach((p, i) => { const q = map(p); if (i) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
  ctx.stroke();
  ctx.setLineDash([]);
}

function drawView(id, bodies, trail, plan, extents, ground) {
  const canvas = $(id);
  const ctx = canvas.getContext("2d");
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const map = mapper(canvas, ...extents);
  ctx.lineCap = "round";
  if (ground) polyline(ctx, map, [[extents[0], 0], [extents[1], 0]], "#8d6e63", 2);
  else {
    ctx.strokeStyle = "#ddd"; ctx.lineWidth = 1;
    const c = map([0, 0]), r = map([lastFrame.reach, 0])[0] - c[0];
    ctx.beginPath(); ctx.arc(c[0], c[1], r, 0, 2 * Math.PI); ctx.stroke();
  }
  polyline(ctx, map, plan, "#2ca02c", 2, [6, 4]);
  polyline(ctx, map, trail, "#d62728", 2);
  for (const [name, pts] of Object.entries(bodies || {})) {
    const style = BODY[name] || ["#444", 2];
    polyline(ctx, map, pts, style[0], style[1]);
  }
  if (bodies && bodies.knuckle_boom) {
    const tip = map(bodies.knuckle_boom[1]);
    ctx.fillStyle = "#d62728"; ctx.beginPath(); ctx.arc(tip[0], tip[1], 5, 0, 2 * Math.PI); ctx.fill();
  }
  if (bodies && bodies.rope) {
    const p = map(bodies.rope[1]);
    ctx.fillStyle = "#1f5fbf"; ctx.fillRect(p[0] - 8, p[1], 16, 16);
  }
}

function drawPlot(id, series, fixedRange) {
  const canvas = $(id);
  const ctx = canvas.getContext("2d");
  const w = canvas.width, h = canvas.height, pad = 30;
  ctx.clearRect(0, 0, w, h);
  let lo = fixedRange ? fixedRange[0] : Infinity, hi = fixedRange ? fixedRange[1] : -Infinity;
  if (!fixedRange) {
    for (const s of series) for (const v of s) if (isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    if (!isFinite(lo)) { lo = -1; hi = 1; }
    const m = Math.max(Math.abs(lo), Math.abs(hi), 1e-3) * 1.1;
    lo = -m; hi = m;
  }
  const n = plot.t.length;
  const t1 = n ? plot.t[n - 1] : 0, t0 = t1 - HISTORY_S;
  const X = (t) => pad + ((t - t0) / HISTORY_S) * (w - pad - 5);
  const Y = (v) => h - 15 - ((v - lo) / (hi - lo)) * (h - 25);
  ctx.strokeStyle = "#bbb"; ctx.lineWidth = 1; ctx.beginPath(); ctx.moveTo(pad, Y(0)); ctx.lineTo(w - 5, Y(0)); ctx.stroke();
  ctx.fillStyle = "#555"; ctx.font = "11px sans-serif";
  ctx.fillText(hi.toPrecision(2), 2, 12); ctx.fillText(lo.toPrecision(2), 2, h - 15);
  series.forEach((s, i) => {
    ctx.strokeStyle = COLORS[i]; ctx.lineWidth = 1.5; ctx.beginPath();
    let pen = false;
    for (let k = 0; k < n; k++) {
      if (!isFinite(s[k])) { pen = false; continue; }
      if (pen) ctx.lineTo(X(plot.t[k]), Y(s[k])); else ctx.moveTo(X(plot.t[k]), Y(s[k]));
      pen = true;
    }
    ctx.stroke();
    ctx.fillStyle = COLORS[i]; ctx.fillText(NAMES[i], w - 60, 12 + 12 * i);
  });
}

function draw() {
  const s = lastFrame;
  if (!s) return;
  const R = s.reach;
  drawView("side", s.side, paths.trail.side, paths.plan.side, [-0.5, R, -0.5, s.hinge_height + R * 0.75], true);
  drawView("top", s.top, paths.trail.top, paths.plan.top, [-R, R, -R, R], false);
  drawPlot("plot-error", plot.e, null);
  drawPlot("plot-u", plot.u, [-1, 1]);
}

// -- commands ----------------------------------------------------------------------------
async function command(name) {
  $("command-reply").textContent = name + "...";
  try {
    const res = await fetch("api/" + name, { method: "POST" });
    const body = await res.json();
    $("command-reply").textContent = name + ": " + (body.success ? "ok" : "refused") + (body.message ? " (" + body.message + ")" : "");
  } catch (e) {
    $("command-reply").textContent = name + " failed: " + e;
  }
}

async function start() {
  try {
    config = await (await fetch("config.json")).json();
  } catch (e) { /* defaults */ }
  $("commands").hidden = !config.commands;
  $("btn-stop").onclick = () => command("stop");
  $("btn-estop").onclick = () => command("estop");
  connect();
}

start();
