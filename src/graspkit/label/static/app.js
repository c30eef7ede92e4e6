// graspkit label: the page. Plain JS, no build step, nothing from outside this server.
// Every label is posted when it is made; the answer (after the database commit) holds the next item.
"use strict";

const $ = (sel) => document.querySelector(sel);
const el = (tag, props = {}, ...kids) => {
  const e = document.createElement(tag);
  Object.assign(e, props);
  for (const k of kids) e.append(k);
  return e;
};
const COLOURS = ["#e53935", "#1e88e5", "#43a047", "#fb8c00", "#8e24aa", "#00acc1", "#6d4c41", "#c0ca33", "#546e7a"];

const state = { task: null, item: null, busy: false, seq: 0, preloaded: new Map(), edit: null };
window.graspkitLabel = state;  // for tests and the benchmark: what is shown, how fast

async function api(method, path, body) {
  const opts = { method, headers: {} };
  if (body !== undefined) {
    opts.headers["Content-Type"] = "application/json";
    opts.body = JSON.stringify(body);
  }
  const r = await fetch(path, opts);
  const data = await r.json().catch(() => ({ error: `HTTP ${r.status}` }));
  if (!r.ok) throw new Error(data.field ? `${data.field}: ${data.error}` : data.error);
  return data;
}

function status(text, kind = "") {
  const s = $("#status");
  s.textContent = text;
  s.className = kind;
}

function showProgress(p) {
  if (!p) return;
  $("#progress").textContent = `${p.labelled} labelled · ${p.open} open · ${p.skipped} skipped of ${p.total}`;
  $("#rate").textContent = `this session: ${p.session_labels}` +
    (p.labels_per_hour ? ` · ${Math.round(p.labels_per_hour)} labels/h` : "");
}

function preload(upcoming) {
  for (const u of upcoming || []) {
    for (const url of Object.values(u.pictures)) {
      if (state.preloaded.has(url)) continue;
      const img = new Image();
      img.src = url;
      state.preloaded.set(url, img);
    }
  }
  if (state.preloaded.size > 40) state.preloaded = new Map([...state.preloaded].slice(-20));
}

function loadImage(url) {
  const img = new Image();
  img.src = url;
  return img.decode().then(() => img);
}

// ---- one item on screen ---------------------------------------------------------------------

async function show(answer) {
  showProgress(answer.progress);
  const item = answer.item;
  state.item = item;
  if (!item) {
    $("#name").textContent = "";
    $("#pictures").replaceChildren(el("div", { id: "done", textContent: "All items are labelled (or skipped: they come back here until labelled). Undo with u." }));
    $("#guess").textContent = "";
    $("#controls").replaceChildren();
    markReady();
    return;
  }
  $("#name").textContent = `#${item.position + 1} ${item.info.name}` + (item.state !== "open" ? ` (${item.state})` : "");
  preload(item.upcoming);
  await KINDS[state.task.kind].show(item);
  markReady();
  if (!$("#history").hidden) history();
}

function markReady() {
  const n = state.seq;
  performance.mark(`ready-${n}`);
  if (performance.getEntriesByName(`key-${n}`).length) performance.measure("item-ready", `key-${n}`, `ready-${n}`);
  state.shown = (state.shown || 0) + 1;
  document.body.dataset.shown = String(state.shown);
  document.body.dataset.item = state.item ? String(state.item.id) : "none";
}

// One post at a time: marks the key press (for the page's timing), shows the answer's item.
async function post(path, body, said, failed) {
  if (state.busy) return;
  state.busy = true;
  state.seq += 1;
  performance.mark(`key-${state.seq}`);
  try {
    const answer = await api("POST", path, body);
    status(said(answer), "saved");
    await show(answer);
  } catch (e) {
    status(`${failed}: ${e.message}`, "error");
  } finally {
    state.busy = false;
  }
}

function send(body) {
  if (!state.item) return;
  post(`/api/items/${state.item.id}`, body, (a) => `saved (${body.action}) · event ${a.saved}`, "not saved");
}

function undo() {
  post("/api/undo", {}, (a) => a.undone === null ? "nothing to undo" : `undone: item ${a.undone} is back`, "undo failed");
}

async function history() {
  const pre = $("#history");
  if (!state.item) return;
  const h = await api("GET", `/api/items/${state.item.id}/history`);
  pre.textContent = h.events.map((e) => `${new Date(e.t * 1000).toLocaleTimeString()} ${e.annotator}: ${e.action}` +
    (e.value ? ` ${JSON.stringify(e.value).slice(0, 80)}` : "")).join("\n") || "no events yet";
}

