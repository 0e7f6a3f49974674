// gcs-planner operator page: the wind inset. The planned wind (the scenario's disturbance: mean arrow,
// 2σ ellipse of Σc, support box) beside each live vehicle's estimate (GET /api/vehicles/{id}/wind),
// drawn to one scale in m/s. In the operation view, where the service has GET /api/operations/{id}/wind,
// the operation's own check: the wind in force, its vehicles' estimates and whether they lie outside
// the planned set. Uses app.js's helpers ($, api, el, uavColour, state) and operation.js's opv.
"use strict";

const WIND_REFRESH_MS = 4000;  // how often a live vehicle's estimate is asked again
const WIND_TICK_MS = 1000;  // a vehicle that has just come alive is asked within this
const WIND_SIGMA = 2;  // the ellipses are drawn at 2σ
const WIND_SIZE_PX = 200, WIND_RADIUS_PX = 82;  // the inset's viewBox and the radius of its outer ring

const OP_WIND_PATH = "/api/operations/{operation_id}/wind";

const wind = {
  estimates: new Map(),  // vehicle id -> {uav, name, ok, summary, disturbance, reason, live}
  busy: false,
  opRoute: false,  // whether the service answers GET OP_WIND_PATH (read from its OpenAPI document)
  op: null,  // {id, at, report} of the operation shown: its wind_report
};

function initWind() {
  // a feature test, not a request that would be refused: older services have only POST …/wind
  fetch("/openapi.json").then((r) => r.json())
    .then((doc) => { wind.opRoute = !!(doc.paths && doc.paths[OP_WIND_PATH] && doc.paths[OP_WIND_PATH].get); })
    .catch(() => {});
  setInterval(() => refreshWind().catch(() => {}), WIND_TICK_MS);
  renderWind();
}

// The operation's own wind check, every WIND_REFRESH_MS while it runs (once more when it has ended).
async function refreshOpWind() {
  const id = opShowing() && wind.opRoute ? opv.id : null;
  if (!id) { const had = wind.op !== null; wind.op = null; return had; }
  const running = opv.row && OP_LIVE_STATES.includes(opv.row.state);
  if (wind.op && wind.op.id === id && (!running || Date.now() - wind.op.at < WIND_REFRESH_MS)) return false;
  try {
    wind.op = { id, at: Date.now(), report: await api("GET", OP_WIND_PATH.replace("{operation_id}", encodeURIComponent(id))) };
  } catch (e) {
    // 409 before any estimate was possible: the reason is shown, it is no error
    wind.op = e.status === 409 ? { id, at: Date.now(), waiting: String(e.message).replace(/^.*? yet: /, "") }
      : { id, at: Date.now(), error: errorText(e) };
  }
  return true;
}

// [lo, hi] of one axis of a support box, as the service writes it ({min, max}) or a file does ([lo, hi]).
function interval(v) {
  if (Array.isArray(v)) return v;
  return v && v.min != null ? [v.min, v.max] : null;
}

async function refreshWind() {
  if (wind.busy) return;
  wind.busy = true;
  let changed = false;
  try {
    changed = await refreshOpWind();
    const live = [...state.vehicles.entries()].filter(([, v]) => v.last && v.last.alive);
    const liveIds = new Set(live.map(([id]) => id));
    for (const [id, e] of wind.estimates) {
      if (!state.vehicles.has(id)) { wind.estimates.delete(id); changed = true; }
      else if (e.live !== liveIds.has(id)) { e.live = liveIds.has(id); changed = true; }  // the last estimate stays, marked
    }
    const now = Date.now();
    const due = live.filter(([id]) => !wind.estimates.has(id) || now - wind.estimates.get(id).at >= WIND_REFRESH_MS);
    if (!due.length) return;
    changed = true;
    await Promise.all(due.map(async ([id, v]) => {
      const base = { uav: v.uav, name: v.row.name, live: true, at: now };
      try {
        const r = await api("GET", `/api/vehicles/${encodeURIComponent(id)}/wind`);
        wind.estimates.set(id, { ...base, ok: true, summary: r.wind_estimate, disturbance: r.disturbance });
      } catch (e) {
        if (e.status !== 409) throw e;
        // not an error: the estimator says what it still lacks (samples, a GNSS fix, a vehicle flying)
        const why = String(e.message).replace(/^.*? yet: /, "");
        wind.estimates.set(id, { ...base, ok: false, reason: why });
      }
    }));
  } finally {
    wind.busy = false;
    if (changed) renderWind();
  }
}

// Semi-axes and angle of the k-σ ellipse of a 2×2 covariance [[a, b], [b, c]] (angle from east, rad).
function ellipseOf(cov, k) {
  const [[a, b], [, c]] = cov;
  const mid = (a + c) / 2, r = Math.hypot((a - c) / 2, b);
  return { rx: k * Math.sqrt(Math.max(mid + r, 0)), ry: k * Math.sqrt(Math.max(mid - r, 0)), angle: 0.5 * Math.atan2(2 * b, a - c) };
}

