// drivelab web UI: one page, hash routes, the JSON API (/api/openapi.json) and uPlot.
// Pages: #/vehicles[/name], #/scenarios, #/run, #/results, #/results/<id>, #/compare/<id,id,…>,
// #/inspect/<id,id,…>.
"use strict";

const $ = (sel, root = document) => root.querySelector(sel);
const main = () => $("#main");
const state = JSON.parse(localStorage.getItem("drivelab") || "{}");
const save = () => localStorage.setItem("drivelab", JSON.stringify(state));
// For tests and the curious: what the page has seen.
window.drivelab = { livePoints: 0, runStatus: "", lastRun: null };

function esc(s) {
  return String(s ?? "").replace(/[&<>"']/g, (c) => ({ "&": "&amp;", "<": "&lt;", ">": "&gt;", '"': "&quot;", "'": "&#39;" }[c]));
}
function flash(msg, bad = false) {
  const f = $("#flash");
  f.textContent = msg;
  f.className = bad ? "bad" : "";
}
async function api(path, opts = {}) {
  const r = await fetch(path, {
    ...opts,
    headers: opts.body ? { "content-type": "application/json" } : {},
  });
  const text = await r.text();
  let body = null;
  try { body = text ? JSON.parse(text) : null; } catch (_) { body = text; }
  if (!r.ok) {
    const err = new Error((body && body.error) || `${r.status} ${r.statusText}`);
    err.field = body && body.field;
    err.status = r.status;
    throw err;
  }
  return body;
}
function fmt(v, digits = 4) {
  if (v === null || v === undefined) return "—";
  if (typeof v !== "number") return esc(v);
  if (v === 0) return "0";
  const a = Math.abs(v);
  return a >= 1e5 || a < 1e-3 ? v.toExponential(3) : Number(v.toPrecision(digits)).toString();
}
function plot(el, title, series, data, opts = {}) {
  el.innerHTML = "";
  const width = Math.max(480, el.clientWidth || 600);
  return new uPlot({
    title, width, height: opts.height || 260,
    scales: { x: { time: false }, ...(opts.scales || {}) },
    axes: opts.axes || [{ label: opts.xLabel || "time, s" }, { label: opts.yLabel || "" }],
    series: [{ label: opts.xLabel || "t" }, ...series],
    hooks: opts.hooks || {},
    cursor: opts.cursor || { drag: { x: true, y: false } },
  }, data, el);
}
const COLORS = ["#1565c0", "#c62828", "#2e7d32", "#ef6c00", "#6a1b9a", "#00838f"];
// A uPlot draw hook marking shifts on the time axis: a line at each shift's start (solid up,
// dashed down), from a summary's `shifts.per_shift`.
function shiftMarks(perShift, color = "#555") {
  return (u) => {
    const g = u.ctx, top = u.bbox.top, h = u.bbox.height;
    g.save(); g.lineWidth = 1; g.strokeStyle = color; g.globalAlpha = 0.45;
    (perShift || []).forEach((s) => {
      const x = u.valToPos(s.start_s, "x", true);
      if (x < u.bbox.left || x > u.bbox.left + u.bbox.width) return;
      g.setLineDash(s.up ? [] : [4, 3]);
      g.beginPath(); g.moveTo(x, top); g.lineTo(x, top + h); g.stroke();
    });
    g.restore();
  };
}

// ---------------------------------------------------------------- vehicles
async function pageVehicles(name) {
  const list = await api("/api/vehicles");
  name = name || state.vehicle || list[0].name;
  main().innerHTML = `<h1>Vehicles</h1><div class="cols">
    <div class="card list" id="vlist">${list.map((v) => `<a href="#/vehicles/${encodeURIComponent(v.name)}" data-name="${esc(v.name)}" class="${v.name === name ? "active" : ""}">${esc(v.name)}<small>${esc(v.source)} · ${esc(v.description)}</small></a>`).join("")}</div>
    <div id="vdetail"><div class="card">loading ${esc(name)}…</div></div></div>`;
  let v;
  try { v = await api(`/api/vehicles/${encodeURIComponent(name)}`); }
  catch (e) { $("#vdetail").innerHTML = `<div class="card err">${esc(e.message)}</div>`; return; }
  state.vehicle = name; save();
  const changes = {};
  $("#vdetail").innerHTML = `
    <div class="card"><h2>${esc(v.name)} <small>(${esc(v.source)})</small></h2>
      <div class="row"><label>Save as <input type="text" id="newname" placeholder="new vehicle name" value="${esc(v.name)}-edited"></label>
      <button id="savev">Save as new vehicle</button><span id="vmsg"></span></div>
      <div class="plots"><div id="fullload"></div><div><canvas class="map" id="bsfc" width="560" height="300"></canvas></div></div></div>
    <div class="card"><h2>Parameters</h2><table id="fields"><tr><th>parameter</th><th>value</th><th>unit</th><th>where it comes from</th><th></th></tr>
      ${v.fields.map((f) => `<tr data-path="${esc(f.path)}"><td>${esc(f.path)}</td><td>${f.kind === "boolean"
        ? `<input type="checkbox" name="${esc(f.path)}" ${f.value ? "checked" : ""}>`
        : f.kind === "array" ? cells(f)
        : `<input type="number" step="any" name="${esc(f.path)}" value="${esc(f.value)}">`}</td><td>${esc(f.unit)}</td><td class="help">${esc(f.help)}</td><td class="err"></td></tr>`).join("")}</table></div>`;
  // The curves and the map drawn from the values as edited (a curve's cells redraw them live).
  const edited = () => {
    const m = JSON.parse(JSON.stringify(v.maps));
    for (const [path, val] of Object.entries(changes)) {
      const [comp, map, key] = path.split(".");
      if (comp === "engine" && m[map] && key in m[map]) m[map][key] = val;
    }
    return m;
  };
  const redraw = () => { drawFullLoad(edited()); drawBsfc($("#bsfc"), edited()); };
  redraw();
  let timer = null;
  const validate = async () => {
    document.querySelectorAll("#fields td.err").forEach((td) => (td.textContent = ""));
    document.querySelectorAll("#fields input").forEach((i) => i.classList.remove("invalid"));
    let verdict;
    try {
      verdict = await api(`/api/vehicles/${encodeURIComponent(name)}/validate`, { method: "POST", body: JSON.stringify({ changes }) });
    } catch (e) { verdict = { ok: false, error: e.message }; }
    if (verdict.ok) {
      $("#vmsg").textContent = Object.keys(changes).length ? `${Object.keys(changes).length} change(s), valid` : "";
      $("#vmsg").className = "";
      return true;
    }
    const row = verdict.field && document.querySelector(`#fields tr[data-path="${CSS.escape(verdict.field)}"]`);
    if (row) { row.querySelector("td.err").textContent = verdict.error; row.querySelector("input").classList.add("invalid"); }
    $("#vmsg").textContent = verdict.error; $("#vmsg").className = "err";
    return false;
  };
  $("#fields").addEventListener("input", (ev) => {
    const i = ev.target;
    if (i.classList.contains("cell")) {
      // One cell of an array (a curve, a map's row): the whole array is the change.
      const path = i.dataset.path, field = v.fields.find((f) => f.path === path);
      const cur = JSON.parse(JSON.stringify(changes[path] ?? field.value));
      const x = i.value === "" ? null : Number(i.value), j = Number(i.dataset.j), k = Number(i.dataset.i);
      if (j >= 0) cur[j][k] = x; else cur[k] = x;
      if (JSON.stringify(cur) === JSON.stringify(field.value)) delete changes[path]; else changes[path] = cur;
      const orig = j >= 0 ? field.value[j][k] : field.value[k];
      i.classList.toggle("changed", x !== orig);
      redraw();
      clearTimeout(timer); timer = setTimeout(validate, 250);
      return;
    }
    const field = v.fields.find((f) => f.path === i.name);
    if (!field) return;
    const val = i.type === "checkbox" ? i.checked : i.value === "" ? null : Number(i.value);
    if (val === field.value) delete changes[i.name]; else changes[i.name] = val;
    i.classList.toggle("changed", i.name in changes);
    clearTimeout(timer); timer = setTimeout(validate, 250);
  });
  $("#savev").onclick = async () => {
    if (!(await validate())) return;
    try {
      const r = await api("/api/vehicles", { method: "POST", body: JSON.stringify({ name: $("#newname").value.trim(), base: name, changes }) });
      flash(`saved ${r.name}`);
      state.vehicle = r.name; save();
      location.hash = `#/vehicles/${encodeURIComponent(r.name)}`;
    } catch (e) { $("#vmsg").textContent = e.message; $("#vmsg").className = "err"; }
  };
}

// An array field as a table of cells: one row, or a map's rows.
function cells(f) {
  const nested = Array.isArray(f.value[0]);
  const rows = nested ? f.value : [f.value];
  return `<div class="cells">${rows.map((r, j) => `<div class="cellrow">${r.map((x, i) => `<input type="number" step="any" class="cell" data-path="${esc(f.path)}" data-j="${nested ? j : -1}" data-i="${i}" value="${esc(x)}">`).join("")}</div>`).join("")}</div>`;
}

function drawFullLoad(m) {
  const fl = m.full_load;
  if (!fl) return;
  const fr = m.friction;
  const x = fl.speed_rpm;
  const drag = fr ? x.map((n) => -interp(fr.speed_rpm, fr.torque_nm, n)) : x.map(() => null);
  const lines = [["upshift", m.upshift_rpm, "#2e7d32"], ["downshift", m.downshift_rpm, "#ef6c00"], ["idle", m.idle_rpm, "#6b7484"]];
  plot($("#fullload"), "Full load, friction and shift lines", [
    { label: "full load, N·m", stroke: COLORS[0], width: 2 },
    { label: "friction (motoring), N·m", stroke: COLORS[1] },
  ], [x, fl.torque_nm, drag], {
    xLabel: "engine speed, rpm", yLabel: "torque, N·m",
    hooks: { draw: [(u) => {
      const ctx = u.ctx;
      for (const [label, rpm, color] of lines) {
        if (typeof rpm !== "number") continue;
        const px = u.valToPos(rpm, "x", true);
        ctx.save(); ctx.strokeStyle = color; ctx.setLineDash([6, 4]); ctx.lineWidth = 1.5;
        ctx.beginPath(); ctx.moveTo(px, u.bbox.top); ctx.lineTo(px, u.bbox.top + u.bbox.height); ctx.stroke();
        ctx.fillStyle = color; ctx.font = "12px sans-serif"; ctx.fillText(`${label} ${rpm}`, px + 4, u.bbox.top + 14);
        ctx.restore();
      }
    }] },
  });
}

function interp(xs, ys, x) {
  if (x <= xs[0]) return ys[0];
  for (let i = 1; i < xs.length; i++) if (x <= xs[i]) return ys[i - 1] + (ys[i] - ys[i - 1]) * (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
  return ys[ys.length - 1];
}

// BSFC (g/kWh) over speed × torque as a heat map, the full-load curve on top; `points` are
// engine operating points [rpm, N·m] drawn as dots.
function drawBsfc(cv, m, points) {
  const fm = m.fuel_map, fl = m.full_load;
  const ctx = cv.getContext("2d");
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, cv.width, cv.height);
  if (!fm || !fl) { ctx.fillStyle = "#6b7484"; ctx.fillText("no fuel map", 20, 20); return; }
  const L = 50, R = 70, T = 24, B = 34, W = cv.width - L - R, H = cv.height - T - B;
  const n0 = fm.speed_rpm[0], n1 = fm.speed_rpm[fm.speed_rpm.length - 1];
  const t1 = Math.max(...fl.torque_nm) * 1.05;
  const X = (n) => L + (n - n0) / (n1 - n0) * W, Y = (t) => T + H - t / t1 * H;
  const rows = fm.fuel_g_per_h; // one row per speed, over torque
  const bsfc = (n, t) => {
    if (t <= 0) return null;
    const f = interp(fm.speed_rpm, rows.map((row) => interp(fm.torque_nm, row, t)), n);
    const p = t * n * Math.PI / 30 / 1000; // kW
    return f / p;
  };
  const lo = 180, hi = 320;
  for (let px = 0; px < W; px += 4) for (let py = 0; py < H; py += 4) {
    const n = n0 + (px / W) * (n1 - n0), t = (1 - py / H) * t1;
    if (t > interp(fl.speed_rpm, fl.torque_nm, n)) continue;
    const b = bsfc(n, t);
    if (b === null || !isFinite(b)) continue;
    const q = Math.min(1, Math.max(0, (b - lo) / (hi - lo)));
    ctx.fillStyle = `hsl(${(1 - q) * 220}, 70%, ${45 + q * 25}%)`;
    ctx.fillRect(L + px, T + py, 4, 4);
  }
  ctx.strokeStyle = "#000"; ctx.lineWidth = 2; ctx.beginPath();
  fl.speed_rpm.forEach((n, i) => { const x = X(Math.min(n1, n)), y = Y(fl.torque_nm[i]); i ? ctx.lineTo(x, y) : ctx.moveTo(x, y); });
  ctx.stroke();
  if (points) {
    ctx.save(); ctx.beginPath(); ctx.rect(L, T, W, H); ctx.clip();
    ctx.fillStyle = "rgba(0,0,0,.45)";
    for (const [n, t] of points) if (t > 0) { ctx.beginPath(); ctx.arc(X(n), Y(t), 1.6, 0, 7); ctx.fill(); }
    ctx.restore();
  }
  ctx.fillStyle = "#1d2430"; ctx.font = "12px sans-serif";
  ctx.fillText("BSFC, g/kWh (full load in black)", L, 14);
  ctx.fillText(`${n0}`, L - 8, cv.height - 14); ctx.fillText(`${n1} rpm`, L + W - 30, cv.height - 14);
  ctx.fillText(`${Math.round(t1)} N·m`, 2, T + 10); ctx.fillText("0", L - 14, T + H);
  for (let i = 0; i <= 10; i++) {
    const q = i / 10; ctx.fillStyle = `hsl(${(1 - q) * 220}, 70%, ${45 + q * 25}%)`;
    ctx.fillRect(L + W + 14, T + H - (i + 1) * H / 11, 14, H / 11);
  }
  ctx.fillStyle = "#1d2430"; ctx.fillText(`${lo}`, L + W + 32, T + H); ctx.fillText(`${hi}`, L + W + 32, T + 10);
}

// ---------------------------------------------------------------- scenarios
const SETTINGS = {
  "drive-cycle": [],
  wot: [["from_kmh", "start speed, km/h", 0], ["duration_s", "duration, s", 150]],
  gradeability: [],
  cruise: [["speed_kmh", "speed, km/h", 50], ["grade_pct", "grade, %", 0]],
  coastdown: [["from_kmh", "start speed, km/h", 80], ["to_kmh", "end speed, km/h", 10]],
};
async function pageScenarios() {
  const [scen, cycles] = await Promise.all([api("/api/scenarios"), api("/api/cycles")]);
  const sc = state.scenario || { scenario: "drive-cycle", cycle: "manhattan_bus", settings: {} };
  main().innerHTML = `<h1>Scenarios</h1><div class="card">
    <div class="row"><label>Scenario <select id="scen">${scen.filter((s) => SETTINGS[s.name]).map((s) => `<option value="${esc(s.name)}" ${s.name === sc.scenario ? "selected" : ""}>${esc(s.name)} — ${esc(s.description)}</option>`).join("")}</select></label></div>
    <div class="row" id="cyclerow"><label>Cycle or mission <select id="cycle">${cycles.map((c) => `<option value="${esc(c.kind)}:${esc(c.name)}" ${c.name === (sc.mission || sc.cycle) ? "selected" : ""}>${esc(c.name)} (${esc(c.kind)}) — ${esc(c.description)}</option>`).join("")}</select></label></div>
    <div class="row" id="settings"></div>
    <div class="row"><button id="use">Use for the next run</button></div></div>
    <div class="card"><div id="cycleplot"></div></div>`;
  const draw = async () => {
    const s = $("#scen").value;
    $("#cyclerow").style.display = s === "drive-cycle" ? "" : "none";
    $("#settings").innerHTML = SETTINGS[s].map(([k, label, d]) => `<label>${esc(label)} <input type="number" step="any" name="${k}" value="${esc(sc.settings?.[k] ?? d)}"></label>`).join("");
    if (s !== "drive-cycle") { $("#cycleplot").innerHTML = `<p>${esc(scen.find((x) => x.name === s).description)}</p>`; return; }
    const [, name] = $("#cycle").value.split(":");
    const c = await api(`/api/cycles/${encodeURIComponent(name)}`);
    plot($("#cycleplot"), `${c.name}: ${fmt(c.distance_km)} km${c.duration_s ? `, ${fmt(c.duration_s)} s` : ""}`, [{ label: "target speed, km/h", stroke: COLORS[0] }], [c.x, c.speed_kmh], { xLabel: c.x_label, yLabel: "km/h" });
  };
  $("#scen").onchange = draw; $("#cycle").onchange = draw;
  await draw();
  $("#use").onclick = () => {
    const s = $("#scen").value, [kind, name] = $("#cycle").value.split(":");
    const settings = {};
    document.querySelectorAll("#settings input").forEach((i) => (settings[i.name] = Number(i.value)));
    state.scenario = { scenario: s, cycle: kind === "cycle" ? name : null, mission: kind === "mission" ? name : null, settings };
    save(); flash(`next run: ${s}${s === "drive-cycle" ? " on " + name : ""}`);
    location.hash = "#/run";
  };
}

// ---------------------------------------------------------------- run
async function pageRun() {
  const vehicles = await api("/api/vehicles");
  const sc = state.scenario || { scenario: "drive-cycle", cycle: "manhattan_bus", settings: {} };
  const what = sc.scenario === "drive-cycle" ? `${sc.mission || sc.cycle}` : `${sc.scenario} ${JSON.stringify(sc.settings)}`;
  main().innerHTML = `<h1>Run</h1><div class="card">
    <div class="row"><label>Vehicle <select id="rveh">${vehicles.map((v) => `<option ${v.name === state.vehicle ? "selected" : ""}>${esc(v.name)}</option>`).join("")}</select></label>
      <span>Scenario: <b id="rscen">${esc(what)}</b> (<a href="#/scenarios">change</a>)</span>
      <label title="vehicle values by their path in the vehicle file, as drivelab run --set: PATH=VALUE, PATH*=FACTOR or PATH+=OFFSET, separated by ;">Settings <input id="rset" size="36" placeholder="chassis.cda_m2=5.04; chassis.payload_kg=2000" value="${esc(state.set || "")}"></label>
      <label title="the payload carried (replaces the vehicle file's); empty: the file's">Payload, kg <input type="number" step="any" id="rpayload" size="7" value="${esc(state.payload ?? "")}"></label>
      <label title="the model step; empty: 1 ms">Step, ms <input type="number" step="any" id="rstep" size="5" value="${esc(state.step ?? "")}"></label>
      <label title="rows a second in the trace; empty: 10 Hz">Recording, Hz <input type="number" step="any" id="rhz" size="5" value="${esc(state.hz ?? "")}"></label>
      <label>Speed <select id="rspeed">${["x10", "x100", "x1000", "max"].map((s) => `<option ${s === (state.speed || "x100") ? "selected" : ""}>${s}</option>`).join("")}</select></label>
      <button id="start">Start</button><button class="secondary" id="cancel" disabled>Cancel</button></div>
    ${progressRow()}</div>${livePlots()}`;
  $("#start").onclick = async () => {
    state.vehicle = $("#rveh").value; state.speed = $("#rspeed").value; state.set = $("#rset").value;
    state.payload = $("#rpayload").value; state.step = $("#rstep").value; state.hz = $("#rhz").value; save();
    const set = state.set.split(/[;\n]/).map((x) => x.trim()).filter(Boolean);
    // Payload, step and recording rate when given (the server checks each and names it).
    const num = (v) => (v === "" || v === undefined ? undefined : Number(v));
    const extra = { payload_kg: num(state.payload), step_ms: num(state.step), record_hz: num(state.hz) };
    try {
      const r = await api("/api/runs", { method: "POST", body: JSON.stringify({ vehicle: state.vehicle, scenario: sc.scenario, cycle: sc.cycle || undefined, mission: sc.mission || undefined, speed: state.speed, settings: { ...(sc.settings || {}), ...extra, set } }) });
      watchRun(r.id);
    } catch (e) { $("#rstatus").textContent = e.message; $("#rstatus").className = "err"; }
  };
}

let liveSocket = null; // the live run the Run page is watching; closed when the page changes

const progressRow = () => `<div class="row"><progress id="prog" max="1" value="0"></progress><span id="rstatus"></span><span id="rnote"></span></div>`;
const livePlots = () => `<div class="plots"><div class="card"><div id="lspeed"></div></div><div class="card"><div id="lrpm"></div></div><div class="card"><div id="lfuel"></div></div></div>`;

// The live view of a run this server is showing: a `drivelab realtime --live-port` run, or a
// UI run opened from elsewhere.
async function pageLive(id) {
  main().innerHTML = `<h1>Live: run ${esc(id)}</h1><div class="card">${progressRow()}
    <button id="start" hidden></button><button id="cancel" hidden></button></div>${livePlots()}`;
  watchRun(id);
}

function watchRun(id) {
  window.drivelab.lastRun = id; window.drivelab.livePoints = 0; window.drivelab.runStatus = "running";
  $("#start").disabled = true; $("#cancel").disabled = false;
  $("#rstatus").className = "status-running"; $("#rstatus").textContent = `run ${id} running`;
  const d = [[], [], [], [], [], []];
  const speed = plot($("#lspeed"), "Vehicle speed", [{ label: "speed, km/h", stroke: COLORS[0], width: 2 }, { label: "target, km/h", stroke: COLORS[1], dash: [5, 3] }], [[], [], []], { yLabel: "km/h" });
  const rpm = plot($("#lrpm"), "Engine speed and gear", [{ label: "engine, rpm", stroke: COLORS[2], scale: "rpm" }, { label: "gear", stroke: COLORS[3], scale: "gear" }], [[], [], []], {
    scales: { rpm: {}, gear: { range: [0, 14] } }, axes: [{ label: "time, s" }, { scale: "rpm", label: "rpm" }, { scale: "gear", side: 1, label: "gear", grid: { show: false } }],
  });
  const fuel = plot($("#lfuel"), "Fuel rate", [{ label: "fuel, g/s", stroke: COLORS[4] }], [[], []], { yLabel: "g/s" });
  $("#cancel").onclick = () => api(`/api/runs/${id}/cancel`, { method: "POST" }).catch((e) => flash(e.message, true));
  const ws = new WebSocket(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}/api/runs/${id}/live`);
  liveSocket = ws;
  let dirty = false;
  const redraw = () => {
    if (!dirty) return; dirty = false;
    speed.setData([d[0], d[1], d[2]]); rpm.setData([d[0], d[3], d[4]]); fuel.setData([d[0], d[5]]);
  };
  const timer = setInterval(redraw, 250);
  ws.onmessage = (ev) => {
    const m = JSON.parse(ev.data);
    for (const s of m.samples || []) for (let k = 0; k < 6; k++) d[k].push(s[k]);
    if (m.samples && m.samples.length) { dirty = true; window.drivelab.livePoints = d[0].length; }
    if (typeof m.progress === "number") $("#prog").value = m.progress;
    if (m.note) $("#rnote").textContent = " · " + m.note;
    if (m.status) {
      clearInterval(timer); dirty = true; redraw();
      window.drivelab.runStatus = m.status;
      $("#start").disabled = false; $("#cancel").disabled = true;
      $("#rstatus").className = `status-${m.status}`;
      $("#rstatus").innerHTML = m.status === "done"
        ? `run ${id} done — <a href="#/results/${id}" id="openresult">open the result</a>`
        : `run ${id} ${esc(m.status)}${m.message ? ": " + esc(m.message) : ""}`;
      if (m.status === "done") $("#prog").value = 1;
    }
  };
  ws.onerror = () => { if (liveSocket === ws) flash("live connection lost", true); };
}

// ---------------------------------------------------------------- results
async function pageResults() {
  const runs = await api("/api/runs");
  let sortKey = "id", desc = true, filter = state.filter || "";
  main().innerHTML = `<h1>Results</h1><div class="card">
    <div class="row"><input type="text" id="filter" placeholder="filter: vehicle, cycle, status…" value="${esc(filter)}">
    <button id="cmp" disabled>Compare selected</button><span id="rmsg"></span></div>
    <table id="runs"></table></div>`;
  const cols = [["id", "id"], ["vehicle", "vehicle"], ["scenario", "scenario"], ["cycle", "cycle / mission"], ["status", "status"], ["fuel", "l/100 km"], ["rmse", "RMSE km/h"], ["headline", "scenario result"], ["started_at", "started (UTC)"], ["source", "from"]];
  const val = (r, k) => k === "fuel" ? r.metrics?.fuel_l_per_100km : k === "rmse" ? r.metrics?.trace_rmse_kmh : k === "headline" ? r.metrics?.headline_text ?? "" : r[k];
  const selected = new Set();
  const draw = () => {
    const f = filter.toLowerCase();
    const rows = runs.filter((r) => !f || [r.vehicle, r.scenario, r.cycle, r.status, r.source, String(r.id)].some((x) => String(x).toLowerCase().includes(f)))
      .sort((a, b) => { const x = val(a, sortKey), y = val(b, sortKey); return (x > y ? 1 : x < y ? -1 : 0) * (desc ? -1 : 1); });
    $("#runs").innerHTML = `<tr><th></th>${cols.map(([k, l]) => `<th class="sort" data-k="${k}">${esc(l)}${k === sortKey ? (desc ? " ▾" : " ▴") : ""}</th>`).join("")}<th></th></tr>` +
      rows.map((r) => `<tr data-id="${r.id}"><td><input type="checkbox" class="pick" value="${r.id}" ${selected.has(r.id) ? "checked" : ""} ${r.status === "done" ? "" : "disabled"}></td>
        <td><a href="#/results/${r.id}">${r.id}</a></td><td>${esc(r.vehicle)}</td><td>${esc(r.scenario)}</td><td>${esc(r.cycle)}</td>
        <td class="status-${esc(r.status)}" title="${esc(r.message)}">${esc(r.status)}${r.metrics?.following && r.metrics.following !== "followed" ? ` (${esc(r.metrics.following.replace("_", " "))})` : ""}</td><td class="num">${fmt(val(r, "fuel"))}</td><td class="num">${fmt(val(r, "rmse"))}</td><td>${esc(val(r, "headline"))}</td>
        <td>${esc(r.started_at.replace("T", " ").slice(0, 19))}</td><td>${esc(r.source)}</td>
        <td><button class="secondary del" data-id="${r.id}" ${r.status === "running" ? "disabled" : ""}>Delete</button></td></tr>`).join("");
    $("#cmp").disabled = selected.size < 2;
  };
  draw();
  $("#filter").oninput = (e) => { filter = e.target.value; state.filter = filter; save(); draw(); };
  $("#runs").onclick = async (e) => {
    const t = e.target;
    if (t.matches("th.sort")) { const k = t.dataset.k; desc = k === sortKey ? !desc : false; sortKey = k; draw(); }
    if (t.matches(".pick")) { const id = Number(t.value); t.checked ? selected.add(id) : selected.delete(id); $("#cmp").disabled = selected.size < 2; }
    if (t.matches(".del")) {
      const id = Number(t.dataset.id);
      try { await api(`/api/runs/${id}`, { method: "DELETE" }); runs.splice(runs.findIndex((r) => r.id === id), 1); selected.delete(id); draw(); flash(`deleted run ${id}`); }
      catch (err) { flash(err.message, true); }
    }
  };
  $("#cmp").onclick = () => { location.hash = `#/compare/${[...selected].sort((a, b) => a - b).join(",")}`; };
}

function metricsTable(summary) {
  const rows = [];
  const walk = (o, p) => {
    for (const [k, v] of Object.entries(o)) {
      const key = p ? `${p}.${k}` : k;
      if (v && typeof v === "object" && !Array.isArray(v)) walk(v, key);
      else if (!Array.isArray(v)) rows.push([key, v]);
    }
  };
  walk(summary, "");
  return `<table class="metrics">${rows.map(([k, v]) => `<tr><td>${esc(k)}</td><td class="num">${fmt(v, 6)}</td></tr>`).join("")}</table>`;
}

function auditChart(cv, e) {
  const ctx = cv.getContext("2d");
  const items = Object.entries(e || {}).filter(([k, v]) => typeof v === "number" && k !== "residual");
  const max = Math.max(1e-9, ...items.map(([, v]) => Math.abs(v)));
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, cv.width, cv.height);
  const rowH = Math.min(22, (cv.height - 20) / Math.max(1, items.length));
  ctx.font = "12px sans-serif";
  items.forEach(([k, v], i) => {
    const y = 10 + i * rowH, w = Math.abs(v) / max * (cv.width - 260);
    ctx.fillStyle = "#1d2430"; ctx.fillText(k.replace(/_/g, " "), 4, y + rowH * 0.7);
    ctx.fillStyle = v >= 0 ? "#1565c0" : "#ef6c00"; ctx.fillRect(170, y + 3, w, rowH - 6);
    ctx.fillStyle = "#1d2430"; ctx.fillText(`${fmt(v)} kWh`, 176 + w, y + rowH * 0.7);
  });
}

async function pageRunDetail(id) {
  const d = await api(`/api/runs/${id}`);
  const r = d.run;
  main().innerHTML = `<h1>Run ${r.id}: ${esc(r.vehicle)} — ${esc(r.scenario)} ${esc(r.cycle)} <span class="status-${esc(r.status)}">${esc(r.status)}</span></h1>
    ${r.message ? `<div class="card err">${esc(r.message)}</div>` : ""}
    <div class="card row"><a href="/api/runs/${r.id}/files/timeseries.csv" download id="csv"><button class="secondary">Export CSV</button></a>
      <a href="/api/runs/${r.id}/files/timeseries.parquet" download id="parquet"><button class="secondary">Export Parquet</button></a>
      <a href="/api/runs/${r.id}/files/summary.json" download><button class="secondary">summary.json</button></a>
      <a href="/api/runs/${r.id}/report.html" target="_blank" id="reportlink"><button class="secondary">HTML report</button></a>
      ${r.status === "done" ? `<a href="#/inspect/${r.id}" id="inspectlink"><button class="secondary">Inspect signals</button></a>` : ""}
      <span>folder: <code>${esc(r.dir)}</code></span></div>`;
  if (r.status !== "done") return;
  main().insertAdjacentHTML("beforeend", `<div class="cols wide"><div class="card"><h2>Metrics</h2>${metricsTable(d.summary)}</div><div>
    <div class="card"><h2>Energy audit</h2><canvas id="audit" width="640" height="340"></canvas></div>
    <div class="card"><h2>Engine operating points on the BSFC map</h2><canvas class="map" id="opmap" width="640" height="340"></canvas></div>
    <div class="card"><h2>Signals</h2><div class="row"><select id="sig" multiple size="6">${(d.signals || []).map((s) => `<option ${["Vehicle_Speed_kmh", "Cycle_TargetSpeed_kmh"].includes(s) ? "selected" : ""}>${esc(s)}</option>`).join("")}</select>
      <button id="plotsig">Plot</button><span>drag to zoom, double-click to reset; shifts marked (solid up, dashed down)</span></div><div id="sigplot"></div></div></div></div>`);
  auditChart($("#audit"), d.summary.energy_kwh);
  api(`/api/runs/${r.id}/trace?signals=Engine_Speed_rpm,Engine_Torque_Nm&max_points=4000`)
    .then((t) => drawBsfc($("#opmap"), d.vehicle_maps || {}, t.time.map((_, i) => [t.series[0][i], t.series[1][i]])))
    .catch(() => drawBsfc($("#opmap"), d.vehicle_maps || {}, null));
  const show = async () => {
    const names = [...$("#sig").selectedOptions].map((o) => o.value).slice(0, 6);
    if (!names.length) return;
    const full = await api(`/api/runs/${r.id}/trace?signals=${names.join(",")}&max_points=2000`);
    let u = plot($("#sigplot"), `${full.samples_in_run} samples, drawn ${full.time.length}`, names.map((n, k) => ({ label: n, stroke: COLORS[k % COLORS.length] })), [full.time, ...full.series], {
      height: 340,
      hooks: { draw: [shiftMarks(((d.summary || {}).shifts || {}).per_shift)], setSelect: [async (u) => {
        if (u.select.width < 2) return;
        const from = u.posToVal(u.select.left, "x"), to = u.posToVal(u.select.left + u.select.width, "x");
        const w = await api(`/api/runs/${r.id}/trace?signals=${names.join(",")}&from=${from}&to=${to}&max_points=2000`);
        u.setData([w.time, ...w.series]); u.setSelect({ left: 0, width: 0, top: 0, height: 0 }, false);
      }] },
    });
    u.over.ondblclick = () => u.setData([full.time, ...full.series]);
  };
  $("#plotsig").onclick = show;
  show();
}

async function pageCompare(ids) {
  const c = await api(`/api/compare?ids=${ids}`);
  const runs = c.runs;
  const key = (m) => ["fuel_l_per_100km", "co2_g_per_km", "fuel_kg", "distance_km", "trace_rmse_kmh", "gearshifts", "average_speed_kmh", "energy_residual_pct"].indexOf(m.key);
  const metrics = c.metrics.slice().sort((a, b) => (key(a) < 0 ? 99 : key(a)) - (key(b) < 0 ? 99 : key(b)));
  main().innerHTML = `<h1>Compare runs ${runs.map((r) => r.id).join(", ")}</h1>
    <div class="card row"><a href="/api/compare/report.html?ids=${ids}" target="_blank"><button class="secondary">Overlaid HTML report</button></a>
      <a href="#/inspect/${ids}" id="inspectlink"><button class="secondary">Inspect these runs</button></a></div>
    <div class="card"><div class="row" id="cmpctl"><label>signal <select id="cmpsig">${["Vehicle_Speed_kmh", "Engine_Speed_rpm", "Gearbox_Gear_1", "Engine_Torque_Nm", "Engine_FuelRate_gps", "Vehicle_Accel_mps2"].map((n) => `<option>${n}</option>`).join("")}</select></label>
      <span id="cmpaxis">axis: ${AXES.map(([v, l]) => `<label><input type="radio" name="cmpaxis" value="${v}" ${v === "time" ? "checked" : ""}> ${l}</label>`).join(" ")}</span>
      <label><input type="checkbox" id="cmpdiff"> difference to run ${runs[0].id}</label><span id="cmpmsg"></span></div><div id="cmpplot"></div></div>
    <div class="card"><h2>Metrics (Δ to run ${runs[0].id})</h2><table id="cmptable"><tr><th>metric</th>${runs.map((r) => `<th>run ${r.id}: ${esc(r.vehicle)} ${esc(r.cycle)}</th>`).join("")}</tr>
    ${metrics.map((m) => `<tr><td>${esc(m.key)}</td>${m.values.map((v, i) => `<td class="num">${fmt(v, 6)}${i && m.delta[i] !== null ? ` <span class="${m.delta[i] > 0 ? "delta-pos" : m.delta[i] < 0 ? "delta-neg" : ""}">(${m.delta[i] > 0 ? "+" : ""}${fmt(m.delta[i])}${m.delta_pct[i] !== null ? `, ${m.delta_pct[i] > 0 ? "+" : ""}${m.delta_pct[i].toFixed(2)} %` : ""})</span>` : ""}</td>`).join("")}</tr>`).join("")}</table></div>`;
  // One signal of every run on a shared axis (the server aligns them: by time, distance, or
  // the first run's clock with the others aligned at the stops or shifts they share), and
  // optionally each run's difference to the first as its own trace.
  const draw = async () => {
    const signal = $("#cmpsig").value, axis = document.querySelector("input[name=cmpaxis]:checked").value;
    $("#cmpmsg").textContent = "";
    let a;
    try { a = await api(`/api/compare/aligned?ids=${ids}&signals=${signal}&axis=${axis}&max_points=3000`); }
    catch (e) { $("#cmpmsg").textContent = e.message; $("#cmpplot").innerHTML = ""; return; }
    const series = runs.map((r, k) => ({ label: `run ${r.id} ${r.vehicle}`, stroke: COLORS[k % COLORS.length], spanGaps: false }));
    const data = [a.x, ...a.series[0]];
    if ($("#cmpdiff").checked) addDifferences(series, data, a.series[0], runs);
    plot($("#cmpplot"), `${signal} (${a.axis})`, series, data, { height: 320, xLabel: a.x_label, yLabel: signal });
  };
  $("#cmpsig").onchange = draw; $("#cmpdiff").onchange = draw;
  document.querySelectorAll("input[name=cmpaxis]").forEach((r) => { r.onchange = draw; });
  await draw();
}

// The shared axes of a comparison (the server's `/api/compare/aligned?axis=`).
const AXES = [["time", "time"], ["distance", "distance"], ["stops", "aligned at stops"], ["shifts", "aligned at shifts"]];

// Each run's difference to the first (one signal on a shared axis: `ys[run][point]`) as a
// dashed trace of its own, null where either has no value.
function addDifferences(series, data, ys, runs) {
  ys.slice(1).forEach((y1, k) => {
    series.push({ label: `run ${runs[k + 1].id} − run ${runs[0].id}`, stroke: COLORS[(k + 1) % COLORS.length], dash: [6, 4], spanGaps: false });
    data.push(y1.map((y, i) => (y === null || ys[0][i] === null ? null : y - ys[0][i])));
  });
}

// ---------------------------------------------------------------- inspector
// #/inspect/<id,id,…>: the signals the runs share as a tree grouped by component (the name's
// first part); the ticked ones as stacked plots on one axis (time, distance, or the first
// run's clock aligned at stops or shifts); one cursor across all plots with a readout of
// every signal of every run where it stands; a drag-zoom every plot follows; and each run's
// difference to the first as traces of their own.
async function pageInspect(ids) {
  const details = await Promise.all(ids.split(",").map((id) => api(`/api/runs/${id}`)));
  const runs = details.map((d) => d.run);
  const shared = (details[0].signals || []).filter((n) => details.every((d) => (d.signals || []).includes(n)));
  const groups = {};
  shared.forEach((n) => { const g = n.split("_")[0]; (groups[g] = groups[g] || []).push(n); });
  const picked = new Set((state.inspect || ["Vehicle_Speed_kmh", "Engine_Speed_rpm", "Gearbox_Gear_1"]).filter((n) => shared.includes(n)));
  const many = runs.length > 1;
  main().innerHTML = `<h1>Inspect ${runs.map((r) => `run ${r.id} (${esc(r.vehicle)}, ${esc(r.cycle)})`).join(" · ")}</h1>
    <div class="cols"><div class="card tree" id="itree"><h2>Signals</h2>${Object.keys(groups).sort().map((g) => `<details open><summary>${esc(g)} (${groups[g].length})</summary>
      ${groups[g].map((n) => `<label class="leaf"><input type="checkbox" class="isig" value="${esc(n)}" ${picked.has(n) ? "checked" : ""}> ${esc(n.slice(g.length + 1))}</label>`).join("")}</details>`).join("")}</div>
    <div><div class="card row" id="ictl"><span>axis: ${AXES.map(([v, l]) => `<label><input type="radio" name="iaxis" value="${v}" ${v === "time" ? "checked" : ""} ${many || v !== "stops" && v !== "shifts" ? "" : "disabled"}> ${l}</label>`).join(" ")}</span>
      ${many ? `<label><input type="checkbox" id="idiff"> difference to run ${runs[0].id}</label>` : ""}<span>drag to zoom every plot, double-click to reset</span><span id="imsg"></span></div>
      <div class="card"><table id="iread"></table></div><div class="card" id="iplots"></div></div></div>`;
  let plots = [], names = [], a = null, syncing = false;
  const diff = () => many && $("#idiff").checked;
  // The readout: every ticked signal of every run (and its difference) at the cursor's point.
  const readout = (i) => {
    const x = a && i !== null && i !== undefined ? a.x[i] : null;
    const head = `<tr><th>${esc(a ? a.x_label : "")}: ${x === null ? "–" : fmt(x, 6)}</th>${runs.map((r) => `<th>run ${r.id}</th>`).join("")}${diff() ? runs.slice(1).map((r) => `<th>run ${r.id} − run ${runs[0].id}</th>`).join("") : ""}</tr>`;
    $("#iread").innerHTML = head + names.map((n, k) => {
      const v = a.series[k].map((ys) => (x === null ? null : ys[i]));
      const d = diff() ? v.slice(1).map((y) => (y === null || v[0] === null ? null : y - v[0])) : [];
      return `<tr><td>${esc(n)}</td>${v.concat(d).map((y) => `<td class="num">${y === null ? "–" : fmt(y, 6)}</td>`).join("")}</tr>`;
    }).join("");
  };
  const draw = async () => {
    names = [...document.querySelectorAll(".isig:checked")].map((c) => c.value).slice(0, 12);
    state.inspect = names; save();
    const axis = document.querySelector("input[name=iaxis]:checked").value;
    $("#imsg").textContent = "";
    plots.forEach((u) => u.destroy()); plots = [];
    $("#iplots").innerHTML = ""; $("#iread").innerHTML = "";
    if (!names.length) { $("#imsg").textContent = "tick signals in the tree"; return; }
    try { a = await api(`/api/compare/aligned?ids=${ids}&signals=${names.join(",")}&axis=${axis}&max_points=2000`); }
    catch (e) { $("#imsg").textContent = e.message; return; }
    names.forEach((n, k) => {
      const div = document.createElement("div");
      div.className = "istack";
      $("#iplots").appendChild(div);
      const series = runs.map((r, j) => ({ label: many ? `run ${r.id}` : n, stroke: COLORS[j % COLORS.length], spanGaps: false }));
      const data = [a.x, ...a.series[k]];
      if (diff()) addDifferences(series, data, a.series[k], runs);
      plots.push(plot(div, n, series, data, {
        height: 170, xLabel: a.x_label, yLabel: n.split("_").slice(-1)[0],
        cursor: { sync: { key: "drivelab-inspect" }, drag: { x: true, y: false } },
        hooks: {
          setCursor: [(u) => readout(u.cursor.idx)],
          setScale: [(u, key) => {
            if (key !== "x" || syncing) return;
            syncing = true;
            plots.forEach((o) => { if (o !== u) o.setScale("x", { min: u.scales.x.min, max: u.scales.x.max }); });
            syncing = false;
          }],
        },
      }));
    });
    readout(null);
  };
  $("#itree").onchange = draw;
  $("#ictl").onchange = draw;
  await draw();
}

// ---------------------------------------------------------------- router
async function route() {
  if (liveSocket) { liveSocket.onmessage = null; liveSocket.onerror = null; liveSocket.close(); liveSocket = null; }
  const [page, arg] = location.hash.replace(/^#\//, "").split("/");
  document.querySelectorAll("nav a").forEach((a) => a.classList.toggle("active", a.dataset.page === (["compare", "inspect"].includes(page) ? "results" : page || "vehicles")));
  try {
    if (!page || page === "vehicles") await pageVehicles(arg && decodeURIComponent(arg));
    else if (page === "scenarios") await pageScenarios();
    else if (page === "run") await pageRun();
    else if (page === "results" && arg) await pageRunDetail(arg);
    else if (page === "results") await pageResults();
    else if (page === "compare") await pageCompare(arg);
    else if (page === "inspect") await pageInspect(arg);
    else if (page === "live") await pageLive(arg);
    else main().innerHTML = `<div class="card">no page ${esc(page)}</div>`;
  } catch (e) {
    main().innerHTML = `<div class="card err">${esc(e.message)}</div>`;
  }
}
window.addEventListener("hashchange", route);
route();
