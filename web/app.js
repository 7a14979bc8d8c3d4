// The lab page: one session (id in ?session=ID or sessionStorage), the canvas editor, the
// embedded viser scene of the session, controller picker and runs.  Plain JS, no build step.
import { Editor, clone } from "./editor.js";

const $ = (id) => document.getElementById(id);
const params = new URLSearchParams(location.search);
let viewOnly = params.get("mode") === "view";   // also set when the server says the link is read-only
const state = {
  sid: null, scenario: null, revision: -1, history: [], future: [], controllers: [],
  runs: [], trajectories: {}, paused: false, pending: null, inflight: false, lastField: null, dragBase: null,
};
window.hpfviz = state;   // for debugging and the browser tests

// ------------------------------------------------------------------------------ API
async function api(method, path, body, { raw = false, headers = {} } = {}) {
  const opts = { method, headers: { ...headers } };
  if (body instanceof FormData) opts.body = body;
  else if (body !== undefined) { opts.body = JSON.stringify(body); opts.headers["Content-Type"] = "application/json"; }
  const r = await fetch(`/api${path}`, opts);
  if (!r.ok) {
    let msg = `${r.status} ${r.statusText}`, j = null;
    try { j = await r.json(); msg = j.message || (typeof j.detail === "string" ? j.detail : JSON.stringify(j.detail)); } catch (_) {}
    const err = new Error(msg); err.status = r.status; err.body = j; throw err;
  }
  if (raw) return r;
  return r.status === 204 ? null : r.json();
}
const sess = (p = "") => `/sessions/${state.sid}${p}`;
// every edit names the revision it was made on: if someone else (another tab with the edit link,
// the 3D scene) edited meanwhile, the server answers 409 with the current scenario instead of
// silently overwriting their change
const ifMatch = () => ({ "If-Match": `"${state.revision}"` });
function adoptCurrent(err) {
  if (err.status !== 409 || !err.body || !err.body.scenario) return false;
  state.scenario = err.body.scenario; state.revision = err.body.revision;
  editor.setScenario(state.scenario); renderControllers();
  showError(`Someone else changed this scenario (now revision ${err.body.revision}); your last change was not applied. ` +
    "This is their version: make your change again.");
  return true;
}

// --------------------------------------------------------------------- status, errors
function showError(msg) { $("error-text").textContent = msg; $("error").hidden = false; }
function clearError() { $("error").hidden = true; $("error-text").textContent = ""; }
$("error-close").onclick = clearError;
const status = { field: "", runs: "" };
function setStatus(part, text) { status[part] = text; $("status").textContent = [status.field, status.runs].filter(Boolean).join("\n"); }

// ---------------------------------------------------------------------------- session
async function openSession() {
  const linked = params.get("session");
  const sid = linked || sessionStorage.getItem("hpfviz-session");
  let info = null;
  if (sid) {
    try { info = await api("GET", `/sessions/${sid}`); }
    catch (err) {
      if (err.status !== 404) throw err;
      if (sessionStorage.getItem("hpfviz-session") === sid) sessionStorage.removeItem("hpfviz-session");
      if (linked) { sessionGone(); return false; }   // a stale link: say so, never open another session silently
    }
  }
  if (!info) info = await api("POST", "/sessions", {});
  state.sid = info.id;
  sessionStorage.setItem("hpfviz-session", info.id);
  if (params.get("session") !== info.id) { params.set("session", info.id); history.replaceState(null, "", `?${params}`); }
  // the edit link carries the owner's id; the view link a read-only token the server enforces (403 on edits)
  const share = `${location.origin}${info.share_path}`, view = `${location.origin}${info.view_path}`;
  if (info.read_only) setViewOnly();
  $("share").innerHTML = info.read_only ? `view only: <a href="${view}">${view}</a>`
    : `share: <a href="${share}">${share}</a> · <a href="${view}">view only</a>`;
  $("save-link").href = `/api${sess("/export/scenario")}`;
  // ?viser=off: 2D editor only (slow machines); ?viser_host=NAME: load the scene from another host
  // name -- a different site gets its own renderer process, so a slow WebGL scene never stalls the editor
  const off = params.get("viser") === "off";
  // the scene is served by the lab itself at /viser/TOKEN/ (the server checks the token)
  const host = params.get("viser_host");
  if (info.viser_path && !off) $("viser").src = host ? `${location.protocol}//${host}${location.port ? ":" + location.port : ""}${info.viser_path}` : info.viser_path;
  else $("viser").replaceWith(Object.assign(document.createElement("p"), { textContent: off ? "3D scene off (?viser=off)." : "3D scene disabled on this server." }));
  await loadScenario();
  listen();
  refreshField();
  refreshRuns();
  refreshClassic();
  return true;
}