function windSources() {
  const out = [];
  const report = wind.op && wind.op.report;
  // in an operation the wind in force may be one the operator gave since the plan was made
  const d = report && report.planned ? report.planned : state.scenario && state.scenario.disturbance;
  if (d) {
    out.push({ kind: "planned", label: "planned", colour: "#1d2a44", mean: d.mean_m_s, cov: d.covariance_m2_s,
      support: [interval(d.support_m_s.x), interval(d.support_m_s.y)] });
  }
  const fromOp = opWindVehicles();
  for (const [uav, e] of fromOp) {
    const sup = e.disturbance && e.disturbance.support_m_s;
    out.push({ kind: "estimate", vehicle: uav, label: uav, colour: uavColour(uav), mean: e.mean_m_s, cov: e.covariance_m2_s,
      support: sup ? [interval(sup.x), interval(sup.y)] : null, live: true });
  }
  for (const [id, e] of wind.estimates) {
    if (fromOp.has(e.uav)) continue;  // the operation's check has this vehicle's estimate
    if (!e.ok) continue;
    const sup = e.disturbance && e.disturbance.support_m_s;
    out.push({ kind: "estimate", vehicle: id, label: e.name, colour: e.uav ? uavColour(e.uav) : "#8c564b",
      mean: e.summary.mean_m_s, cov: e.summary.covariance_m2_s, support: sup ? [interval(sup.x), interval(sup.y)] : null,
      live: e.live });
  }
  return out;
}

// The smallest of 1, 2, 5 × 10^k m/s that holds every arrow, ellipse and support corner.
function windScale(sources) {
  let reach = 1;
  for (const s of sources) {
    const e = ellipseOf(s.cov, WIND_SIGMA);
    reach = Math.max(reach, Math.hypot(s.mean[0], s.mean[1]) + e.rx);
    if (s.support && s.support[0] && s.support[1]) {
      for (const x of s.support[0]) for (const y of s.support[1]) reach = Math.max(reach, Math.hypot(x, y));
    }
  }
  const mag = 10 ** Math.floor(Math.log10(reach));
  return [1, 2, 5, 10].map((k) => k * mag).find((v) => v >= reach);
}

function renderWind() {
  const svg = $("wind-inset");
  svg.innerHTML = "";
  const sources = windSources();
  const R = windScale(sources);
  const k = WIND_RADIUS_PX / R, c0 = WIND_SIZE_PX / 2;
  const X = (x) => c0 + k * x, Y = (y) => c0 - k * y;  // m/s east/north → inset pixels
  svg.dataset.scaleMS = R;
  for (const f of [0.5, 1]) {
    el("circle", { cx: c0, cy: c0, r: f * WIND_RADIUS_PX, fill: "none", stroke: "#dde3ec", class: "wind-ring" }, svg);
    el("text", { x: c0 + f * WIND_RADIUS_PX * 0.71 + 2, y: c0 - f * WIND_RADIUS_PX * 0.71 - 2, "font-size": 10, fill: "#8893a7",
      class: "wind-scale" }, svg).textContent = `${+(f * R).toPrecision(3)} m/s`;
  }
  el("path", { d: `M${c0 - WIND_RADIUS_PX},${c0}h${2 * WIND_RADIUS_PX}M${c0},${c0 - WIND_RADIUS_PX}v${2 * WIND_RADIUS_PX}`,
    stroke: "#dde3ec" }, svg);
  el("text", { x: c0, y: 10, "font-size": 10, "text-anchor": "middle", fill: "#3a475e" }, svg).textContent = "N";
  el("text", { x: WIND_SIZE_PX - 4, y: c0 + 4, "font-size": 10, "text-anchor": "end", fill: "#3a475e" }, svg).textContent = "E";
  for (const s of sources) {
    const g = el("g", { class: `wind-${s.kind}`, "data-vehicle": s.vehicle || "", opacity: s.live === false ? 0.4 : 1 }, svg);
    if (s.support && s.support[0] && s.support[1]) {
      const [[x0, x1], [y0, y1]] = s.support;
      el("rect", { x: X(x0), y: Y(y1), width: k * (x1 - x0), height: k * (y1 - y0), fill: "none", stroke: s.colour,
        "stroke-dasharray": "2 3", class: "wind-support" }, g);
    }
    const e = ellipseOf(s.cov, WIND_SIGMA);
    el("ellipse", { cx: X(s.mean[0]), cy: Y(s.mean[1]), rx: k * e.rx, ry: k * e.ry, fill: s.colour, "fill-opacity": 0.12,
      stroke: s.colour, transform: `rotate(${-e.angle * 180 / Math.PI} ${X(s.mean[0])} ${Y(s.mean[1])})`, class: "wind-ellipse" }, g);
    drawWindArrow(g, c0, c0, X(s.mean[0]), Y(s.mean[1]), s.colour);
  }
  renderWindNotes(sources);
}

