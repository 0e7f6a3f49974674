// gcs-planner operator page: the operation view. A live operation flies a plan and replans in flight;
// this draws its vehicles, deliveries and every replan (the routes it replaced faded, the new ones
// solid) and lists its event log. Uses app.js's helpers ($, api, openStream, el, say, …).
"use strict";

const OP_POLL_MS = 1000;  // GET of the operation while it runs: positions, phases, capacity, flight time
const OP_LOG_MAX = 200;  // entries of the event log kept on screen (the service stores the whole log)
// attaching: reconnecting after a service restart; detached: its vehicles did not answer then (abort only)
const OP_LIVE_STATES = ["starting", "running", "attaching", "detached"];
// a release made while the service was down: its position was not seen (miss_m null)
const missText = (d, digits) => (d.miss_m == null ? "not seen" : d.miss_m.toFixed(digits));
const ABORT_CONFIRM_MS = 5000;  // the abort button asks once more for this long

const opv = {
  id: null,         // the operation shown
  row: null,        // its last GET /api/operations/{id}
  plan: null,       // the plan it started from (GET /api/plans/{plan_id})
  routes: new Map(),  // uav -> [{seq, path: [[x, y], …], why}], oldest first; the last is flown now
  log: [],          // newest first, at most OP_LOG_MAX
  lastSeq: -1,      // the last event seen: a reconnection resumes after it (?after=)
  stream: null,
  poll: null,
  picking: false,   // the next click on the map gives the new site's position
  pending: null,    // [x, y] picked on the map for the next site, drawn until it is added
  queued: new Map(),  // sites the service took but the operation has not applied yet (it may be replanning)
  streamTrouble: false,
  abortArmed: 0,    // time until which a second click on abort sends it
  renderQueued: false,
};

function opShowing() { return opv.id !== null && opv.plan !== null; }

function opVehicleIds() {
  return new Set(opShowing() && opv.row ? Object.values(opv.row.vehicles || {}) : []);
}

// Points the map must include: the operation's added sites and every route drawn.
function opExtentPoints() {
  if (!opShowing()) return [];
  const pts = [];
  for (const s of [...((opv.row && opv.row.sites) || []), ...opv.queued.values()]) pts.push([s.x_m, s.y_m]);
  for (const list of opv.routes.values()) for (const r of list) pts.push(...r.path);
  return pts;
}

// ---- start, list, select ----------------------------------------------------------------

function initOperations() {
  $("op-start").addEventListener("click", () => startOperation().catch((e) => say("op-start-status", errorText(e), true)));
  $("op-refresh").addEventListener("click", () => refreshOperations().catch((e) => say("op-start-status", e.message, true)));
  $("op-close").addEventListener("click", () => { closeOperation(); renderMap(); });
  $("op-replan").addEventListener("click", () => opAction("replan", () => api("POST", `/api/operations/${opv.id}/replan`,
    { reason: "the operator asked" })));
  $("op-abort").addEventListener("click", abortClicked);
  $("op-site-add").addEventListener("click", () => addSite());
  $("op-site-cancel").addEventListener("click", () => cancelSite());
  $("op-site-pick").addEventListener("click", () => setPicking(!opv.picking));
  $("map").addEventListener("click", mapClicked);
}

// The UAV → vehicle table of the start form: one choice per UAV of the plan shown (default: the
// service matches them by MAVLink system id). Rebuilt only when the plan or the vehicles change.
function renderOpStart() {
  const tb = document.querySelector("#op-assign tbody");
  const plan = state.plan;
  const uavs = plan && !opShowing() ? plan.vehicles.filter((v) => v.sequence.length).map((v) => v.id) : [];
  const vehicles = [...state.vehicles.entries()].map(([id, v]) => [id, v.row.name]);
  const key = JSON.stringify([plan && plan.id, uavs, vehicles]);
  if (tb.dataset.key === key) return;
  const kept = new Map([...tb.querySelectorAll("select")].map((s) => [s.dataset.uav, s.value]));
  tb.dataset.key = key;
  tb.replaceChildren(...uavs.map((uav) => {
    const tr = document.createElement("tr");
    const sel = document.createElement("select");
    sel.dataset.uav = uav;
    sel.setAttribute("aria-label", `vehicle for ${uav}`);
    sel.add(new Option("by system id", ""));
    for (const [id, name] of vehicles) sel.add(new Option(name, id));
    if (kept.has(uav)) sel.value = kept.get(uav);
    const td = document.createElement("td");
    td.appendChild(sel);
    tr.innerHTML = `<td style="color:${uavColour(uav)}">${uav}</td>`;
    tr.appendChild(td);
    return tr;
  }));
  const flyable = plan && ["OPTIMAL", "FEASIBLE"].includes(plan.status);
  $("op-start").disabled = !flyable || opShowing();
}

