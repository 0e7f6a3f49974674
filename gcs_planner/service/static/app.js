// gcs-planner operator page: plain DOM + SVG, no external assets (the field has no internet).
"use strict";

const $ = (id) => document.getElementById(id);
const SVGNS = "http://www.w3.org/2000/svg";
const UAV_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#8c564b", "#e377c2"];
const TYPE_COLOURS = ["#e4572e", "#29335c", "#f3a712", "#669bbc", "#a8c686", "#7d5ba6"];

const API_TIMEOUT_MS = 15000;  // an answer later than this is shown as an error, not waited for
const STREAM_SILENCE_MS = 15000;  // a stream with no event for this long is shown as silent

const state = {
  scenario: null,   // the scenario JSON currently on the map
  plan: null,       // the plan currently shown (GET /api/plans/{id})
  job: null,
  events: null,
  vehicles: new Map(),  // id -> {row, stream, trail: [[x, y]], last}
  deliveries: new Map(),
  readsNeedKey: false,  // from /api/health: without a key every read would be refused
};

// A read that needs the key while none is entered is not sent (its 401 would only repeat, once a
// second per poll, what the key field already says).
function withheld(path) {
  return state.readsNeedKey && !apiKey() && !path.startsWith("/api/health");
}

// ---- API --------------------------------------------------------------------------------

function apiKey() { return $("api-key").value.trim(); }

// Said next to the key field, before the request that would be refused is sent.
function needKey(what) {
  if (apiKey()) return false;
  say("key-status", `enter the API key to ${what}`, true);
  $("api-key").focus();
  return true;
}

function keyHeaders() {
  const key = apiKey();
  return key ? { "X-API-Key": key } : {};
}

async function api(method, path, body, contentType) {
  if (withheld(path)) {
    const err = new Error("no API key entered");
    err.status = 401; err.body = null;
    throw err;
  }
  const headers = keyHeaders();
  let data = body;
  if (body !== undefined && contentType === undefined) {
    headers["content-type"] = "application/json";
    data = JSON.stringify(body);
  } else if (contentType) {
    headers["content-type"] = contentType;
  }
  const ctl = new AbortController();
  const timer = setTimeout(() => ctl.abort(), API_TIMEOUT_MS);
  let r;
  try {
    r = await fetch(path, { method, headers, body: data, signal: ctl.signal });
  } catch (e) {
    const msg = ctl.signal.aborted ? `the service did not answer ${method} ${path} within ${API_TIMEOUT_MS / 1000} s`
      : `the service cannot be reached (${e.message})`;
    say("api-status", msg, true);
    throw new Error(msg);
  } finally {
    clearTimeout(timer);
  }
  say("api-status", "");
  const text = await r.text();
  let json = null;
  try { json = text ? JSON.parse(text) : null; } catch (e) { json = { detail: text }; }
  if (r.status === 401) say("key-status", json && json.detail ? json.detail : "the key was refused", true);
  if (!r.ok) {
    const err = new Error(json && json.detail ? json.detail : `${r.status} ${r.statusText}`);
    err.status = r.status; err.body = json;
    throw err;
  }
  return json;
}

// Server-sent events over fetch (EventSource cannot send the key header). Reconnects after a
// dropped connection until close() is called; handlers maps event names to functions of the data.
// path may be a function, asked again at each reconnection (to resume after the last event seen).
// onTrouble(why) hears of a silent ("silent"), refused (the status) or dropped (0) connection: apart
// from the handlers, since a stream may have events of any name (an operation's log has "error").
function openStream(path, handlers, onTrouble) {
  const ctl = { closed: false, abort: null, close() { this.closed = true; if (this.abort) this.abort.abort(); } };
  const run = async () => {
    while (!ctl.closed) {
      ctl.abort = new AbortController();
      const url = typeof path === "function" ? path() : path;
      if (withheld(url)) {  // wait for the key rather than be refused and stop
        await new Promise((res) => setTimeout(res, 2000));
        continue;
      }
      try {
        const silence = setTimeout(() => { if (onTrouble) onTrouble("silent"); }, STREAM_SILENCE_MS);
        const r = await fetch(url, { headers: keyHeaders(), signal: ctl.abort.signal }).finally(() => clearTimeout(silence));
        if (!r.ok) {
          if (onTrouble) onTrouble(r.status);
          if (r.status === 401 || r.status === 404) return;
        } else {
          const reader = r.body.getReader();
          const dec = new TextDecoder();
          let buf = "";
          for (;;) {
            const { value, done } = await reader.read();
            if (done) break;
            buf += dec.decode(value, { stream: true });
            let cut;
            while ((cut = buf.indexOf("\n\n")) >= 0) {
              const chunk = buf.slice(0, cut);
              buf = buf.slice(cut + 2);
              let ev = "message", data = "";
              for (const line of chunk.split("\n")) {
                if (line.startsWith("event: ")) ev = line.slice(7);
                else if (line.startsWith("data: ")) data += line.slice(6);
              }
              if (handlers[ev] && data) handlers[ev](JSON.parse(data));
              if (ctl.closed) return;
            }
          }
        }
      } catch (e) {
        if (ctl.closed) return;
        if (onTrouble) onTrouble(0);
      }
      await new Promise((res) => setTimeout(res, 2000));
    }
  };
  run();
  return ctl;
}