// the link names a session the server does not have (closed, idle too long, server restarted)
function sessionGone() {
  const text = $("error-text");
  text.textContent = "This session is gone: it was closed, sat unused for too long, or the server restarted. ";
  const link = Object.assign(document.createElement("a"), { href: "/", textContent: "Start a new session" });
  link.id = "new-session";
  text.append(link);
  $("error").hidden = false;
  $("status").textContent = "no session";
  $("viser").replaceWith(Object.assign(document.createElement("p"), { textContent: "No session, no 3D scene." }));
  setViewOnly();
}

async function loadScenario() {
  const r = await api("GET", sess("/scenario"), undefined, { raw: true });
  const sc = await r.json(), rev = +r.headers.get("X-Revision");
  if (rev < state.revision) return;   // an answer older than the revision an edit of ours already got
  state.scenario = sc;
  state.revision = rev;
  editor.setScenario(state.scenario);
  renderControllers();
}

// -------------------------------------------------------------------------------- edits
// Every edit is sent as the whole scenario (PUT); the server validates it and re-solves the
// field (debounced, warm-started).  While dragging, edits are throttled; a rejected edit shows
// the server's message and the editor snaps back to the last accepted layout.
function onEdit(candidate, { final }) {
  if (!final && !state.dragBase) state.dragBase = state.scenario;   // undo returns to before the drag
  state.pending = { candidate, final };
  if (!state.inflight) flush();
}
async function flush() {
  if (state.inflight) return;   // one edit at a time: the one in flight sends the newest pending one when answered
  const job = state.pending;
  if (!job) return;
  state.pending = null; state.inflight = true;
  const before = job.final && state.dragBase ? state.dragBase : state.scenario;
  if (job.final) state.dragBase = null;
  try {
    const res = await api("PUT", sess("/scenario"), job.candidate, { headers: ifMatch() });
    state.scenario = res.scenario; state.revision = res.revision;
    if (job.final) { state.history.push(before); state.future = []; if (state.history.length > 100) state.history.shift(); }
    clearError();
    setStatus("field", `field: solving revision ${res.revision}…`);
  } catch (err) {
    if (adoptCurrent(err)) { state.pending = null; return; }
    showError(err.message);
    if (job.final && !state.pending) editor.setScenario(state.scenario);   // keep the accepted layout
  } finally {
    state.inflight = false;
    if (state.pending) setTimeout(flush, 60); else if (job.final) editor.setScenario(state.scenario);
  }
}
async function replaceScenario(sc, { recordHistory = true } = {}) {
  try {
    const before = state.scenario;
    const res = await api("PUT", sess("/scenario"), sc, { headers: ifMatch() });
    if (recordHistory) { state.history.push(before); state.future = []; }
    state.scenario = res.scenario; state.revision = res.revision;
    editor.setScenario(state.scenario); clearError(); renderControllers();
    return true;
  } catch (err) { if (!adoptCurrent(err)) showError(err.message); return false; }
}
// undo/redo act on accepted layouts only: first let the edit in flight (e.g. a drag's mouse-up) settle
function settled() {
  return new Promise((resolve) => { const check = () => (state.inflight || state.pending ? setTimeout(check, 20) : resolve()); check(); });
}
async function undo() {
  await settled();
  if (!state.history.length) return;
  const prev = state.history.pop(), cur = state.scenario;
  if (await replaceScenario(prev, { recordHistory: false })) state.future.push(cur); else state.history.push(prev);
}
async function redo() {
  await settled();
  if (!state.future.length) return;
  const next = state.future.pop(), cur = state.scenario;
  if (await replaceScenario(next, { recordHistory: false })) state.history.push(cur); else state.future.push(next);
}

