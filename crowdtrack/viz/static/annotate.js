// crowdtrack annotate: click heads on a few frames, then Save (to the local server, or as a gt.txt download).
// Image coordinates are px with (0, 0) at the image's top-left corner, as in gt.txt.
"use strict";
(function () {
  const data = JSON.parse(document.getElementById("annotate-data").textContent);
  const W = data.width, H = data.height, N = data.frames.length;
  const MARK_PX = 5;       // marker radius on screen
  const HIT_PX = 7;        // a click this close to a point (on screen) removes it
  const DRAG_PX = 4;       // a press that moves further is a pan, not a click
  const MAX_SCALE = 32;    // screen px per image px
  const BOX = 20;          // gt.txt's box side around each point, px
  const SVG = "http://www.w3.org/2000/svg";

  const $ = (id) => document.getElementById(id);
  const viewport = $("viewport"), stage = $("stage"), image = $("image"), marks = $("marks");
  const state = {
    frame: 0, scale: 1, tx: 0, ty: 0, shown: true, version: 0, savedVersion: 0, lastSave: null,
    points: data.frames.map((f) => f.points.map((p) => ({ x: p[0], y: p[1], mine: false }))),
    history: data.frames.map(() => []),
  };
  const initial = data.frames.map((f) => f.points.length);

  image.width = W;
  image.height = H;
  marks.setAttribute("width", W);
  marks.setAttribute("height", H);
  marks.setAttribute("viewBox", `0 0 ${W} ${H}`);

  // ---- view: fit, zoom about a screen point, pan ----------------------------------------------------------------
  function minScale() {
    return Math.min(fitScale(), 1) / 4;
  }
  function fitScale() {
    const r = viewport.getBoundingClientRect();
    return Math.min(r.width / W, r.height / H);
  }
  function applyView() {
    stage.style.transform = `translate(${state.tx}px, ${state.ty}px) scale(${state.scale})`;
    stage.classList.toggle("pixels", state.scale >= 3);
    const r = (MARK_PX / state.scale).toString();
    for (const c of marks.children) c.setAttribute("r", r);
    $("zoom").textContent = `${Math.round(state.scale * 100)}%`;
  }
  function fit() {
    const r = viewport.getBoundingClientRect();
    state.scale = fitScale();
    state.tx = (r.width - W * state.scale) / 2;
    state.ty = (r.height - H * state.scale) / 2;
    applyView();
  }
  function zoomAt(factor, sx, sy) {
    const next = Math.max(minScale(), Math.min(MAX_SCALE, state.scale * factor));
    state.tx = sx - (sx - state.tx) * (next / state.scale);
    state.ty = sy - (sy - state.ty) * (next / state.scale);
    state.scale = next;
    applyView();
  }
  function zoomCentre(factor) {
    const r = viewport.getBoundingClientRect();
    zoomAt(factor, r.width / 2, r.height / 2);
  }
  function oneToOne() {
    zoomCentre(1 / state.scale);
  }
  function toImage(clientX, clientY) {
    const r = viewport.getBoundingClientRect();
    return { x: (clientX - r.left - state.tx) / state.scale, y: (clientY - r.top - state.ty) / state.scale };
  }

  // ---- points ---------------------------------------------------------------------------------------------------
  function draw() {
    const r = (MARK_PX / state.scale).toString();
    const circles = state.points[state.frame].map((p) => {
      const c = document.createElementNS(SVG, "circle");
      c.setAttribute("class", p.mine ? "ct-head mine" : "ct-head");
      c.setAttribute("cx", p.x);
      c.setAttribute("cy", p.y);
      c.setAttribute("r", r);
      return c;
    });
    marks.replaceChildren(...circles);
    marks.classList.toggle("hidden", !state.shown);
    const pts = state.points[state.frame];
    const mine = pts.filter((p) => p.mine).length;
    const removed = initial[state.frame] - (pts.length - mine);
    $("count").textContent = `${pts.length} heads (${mine} added, ${removed} removed)`;
    const dirty = state.version !== state.savedVersion;
    $("save").classList.toggle("dirty", dirty);
    $("save").textContent = dirty ? "Save*" : "Save";
    $("undo").disabled = state.history[state.frame].length === 0;
  }
  function nearest(pts, x, y) {
    let best = -1, bestD = Infinity;
    for (let i = 0; i < pts.length; i++) {
      const d = Math.hypot(pts[i].x - x, pts[i].y - y);
      if (d < bestD) { best = i; bestD = d; }
    }
    return { index: best, distance: bestD };
  }
  function clickAt(clientX, clientY) {
    const { x, y } = toImage(clientX, clientY);
    const pts = state.points[state.frame];
    const hit = nearest(pts, x, y);
    if (hit.index >= 0 && hit.distance * state.scale <= HIT_PX) {
      const [point] = pts.splice(hit.index, 1);
      state.history[state.frame].push({ op: "remove", point, index: hit.index });
    } else if (x >= 0 && x <= W && y >= 0 && y <= H) {
      const point = { x, y, mine: true };
      pts.push(point);
      state.history[state.frame].push({ op: "add", point });
    } else {
      return;  // outside the image: nothing to do
    }
    state.version++;
    draw();
  }
  function undo() {
    const step = state.history[state.frame].pop();
    if (!step) return;
    const pts = state.points[state.frame];
    if (step.op === "add") pts.splice(pts.indexOf(step.point), 1);
    else pts.splice(step.index, 0, step.point);
    state.version++;
    draw();
  }

  // ---- frames ---------------------------------------------------------------------------------------------------
  const preloaded = new Map();
  function preload(k) {
    if (k >= 0 && k < N && !preloaded.has(k)) {
      const img = new Image();
      img.src = data.frames[k].image;
      preloaded.set(k, img);
    }
  }
  function setFrame(k) {
    state.frame = Math.max(0, Math.min(N - 1, k));
    image.src = data.frames[state.frame].image;
    $("position").textContent = `frame ${state.frame + 1} / ${N} (source frame ${data.frames[state.frame].source_frame})`;
    $("prev").disabled = state.frame === 0;
    $("next").disabled = state.frame === N - 1;
    draw();
    preload(state.frame + 1);
    preload(state.frame - 1);
  }

  // ---- saving ---------------------------------------------------------------------------------------------------
  function payload() {
    return { frames: state.points.map((pts) => pts.map((p) => [p.x, p.y])) };
  }
  function gtText() {
    const rows = [];
    state.points.forEach((pts, k) => pts.forEach((p, i) => {
      rows.push(`${k + 1},${i + 1},${p.x - BOX / 2},${p.y - BOX / 2},${BOX},${BOX},1,-1,-1,-1\n`);
    }));
    return rows.join("");
  }
  function say(text, error) {
    $("status").textContent = text;
    $("status").classList.toggle("error", !!error);
  }
  async function save() {
    const version = state.version;
    const total = state.points.reduce((n, pts) => n + pts.length, 0);
    if (data.mode !== "server") {
      const link = document.createElement("a");
      link.href = URL.createObjectURL(new Blob([gtText()], { type: "text/plain" }));
      link.download = "gt.txt";
      document.body.appendChild(link);
      link.click();
      link.remove();
      state.savedVersion = version;
      state.lastSave = { points: total, frames: N };
      say(`downloaded gt.txt (${total} heads): move it to ${data.folder}/gt/gt.txt`);
      draw();
      return state.lastSave;
    }
    say("saving\u2026");
    let answer;
    try {
      const response = await fetch("save", {
        method: "POST", body: JSON.stringify(payload()),
        headers: { "Content-Type": "application/json", "X-Crowdtrack-Token": data.token },
      });
      answer = await response.json();
      if (!response.ok) throw new Error(answer.error || response.statusText);
    } catch (err) {
      say(`not saved: ${err.message}`, true);
      state.lastSave = { error: err.message };
      return state.lastSave;
    }
    state.savedVersion = version;
    state.lastSave = answer;
    say(`saved ${answer.points} heads in ${answer.frames} frames to ${answer.folder}`);
    draw();
    return answer;
  }

  // ---- input ----------------------------------------------------------------------------------------------------
  let press = null;
  viewport.addEventListener("pointerdown", (e) => {
    if (e.button !== 0 && e.button !== 1) return;
    e.preventDefault();
    press = { id: e.pointerId, button: e.button, x: e.clientX, y: e.clientY, tx: state.tx, ty: state.ty,
              panning: e.button === 1 };
    viewport.setPointerCapture(e.pointerId);
  });
  viewport.addEventListener("pointermove", (e) => {
    if (!press || e.pointerId !== press.id) return;
    const dx = e.clientX - press.x, dy = e.clientY - press.y;
    if (!press.panning && Math.hypot(dx, dy) > DRAG_PX) press.panning = true;
    if (press.panning) {
      viewport.classList.add("panning");
      state.tx = press.tx + dx;
      state.ty = press.ty + dy;
      applyView();
    }
  });
  function release(e, cancelled) {
    if (!press || e.pointerId !== press.id) return;
    const click = !press.panning && press.button === 0 && !cancelled;
    press = null;
    viewport.classList.remove("panning");
    if (click) clickAt(e.clientX, e.clientY);
  }
  viewport.addEventListener("pointerup", (e) => release(e, false));
  viewport.addEventListener("pointercancel", (e) => release(e, true));
  viewport.addEventListener("wheel", (e) => {
    e.preventDefault();
    const r = viewport.getBoundingClientRect();
    zoomAt(Math.pow(1.0015, -e.deltaY), e.clientX - r.left, e.clientY - r.top);
  }, { passive: false });

  const KEYS = {
    ArrowRight: () => setFrame(state.frame + 1), n: () => setFrame(state.frame + 1),
    PageDown: () => setFrame(state.frame + 1),
    ArrowLeft: () => setFrame(state.frame - 1), p: () => setFrame(state.frame - 1),
    PageUp: () => setFrame(state.frame - 1),
    Home: () => setFrame(0), End: () => setFrame(N - 1),
    "+": () => zoomCentre(1.25), "=": () => zoomCentre(1.25), "-": () => zoomCentre(0.8),
    0: fit, 1: oneToOne, u: undo, h: toggle, "?": help,
  };
  document.addEventListener("keydown", (e) => {
    const key = e.key.length === 1 ? e.key.toLowerCase() : e.key;
    if ((e.ctrlKey || e.metaKey) && key === "s") { e.preventDefault(); save(); return; }
    if ((e.ctrlKey || e.metaKey) && key === "z") { e.preventDefault(); undo(); return; }
    if (e.ctrlKey || e.metaKey || e.altKey || !(key in KEYS)) return;
    e.preventDefault();
    KEYS[key]();
  });
  function toggle() {
    state.shown = !state.shown;
    $("toggle").textContent = state.shown ? "hide points" : "show points";
    draw();
  }
  function help() {
    $("help").hidden = !$("help").hidden;
  }
  $("prev").addEventListener("click", () => setFrame(state.frame - 1));
  $("next").addEventListener("click", () => setFrame(state.frame + 1));
  $("zoom-in").addEventListener("click", () => zoomCentre(1.25));
  $("zoom-out").addEventListener("click", () => zoomCentre(0.8));
  $("zoom-fit").addEventListener("click", fit);
  $("zoom-one").addEventListener("click", oneToOne);
  $("undo").addEventListener("click", undo);
  $("toggle").addEventListener("click", toggle);
  $("save").addEventListener("click", save);
  $("help-button").addEventListener("click", help);
  window.addEventListener("beforeunload", (e) => {
    if (state.version !== state.savedVersion) { e.preventDefault(); e.returnValue = ""; }
  });
  $("help-save").textContent = data.mode === "server"
    ? `Save writes every frame to ${data.folder}/ (img1/, gt/gt.txt, seqinfo.ini, frames.json); saving again ` +
      "replaces them."
    : `Opened from disk, the page cannot write files: Save downloads gt.txt; move it to ${data.folder}/gt/gt.txt.`;

  // ---- start ----------------------------------------------------------------------------------------------------
  window.__annotate = {
    get frame() { return state.frame + 1; },
    setFrame: (k) => setFrame(k - 1),
    points: (k) => state.points[(k === undefined ? state.frame + 1 : k) - 1].map((p) => [p.x, p.y]),
    get scale() { return state.scale; },
    get dirty() { return state.version !== state.savedVersion; },
    get lastSave() { return state.lastSave; },
    save,
    gtText,
  };
  window.addEventListener("resize", fit);
  image.addEventListener("load", () => { window.__annotateReady = true; }, { once: true });
  if (N === 0) {
    say("no frames", true);
    return;
  }
  setFrame(0);
  fit();
  say(`${N} frames of ${data.name}, points from ${data.prefill}`);
})();