// One parameter of the address's #fragment set (or removed with null), the others kept.
function setHashParam(name, value) {
  const h = new URLSearchParams(location.hash.slice(1));
  if (value == null) h.delete(name); else h.set(name, value);
  const text = h.toString();
  history.replaceState(null, "", location.pathname + location.search + (text ? `#${text}` : ""));
}

// An API error as a person can act on it: each refused field by its name, else the service's sentence.
function errorText(e) {
  const b = e.body || {};
  if (Array.isArray(b.problems) && b.problems.length) {
    return b.problems.map((p) => (p.path ? `${p.path}: ${p.message}` : p.message)).join("\n");
  }
  return b.path && String(b.path).startsWith("body") ? `${b.path}: ${e.message}` : e.message;
}

function say(id, msg, isError) {
  const el = $(id);
  el.textContent = msg;
  el.classList.toggle("err", !!isError);
}

// ---- scenario ---------------------------------------------------------------------------

async function loadTemplates() {
  const names = await api("GET", "/api/templates");
  const sel = $("template");
  sel.innerHTML = "";
  for (const n of names) {
    const o = document.createElement("option");
    o.value = o.textContent = n;
    if (n === "paper-two-uav-12-sites") o.selected = true;
    sel.appendChild(o);
  }
}

async function loadTemplate() {
  const sc = await api("GET", `/api/templates/${encodeURIComponent($("template").value)}`);
  $("scenario-text").value = JSON.stringify(sc, null, 1);
  state.scenario = sc;
  clearPlan();
  say("scenario-status", `template ${sc.name}: ${sc.sites.length} sites, ${sc.fleet.length} UAVs`);
  renderMap();
}

// Another scenario on the map: the plan, job and exports of the old one go with it.
function clearPlan() {
  closeOperation();
  state.plan = null;
  say("plan-summary", "");
  $("upload").disabled = true;
  renderUavTable();
  renderExports();
  renderOpStart();
}

function scenarioBody() {
  const text = $("scenario-text").value;
  const t = text.trimStart();
  return { text, type: t.startsWith("{") ? "application/json" : "application/yaml" };
}

async function validateScenario() {
  const { text, type } = scenarioBody();
  const v = await api("POST", "/api/scenarios/validate", text, type);
  if (v.valid) say("scenario-status", `valid: ${v.name}`);
  else say("scenario-status", v.problems.map((p) => `${p.path || "(scenario)"}: ${p.message}`).join("\n"), true);
  return v.valid;
}

// ---- planning ---------------------------------------------------------------------------

async function startPlan() {
  if (needKey("plan")) return;
  say("job-status", "");
  let stored;
  try {
    const { text, type } = scenarioBody();
    stored = await api("POST", "/api/scenarios", text, type);
  } catch (e) {
    const probs = e.body && e.body.problems ? e.body.problems.map((p) => `${p.path}: ${p.message}`).join("\n") : e.message;
    say("scenario-status", probs, true);
    return;
  }
  closeOperation();  // the map shows the scenario being planned now
  state.scenario = stored.body;
  state.plan = null;
  renderMap();
  const options = {
    method: $("opt-method").value,
    deterministic: $("opt-deterministic").checked,
    refine: $("opt-refine").checked,
    budget_s: Number($("opt-budget").value) || 60,
  };
  let job;
  try {
    job = await api("POST", "/api/plan-jobs", { scenario_id: stored.id, options });
  } catch (e) { say("job-status", e.message, true); return; }
  followJob(job);
}