function keyHelp(rows) {
  $("#keys").replaceChildren(...rows.map(([k, what]) => {
    const d = el("div");
    for (const key of k.split(" ")) d.append(el("kbd", { textContent: key }), " ");
    d.append(what);
    return d;
  }));
}

const COMMON_KEYS = [["u z", "undo my last label"], ["k", "skip (comes back later)"], ["h", "history of this item"]];

function commonKey(ev) {
  if (ev.key === "u" || ev.key === "z") { undo(); return true; }
  if (ev.key === "k") { send({ action: "skip" }); return true; }
  if (ev.key === "h") { const p = $("#history"); p.hidden = !p.hidden; if (!p.hidden) history(); return true; }
  return false;
}

// ---- pick pairs -----------------------------------------------------------------------------

const PAIR_KEYS = { s: "success", 1: "success", f: "failure", 2: "failure", n: "not_evaluable", 3: "not_evaluable" };

const pairs = {
  setup() {
    keyHelp([["s 1", "success"], ["f 2", "failure"], ["n 3", "not evaluable"], ["m", "type the mode (optional), Enter"],
             ...COMMON_KEYS]);
    const mode = el("input", { id: "mode", placeholder: "mode (optional, e.g. dropped)", maxLength: 80 });
    mode.addEventListener("keydown", (ev) => {
      if (ev.key === "Enter" || ev.key === "Escape") { ev.preventDefault(); mode.blur(); }
      ev.stopPropagation();
    });
    this.figs = ["before", "after", "difference"].map((n) => {
      const img = el("img", { alt: n });
      return [n, img, el("figure", { className: "pair" }, img, el("figcaption", { textContent: n === "difference" ?
        "after − before (red: farther, blue: nearer)" : `${n} (near bright)` }))];
    });
    $("#pictures").replaceChildren(...this.figs.map((f) => f[2]));
    $("#controls").replaceChildren(mode);
  },
  async show(item) {
    if (!this.figs[0][2].isConnected) this.setup();
    const imgs = await Promise.all(this.figs.map(([n]) => loadImage(item.pictures[n])));
    this.figs.forEach(([n, img], i) => { img.src = imgs[i].src; });
    await Promise.all(this.figs.map(([, img]) => img.decode()));
    const g = item.guess;
    $("#guess").textContent = g ? (g.p_failure === null ? `model: cannot judge (${g.reason})` :
      `model: ${g.outcome}, p(failure) = ${g.p_failure.toFixed(3)} (threshold ${g.threshold.toFixed(3)})`) : "";
    if (item.value) $("#guess").textContent += ` · labelled ${item.value.label}${item.value.mode ? " / " + item.value.mode : ""}`;
    $("#mode").value = item.value ? item.value.mode : "";
  },
  key(ev) {
    if (ev.key === "m") { ev.preventDefault(); $("#mode").focus(); return; }
    const label = PAIR_KEYS[ev.key];
    if (label) send({ action: "label", value: { label, mode: $("#mode").value.trim() } });
  },
};

// ---- shared canvas plumbing -----------------------------------------------------------------

function canvasPoint(canvas, ev) {
  const r = canvas.getBoundingClientRect();
  return [(ev.clientX - r.left) * canvas.width / r.width, (ev.clientY - r.top) * canvas.height / r.height];
}

async function canvasItem(kind, item, names) {
  const imgs = await Promise.all(names.map((n) => loadImage(item.pictures[n])));
  const canvas = kind.canvas;
  canvas.width = imgs[0].naturalWidth;
  canvas.height = imgs[0].naturalHeight;
  kind.image = imgs[0];
  return imgs;
}

// ---- grasp rectangles -----------------------------------------------------------------------
// A rectangle: centre (x, y), angle (rad, counter-clockwise on screen), opening (along the closing
// direction), jaw (along the jaws), positive. Corners as graspkit.geometry.Grasps.corners().

function corners(r) {
  const d = [Math.cos(r.angle), -Math.sin(r.angle)], n = [Math.sin(r.angle), Math.cos(r.angle)];
  const ho = [d[0] * r.opening / 2, d[1] * r.opening / 2], hj = [n[0] * r.jaw / 2, n[1] * r.jaw / 2];
  return [[r.x - ho[0] - hj[0], r.y - ho[1] - hj[1]], [r.x + ho[0] - hj[0], r.y + ho[1] - hj[1]],
          [r.x + ho[0] + hj[0], r.y + ho[1] + hj[1]], [r.x - ho[0] + hj[0], r.y - ho[1] + hj[1]]];
}