async function startOperation() {
  if (!state.plan || needKey("start an operation")) return;
  const chosen = [...document.querySelectorAll("#op-assign select")].filter((s) => s.value);
  const body = {
    plan_id: state.plan.id,
    options: {
      lost_after_s: Number($("op-lost").value), budget_s: Number($("op-budget").value),
      navigation: $("op-nav").value, replanning: $("op-replanning").checked,
    },
  };
  if (chosen.length) {
    // a mapping must name every UAV: the ones left "by system id" get the vehicle the service would
    // pick (the last registered with that id); none such, and the service names the UAV left out
    body.vehicles = {};
    for (const s of document.querySelectorAll("#op-assign select")) {
      const sysid = (state.plan.vehicles.find((v) => v.id === s.dataset.uav) || {}).system_id;
      const same = [...state.vehicles.entries()].filter(([, v]) => v.row.system_id === sysid);
      const id = s.value || (same.length ? same[same.length - 1][0] : null);
      if (id) body.vehicles[s.dataset.uav] = id;
    }
  }
  say("op-start-status", "starting…");
  const op = await api("POST", "/api/operations", body);
  say("op-start-status", `operation ${op.id} started; its view is below the map`);
  await refreshOperations();
  await selectOperation(op.id);
}

function opListText(o) {
  return `${o.created_at.slice(0, 19).replace("T", " ")} ${o.state}: ${o.delivered.length} delivered` +
    (o.sites_left.length ? `, ${o.sites_left.length} left` : "") + (o.replans.length ? `, ${o.replans.length} replans` : "");
}

async function refreshOperations() {
  const ops = await api("GET", "/api/operations?limit=20");
  $("op-list").replaceChildren(...ops.map((o) => historyItem(opListText(o), () => selectOperation(o.id), { op: o.id })));
  for (const li of $("op-list").children) li.classList.toggle("selected", li.dataset.op === opv.id);
}

function closeOperation() {
  if (opv.stream) opv.stream.close();
  if (opv.poll) clearInterval(opv.poll);
  Object.assign(opv, { id: null, row: null, plan: null, routes: new Map(), log: [], lastSeq: -1, stream: null, poll: null,
    pending: null, streamTrouble: false, queued: new Map() });
  setPicking(false);
  say("op-stream", "");
  $("op-view").hidden = true;
  setHashParam("op", null);
  renderOpStart();
  for (const li of $("op-list").children) li.classList.remove("selected");
}

async function selectOperation(id) {
  closeOperation();
  let row;
  try {
    row = await api("GET", `/api/operations/${encodeURIComponent(id)}`);
  } catch (e) {
    say("op-start-status", `operation ${id}: ${e.message}`, true);
    return;
  }
  await showPlan(row.plan_id);  // its scenario and first routes; showPlan's tables show the plan it started from
  opv.id = row.id;
  opv.row = row;
  opv.plan = state.plan;
  for (const v of opv.plan.vehicles) {
    const tr = v.trajectory;
    if (tr && v.sequence.length) opv.routes.set(v.id, [{ seq: -1, path: tr.x_m.map((x, i) => [x, tr.y_m[i]]), why: "the plan" }]);
  }
  setHashParam("op", row.id);
  setHashParam("plan", null);
  $("op-view").hidden = false;
  $("op-site-type").replaceChildren(...state.scenario.demand_types.map((t) => new Option(t, t)));
  for (const li of $("op-list").children) li.classList.toggle("selected", li.dataset.op === row.id);
  // the whole log from the start (the service replays it from its store), then whatever follows
  opv.stream = openStream(() => `/api/operations/${encodeURIComponent(row.id)}/events?after=${opv.lastSeq}`, {
    done: (d) => { onOpEnded(d); },
    ...Object.fromEntries(OP_EVENT_NAMES.map((n) => [n, (d) => onOpEvent(n, d)])),
  }, (why) => {
    opv.streamTrouble = true;
    say("op-stream", why === "silent" ? "event stream silent; reconnecting"
      : `event stream ${why ? `error ${why}` : "dropped"}; reconnecting after event ${opv.lastSeq}`, true);
  });
  if (OP_LIVE_STATES.includes(row.state)) opv.poll = setInterval(() => pollOperation().catch(() => {}), OP_POLL_MS);
  renderOpStart();
  renderOperation();
  renderMap();
}