// -------------------------------------------------------------------------------- field
let fieldTimer = null;
function refreshField() {
  clearTimeout(fieldTimer);
  fieldTimer = setTimeout(async () => {
    try {
      const f = await api("GET", sess("/field?size=96&arrows=22&wait=false"));
      if (!f.ready) { if (f.error) setStatus("field", `field: ${f.error}`); return; }
      state.lastField = f;
      editor.setField(f);
      const st = f.stats;
      setStatus("field", `field rev ${f.revision}: ${st.grid[0]}×${st.grid[1]} cells, ${st.bc}, ${st.solver} ` +
        `${(1e3 * st.solve_s).toFixed(0)} ms${st.warm_started ? " (warm)" : ""}, flat cells ${st.flat_cells}`);
    } catch (err) { setStatus("field", `field: ${err.message}`); }
  }, 30);
}

// --------------------------------------------------------------------------- events (SSE)
function listen() {
  const es = new EventSource(`/api${sess("/events")}`);
  es.onmessage = (m) => {
    const ev = JSON.parse(m.data);
    if (ev.kind === "field") {
      if (ev.ok) refreshField();
      else { setStatus("field", `field: ${ev.error}`); showError(ev.error); }
    } else if (ev.kind === "solving") setStatus("field", `field: solving revision ${ev.revision}…`);
    else if (ev.kind === "solve-progress") setStatus("field", `field: solving revision ${ev.revision}: iteration ${ev.iteration}, ` +
      `residual ${ev.residual.toExponential(1)}, ${ev.elapsed_s.toFixed(1)} s`);
    // edited elsewhere (shared link, viser); while an edit of ours is in flight its answer (or its 409) tells
    else if (ev.kind === "scenario" && ev.revision > state.revision && !state.inflight && !state.pending) loadScenario();
    else if (ev.kind === "run") updateRun(ev.run);
    else if (ev.kind === "classic") showClassic(ev);
    else if (ev.kind === "runs") { if (!ev.runs.length) { state.runs = []; state.trajectories = {}; } else ev.runs.forEach(updateRun); renderRuns(); }
    else if (ev.kind === "paused") { state.paused = ev.paused; $("pause").textContent = ev.paused ? "Resume" : "Pause"; }
    else if (ev.kind === "error") showError(ev.message);
    else if (ev.kind === "closed") { showError("this session was closed on the server; reload the page for a new one"); es.close(); }
  };
  es.onerror = () => setStatus("runs", "event stream interrupted; reconnecting…");
}

// ---------------------------------------------------------------------------- controllers
async function loadControllers() {
  state.controllers = await api("GET", "/controllers");
  renderControllers();
}
const DEFAULT_PICK = new Set(["nadf", "linear-damping", "dd-direction", "dd-joint"]);
function renderControllers() {
  if (!state.controllers.length || !state.scenario) return;
  const robot = state.scenario.robot.kind, box = $("controllers");
  const ticked = new Set([...box.querySelectorAll("input.pick:checked")].map((i) => i.value));
  box.innerHTML = "";
  for (const c of state.controllers.filter((c) => c.robot === robot)) {
    const d = document.createElement("details"); d.className = "ctrl"; d.dataset.name = c.name;
    const pick = ticked.size ? ticked.has(c.name) : DEFAULT_PICK.has(c.name);
    d.innerHTML = `<summary><input type="checkbox" class="pick" value="${c.name}" ${pick ? "checked" : ""}> ` +
      `<b>${c.name}</b> <span class="eq">${c.equation}</span></summary><div class="params"></div>`;
    d.title = c.doc;
    const grid = d.querySelector(".params");
    for (const [name, s] of Object.entries(c.params_schema.properties || {})) {
      const spec = (s.anyOf || [s]).find((x) => x.type !== "null") || s;
      const label = document.createElement("label"); label.textContent = name; label.title = s.description || "";
      let input;
      if (spec.enum) {
        input = document.createElement("select");
        for (const v of spec.enum) input.add(new Option(v, v, false, v === s.default));
      } else if (spec.type === "boolean") {
        input = document.createElement("input"); input.type = "checkbox"; input.checked = !!s.default;
      } else {
        input = document.createElement("input"); input.type = "number"; input.step = "any";
        if (s.default !== null && s.default !== undefined) input.value = s.default; else input.placeholder = "default";
        const lo = spec.minimum ?? spec.exclusiveMinimum, hi = spec.maximum ?? spec.exclusiveMaximum;
        if (lo !== undefined) input.min = lo; if (hi !== undefined) input.max = hi;
        input.title = `${s.description || ""} range: ${lo ?? "-∞"} … ${hi ?? "∞"}`;
      }
      input.dataset.param = name; input.dataset.default = JSON.stringify(s.default ?? null);
      grid.append(label, input);
    }
    box.append(d);
  }
}
function chosenControllers() {
  return [...$("controllers").querySelectorAll("details.ctrl")].filter((d) => d.querySelector("input.pick").checked).map((d) => {
    const p = {};
    for (const el of d.querySelectorAll("[data-param]")) {
      const def = JSON.parse(el.dataset.default);
      let v = el.type === "checkbox" ? el.checked : el.type === "number" ? (el.value === "" ? null : Number(el.value)) : el.value;
      if (v !== def && !(v === null && def === null)) p[el.dataset.param] = v;
    }
    return { controller: d.dataset.name, params: p };
  });
}