function followJob(job) {
  state.job = job;
  $("plan").disabled = true;
  $("cancel").disabled = false;
  $("progress").value = 0;
  if (state.events) state.events.close();
  const es = openStream(`/api/plan-jobs/${job.id}/events`, {
    progress: (j) => showJob(j),
    done: async (j) => {
      es.close();
      showJob(j);
      $("plan").disabled = false;
      $("cancel").disabled = true;
      await refreshHistory().catch(() => {});
      if (j.state !== "succeeded") {
        clearPlan();  // a cancelled job's "plan" is its best so far at most: shown only if it is flyable
        if (!j.plan_id) return;
        const p = await api("GET", `/api/plans/${j.plan_id}?trajectory=false`);
        if (!["OPTIMAL", "FEASIBLE"].includes(p.status)) {
          say("plan-summary", `job ${j.state} before a flyable plan was found`, true);
          return;
        }
      }
      if (j.plan_id) await showPlan(j.plan_id);
    },
    // a dropped stream is reopened; the job keeps running server-side
  });
  state.events = es;
}

function showJob(j) {
  // only a finished search fills the bar; a cancelled or failed job shows how far it had got
  $("progress").value = j.state === "succeeded" ? 1 : j.progress;
  const best = j.best_makespan_s != null ? `, best makespan ${j.best_makespan_s.toFixed(2)} s` : "";
  const at = j.state === "succeeded" ? "" : ` at ${(100 * j.progress).toFixed(0)} %`;
  say("job-status", `job ${j.id}: ${j.state}${at}${best}` +
      `${j.exact_solves ? `, ${j.exact_solves} solves` : ""}\n${j.error || j.message || ""}`,
      ["failed", "cancelled", "interrupted"].includes(j.state));
}

async function cancelJob() {
  if (!state.job || needKey("cancel the job")) return;
  try { await api("POST", `/api/plan-jobs/${state.job.id}/cancel`); }
  catch (e) { say("job-status", e.message, true); }
}

async function showPlan(planId) {
  const plan = await api("GET", `/api/plans/${planId}`);
  state.plan = plan;
  state.scenario = plan.scenario;
  const ms = plan.makespan_s != null ? `${plan.makespan_s.toFixed(2)} s` : "—";
  const ok = ["OPTIMAL", "FEASIBLE"].includes(plan.status);
  const demand = `demand ${plan.demand_fulfilled.toFixed(2)} ${plan.demand_fulfilled >= plan.demand_required ? "≥" : "<"} ${plan.demand_required.toFixed(2)}`;
  say("plan-summary", `plan ${plan.id}: ${plan.status}` + (ok ? ` — makespan ${ms}, ${demand}` : "") +
      (plan.reason ? `\n${plan.reason}` : ""), !ok);
  $("upload").disabled = !["OPTIMAL", "FEASIBLE"].includes(plan.status);
  renderMap();
  renderUavTable();
  renderExports();
  renderOpStart();
}

// ---- the map (local metres: x east, y north; the SVG's y axis points down, so y is negated) ----

function el(name, attrs, parent) {
  const e = document.createElementNS(SVGNS, name);
  for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, v);
  if (parent) parent.appendChild(e);
  return e;
}

function uavColour(id) {
  const fleet = state.scenario ? state.scenario.fleet.map((v) => v.id) : [];
  const i = Math.max(0, fleet.indexOf(id));
  return UAV_COLOURS[i % UAV_COLOURS.length];
}

function epsilonFor(uavId) {
  const sc = state.scenario;
  const v = sc.fleet.find((f) => f.id === uavId);
  return v && v.delivery_radius_m ? v.delivery_radius_m : sc.delivery_radius_m;
}