// every kind of the operation's log, as the stream names them (EventKind in lower case)
const OP_EVENT_NAMES = ["started", "attached", "delivery", "trigger", "replan", "infeasible", "upload", "uav_lost",
  "uav_done", "aborted", "finished", "error"];

function onOpEvent(name, d) {
  if (d.seq <= opv.lastSeq) return;  // a resumed stream never repeats, but a replay after reselect could
  opv.lastSeq = d.seq;
  if (opv.streamTrouble) { opv.streamTrouble = false; say("op-stream", ""); }
  opv.log.unshift(d);
  if (opv.log.length > OP_LOG_MAX) opv.log.length = OP_LOG_MAX;
  if (name === "replan" && d.data && d.data.paths_xy_m) {
    const uploads = d.data.uploads || {};
    for (const [uav, path] of Object.entries(d.data.paths_xy_m)) {
      // a vehicle that refused its new mission flies its old route on: that one stays solid
      if (!path.length || (uploads[uav] && uploads[uav].verified === false)) continue;
      if (!opv.routes.has(uav)) opv.routes.set(uav, []);
      opv.routes.get(uav).push({ seq: d.seq, path, why: d.data.reason || "" });
    }
  }
  if (["delivery", "replan", "uav_lost", "uav_done", "aborted", "finished", "infeasible"].includes(name)) {
    pollOperation().catch(() => {});
  }
  queueOpRender(name === "replan");
}

async function onOpEnded(d) {
  if (opv.stream) opv.stream.close();
  if (opv.poll) clearInterval(opv.poll);
  opv.poll = null;
  if (opv.row && d && d.id === opv.id) opv.row.state = d.state;
  await pollOperation().catch(() => {});
  await refreshOperations().catch(() => {});
}

async function pollOperation() {
  if (!opv.id) return;
  const id = opv.id;
  const row = await api("GET", `/api/operations/${encodeURIComponent(id)}`);
  if (opv.id !== id) return;  // another one was selected meanwhile
  opv.row = row;
  const li = document.querySelector(`#op-list li[data-op="${CSS.escape(id)}"]`);
  if (li) li.textContent = opListText(row);  // the list keeps up with the one shown
  queueOpRender(true);
}

// Many events arrive at once when the log is replayed: draw once per frame, not once per event.
function queueOpRender(map) {
  opv.mapDirty = opv.mapDirty || map;
  if (opv.renderQueued) return;
  opv.renderQueued = true;
  requestAnimationFrame(() => {
    opv.renderQueued = false;
    renderOperation();
    if (opv.mapDirty) { opv.mapDirty = false; renderMap(); }
  });
}

// ---- the operator's actions (each needs the change key) ------------------------------------

async function opAction(what, call) {
  if (!opv.id || needKey(what)) return false;
  say("op-status", `${what}…`);
  try {
    const r = await call();
    say("op-status", r && r.queued ? `queued: ${r.queued}` : `${what}: done`);
    return true;
  } catch (e) {
    say("op-status", errorText(e), true);
    return false;
  }
}

async function addSite() {
  const num = (id) => ($(id).value.trim() === "" ? null : Number($(id).value));
  const body = {
    id: $("op-site-id").value.trim(), x_m: num("op-site-x"), y_m: num("op-site-y"),
    type: $("op-site-type").value, value: num("op-site-value") ?? 1,
  };
  const missing = ["id", "x_m", "y_m"].filter((k) => body[k] === null || body[k] === "");
  if (missing.length) {
    say("op-status", missing.map((k) => `body.${k}: required (${k === "id" ? "a new site id" : "pick on the map or type it"})`).join("\n"), true);
    return;
  }
  if (await opAction(`add site ${body.id}`, () => api("POST", `/api/operations/${opv.id}/sites`, body))) {
    say("op-status", `site ${body.id} added at (${body.x_m.toFixed(0)}, ${body.y_m.toFixed(0)}) m; the replan follows on the log`);
    $("op-site-id").value = "";
    opv.pending = null;
    opv.queued.set(body.id, body);
    setPicking(false);
    await pollOperation().catch(() => {});
  }
}

