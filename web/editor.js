// 2D obstacle editor on a <canvas>: world coordinates in metres, y up (origin lower-left).
// Draws the field preview (potential heat map + unit arrows), obstacles, start/goal and the
// runs' trajectories; edits emit onChange(candidateScenario, {final}) -- the app sends them to
// the server, which validates them (the editor never decides what is valid).

const HANDLE_PX = 6;

export function clone(x) { return JSON.parse(JSON.stringify(x)); }

// viridis-like colormap, t in [0, 1] -> [r, g, b]
const STOPS = [[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]];
export function colormap(t) {
  t = Math.min(1, Math.max(0, t)) * (STOPS.length - 1);
  const i = Math.min(STOPS.length - 2, Math.floor(t)), f = t - i;
  return STOPS[i].map((a, k) => Math.round(a + f * (STOPS[i + 1][k] - a)));
}

function pointInPolygon(x, y, pts) {
  let inside = false;
  for (let i = 0, j = pts.length - 1; i < pts.length; j = i++) {
    const [xi, yi] = pts[i], [xj, yj] = pts[j];
    if ((yi > y) !== (yj > y) && x < ((xj - xi) * (y - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}

export class Editor {
  constructor(canvas, { onChange, onSelect }) {
    this.canvas = canvas;
    this.ctx = canvas.getContext("2d");
    this.onChange = onChange;
    this.onSelect = onSelect || (() => {});
    this.scenario = null;   // what is drawn (may be a candidate the server has not accepted yet)
    this.field = null;      // compact field preview from the server
    this.runs = [];         // [{color, points: [[x, y], ...]}]
    this.tool = "select";
    this.snap = true;
    this.showField = true;
    this.readOnly = false;
    this.selected = -1;
    this.drag = null;
    this.draft = null;      // polygon vertices being drawn
    this.fieldImage = null;
    canvas.addEventListener("pointerdown", (e) => this.down(e));
    canvas.addEventListener("pointermove", (e) => this.move(e));
    canvas.addEventListener("pointerup", (e) => this.up(e));
    canvas.addEventListener("dblclick", (e) => this.closePolygon(e));
    canvas.addEventListener("keydown", (e) => this.key(e));
    new ResizeObserver(() => this.resize()).observe(canvas);
  }

  // -- coordinates ---------------------------------------------------------------------
  resize() {
    const r = this.canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(50, Math.round(r.width * dpr)), h = Math.max(50, Math.round(r.height * dpr));
    if (this.canvas.width !== w || this.canvas.height !== h) { this.canvas.width = w; this.canvas.height = h; }
    this.draw();
  }
  get world() { return this.scenario.world; }
  view() {
    const W = this.canvas.width, H = this.canvas.height, m = 10;
    const s = Math.min((W - 2 * m) / this.world.width, (H - 2 * m) / this.world.height);
    return { s, ox: (W - s * this.world.width) / 2, oy: (H + s * this.world.height) / 2 };
  }
  toPx([x, y]) { const v = this.view(); return [v.ox + x * v.s, v.oy - y * v.s]; }
  toWorld(e) {
    const r = this.canvas.getBoundingClientRect(), v = this.view();
    const px = ((e.clientX - r.left) * this.canvas.width) / r.width;
    const py = ((e.clientY - r.top) * this.canvas.height) / r.height;
    return [(px - v.ox) / v.s, (v.oy - py) / v.s];
  }
  snapStep() { return Math.max(this.world.resolution, 0.05); }
  snapped([x, y]) {
    if (!this.snap) return [+x.toFixed(4), +y.toFixed(4)];
    const h = this.snapStep();
    return [+(Math.round(x / h) * h).toFixed(4), +(Math.round(y / h) * h).toFixed(4)];
  }
  clampIn([x, y]) {
    const e = 1e-3;
    return [Math.min(this.world.width - e, Math.max(e, x)), Math.min(this.world.height - e, Math.max(e, y))];
  }

  // -- state from the app --------------------------------------------------------------
  setScenario(sc) {
    this.scenario = clone(sc);
    if (this.selected >= sc.obstacles.length) this.selected = -1;
    this.draw();
  }
  setField(preview) {
    this.field = preview;
    this.fieldImage = null;
    if (preview && preview.potential) {
      const my = preview.potential.length, mx = preview.potential[0].length;
      const img = document.createElement("canvas");
      img.width = mx; img.height = my;
      const g = img.getContext("2d"), data = g.createImageData(mx, my);
      for (let r = 0; r < my; r++) for (let c = 0; c < mx; c++) {
        const v = preview.potential[r][c], k = 4 * ((my - 1 - r) * mx + c);   // row 0 is y = 0 (bottom)
        const [R, G, B] = v === null ? [150, 150, 150] : colormap(v);
        data.data.set([R, G, B, 255], k);
      }
      g.putImageData(data, 0, 0);
      this.fieldImage = img;
    }
    this.draw();
  }
  setRuns(runs) { this.runs = runs; this.draw(); }
  setClassic(planners) { this.classic = planners || []; this.draw(); }

  // -- hit testing ---------------------------------------------------------------------
  hitObstacle([x, y]) {
    const obs = this.scenario.obstacles;
    for (let i = obs.length - 1; i >= 0; i--) {
      const o = obs[i];
      if (o.kind === "rect" && x >= o.x && x <= o.x + o.w && y >= o.y && y <= o.y + o.h) return i;
      if (o.kind === "circle" && Math.hypot(x - o.x, y - o.y) <= o.r) return i;
      if (o.kind === "polygon" && pointInPolygon(x, y, o.points)) return i;
    }
    return -1;
  }
  handles(i) {   // resize handles of obstacle i: [{id, p: [x, y]}]
    const o = this.scenario.obstacles[i];
    if (!o) return [];
    if (o.kind === "rect") return [
      { id: "ll", p: [o.x, o.y] }, { id: "lr", p: [o.x + o.w, o.y] },
      { id: "ur", p: [o.x + o.w, o.y + o.h] }, { id: "ul", p: [o.x, o.y + o.h] }];
    if (o.kind === "circle") return [{ id: "r", p: [o.x + o.r, o.y] }];
    return o.points.map((p, k) => ({ id: k, p }));
  }
  near(a, b) { const [ax, ay] = this.toPx(a), [bx, by] = this.toPx(b); return Math.hypot(ax - bx, ay - by) <= 2 * HANDLE_PX; }

  // -- pointer -------------------------------------------------------------------------
  down(e) {
    if (!this.scenario || this.readOnly) return;
    this.canvas.focus();
    this.canvas.setPointerCapture(e.pointerId);
    const raw = this.toWorld(e), p = this.clampIn(this.snapped(raw));
    const sc = this.scenario;
    if (this.tool === "start" || this.tool === "goal") {
      sc[this.tool] = p; this.emit(true); return;
    }
    if (this.tool === "rect" || this.tool === "circle") {
      this.drag = { kind: "create", from: p, index: sc.obstacles.length };
      sc.obstacles.push(this.tool === "rect" ? { kind: "rect", x: p[0], y: p[1], w: 1e-3, h: 1e-3 }
                                             : { kind: "circle", x: p[0], y: p[1], r: 1e-3 });
      this.draw(); return;
    }
    if (this.tool === "polygon") {
      this.draft = this.draft || [];
      if (this.draft.length >= 3 && this.near(p, this.draft[0])) { this.closePolygon(); return; }
      this.draft.push(p); this.draw(); return;
    }
    // select: markers first, then handles of the selection, then obstacles
    for (const m of ["start", "goal"]) if (this.near(raw, sc[m])) { this.drag = { kind: "marker", which: m }; return; }
    for (const h of this.handles(this.selected)) if (this.near(raw, h.p)) {
      this.drag = { kind: "handle", id: h.id, orig: clone(sc.obstacles[this.selected]) }; return;
    }
    const i = this.hitObstacle(raw);
    this.select(i);
    if (i >= 0) this.drag = { kind: "move", from: p, orig: clone(sc.obstacles[i]) };
    this.draw();
  }
  move(e, send = true) {
    if (!this.drag || !this.scenario) return;
    const p = this.clampIn(this.snapped(this.toWorld(e)));
    const sc = this.scenario, d = this.drag;
    if (d.kind === "marker") sc[d.which] = p;
    else if (d.kind === "create") {
      const o = sc.obstacles[d.index], [x0, y0] = d.from;
      if (o.kind === "rect") Object.assign(o, { x: Math.min(x0, p[0]), y: Math.min(y0, p[1]),
        w: Math.max(1e-3, +Math.abs(p[0] - x0).toFixed(4)), h: Math.max(1e-3, +Math.abs(p[1] - y0).toFixed(4)) });
      else o.r = Math.max(1e-3, +Math.hypot(p[0] - x0, p[1] - y0).toFixed(4));
      this.draw(); return;   // a shape is sent when the drag ends
    } else if (d.kind === "move") {
      const dx = p[0] - d.from[0], dy = p[1] - d.from[1], o = d.orig;
      sc.obstacles[this.selected] = o.kind === "polygon"
        ? { ...o, points: o.points.map(([x, y]) => [+(x + dx).toFixed(4), +(y + dy).toFixed(4)]) }
        : { ...o, x: +(o.x + dx).toFixed(4), y: +(o.y + dy).toFixed(4) };
    } else if (d.kind === "handle") {
      const o = clone(d.orig);
      if (o.kind === "rect") {
        let x0 = o.x, y0 = o.y, x1 = o.x + o.w, y1 = o.y + o.h;
        if (d.id[1] === "l") x0 = p[0]; else x1 = p[0];   // id: [lower|upper][left|right]
        if (d.id[0] === "l") y0 = p[1]; else y1 = p[1];
        Object.assign(o, { x: Math.min(x0, x1), y: Math.min(y0, y1),
          w: Math.max(1e-3, +Math.abs(x1 - x0).toFixed(4)), h: Math.max(1e-3, +Math.abs(y1 - y0).toFixed(4)) });
      } else if (o.kind === "circle") o.r = Math.max(1e-3, +Math.hypot(p[0] - o.x, p[1] - o.y).toFixed(4));
      else o.points[d.id] = p;
      sc.obstacles[this.selected] = o;
    }
    if (send) this.emit(false); else this.draw();
  }
  up(e) {
    this.move(e, false);   // the release point counts (moves may be coalesced away before it)
    const d = this.drag;
    this.drag = null;
    if (!d) return;
    if (d.kind === "create") {
      const o = this.scenario.obstacles[d.index];
      const tiny = o.kind === "rect" ? (o.w < this.snapStep() || o.h < this.snapStep()) : o.r < this.snapStep();
      if (tiny) { this.scenario.obstacles.pop(); this.draw(); return; }
      this.select(d.index);
    }
    this.emit(true);
  }
  closePolygon() {
    if (this.tool !== "polygon" || !this.draft) return;
    const pts = this.draft; this.draft = null;
    if (pts.length < 3) { this.draw(); return; }
    this.scenario.obstacles.push({ kind: "polygon", points: pts });
    this.select(this.scenario.obstacles.length - 1);
    this.emit(true);
  }
  key(e) {
    if (e.key === "Escape") { this.draft = null; this.drag = null; this.draw(); }
    else if (e.key === "Enter") this.closePolygon();
    else if ((e.key === "Delete" || e.key === "Backspace") && this.selected >= 0) { e.preventDefault(); this.deleteSelected(); }
  }
  deleteSelected() {
    if (this.selected < 0 || this.readOnly) return;
    this.scenario.obstacles.splice(this.selected, 1);
    this.select(-1);
    this.emit(true);
  }
  select(i) { this.selected = i; this.onSelect(i); }
  setTool(t) { this.tool = t; this.draft = null; this.draw(); }
  emit(final) { this.draw(); this.onChange(clone(this.scenario), { final }); }

  // -- drawing -------------------------------------------------------------------------
  draw() {
    const g = this.ctx, W = this.canvas.width, H = this.canvas.height;
    g.clearRect(0, 0, W, H);
    if (!this.scenario) return;
    const v = this.view(), w = this.world;
    const [x0, y0] = this.toPx([0, w.height]);
    if (this.showField && this.fieldImage && this.field && Math.abs(this.field.width - w.width) < 1e-6) {
      g.imageSmoothingEnabled = false;
      g.drawImage(this.fieldImage, x0, y0, w.width * v.s, w.height * v.s);
      g.strokeStyle = "rgba(255,255,255,0.85)"; g.lineWidth = 1.2;
      const L = 0.35 * (Math.max(w.width, w.height) / Math.sqrt(Math.max(1, this.field.arrows.length))) * v.s;
      g.beginPath();
      for (const [x, y, ux, uy] of this.field.arrows) {
        const [px, py] = this.toPx([x, y]), qx = px + L * ux, qy = py - L * uy;
        g.moveTo(px - L * ux * 0.5, py + L * uy * 0.5); g.lineTo(qx, qy);
        g.lineTo(qx - 0.35 * L * (ux - 0.5 * uy), qy + 0.35 * L * (uy + 0.5 * ux));
        g.moveTo(qx, qy); g.lineTo(qx - 0.35 * L * (ux + 0.5 * uy), qy + 0.35 * L * (uy - 0.5 * ux));
      }
      g.stroke();
    } else { g.fillStyle = "#fff"; g.fillRect(x0, y0, w.width * v.s, w.height * v.s); }
    g.strokeStyle = "#222"; g.lineWidth = 2; g.strokeRect(x0, y0, w.width * v.s, w.height * v.s);
    // obstacles
    this.scenario.obstacles.forEach((o, i) => {
      g.beginPath();
      if (o.kind === "rect") { const [px, py] = this.toPx([o.x, o.y + o.h]); g.rect(px, py, o.w * v.s, o.h * v.s); }
      else if (o.kind === "circle") { const [px, py] = this.toPx([o.x, o.y]); g.arc(px, py, o.r * v.s, 0, 2 * Math.PI); }
      else { o.points.forEach((p, k) => { const [px, py] = this.toPx(p); k ? g.lineTo(px, py) : g.moveTo(px, py); }); g.closePath(); }
      g.fillStyle = i === this.selected ? "rgba(214,90,0,0.85)" : "rgba(60,60,70,0.85)";
      g.fill(); g.strokeStyle = "#111"; g.lineWidth = 1; g.stroke();
    });
    for (const h of this.handles(this.selected)) {
      const [px, py] = this.toPx(h.p);
      g.fillStyle = "#fff"; g.strokeStyle = "#d55e00"; g.lineWidth = 2;
      g.fillRect(px - HANDLE_PX / 2, py - HANDLE_PX / 2, HANDLE_PX, HANDLE_PX); g.strokeRect(px - HANDLE_PX / 2, py - HANDLE_PX / 2, HANDLE_PX, HANDLE_PX);
    }
    if (this.draft) {
      g.beginPath(); g.strokeStyle = "#d55e00"; g.lineWidth = 2;
      this.draft.forEach((p, k) => { const [px, py] = this.toPx(p); k ? g.lineTo(px, py) : g.moveTo(px, py); });
      g.stroke();
      for (const p of this.draft) { const [px, py] = this.toPx(p); g.fillStyle = "#d55e00"; g.fillRect(px - 3, py - 3, 6, 6); }
    }
    // classic planners' paths (dashed, in their own colours)
    for (const c of this.classic || []) {
      if (!c.path || c.path.length < 2) continue;
      g.beginPath(); g.strokeStyle = c.color; g.lineWidth = 2; g.setLineDash([6, 4]);
      c.path.forEach((p, k) => { const [px, py] = this.toPx(p); k ? g.lineTo(px, py) : g.moveTo(px, py); });
      g.stroke(); g.setLineDash([]);
    }
    // trajectories
    for (const r of this.runs) {
      if (!r.points || r.points.length < 2) continue;
      g.beginPath(); g.strokeStyle = r.color; g.lineWidth = 2.5;
      r.points.forEach((p, k) => { const [px, py] = this.toPx(p); k ? g.lineTo(px, py) : g.moveTo(px, py); });
      g.stroke();
      const [ex, ey] = this.toPx(r.points[r.points.length - 1]);
      g.beginPath(); g.arc(ex, ey, 5, 0, 2 * Math.PI); g.fillStyle = r.color; g.fill();
    }
    // start and goal
    for (const [m, color] of [["start", "#009E73"], ["goal", "#CC79A7"]]) {
      const [px, py] = this.toPx(this.scenario[m]);
      g.beginPath(); g.arc(px, py, 7, 0, 2 * Math.PI); g.fillStyle = color; g.fill();
      g.lineWidth = 2; g.strokeStyle = "#fff"; g.stroke();
      g.fillStyle = "#000"; g.font = `${12 * (window.devicePixelRatio || 1)}px sans-serif`; g.fillText(m, px + 9, py - 6);
    }
  }
}