// ---------------------------------------------------------------------------------- runs
async function run() {
  const controllers = chosenControllers();
  if (!controllers.length) { showError("tick at least one controller"); return; }
  const speed = Number($("speed").value);
  const body = { controllers, duration: Number($("duration").value) || null, speed: speed > 0 ? speed : null };
  try {
    state.runs = []; state.trajectories = {};
    const res = await api("POST", sess("/runs"), body);
    res.runs.forEach(updateRun); clearError();
    state.paused = false; $("pause").textContent = "Pause";
  } catch (err) { showError(err.message); }
}
function updateRun(r) {
  const i = state.runs.findIndex((x) => x.id === r.id);
  if (i >= 0) state.runs[i] = r; else state.runs.push(r);
  renderRuns();
  pollTrajectory(r);
}
const trajBusy = {}, trajAgain = {};
// at most one trajectory request per run each 400 ms; an update arriving meanwhile (the final
// one of a fast run, say) is fetched when the window ends, never dropped
async function pollTrajectory(r) {
  if (trajBusy[r.id]) { trajAgain[r.id] = r; return; }
  trajBusy[r.id] = true;
  try {
    const tr = await api("GET", sess(`/runs/${r.id}/trajectory`));
    state.trajectories[r.id] = { color: r.color, points: tr.states.map((s) => [s[0], s[1]]) };
    editor.setRuns(Object.values(state.trajectories));
  } catch (_) { /* run dropped from the history */ } finally {
    setTimeout(() => {
      trajBusy[r.id] = false;
      const again = trajAgain[r.id];
      if (again) { delete trajAgain[r.id]; pollTrajectory(again); }
    }, 400);
  }
}
async function refreshRuns() {
  try { const res = await api("GET", sess("/runs")); state.runs = res.runs; state.paused = res.paused; renderRuns(); res.runs.forEach(pollTrajectory); }
  catch (err) { showError(err.message); }
}
const fmt = (v, d = 2) => (v === null || v === undefined || Number.isNaN(v) ? "–" : typeof v === "number" ? v.toFixed(d) : String(v));
function renderRuns() {
  const tb = $("runs").querySelector("tbody");
  tb.innerHTML = "";
  for (const r of state.runs) {
    const m = r.metrics || {}, tr = document.createElement("tr");
    tr.dataset.run = r.id; tr.dataset.status = r.status;
    const st = r.status === "running" ? `running ${(100 * r.progress).toFixed(0)}%` : r.status;
    tr.innerHTML = `<td><span class="swatch" style="background:${r.color}"></span></td><td>${r.controller}</td>` +
      `<td title="${r.error || ""}">${st}</td><td>${fmt(m.settling_time_s, 1)}</td><td>${fmt(m.path_length_m, 1)}</td><td>${fmt(m.min_clearance_m)}</td>`;
    tb.append(tr);
  }
  const running = state.runs.filter((r) => r.status === "running").length;
  setStatus("runs", state.runs.length ? `runs: ${running} running, ${state.runs.length - running} finished` : "");
}