async function cancelSite() {
  const site = $("op-cancel-site").value;
  if (!site) { say("op-status", "no open site to cancel", true); return; }
  await opAction(`cancel site ${site}`, () => api("DELETE", `/api/operations/${opv.id}/sites/${encodeURIComponent(site)}`));
}

function abortClicked() {
  const btn = $("op-abort");
  if (Date.now() > opv.abortArmed) {  // the first click only asks: an abort sends every UAV home
    if (!opv.id || needKey("abort the operation")) return;
    opv.abortArmed = Date.now() + ABORT_CONFIRM_MS;
    btn.textContent = "Confirm: all UAVs RTL";
    setTimeout(() => { if (Date.now() > opv.abortArmed) btn.textContent = "Abort: RTL all"; }, ABORT_CONFIRM_MS + 50);
    return;
  }
  opv.abortArmed = 0;
  btn.textContent = "Abort: RTL all";
  opAction("abort", () => api("POST", `/api/operations/${opv.id}/abort`));
}

function setPicking(on) {
  opv.picking = on && opShowing();
  $("op-site-pick").setAttribute("aria-pressed", String(opv.picking));
  $("op-site-pick").classList.toggle("active", opv.picking);
  $("map").classList.toggle("picking", opv.picking);
}

// A click on the map while picking gives the new site's position (and a free id if none is typed).
function mapClicked(ev) {
  if (!opv.picking) return;
  const svg = $("map");
  const pt = svg.createSVGPoint();
  pt.x = ev.clientX; pt.y = ev.clientY;
  const m = pt.matrixTransform(svg.getScreenCTM().inverse());
  $("op-site-x").value = m.x.toFixed(0);
  $("op-site-y").value = (-m.y).toFixed(0);
  if (!$("op-site-id").value.trim()) {
    const taken = new Set(((opv.row && opv.row.sites) || []).map((s) => s.id));
    let i = 1;
    while (taken.has(`n${i}`)) i += 1;
    $("op-site-id").value = `n${i}`;
  }
  setPicking(false);
  opv.pending = [m.x, -m.y];
  renderOpLayer();
}

// ---- drawing ------------------------------------------------------------------------------

function renderOperation() {
  const row = opv.row;
  if (!row) return;
  const live = OP_LIVE_STATES.includes(row.state);
  $("op-title").textContent = `${row.id} · ${row.state}`;
  const total = (row.sites || []).filter((s) => !s.cancelled).length;
  const within = (row.deliveries || []).filter((d) => d.within_eps).length;
  const fmt = (v) => (v == null ? "—" : v.toFixed(1));
  say("op-summary", `time ${fmt(row.time_s)} s · makespan ${fmt(row.makespan_s)} s · delivered within ε ${within} of ${total}` +
      ` · ${row.sites_left.length} left · ${row.replans.length} replans` + (row.error ? `\n${row.error}` : ""),
      ["failed", "interrupted", "detached"].includes(row.state));
  for (const id of ["op-replan", "op-abort", "op-site-add", "op-site-cancel", "op-site-pick"]) {
    $(id).disabled = !live || (row.state === "detached" && id !== "op-abort");
  }
  const sel = $("op-cancel-site");
  const keep = sel.value;
  // a site just added can be cancelled before the operation has applied it (the service takes it)
  const open = [...row.sites_left, ...[...opv.queued.keys()].filter((id) => !(row.sites || []).some((s) => s.id === id))];
  sel.replaceChildren(...open.map((s) => new Option(s, s)));
  if (open.includes(keep)) sel.value = keep;
  renderOpUavs(row);
  renderOpReplans(row);
  renderOpDeliveries(row);
  renderOpLog();
}

function cells(tr, values) {
  for (const v of values) {
    const td = document.createElement("td");
    if (v instanceof Node) td.appendChild(v); else td.textContent = v;
    tr.appendChild(td);
  }
  return tr;
}