function fromAxis(p0, p1, jaw, positive) {
  const dx = p1[0] - p0[0], dy = p1[1] - p0[1];
  return { x: (p0[0] + p1[0]) / 2, y: (p0[1] + p1[1]) / 2, angle: Math.atan2(-dy, dx),
           opening: Math.max(Math.hypot(dx, dy), 1), jaw, positive };
}

function wrapAngle(a) {  // into (-pi/2, pi/2], as graspkit.geometry.wrap_angle: a grasp turned by pi is the same grasp
  while (a > Math.PI / 2) a -= Math.PI;
  while (a <= -Math.PI / 2) a += Math.PI;
  return a;
}

function inside(r, p) {  // p in the rectangle's own frame
  const dx = p[0] - r.x, dy = p[1] - r.y;
  const u = dx * Math.cos(r.angle) - dy * Math.sin(r.angle), v = dx * Math.sin(r.angle) + dy * Math.cos(r.angle);
  return Math.abs(u) <= r.opening / 2 && Math.abs(v) <= r.jaw / 2;
}

const rectangles = {
  setup() {
    keyHelp([["drag", "draw a rectangle: from one jaw to the other"], ["click", "select"],
             ["drag ●", "turn / open the selected one"], ["drag inside", "move it"],
             ["q e", "turn ∓5°"], ["a d", "opening −/+"], ["w s", "jaw +/−"], ["p", "positive / negative"],
             ["x Delete", "remove the selected"], ["Tab", "next rectangle"], ["Esc", "select none"], ["r", "back to the start"],
             ["g", "start from the model's proposals instead"],
             ["Enter", "save this image"], ...COMMON_KEYS]);
    this.canvas = el("canvas", { id: "canvas" });
    this.depth = el("img", { alt: "depth" });
    $("#pictures").replaceChildren(el("figure", {}, this.canvas, el("figcaption", { textContent: "RGB: green positive, red negative" })),
      el("figure", { className: "depth" }, this.depth, el("figcaption", { textContent: "depth (near bright)" })));
    $("#controls").replaceChildren();
    this.canvas.addEventListener("mousedown", (ev) => this.down(ev));
    window.addEventListener("mousemove", (ev) => this.move(ev));
    window.addEventListener("mouseup", (ev) => this.up(ev));
  },
  async show(item) {
    if (!this.canvas || !this.canvas.isConnected) this.setup();
    const [, depth] = await canvasItem(this, item, ["rgb", "depth"]);
    this.depth.src = depth.src;
    this.rects = JSON.parse(JSON.stringify((item.start && item.start.rects) || []));
    this.selected = this.rects.length ? 0 : -1;
    this.jaw = Math.max(6, Math.round(this.canvas.width / 20));
    this.drag = null;
    const g = item.guess;
    $("#guess").textContent = `start: ${item.start_from || "empty"}` + (g && g.rects ? ` · model: ${g.rects.length} proposals` +
      (g.rects.length ? `, best quality ${g.rects[0].quality}` : "") : "");
    this.draw();
  },
  handle(r) { const c = corners(r); return [(c[1][0] + c[2][0]) / 2, (c[1][1] + c[2][1]) / 2]; },
  down(ev) {
    if (ev.button !== 0) return;
    const p = canvasPoint(this.canvas, ev), tol = this.canvas.width / 60;
    const sel = this.rects[this.selected];
    if (sel) {
      const h = this.handle(sel);
      if (Math.hypot(p[0] - h[0], p[1] - h[1]) <= tol * 1.5) { this.drag = { kind: "turn" }; return; }
      if (inside(sel, p)) { this.drag = { kind: "move", from: p, x: sel.x, y: sel.y }; return; }
    }
    this.drag = { kind: "draw", from: p, to: p };
  },
  move(ev) {
    if (!this.drag) return;
    const p = canvasPoint(this.canvas, ev), r = this.rects[this.selected];
    if (this.drag.kind === "draw") this.drag.to = p;
    else if (this.drag.kind === "move") { r.x = this.drag.x + p[0] - this.drag.from[0]; r.y = this.drag.y + p[1] - this.drag.from[1]; }
    else if (this.drag.kind === "turn") {
      const dx = p[0] - r.x, dy = p[1] - r.y;
      r.angle = Math.atan2(-dy, dx);
      r.opening = Math.max(2 * Math.hypot(dx, dy), 1);
    }
    this.draw();
  },
  up(ev) {
    if (!this.drag) return;
    const d = this.drag;
    this.drag = null;
    if (d.kind === "draw") {
      const p = canvasPoint(this.canvas, ev);
      if (Math.hypot(p[0] - d.from[0], p[1] - d.from[1]) < 4) {  // a click: select what is under it
        const hit = this.rects.findIndex((r) => inside(r, p));
        this.selected = hit;
      } else {
        this.rects.push(fromAxis(d.from, p, this.jaw, true));
        this.selected = this.rects.length - 1;
      }
    }
    this.draw();
  },
  draw() {
    const ctx = this.canvas.getContext("2d"), lw = Math.max(1, this.canvas.width / 400);
    ctx.drawImage(this.image, 0, 0);
    const all = this.rects.map((r, i) => [r, i === this.selected]);
    if (this.drag && this.drag.kind === "draw") all.push([fromAxis(this.drag.from, this.drag.to, this.jaw, true), true]);
    for (const [r, sel] of all) {
      const c = corners(r);
      ctx.strokeStyle = r.positive ? "#00e676" : "#ff1744";
      ctx.lineWidth = lw * (sel ? 2 : 1);
      ctx.beginPath(); ctx.moveTo(...c[0]); ctx.lineTo(...c[1]); ctx.moveTo(...c[2]); ctx.lineTo(...c[3]); ctx.stroke();
      ctx.lineWidth = lw * (sel ? 5 : 3);  // the jaws
      ctx.beginPath(); ctx.moveTo(...c[1]); ctx.lineTo(...c[2]); ctx.moveTo(...c[3]); ctx.lineTo(...c[0]); ctx.stroke();
      if (sel) {
        const h = this.handle(r);
        ctx.fillStyle = "#ffeb3b";
        ctx.beginPath(); ctx.arc(h[0], h[1], lw * 4, 0, 2 * Math.PI); ctx.fill();
      }
    }
    $("#controls").textContent = `${this.rects.filter((r) => r.positive).length} positive, ` +
      `${this.rects.filter((r) => !r.positive).length} negative`;
  },
  key(ev) {
    const r = this.rects[this.selected], step = Math.PI / 36;
    const edits = { q: () => { r.angle += step; }, e: () => { r.angle -= step; }, a: () => { r.opening = Math.max(1, r.opening - 2); },
                    d: () => { r.opening += 2; }, w: () => { r.jaw += 2; }, s: () => { r.jaw = Math.max(1, r.jaw - 2); },
                    p: () => { r.positive = !r.positive; },
                    x: () => { this.rects.splice(this.selected, 1); this.selected = Math.min(this.selected, this.rects.length - 1); } };
    edits.Delete = edits.x;
    if (ev.key === "Enter") {
      send({ action: "label", value: { rects: this.rects.map(({ x, y, angle, opening, jaw, positive }) =>
        ({ x, y, angle: wrapAngle(angle), opening, jaw, positive })) } });
    } else if (ev.key === "g" && state.item.guess && state.item.guess.rects) {
      this.rects = state.item.guess.rects.map(({ x, y, angle, opening, jaw }) => ({ x, y, angle, opening, jaw, positive: true }));
      this.selected = this.rects.length ? 0 : -1;
    } else if (ev.key === "Escape") {
      this.selected = -1;
    } else if (ev.key === "Tab") {
      ev.preventDefault();
      if (this.rects.length) this.selected = (this.selected + 1) % this.rects.length;
    } else if (ev.key === "r") {
      this.show(state.item);
      return;
    } else if (edits[ev.key] && r) {
      edits[ev.key]();
      if (ev.key === "w" || ev.key === "s") this.jaw = r ? r.jaw : this.jaw;
    }
    this.draw();
  },
};