// ------------------------------------------------------------------------ classic planners
function showClassic(info) {
  $("classic").checked = !!info.enabled;
  const planners = info.enabled ? info.planners : [];
  state.editor.setClassic(planners);
  const table = $("classic-table"), tb = table.querySelector("tbody");
  tb.replaceChildren();
  for (const c of planners) {
    const tr = document.createElement("tr"), sw = document.createElement("span");
    tr.dataset.method = c.method;
    sw.className = "swatch"; sw.style.background = c.color;
    const cells = [sw, c.method, c.status, fmt(c.path_length, 1), fmt(c.min_clearance_m), fmt(c.turning_deg, 0),
      c.plan_time_s === null ? "–" : (1e3 * c.plan_time_s).toFixed(1)];
    for (const v of cells) {
      const td = document.createElement("td");
      if (v instanceof Node) td.append(v); else td.textContent = v;
      tr.append(td);
    }
    tb.append(tr);
  }
  table.hidden = !planners.length;
}
async function toggleClassic() {
  const on = $("classic").checked;
  try {
    await api("PUT", sess("/classic"), { enabled: on });  // the paths follow as a "classic" event
    if (!on) showClassic({ enabled: false, planners: [] });
  } catch (err) { $("classic").checked = !on; showError(err.message); }
}
async function refreshClassic() {
  try { showClassic(await api("GET", sess("/classic"))); } catch (err) { setStatus("runs", `classic planners: ${err.message}`); }
}

// ---------------------------------------------------------------------------------- wiring
const editor = new Editor($("editor"), { onChange: onEdit });
editor.readOnly = viewOnly;
state.editor = editor;
document.querySelectorAll("button.tool").forEach((b) => b.addEventListener("click", () => {
  document.querySelectorAll("button.tool").forEach((x) => x.classList.toggle("active", x === b));
  editor.setTool(b.dataset.tool);
}));
$("delete").onclick = () => editor.deleteSelected();
$("classic").onchange = toggleClassic;
$("undo").onclick = undo;
$("redo").onclick = redo;
$("snap").onchange = (e) => { editor.snap = e.target.checked; };
$("show-field").onchange = (e) => { editor.showField = e.target.checked; editor.draw(); };
document.addEventListener("keydown", (e) => {
  if (e.target.tagName === "INPUT") return;
  if ((e.ctrlKey || e.metaKey) && e.key === "z") { e.preventDefault(); e.shiftKey ? redo() : undo(); }
  else if ((e.ctrlKey || e.metaKey) && e.key === "y") { e.preventDefault(); redo(); }
});
$("run").onclick = run;
$("pause").onclick = async () => { try { const r = await api("POST", sess("/runs/pause"), { paused: !state.paused }); state.paused = r.paused; $("pause").textContent = r.paused ? "Resume" : "Pause"; } catch (err) { showError(err.message); } };
$("reset").onclick = async () => { try { await api("DELETE", sess("/runs")); state.runs = []; state.trajectories = {}; editor.setRuns([]); renderRuns(); } catch (err) { showError(err.message); } };
$("load-btn").onclick = () => $("load-file").click();
$("load-file").onchange = async (e) => {
  const f = e.target.files[0]; e.target.value = "";
  if (!f) return;
  let sc;
  try { sc = JSON.parse(await f.text()); } catch (err) { showError(`${f.name}: not valid JSON (${err.message})`); return; }
  await replaceScenario(sc);
};
$("map-btn").onclick = () => $("map-file").click();
$("map-file").onchange = async (e) => {
  const files = [...e.target.files]; e.target.value = "";
  if (!files.length) return;
  const fd = new FormData();
  files.forEach((f) => fd.append("files", f, f.name));
  try {
    const before = state.scenario;
    const res = await api("POST", sess("/map"), fd, { headers: ifMatch() });
    state.history.push(before); state.future = [];
    state.scenario = res.scenario; state.revision = res.revision; editor.setScenario(res.scenario); clearError(); renderControllers();
  } catch (err) { if (!adoptCurrent(err)) showError(err.message); }
};
$("preset").onchange = async (e) => {
  if (!e.target.value) return;
  try {
    const sc = await (await fetch(`/api/presets/${e.target.value}`)).json();
    await replaceScenario(sc);
  } catch (err) { showError(err.message); }
};
function setViewOnly() {
  viewOnly = true;
  editor.readOnly = true;
  document.querySelectorAll("#toolbar button, #load-btn, #map-btn, #preset, #run, #pause, #reset, #classic").forEach((b) => { b.disabled = true; });
}
if (viewOnly) setViewOnly();

(async () => {
  try {
    const presets = await api("GET", "/presets");
    $("preset").add(new Option("—", ""));
    for (const p of presets) $("preset").add(new Option(p.name, p.name));
    await loadControllers();
    if (!(await openSession())) return;
    // show which preset the session opened on (the select is the "load a preset" control too)
    const name = state.scenario && state.scenario.name;
    if (name && [...$("preset").options].some((o) => o.value === name)) $("preset").value = name;
  } catch (err) { showError(`cannot start: ${err.message}`); }
})();