function drawWindArrow(g, x0, y0, x1, y1, colour) {
  const len = Math.hypot(x1 - x0, y1 - y0);
  if (len < 1) {  // a calm mean: a dot, not an arrow of no direction
    el("circle", { cx: x0, cy: y0, r: 2.5, fill: colour, class: "wind-arrow" }, g);
    return;
  }
  const ux = (x1 - x0) / len, uy = (y1 - y0) / len, h = Math.min(8, len / 2);
  el("path", { d: `M${x0},${y0}L${x1},${y1}M${x1 - h * ux + 0.5 * h * uy},${y1 - h * uy - 0.5 * h * ux}L${x1},${y1}` +
    `L${x1 - h * ux - 0.5 * h * uy},${y1 - h * uy + 0.5 * h * ux}`, fill: "none", stroke: colour, "stroke-width": 2,
    class: "wind-arrow" }, g);
}

// {uav: estimate} of the operation: the one its last check held against the set in force (with that
// estimate's own ambiguity set), then any other UAV's estimate of the same check.
function opWindVehicles() {
  const report = wind.op && wind.op.report;
  const out = new Map();
  if (!report) return out;
  if (report.estimate && report.estimate.vehicle_id) out.set(report.estimate.vehicle_id, report.estimate);
  for (const [uav, v] of Object.entries(report.vehicles || {})) if (v && v.estimate && !out.has(uav)) out.set(uav, v.estimate);
  return out;
}

function opWindLines() {
  if (!wind.op) return [];
  if (wind.op.error) return [["#b3261e", `operation wind: ${wind.op.error}`, "op-wind error"]];
  if (wind.op.waiting) return [["#3a475e", `operation: no estimate yet: ${wind.op.waiting}`, "op-wind waiting"]];
  const r = wind.op.report;
  const colour = r.status === "OUTSIDE" ? "#b3261e" : r.status === "INSIDE" ? "#17803d" : "#3a475e";
  // NO_ESTIMATE's reason lists each vehicle's refusal, which the lines below give one by one
  const why = r.reason && r.status !== "NO_ESTIMATE" ? ` — ${r.reason}` : "";
  const lines = [[colour, `operation: ${r.status}${why}`, `op-wind status-${String(r.status).toLowerCase()}`]];
  for (const [uav, v] of Object.entries(r.vehicles || {})) {
    if (v && !v.estimate && v.refusal) lines.push([uavColour(uav), `${uav}: no estimate yet: ${v.refusal}`, "no-estimate", uav]);
  }
  return lines;
}

function renderWindNotes(sources) {
  const f = (v) => v.toFixed(1).replace(/^-(0\.0)$/, "$1");  // a calm axis is 0.0, not -0.0
  const lines = [];
  for (const s of sources) {
    if (s.kind !== "planned") continue;
    lines.push([s.colour, `planned: mean (${f(s.mean[0])}, ${f(s.mean[1])}) m/s`, "planned"]);
  }
  const opLines = opWindLines();
  lines.push(...opLines);
  const fromOp = opWindVehicles();
  const refusedInOp = new Set(opLines.filter((l) => l[2] === "no-estimate").map((l) => l[3]));
  for (const s of sources) {
    if (s.kind === "estimate" && fromOp.has(s.vehicle)) {
      const e = fromOp.get(s.vehicle);
      lines.push([s.colour, `${s.vehicle}: mean (${f(e.mean_m_s[0])}, ${f(e.mean_m_s[1])}) m/s, τ ${f(e.tau_s)} s, ` +
        `${e.samples} samples, ${Math.round(100 * e.confidence)} % (operation's check)`, "estimate", s.vehicle]);
    }
  }
  for (const [id, e] of wind.estimates) {
    if (fromOp.has(e.uav) || refusedInOp.has(e.uav)) continue;
    const colour = e.uav ? uavColour(e.uav) : "#8c564b";
    const stale = e.live ? "" : " (last, vehicle not live)";
    if (e.ok) {
      const m = e.summary.mean_m_s;
      lines.push([colour, `${e.name}: mean (${f(m[0])}, ${f(m[1])}) m/s, τ ${f(e.summary.tau_s)} s, ` +
        `${e.summary.samples} samples, ${Math.round(100 * e.summary.confidence)} %${stale}`, "estimate", id]);
    } else {
      lines.push([colour, `${e.name}: no estimate yet: ${e.reason}${stale}`, "no-estimate", id]);
    }
  }
  if (!lines.length) lines.push(["#3a475e", "no scenario or live vehicle yet", "none"]);
  lines.push(["#8893a7", `arrow: mean wind (toward) · ellipse: ${WIND_SIGMA}σ of Σc · dashed: support`, "key"]);
  $("wind-notes").replaceChildren(...lines.map(([colour, text, kind, vid]) => {
    const div = document.createElement("div");
    div.textContent = text;
    div.style.color = colour;
    div.className = `wind-note ${kind}`;
    if (vid) div.dataset.vehicle = vid;
    return div;
  }));
}