function renderMap() {
  renderWind();  // its planned wind is the scenario's
  const svg = $("map");
  svg.innerHTML = "";
  const sc = state.scenario;
  if (!sc) return;
  const xs = [], ys = [];
  for (const s of sc.sites) { xs.push(s.x_m); ys.push(s.y_m); }
  for (const v of sc.fleet) { xs.push(v.start.x_m); ys.push(v.start.y_m); }
  const plan = state.plan;
  if (plan) for (const v of plan.vehicles) if (v.trajectory) { xs.push(...v.trajectory.x_m); ys.push(...v.trajectory.y_m); }
  for (const [x, y] of opExtentPoints()) { xs.push(x); ys.push(y); }
  const pad = 2 * sc.delivery_radius_m + 40;
  const x0 = Math.min(...xs) - pad, x1 = Math.max(...xs) + pad;
  const y0 = Math.min(...ys) - pad, y1 = Math.max(...ys) + pad;
  svg.setAttribute("viewBox", `${x0} ${-y1} ${x1 - x0} ${y1 - y0}`);
  // metres per screen pixel as drawn: "meet" scales by the tighter of width and height, so a tall
  // area is height-limited (sizing by width alone drew the 12-site labels at 6 px)
  const box = svg.getBoundingClientRect();
  const px = box.width > 0 && box.height > 0 ? Math.max((x1 - x0) / box.width, (y1 - y0) / box.height) : (x1 - x0) / 800;
  svg.dataset.px = px;
  const g = el("g", { id: "layer-base" }, svg);
  // grid every 100/500 m for scale
  const step = (x1 - x0) > 3000 ? 500 : 100;
  for (let x = Math.ceil(x0 / step) * step; x <= x1; x += step) el("line", { x1: x, x2: x, y1: -y1, y2: -y0, stroke: "#eef1f5", "stroke-width": px }, g);
  for (let y = Math.ceil(y0 / step) * step; y <= y1; y += step) el("line", { y1: -y, y2: -y, x1: x0, x2: x1, stroke: "#eef1f5", "stroke-width": px }, g);
  el("text", { x: x0 + 6 * px, y: -y0 - 6 * px, "font-size": 11 * px, fill: "#8893a7" }, g).textContent = `grid ${step} m`;

  const types = sc.demand_types;
  for (const s of sc.sites) {
    const colour = TYPE_COLOURS[types.indexOf(s.type) % TYPE_COLOURS.length];
    el("circle", { cx: s.x_m, cy: -s.y_m, r: sc.delivery_radius_m, fill: colour, "fill-opacity": 0.08, stroke: colour,
      "stroke-dasharray": `${4 * px} ${3 * px}`, "stroke-width": px, class: "delivery-circle" }, g);
    el("circle", { cx: s.x_m, cy: -s.y_m, r: 4 * px, fill: colour, class: "site", "data-site": s.id, "data-type": s.type }, g);
    el("text", { x: s.x_m + 6 * px, y: -s.y_m - 6 * px, "font-size": 12 * px, fill: "#1d2433" }, g).textContent = s.id;
  }
  for (const v of sc.fleet) {
    const c = uavColour(v.id);
    el("rect", { x: v.start.x_m - 5 * px, y: -v.start.y_m - 5 * px, width: 10 * px, height: 10 * px, fill: c }, g);
    el("text", { x: v.start.x_m + 8 * px, y: -v.start.y_m + 14 * px, "font-size": 11 * px, fill: c }, g).textContent = v.id;
  }
  if (plan && !opShowing()) {  // an operation draws its own routes, each replan's over the last
    const pg = el("g", { id: "layer-plan" }, svg);
    for (const v of plan.vehicles) {
      const c = uavColour(v.id);
      if (v.trajectory) {
        const pts = v.trajectory.x_m.map((x, i) => `${x.toFixed(1)},${(-v.trajectory.y_m[i]).toFixed(1)}`).join(" ");
        el("polyline", { points: pts, fill: "none", stroke: c, "stroke-width": 2 * px, class: "trajectory", "data-uav": v.id }, pg);
      }
      for (const a of v.arrivals) {
        const site = sc.sites.find((s) => s.id === a.site);
        if (!site || a.radius_m <= 0) continue;
        el("circle", { cx: site.x_m, cy: -site.y_m, r: a.radius_m, fill: "none", stroke: c, "stroke-width": 1.2 * px,
          class: "margin-circle", "data-uav": v.id }, pg);
        el("circle", { cx: a.x_m, cy: -a.y_m, r: 2.5 * px, fill: c }, pg);
      }
    }
  }
  el("g", { id: "layer-op" }, svg);
  el("g", { id: "layer-live" }, svg);
  renderOpLayer();
  renderLive();
  drawScaleAndNorth(svg, x0, x1, y0, y1, px);
  const legend = $("legend");
  legend.innerHTML = types.map((t, i) => `<span style="background:${TYPE_COLOURS[i % TYPE_COLOURS.length]}"></span>${t}`).join("") +
    (opShowing() ? " · dashed: ε · solid line: route flown now · faded: replaced by a replan · ✓/✗ delivered within ε / missed · triangle: UAV"
      : " · dashed: ε · solid: ε−γ · line: planned path · dotted with ring: flown (live)");
}

