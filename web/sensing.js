// @ts-check
// Sensor-based runs in the page: the "sensor" controls (they write the scenario's `sensor` key
// through the edit API, If-Match and all, so the server's model validates them and a 422's message
// shows as text), and the belief of the comparison's first sensed run at the page's playback time
// (a slider from 0 to the run's newest sample, which moves the 3D scene's timeline too), drawn by
// the editor beside the true layout, with the run's rays, its movers and a re-plan / re-solve readout.
import { api } from "./api.js";
import { $, showError } from "./ui.js";

/** @typedef {import("./editor.js").Editor} Editor */
/** @typedef {import("./session.js").Session} Session */
/** @typedef {import("./types.js").BeliefAt} BeliefAt */
/** @typedef {import("./types.js").RunInfo} RunInfo */
/** @typedef {import("./types.js").Scenario} Scenario */
/** @typedef {import("./types.js").SensorSpec} SensorSpec */

/** The belief states' colours (RGBA): unknown grey, seen free a light veil, seen occupied red. */
export const BELIEF_RGBA = [[110, 110, 125, 170], [255, 255, 255, 40], [205, 30, 30, 220]];
/** The lidar the "on" box adds when the scenario has none (the scenario model's defaults). */
const DEFAULT_SENSOR = { kind: "lidar", range: 3, rays: 180, fov_deg: 360, rate_hz: 10, noise_std: 0, unknown: "free" };

/** @param {string} id */
const input = (id) => /** @type {HTMLInputElement} */ ($(id));
/** @param {string} id  a number input's value, null when empty (the server names the field then) */
const num = (id) => { const v = input(id).value.trim(); return v === "" ? null : Number(v); };

/**
 * The belief as an image, one pixel per cell, row 0 (y = 0) at the bottom.
 * @param {BeliefAt} b
 * @returns {HTMLCanvasElement | null}
 */
export function beliefImage(b) {
  if (!b.shape || !b.cells) return null;
  const [ny, nx] = b.shape, img = document.createElement("canvas");
  img.width = nx; img.height = ny;
  const g = /** @type {CanvasRenderingContext2D} */ (img.getContext("2d")), data = g.createImageData(nx, ny);
  let k = 0;
  for (let i = 0; i < b.cells.length; i += 2) {
    const rgba = BELIEF_RGBA[b.cells[i]] || BELIEF_RGBA[0];
    for (let n = 0; n < b.cells[i + 1]; n++, k++) {
      const r = Math.floor(k / nx), c = k % nx;
      data.data.set(rgba, 4 * ((ny - 1 - r) * nx + c));
    }
  }
  g.putImageData(data, 0, 0);
  return img;
}

/**
 * The sensor controls: filled from the scenario, Apply writes its `sensor` key.
 * @param {object} deps
 * @param {Session} deps.session
 * @param {(sc: Scenario) => Promise<boolean>} deps.replaceScenario  the edit history's whole-scenario edit
 */
export function createSensorControls({ session, replaceScenario }) {
  /** the scenario's sensor into the inputs */
  function show() {
    const sc = session.scenario;
    if (!sc) return;
    const s = sc.sensor || null, d = s || DEFAULT_SENSOR;
    input("sensor-on").checked = !!s;
    input("sensor-range").value = String(d.range);
    input("sensor-rays").value = String(d.rays);
    input("sensor-fov").value = String(d.fov_deg);
    input("sensor-noise").value = String(d.noise_std);
  }
  async function apply() {
    const sc = session.scenario;
    if (!sc) return;
    /** @type {Scenario} */
    const next = JSON.parse(JSON.stringify(sc));
    if (input("sensor-on").checked) {
      next.sensor = /** @type {SensorSpec} */ ({
        ...(sc.sensor || DEFAULT_SENSOR), range: num("sensor-range"), rays: num("sensor-rays"),
        fov_deg: num("sensor-fov"), noise_std: num("sensor-noise"),
      });
    } else delete next.sensor;
    if (await replaceScenario(next)) show();
  }
  $("sensor-apply").onclick = apply;
  return { show, apply };
}

/**
 * The belief of the comparison's first sensed run at the page's playback time.
 * @param {object} deps
 * @param {Session} deps.session
 * @param {Editor} deps.editor
 */
export function createSensingView({ session, editor }) {
  const box = $("sensing"), slider = input("belief-t"), readout = $("belief-readout");
  /** @type {RunInfo | null} */
  let focus = null;
  let follow = true, busy = false, again = false;
  /** @type {BeliefAt | null} */
  let last = null;

  function overlay() {
    if (!last || !input("belief-show").checked) { editor.setBelief(null); return; }
    editor.setBelief({
      image: beliefImage(last), movers: last.movers || [], rays: last.rays, arrows: last.field ? last.field.arrows : null,
    });
  }

  /** @param {BeliefAt} b */
  function describe(b) {
    const ms = b.resolve_ms, lastMs = ms.length ? ms[ms.length - 1] : null;
    const sorted = [...ms].sort((a, c) => a - c), median = sorted.length ? sorted[Math.floor(sorted.length / 2)] : null;
    const parts = [`t = ${b.t.toFixed(2)} s`];
    if (b.counts) parts.push(`seen ${b.discovered_cells} cells, unknown ${b.counts.unknown}`);
    parts.push(`re-plans ${b.replan_times.length}`);
    if (median !== null && lastMs !== null) parts.push(`re-solve median ${median.toFixed(1)} ms, last ${lastMs.toFixed(1)} ms`);
    readout.textContent = parts.join(" · ");
  }

  async function fetchBelief() {
    if (!focus) return;
    if (busy) { again = true; return; }
    busy = true;
    try {
      /** @type {BeliefAt} */
      const b = await api("GET", session.path(`/runs/${focus.id}/belief?t=${Number(slider.value)}`));
      last = b; describe(b); overlay();
    } catch (err) { showError(err.message); } finally {
      busy = false;
      if (again) { again = false; fetchBelief(); }
    }
  }

  // the 3D scene's timeline follows the slider (a session without a scene answers 409: ignored)
  let seeking = false, seekAgain = false;
  async function seekScene() {
    if (seeking) { seekAgain = true; return; }
    seeking = true;
    try { await api("POST", session.path("/scene/seek"), { t: Number(slider.value) }); } catch { /* no 3D scene */ }
    finally { seeking = false; if (seekAgain) { seekAgain = false; seekScene(); } }
  }

  slider.oninput = () => {
    follow = Number(slider.value) >= Number(slider.max) - 1e-9;
    fetchBelief();
    if (!follow) seekScene();
  };
  input("belief-show").onchange = overlay;

  return {
    /** @param {RunInfo[]} runs  the comparison's runs (a status update) */
    update(runs) {
      const f = runs.find((r) => r.sensing) || null;
      if (!f) { if (focus) { focus = null; last = null; box.hidden = true; editor.setBelief(null); } return; }
      const fresh = !focus || focus.id !== f.id;
      focus = f; box.hidden = false;
      if (fresh) follow = true;
      // the slider's last step must hold the run's end: a max off the 0.01 grid snaps the value below it
      slider.max = String(Math.max(0.01, Math.ceil(f.t * 100 - 1e-6) / 100));
      if (follow) slider.value = slider.max;
      if (follow || fresh) fetchBelief();
    },
    /** the last belief fetched (read by the debug handle) */
    get last() { return last; },
  };
}

/** @typedef {ReturnType<typeof createSensingView>} SensingView */