// ---- grasp points ---------------------------------------------------------------------------

const points = {
  setup() {
    const t = state.task;
    keyHelp([["1 … 9", "object type"], ["click", "place a point"], ["shift+click", "remove the nearest"],
             ...(t.centre_classes.length ? [["c", "grasp points / centres of gravity"]] : []),
             ["r", "back to the start"], ["g", "start from the model's points instead"], ["Enter", "save this image"],
             ...COMMON_KEYS]);
    this.canvas = el("canvas", { id: "canvas" });
    $("#pictures").replaceChildren(el("figure", {}, this.canvas));
    this.layer = "points";
    this.type = 0;
    this.canvas.addEventListener("mousedown", (ev) => this.click(ev));
    this.canvas.addEventListener("contextmenu", (ev) => ev.preventDefault());
  },
  classes() { return this.layer === "centres" ? state.task.centre_classes : state.task.classes; },
  legend() {
    const names = this.classes();
    $("#legend").replaceChildren(el("div", { textContent: this.layer === "centres" ? "centres of gravity:" : "grasp points:" }),
      ...names.map((n, i) => {
        const chip = el("span", { className: "chip" });
        chip.style.background = COLOURS[i % COLOURS.length];
        return el("div", { className: i === this.type ? "current" : "" }, chip, `${i + 1} ${n}`);
      }));
  },
  async show(item) {
    if (!this.canvas || !this.canvas.isConnected) this.setup();
    await canvasItem(this, item, ["image"]);
    const s = item.start || {};
    this.pts = { points: JSON.parse(JSON.stringify(s.points || [])), centres: JSON.parse(JSON.stringify(s.centres || [])) };
    const g = item.guess;
    $("#guess").textContent = `start: ${item.start_from || "empty"}` + (g && g.points ? ` · model: ${g.points.length} points` : "");
    this.legend();
    this.draw();
  },
  click(ev) {
    const p = canvasPoint(this.canvas, ev), list = this.pts[this.layer];
    if (ev.shiftKey || ev.button === 2) {
      let best = -1, dist = this.canvas.width / 25;
      list.forEach((q, i) => { const d = Math.hypot(q.x - p[0], q.y - p[1]); if (d < dist) { dist = d; best = i; } });
      if (best >= 0) list.splice(best, 1);
    } else if (ev.button === 0) {
      list.push({ x: p[0] - 0.5, y: p[1] - 0.5, type: this.classes()[this.type] });  // pixel centres at integers
    }
    this.draw();
  },
  draw() {
    const ctx = this.canvas.getContext("2d"), r = Math.max(3, this.canvas.width / 70);
    ctx.drawImage(this.image, 0, 0);
    for (const layer of ["points", "centres"]) {
      const names = layer === "centres" ? state.task.centre_classes : state.task.classes;
      for (const q of this.pts[layer]) {
        ctx.strokeStyle = ctx.fillStyle = COLOURS[names.indexOf(q.type) % COLOURS.length];
        ctx.lineWidth = 2;
        ctx.beginPath();
        if (layer === "points") { ctx.arc(q.x + 0.5, q.y + 0.5, r, 0, 2 * Math.PI); ctx.stroke(); }
        else { ctx.moveTo(q.x + 0.5 - r, q.y + 0.5); ctx.lineTo(q.x + 0.5 + r, q.y + 0.5); ctx.moveTo(q.x + 0.5, q.y + 0.5 - r); ctx.lineTo(q.x + 0.5, q.y + 0.5 + r); ctx.stroke(); }
      }
    }
    $("#controls").textContent = `${this.pts.points.length} grasp points` +
      (state.task.centre_classes.length ? `, ${this.pts.centres.length} centres` : "") + ` · placing: ${this.layer}`;
  },
  key(ev) {
    const n = Number(ev.key);
    if (n >= 1 && n <= this.classes().length) { this.type = n - 1; this.legend(); return; }
    if (ev.key === "c" && state.task.centre_classes.length) {
      this.layer = this.layer === "points" ? "centres" : "points";
      this.type = Math.min(this.type, this.classes().length - 1);
      this.legend(); this.draw(); return;
    }
    if (ev.key === "r") { this.show(state.item); return; }
    if (ev.key === "g" && state.item.guess && state.item.guess.points) {
      this.pts.points = state.item.guess.points.map(({ x, y, type }) => ({ x, y, type }));
      this.draw();
      return;
    }
    if (ev.key === "Enter") {
      const clip = (q) => {
        const out = { x: Math.min(Math.max(q.x, -0.5), this.canvas.width - 0.5), y: Math.min(Math.max(q.y, -0.5), this.canvas.height - 0.5), type: q.type };
        if (q.radius !== undefined && q.radius !== null) out.radius = q.radius;
        return out;
      };
      const value = { points: this.pts.points.map(clip) };
      if (state.task.centre_classes.length) value.centres = this.pts.centres.map(clip);
      send({ action: "label", value });
    }
  },
};

const KINDS = { pairs, rectangles, points };

document.addEventListener("keydown", (ev) => {
  if (!state.task || ev.ctrlKey || ev.metaKey || ev.altKey) return;
  if (ev.target instanceof HTMLInputElement) return;
  if (commonKey(ev)) { ev.preventDefault(); return; }
  KINDS[state.task.kind].key(ev);
});

(async function boot() {
  try {
    state.task = await api("GET", "/api/task");
    $("#task").textContent = `${state.task.kind}${state.task.source ? " (" + state.task.source + ")" : ""} · ` +
      `${state.task.data} · ${state.task.annotator} · order: ${state.task.order}` + (state.task.model ? ` · model ${state.task.model}` : "");
    KINDS[state.task.kind].setup();
    await show(await api("GET", "/api/next"));
    status("ready");
  } catch (e) {
    status(`cannot start: ${e.message}`, "error");
  }
})();