function renderOpUavs(row) {
  const names = new Map([...state.vehicles.entries()].map(([id, v]) => [id, v.row.name]));
  document.querySelector("#op-uavs tbody").replaceChildren(...Object.entries(row.uavs || {}).map(([uav, u]) => {
    const tr = document.createElement("tr");
    tr.dataset.uav = uav;
    const vid = (row.vehicles || {})[uav];
    const pos = u.x_m == null ? "—" : `${u.x_m.toFixed(0)}, ${u.y_m.toFixed(0)}`;
    const cap = Object.entries(u.capacity_left || {}).map(([t, n]) => `${t} ${n}`).join(", ");
    const end = u.endurance_s == null ? "∞" : u.endurance_s.toFixed(0);
    const time = document.createElement("span");
    time.textContent = `${u.flight_time_s.toFixed(0)} / ${end}`;
    if (u.endurance_s != null) {  // a bar that fills toward the endurance, red in its last fifth
      const m = document.createElement("meter");
      Object.assign(m, { min: 0, max: u.endurance_s, value: Math.min(u.flight_time_s, u.endurance_s), high: 0.8 * u.endurance_s });
      time.append(" ", m);
    }
    const phase = document.createElement("span");
    phase.textContent = u.phase;
    phase.className = u.phase === "LOST" ? "lost" : u.phase === "FLYING" ? "alive" : "";
    if (u.phase_reason) phase.title = u.phase_reason;
    cells(tr, [uav, names.get(vid) || vid || "—", phase, `${u.armed ? "armed " : ""}${u.mode || ""}`, pos, cap, time,
      (u.open_sites || []).join(" → ") || "—"]);
    tr.firstChild.style.color = uavColour(uav);
    return tr;
  }));
}

function renderOpReplans(row) {
  const f = (v) => (v == null ? "—" : v.toFixed(1));
  document.querySelector("#op-replans tbody").replaceChildren(...row.replans.map((r, i) => {
    const tr = cells(document.createElement("tr"), [String(i + 1), r.reason + (r.why ? ` (${r.why})` : ""), r.status,
      `${f(r.makespan_before_s)} → ${f(r.makespan_after_s)}`, r.latency_s == null ? "—" : r.latency_s.toFixed(2)]);
    tr.dataset.status = r.status;
    return tr;
  }).reverse());
}

function renderOpDeliveries(row) {
  document.querySelector("#op-deliveries tbody").replaceChildren(...[...row.deliveries].reverse().map((d) => {
    const tr = cells(document.createElement("tr"), [d.time_s.toFixed(1), d.uav_id, d.site_id, missText(d, 1),
      d.within_eps ? "yes" : "no"]);
    tr.lastChild.className = d.within_eps ? "ok" : "bad";
    tr.dataset.site = d.site_id;
    return tr;
  }));
}

function renderOpLog() {
  $("op-log").replaceChildren(...opv.log.map((d) => {
    const li = document.createElement("li");
    li.dataset.seq = d.seq;
    li.dataset.kind = d.kind;
    li.className = `kind-${d.kind.toLowerCase()}`;
    li.textContent = `${(d.time_s || 0).toFixed(1)} s  ${d.kind}  ${d.message}`;
    return li;
  }));
}