// A scale bar of a round length (about a fifth of the width) and a north arrow, in screen-sized symbols.
function drawScaleAndNorth(svg, x0, x1, y0, y1, px) {
  const g = el("g", { id: "layer-scale" }, svg);
  const target = (x1 - x0) / 5;
  const mag = 10 ** Math.floor(Math.log10(target));
  const len = [5, 2, 1].map((k) => k * mag).find((v) => v <= target) || mag;
  const bx = x0 + 16 * px, by = -y0 - 18 * px;
  el("path", { d: `M${bx},${by - 5 * px}v${5 * px}h${len}v${-5 * px}`, fill: "none", stroke: "#1d2433",
    "stroke-width": 1.5 * px, class: "scale-bar", "data-length-m": len }, g);
  el("text", { x: bx + len / 2, y: by - 8 * px, "font-size": 12 * px, "text-anchor": "middle", fill: "#1d2433" }, g)
    .textContent = len >= 1000 ? `${len / 1000} km` : `${len} m`;
  const nx = x0 + 22 * px, ny = -y1 + 16 * px;
  el("path", { d: `M${nx},${ny}l${7 * px},${20 * px}l${-7 * px},${-6 * px}l${-7 * px},${6 * px}z`, fill: "#1d2433",
    class: "north-arrow" }, g);
  el("text", { x: nx, y: ny + 34 * px, "font-size": 12 * px, "text-anchor": "middle", fill: "#1d2433" }, g).textContent = "N";
}

function renderLive() {
  const layer = document.getElementById("layer-live");
  if (!layer) return;
  layer.innerHTML = "";
  const px = Number($("map").dataset.px || 1);
  for (const d of state.deliveries.values()) {
    const c = d.within_radius ? "#17803d" : "#b3261e";
    el("path", { d: `M${d.x_m - 5 * px},${-d.y_m - 5 * px}l${10 * px},${10 * px}m0,${-10 * px}l${-10 * px},${10 * px}`,
      stroke: c, "stroke-width": 2 * px, class: "release-mark" }, layer);
  }
  for (const [id, v] of state.vehicles) {
    if (!v.last || v.last.x_m == null) continue;
    const c = v.uav ? uavColour(v.uav) : "#333";
    // the flown track: dotted, round dots, over a white casing, so it never reads as the planned line
    if (v.trail.length > 1) {
      const pts = v.trail.map(([x, y]) => `${x},${-y}`).join(" ");
      el("polyline", { points: pts, fill: "none", stroke: "#fff", "stroke-width": 4 * px, "stroke-opacity": 0.8 }, layer);
      el("polyline", { points: pts, fill: "none", stroke: c, "stroke-dasharray": `0 ${4 * px}`, "stroke-linecap": "round",
        "stroke-width": 3 * px, class: "live-trail", "data-vehicle": id }, layer);
    }
    if (opVehicleIds().has(id)) continue;  // the operation's layer marks its UAVs, with their course
    el("circle", { cx: v.last.x_m, cy: -v.last.y_m, r: 6 * px, fill: "#fff", stroke: c, "stroke-width": 3 * px,
      class: "vehicle-marker", "data-vehicle": id }, layer);
  }
}

// ---- tables and exports -------------------------------------------------------------------

function renderUavTable() {
  const tb = document.querySelector("#uavs tbody");
  tb.innerHTML = "";
  if (!state.plan) return;
  for (const v of state.plan.vehicles) {
    const tr = document.createElement("tr");
    tr.dataset.uav = v.id;
    const arr = v.arrivals.map((a) => `${a.site}@${a.time_s.toFixed(1)}`).join(", ");
    const mar = v.arrivals.map((a) => a.margin_m.toFixed(1) + (a.fallback ? "*" : "")).join(", ");
    const flyable = ["OPTIMAL", "FEASIBLE"].includes(state.plan.status) && ["OPTIMAL", "FALLBACK_USED"].includes(v.status);
    const exp = !flyable ? "—" : ["json", "qgc", "wpl"].map((f) =>
      `<a href="/api/plans/${state.plan.id}/missions/${encodeURIComponent(v.id)}?format=${f}" download>${f}</a>`).join(" ");
    tr.innerHTML = `<td style="color:${uavColour(v.id)}">${v.id}</td><td>${v.status}</td><td>${v.sequence.join(" → ")}</td>` +
      `<td>${arr}</td><td>${mar}</td><td>${v.total_time_s != null ? v.total_time_s.toFixed(2) : "—"}</td><td>${exp}</td>`;
    tb.appendChild(tr);
  }
}

function renderExports() {
  const box = $("exports");
  if (!state.plan || !["OPTIMAL", "FEASIBLE"].includes(state.plan.status)) { box.innerHTML = ""; return; }
  const id = state.plan.id;
  box.innerHTML = `<a href="/api/plans/${id}" download="plan-${id}.json"><button type="button">Plan JSON</button></a>` +
    `<a href="/api/plans/${id}/check" target="_blank"><button type="button">Constraint check</button></a>` +
    `<a href="/api/plans/${id}/montecarlo?samples=20000" target="_blank"><button type="button">Monte Carlo</button></a>` +
    `<a href="/api/plans/${id}/figures/trajectories" target="_blank"><button type="button">Figure</button></a>`;
}

function renderDeliveries() {
  const tb = document.querySelector("#deliveries tbody");
  tb.innerHTML = "";
  const rows = [...state.deliveries.values()].sort((a, b) => (a.planned_time_s || 0) - (b.planned_time_s || 0));
  for (const d of rows) {
    const tr = document.createElement("tr");
    tr.innerHTML = `<td style="color:${uavColour(d.uav_id)}">${d.uav_id}</td><td>${d.site_id}</td>` +
      `<td>${d.planned_time_s != null ? d.planned_time_s.toFixed(1) : "—"}</td><td>${d.margin_m != null ? d.margin_m.toFixed(1) : "—"}</td>` +
      `<td>${d.miss_distance_m.toFixed(1)}</td><td class="${d.within_radius ? "ok" : "bad"}">${d.within_radius ? "yes" : "no"}</td><td>${d.source}</td>`;
    tb.appendChild(tr);
  }
}

// ---- history: past plans and jobs ---------------------------------------------------------

function historyItem(text, onClick, dataset) {
  const li = document.createElement("li");
  li.textContent = text;
  Object.assign(li.dataset, dataset);
  li.addEventListener("click", () => onClick().catch((e) => say("job-status", e.message, true)));
  return li;
}

async function refreshHistory() {
  const [plans, jobs] = await Promise.all([api("GET", "/api/plans?limit=20"), api("GET", "/api/plan-jobs?limit=20")]);
  const pl = $("plan-list"), jl = $("job-list");
  pl.replaceChildren(...plans.map((p) => historyItem(
    `${p.created_at.slice(0, 19).replace("T", " ")} ${p.scenario_name}: ${p.status}` +
    (p.makespan_s != null ? `, ${p.makespan_s.toFixed(1)} s` : ""), () => { closeOperation(); return showPlan(p.id); }, { plan: p.id })));
  jl.replaceChildren(...jobs.map((j) => historyItem(
    `${j.created_at.slice(0, 19).replace("T", " ")} ${j.state}` + (j.state === "succeeded" ? "" : ` at ${(100 * j.progress).toFixed(0)} %`),
    async () => { showJob(j); if (j.plan_id && j.state === "succeeded") await showPlan(j.plan_id); }, { job: j.id })));
}

// ---- vehicles ---------------------------------------------------------------------------

async function refreshVehicles() {
  const rows = await api("GET", "/api/vehicles");
  for (const row of rows) {
    if (!state.vehicles.has(row.id)) {
      const v = { row, trail: [], last: null, uav: null, stream: null };
      state.vehicles.set(row.id, v);
      watchVehicle(row.id, v);
    } else {
      state.vehicles.get(row.id).row = row;
    }
  }
  renderVehicles();
  renderOpStart();
}

function watchVehicle(id, v) {
  v.stream = openStream(`/api/vehicles/${id}/telemetry`, {
    state: (s) => { v.silent = null; onVehicleState(v, s); },
    delivery: (d) => {
      state.deliveries.set(d.id, d);
      renderDeliveries();
      renderLive();
    },
  }, (why) => { v.silent = why; renderVehicles(); });
}

function onVehicleState(v, s) {
  v.last = s;
  if (s.uav_id) v.uav = s.uav_id;
  if (s.x_m != null) {
    const tail = v.trail[v.trail.length - 1];
    if (!tail || Math.hypot(tail[0] - s.x_m, tail[1] - s.y_m) > 3) v.trail.push([s.x_m, s.y_m]);
    if (v.trail.length > 4000) v.trail.shift();
  }
  renderVehicles();
  renderLive();
}