// The operation on the map: each UAV's routes (replaced ones faded, the one flown now solid), its
// added and cancelled sites, each delivery (✓ within ε / ✗ missed, with the miss), and its UAVs.
function renderOpLayer() {
  const layer = document.getElementById("layer-op");
  if (!layer) return;
  layer.innerHTML = "";
  if (!opShowing()) return;
  const px = Number($("map").dataset.px || 1);
  const pts = (path) => path.map(([x, y]) => `${x.toFixed(1)},${(-y).toFixed(1)}`).join(" ");
  const uavs = (opv.row && opv.row.uavs) || {};
  for (const [uav, list] of opv.routes) {
    const c = uavColour(uav);
    const lost = uavs[uav] && uavs[uav].phase === "LOST";  // nobody flies its route any more
    list.forEach((r, i) => {
      const current = i === list.length - 1 && !lost;
      el("polyline", { points: pts(r.path), fill: "none", stroke: c, "stroke-width": (current ? 2.5 : 1.5) * px,
        "stroke-opacity": current ? 1 : 0.3, "stroke-dasharray": current ? "none" : `${6 * px} ${4 * px}`,
        class: `op-route ${current ? "current" : i === list.length - 1 ? "abandoned" : "old"}`, "data-uav": uav, "data-seq": r.seq }, layer)
        .appendChild(document.createElementNS(SVGNS, "title")).textContent =
          `${uav}: ${current ? "flown now" : i === list.length - 1 ? "not flown: the UAV is lost" : "replaced"} (${r.why})`;
    });
  }
  const row = opv.row || {};
  const planned = new Set(state.scenario.sites.map((s) => s.id));
  const eps = state.scenario.delivery_radius_m;
  const known = new Set((row.sites || []).map((s) => s.id));
  for (const id of [...opv.queued.keys()]) if (known.has(id)) opv.queued.delete(id);
  for (const s of [...(row.sites || []), ...opv.queued.values()]) {
    if (!planned.has(s.id)) {  // added in flight: drawn like the others, outlined as new (or queued)
      const queued = !known.has(s.id);
      el("circle", { cx: s.x_m, cy: -s.y_m, r: eps, fill: "none", stroke: "#7d5ba6", "stroke-dasharray": `${4 * px} ${3 * px}`,
        "stroke-width": px, class: "delivery-circle" }, layer);
      el("circle", { cx: s.x_m, cy: -s.y_m, r: 5 * px, fill: "#fff", stroke: "#7d5ba6", "stroke-width": 2 * px,
        class: `site op-added${queued ? " queued" : ""}`, "data-site": s.id }, layer);
      el("text", { x: s.x_m + 7 * px, y: -s.y_m - 7 * px, "font-size": 12 * px, fill: "#7d5ba6" }, layer)
        .textContent = `${s.id} (${queued ? "queued" : "new"})`;
    }
    if (s.cancelled) {
      el("path", { d: `M${s.x_m - 8 * px},${-s.y_m - 8 * px}l${16 * px},${16 * px}m0,${-16 * px}l${-16 * px},${16 * px}`,
        stroke: "#6b7385", "stroke-width": 2 * px, class: "site-cancelled", "data-site": s.id }, layer);
    }
  }
  const sites = new Map((row.sites || []).map((s) => [s.id, s]));
  for (const d of row.deliveries || []) {
    const s = sites.get(d.site_id);
    if (!s) continue;
    const c = d.within_eps ? "#17803d" : "#b3261e";
    const [rx, ry] = d.release_xy_m;
    if (d.position_known !== false) {
      el("line", { x1: s.x_m, y1: -s.y_m, x2: rx, y2: -ry, stroke: c, "stroke-width": px }, layer);
      el("circle", { cx: rx, cy: -ry, r: 3 * px, fill: c, class: "op-release" }, layer);
    }
    el("circle", { cx: s.x_m, cy: -s.y_m, r: 9 * px, fill: "none", stroke: c, "stroke-width": 2.5 * px,
      class: `delivered-site ${d.within_eps ? "within" : "missed"}`, "data-site": d.site_id, "data-miss-m": missText(d, 1) }, layer);
    el("text", { x: s.x_m + 10 * px, y: -s.y_m + 16 * px, "font-size": 11 * px, fill: c, class: "delivered-label" }, layer)
      .textContent = d.miss_m == null ? "✓ not seen" : `${d.within_eps ? "✓" : "✗"} ${d.miss_m.toFixed(0)} m`;
  }
  if (opv.pending) {
    const [x, y] = opv.pending;
    el("path", { d: `M${x},${-y - 8 * px}v${16 * px}M${x - 8 * px},${-y}h${16 * px}`, stroke: "#7d5ba6",
      "stroke-width": 2 * px, class: "op-pick" }, layer);
  }
  for (const [uav, u] of Object.entries(row.uavs || {})) {
    if (u.x_m == null) continue;
    // a triangle along the course (from east, counter-clockwise; the SVG's y points down)
    const deg = u.course_from_east_rad == null ? 0 : -u.course_from_east_rad * 180 / Math.PI;
    const c = uavColour(uav);
    const g = el("g", { transform: `translate(${u.x_m},${-u.y_m}) rotate(${deg})`, class: "op-vehicle", "data-uav": uav,
      "data-phase": u.phase }, layer);
    el("path", { d: `M${10 * px},0L${-7 * px},${6 * px}L${-4 * px},0L${-7 * px},${-6 * px}z`,
      fill: u.phase === "LOST" ? "#fff" : c, stroke: c, "stroke-width": 1.5 * px }, g);
    el("text", { x: u.x_m + 10 * px, y: -u.y_m - 8 * px, "font-size": 11 * px, fill: c, class: "op-vehicle-label" }, layer)
      .textContent = `${uav} ${u.phase === "FLYING" ? "" : u.phase}`;
  }
}