function renderVehicles() {
  const tb = document.querySelector("#vehicles tbody");
  tb.innerHTML = "";
  for (const [id, v] of state.vehicles) {
    const s = v.last || {};
    const tr = document.createElement("tr");
    tr.dataset.vehicle = id;
    const quiet = v.silent === "silent" ? "no telemetry" : v.silent ? `telemetry error ${v.silent || ""}` : "waiting";
    const link = s.alive ? `<span class="alive">alive</span>` : `<span class="lost">${s.alive === false ? "lost" : quiet}</span>`;
    tr.innerHTML = `<td>${v.row.name}</td><td>${v.row.system_id}</td><td>${link}</td><td>${s.armed ? "armed " : ""}${s.mode || ""}</td>` +
      `<td>${s.mission_seq != null ? s.mission_seq : ""}</td>`;
    tb.appendChild(tr);
  }
}

async function addVehicle() {
  if (needKey("register a vehicle")) return;
  try {
    await api("POST", "/api/vehicles", {
      name: $("veh-name").value.trim(), connection: $("veh-conn").value.trim(),
      system_id: Number($("veh-sysid").value), backend: $("veh-backend").value,
    });
    say("upload-status", "");
    await refreshVehicles();
  } catch (e) { say("upload-status", e.message, true); }
}

async function upload() {
  if (!state.plan || needKey("upload the plan")) return;
  say("upload-status", "uploading…");
  try {
    const up = await api("POST", "/api/uploads", { plan_id: state.plan.id, start: $("upload-start").checked });
    say("upload-status", up.results.map((r) => `${r.uav_id} → ${r.vehicle_name}: ${r.verified ? "verified" : "NOT verified"}` +
      ` (${r.items_sent} items, ${r.elapsed_s.toFixed(2)} s)${r.started ? ", started" : ""}`).join("\n"), !up.verified);
  } catch (e) {
    const res = e.body && e.body.results ? "\n" + e.body.results.map((r) => `${r.uav_id}: ${r.error || "ok"}`).join("\n") : "";
    say("upload-status", e.message + res, true);
  }
}

// ---- start ------------------------------------------------------------------------------

async function main() {
  const hash = new URLSearchParams(location.hash.slice(1));
  const key = hash.get("key") || localStorage.getItem("gcs-api-key") || "";
  $("api-key").value = key;
  if (hash.get("key")) setHashParam("key", null);  // keep the key out of the address bar
  if (key) localStorage.setItem("gcs-api-key", key);
  const health = await api("GET", "/api/health");
  state.readsNeedKey = health.reads !== "open";
  const keyed = new Promise((resolve) => {
    $("api-key").addEventListener("change", () => {
      localStorage.setItem("gcs-api-key", apiKey());
      say("key-status", "");
      if (apiKey()) resolve();
    });
    if (key || health.reads === "open") resolve();
  });
  if (!key) {
    say("key-status", health.reads === "open" ? "reading is open; enter the API key to plan, register or upload"
      : "enter the API key to see scenarios, plans and vehicles", health.reads !== "open");
  }
  await keyed;
  $("load-template").addEventListener("click", () => loadTemplate().catch((e) => say("scenario-status", e.message, true)));
  $("validate").addEventListener("click", () => validateScenario().catch((e) => say("scenario-status", e.message, true)));
  $("plan").addEventListener("click", () => startPlan().catch((e) => say("job-status", e.message, true)));
  $("cancel").addEventListener("click", cancelJob);
  $("veh-add").addEventListener("click", addVehicle);
  $("upload").addEventListener("click", upload);
  $("history-refresh").addEventListener("click", () => refreshHistory().catch((e) => say("api-status", e.message, true)));
  initOperations();
  initWind();
  await loadTemplates();
  await loadTemplate();
  await refreshVehicles();
  await refreshHistory();
  await refreshOperations();
  const planId = hash.get("plan"), opId = hash.get("op");
  if (opId) await selectOperation(opId);
  else if (planId) await showPlan(planId);
  setInterval(() => refreshVehicles().catch(() => {}), 5000);
  window.addEventListener("resize", () => renderMap());
}

// after operation.js and wind.js, which add the operation view and the wind inset, have loaded
document.addEventListener("DOMContentLoaded", () => main().catch((e) => say("job-status", e.message, true)));
