// ego2hands annotate: the page of the annotation tool (plain JS, no build step).
// State per image comes from /api/item/<i>; every edit goes to the page's state at once (and to
// localStorage as a backup), and reaches the server's files only through "save".
"use strict";

const COLOURS = { left: "rgb(255,140,0)", right: "rgb(0,170,255)" };
const ZOOM_MIN_SIDE = 60;
const $ = (id) => document.getElementById(id);

const ui = {
  info: null, index: 0, state: null, side: "right", joint: 0, overlay: true, dirty: false,
  view: { scale: 1 }, zoom: { x0: 0, y0: 0, scale: 1 }, drag: null, image: null, forwardBusy: false,
  forwardAgain: false,
};

async function api(method, path, body) {
  const opts = { method, headers: {} };
  if (body !== undefined) { opts.headers["Content-Type"] = "application/json"; opts.body = JSON.stringify(body); }
  const res = await fetch(path, opts);
  let data = null;
  try { data = await res.json(); } catch (e) { data = { error: `HTTP ${res.status}` }; }
  if (!res.ok) throw new Error(data && data.error ? data.error : `HTTP ${res.status}`);
  return data;
}

function status(text, kind) {
  const el = $("status");
  el.textContent = text;
  el.className = kind || "";
}

function hand() { return ui.state.hands[ui.side]; }

function backupKey() { return `e2h:${ui.info.source}:${ui.state.key}`; }

function markDirty() {
  ui.dirty = true;
  try { localStorage.setItem(backupKey(), JSON.stringify({ hands: ui.state.hands, verdict: ui.state.verdict })); }
  catch (e) { /* storage full or disabled: the page still holds the edits */ }
  status("unsaved changes");
}

// ------------------------------------------------------------------ drawing
function drawSkeleton(ctx, uv, colour, width, map) {
  if (!uv) return;
  ctx.strokeStyle = colour; ctx.lineWidth = width;
  for (const [a, b] of ui.info.bones) {
    if (!uv[a] || !uv[b] || uv[a][0] === null || uv[b][0] === null) continue;
    const p = map(uv[a]), q = map(uv[b]);
    ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke();
  }
  ctx.fillStyle = "white";
  for (const pt of uv) {
    if (!pt || pt[0] === null) continue;
    const p = map(pt);
    ctx.beginPath(); ctx.arc(p[0], p[1], width + 0.5, 0, 2 * Math.PI); ctx.fill();
  }
}

function drawPlaced(ctx, h, active, map) {
  h.keypoints_2d.forEach((pt, k) => {
    if (!pt || pt[0] === null) return;
    const p = map(pt);
    ctx.fillStyle = active ? "yellow" : "#888";
    ctx.beginPath(); ctx.arc(p[0], p[1], active ? 4 : 3, 0, 2 * Math.PI); ctx.fill();
    if (active && k === ui.joint) {
      ctx.strokeStyle = "red"; ctx.lineWidth = 2;
      ctx.beginPath(); ctx.arc(p[0], p[1], 8, 0, 2 * Math.PI); ctx.stroke();
    }
    if (active) { ctx.fillStyle = "yellow"; ctx.font = "10px sans-serif"; ctx.fillText(String(k), p[0] + 5, p[1] - 5); }
  });
}

function drawAll(ctx, map) {
  for (const side of ["left", "right"]) {
    const h = ui.state.hands[side];
    if (ui.overlay && h.present) drawSkeleton(ctx, h.joints_2d, COLOURS[side], side === ui.side ? 2 : 1, map);
  }
  for (const side of ["left", "right"]) drawPlaced(ctx, ui.state.hands[side], side === ui.side, map);
}

function zoomRegion() {
  const h = hand();
  let pts = h.keypoints_2d.filter((p) => p && p[0] !== null);
  if (pts.length < 2 && h.present && h.joints_2d) pts = h.joints_2d.filter((p) => p && p[0] !== null);
  const w = ui.state.width || 1, ht = ui.state.height || 1;
  let cx = w / 2, cy = ht / 2, side = Math.max(w, ht) / 3;
  if (pts.length >= 1) {
    const xs = pts.map((p) => p[0]), ys = pts.map((p) => p[1]);
    const x0 = Math.min(...xs), x1 = Math.max(...xs), y0 = Math.min(...ys), y1 = Math.max(...ys);
    cx = (x0 + x1) / 2; cy = (y0 + y1) / 2;
    side = Math.max(ZOOM_MIN_SIDE, 1.4 * Math.max(x1 - x0, y1 - y0));
  }
  const c = $("zoom");
  ui.zoom = { x0: cx - side / 2, y0: cy - side / 2, scale: c.width / side };
}

function render() {
  const v = $("view"), ctx = v.getContext("2d");
  ctx.clearRect(0, 0, v.width, v.height);
  const z = $("zoom"), zctx = z.getContext("2d");
  zctx.clearRect(0, 0, z.width, z.height);
  if (!ui.state) return;
  if (ui.image) ctx.drawImage(ui.image, 0, 0, ui.state.width * ui.view.scale, ui.state.height * ui.view.scale);
  else if (ui.state.image_error) {
    ctx.fillStyle = "#ff6b6b"; ctx.font = "14px sans-serif"; ctx.fillText(ui.state.image_error, 10, 24);
    return;
  }
  drawAll(ctx, (p) => [p[0] * ui.view.scale, p[1] * ui.view.scale]);
  zoomRegion();
  const zm = ui.zoom;
  if (ui.image) {
    zctx.imageSmoothingEnabled = false;
    zctx.drawImage(ui.image, zm.x0, zm.y0, z.width / zm.scale, z.height / zm.scale, 0, 0, z.width, z.height);
  }
  drawAll(zctx, (p) => [(p[0] - zm.x0) * zm.scale, (p[1] - zm.y0) * zm.scale]);
}

// ------------------------------------------------------------------ joints: click, drag
function toImage(canvas, ev) {
  const r = canvas.getBoundingClientRect();
  const x = ev.clientX - r.left, y = ev.clientY - r.top;
  if (canvas.id === "view") return [x / ui.view.scale, y / ui.view.scale, ui.view.scale];
  return [ui.zoom.x0 + x / ui.zoom.scale, ui.zoom.y0 + y / ui.zoom.scale, ui.zoom.scale];
}

function nearestPlaced(x, y, scale) {
  let best = -1, bestD = 8 / scale;
  hand().keypoints_2d.forEach((p, k) => {
    if (!p || p[0] === null) return;
    const d = Math.hypot(p[0] - x, p[1] - y);
    if (d < bestD) { best = k; bestD = d; }
  });
  return best;
}

function onDown(ev) {
  if (!ui.state || ui.state.image_error) return;
  const [x, y, scale] = toImage(ev.currentTarget, ev);
  const near = nearestPlaced(x, y, scale);
  const zoomBefore = { ...ui.zoom };
  if (near >= 0) {
    ui.drag = { joint: near, canvas: ev.currentTarget, moved: false, zoom: zoomBefore };
    selectJoint(near);
  } else {
    hand().keypoints_2d[ui.joint] = [x, y];
    ui.drag = { joint: ui.joint, canvas: ev.currentTarget, moved: false, placed: true, zoom: zoomBefore };
    markDirty();
  }
  render();
}

function onMove(ev) {
  if (!ui.drag) return;
  const c = ui.drag.canvas;
  let x, y;
  if (c.id === "zoom") {  // keep the crop still while dragging inside it
    const r = c.getBoundingClientRect();
    x = ui.drag.zoom.x0 + (ev.clientX - r.left) / ui.drag.zoom.scale;
    y = ui.drag.zoom.y0 + (ev.clientY - r.top) / ui.drag.zoom.scale;
  } else {
    [x, y] = toImage(c, ev);
  }
  hand().keypoints_2d[ui.drag.joint] = [x, y];
  ui.drag.moved = true;
  markDirty();
  render();
}

function onUp() {
  if (!ui.drag) return;
  const d = ui.drag;
  ui.drag = null;
  if (d.placed && !d.moved && $("advance").checked) {
    const kp = hand().keypoints_2d;
    for (let s = 1; s <= 21; s++) {
      const k = (d.joint + s) % 21;
      if (!kp[k] || kp[k][0] === null) { selectJoint(k); break; }
    }
  }
  render();
}

function selectJoint(k) {
  ui.joint = ((k % 21) + 21) % 21;
  $("joint").value = String(ui.joint);
}

// ------------------------------------------------------------------ sliders
function buildSliders() {
  const aside = $("sliders");
  aside.innerHTML = "";
  const groups = {};
  for (const s of ui.info.sliders) {
    if (!groups[s.group]) {
      const fs = document.createElement("fieldset");
      const lg = document.createElement("legend");
      lg.textContent = s.group;
      fs.appendChild(lg);
      aside.appendChild(fs);
      groups[s.group] = fs;
    }
    const row = document.createElement("div");
    row.className = "slider";
    const lab = document.createElement("label");
    lab.textContent = s.name;
    const input = document.createElement("input");
    input.type = "range"; input.min = s.min; input.max = s.max; input.step = "0.005";
    input.dataset.param = s.param; input.dataset.index = s.index;
    input.id = `slider-${s.param}-${s.index}`;
    const out = document.createElement("output");
    input.addEventListener("input", () => {
      const h = hand();
      h[s.param][s.index] = parseFloat(input.value);
      out.textContent = Number(input.value).toFixed(2);
      if (!h.present) { h.present = true; $("present").checked = true; }
      markDirty();
      requestForward();
    });
    row.append(lab, input, out);
    groups[s.group].appendChild(row);
  }
}

function syncSliders() {
  const h = hand();
  for (const input of document.querySelectorAll("#sliders input[type=range]")) {
    const v = h[input.dataset.param][Number(input.dataset.index)];
    input.value = v;
    input.nextSibling.textContent = Number(v).toFixed(2);
  }
  $("present").checked = !!h.present;
}

async function requestForward() {
  if (ui.forwardBusy) { ui.forwardAgain = true; return; }
  ui.forwardBusy = true;
  const side = ui.side, h = hand(), index = ui.index;
  try {
    const r = await api("POST", `/api/forward/${index}`, { side, shape: h.shape, pose: h.pose,
      global_orient: h.global_orient, transl: h.transl });
    if (index === ui.index) { h.joints_2d = r.joints_2d; h.joints_3d = r.joints_3d; render(); }
  } catch (e) {
    status(`error: ${e.message}`, "error");
  } finally {
    ui.forwardBusy = false;
    if (ui.forwardAgain) { ui.forwardAgain = false; requestForward(); }
  }
}

// ------------------------------------------------------------------ actions
async function busy(button, fn) {
  const b = $(button);
  b.disabled = true;
  try { await fn(); } catch (e) { status(`error: ${e.message}`, "error"); } finally { b.disabled = false; }
}

function applyHand(side, h) {
  ui.state.hands[side] = Object.assign(ui.state.hands[side], h);
}

async function doFit() {
  await busy("fit", async () => {
    status("fitting...");
    const h = hand();
    const r = await api("POST", `/api/fit/${ui.index}`, { side: ui.side, params: h, keypoints_2d: h.keypoints_2d });
    applyHand(ui.side, r);
    markDirty();
    syncSliders(); render();
    status(`fitted: 2D residual ${r.residual_2d_px.toFixed(1)} px (unsaved)`, "ok");
    ui.state.lastFit = r.residual_2d_px;
  });
}

async function doEstimate() {
  await busy("estimate", async () => {
    status("estimating (MediaPipe + 3D canonical + ManoFit)...");
    const r = await api("POST", `/api/estimate/${ui.index}`);
    for (const [side, h] of Object.entries(r.hands)) applyHand(side, h);
    const sides = Object.keys(r.hands);
    if (sides.length && !sides.includes(ui.side)) { ui.side = sides[0]; $("side").value = ui.side; }
    if (sides.length) markDirty();
    syncSliders(); render();
    status(`${r.message}${sides.length ? " (unsaved)" : ""}`, sides.length ? "ok" : "error");
  });
}

function doReset(clearJoints) {
  const d = JSON.parse(JSON.stringify(ui.info.default_hand));
  const h = hand();
  const keep = clearJoints ? d.keypoints_2d : h.keypoints_2d;
  Object.assign(h, d, { keypoints_2d: keep, present: true });
  markDirty();
  syncSliders();
  requestForward();
}

async function doSave() {
  const verdictEl = document.querySelector("input[name=verdict]:checked");
  const verdict = verdictEl && verdictEl.value ? verdictEl.value : null;
  ui.state.verdict = verdict;
  let ok = false;
  await busy("save", async () => {
    const r = await api("POST", `/api/save/${ui.index}`, { hands: ui.state.hands, verdict });
    ui.dirty = false;
    ui.state.saved = true;
    try { localStorage.removeItem(backupKey()); } catch (e) { /* ignore */ }
    status(`saved ${r.path}`, "ok");
    ok = true;
  });
  return ok;
}

function setVerdict(v) {
  for (const el of document.querySelectorAll("input[name=verdict]")) el.checked = (el.value === (v || ""));
  if (ui.state) { ui.state.verdict = v || null; markDirty(); }
}

// ------------------------------------------------------------------ navigation
async function load(index) {
  if (ui.dirty && ui.state) {
    status("saving before leaving...");
    if (!(await doSave())) return;  // the error stays on screen; the edits stay in the page
  }
  const st = await api("GET", `/api/item/${index}`);
  ui.index = index; ui.state = st; ui.dirty = false; ui.image = null;
  $("position").textContent = `${index + 1} / ${st.count}`;
  $("label").textContent = st.label + (st.saved ? " (saved)" : "");
  $("auto-verdict").textContent = st.auto_verdict ? `conversion: ${st.auto_verdict}` +
    (st.reasons && st.reasons.length ? ` (${st.reasons.join("; ")})` : "") : "";
  for (const el of document.querySelectorAll("input[name=verdict]")) el.checked = (el.value === (st.verdict || ""));
  if (!st.hands[ui.side].present && st.hands[ui.side === "right" ? "left" : "right"].present) {
    ui.side = ui.side === "right" ? "left" : "right";
    $("side").value = ui.side;
  }
  if (!st.image_error) {
    const v = $("view");
    ui.view.scale = Math.min(v.width / st.width, v.height / st.height);
    const img = new Image();
    await new Promise((resolve) => {
      img.onload = () => { ui.image = img; resolve(); };
      img.onerror = () => { st.image_error = "the image does not decode"; resolve(); };
      img.src = `/api/image/${index}?t=${Date.now()}`;
    });
  }
  syncSliders();
  render();
  status(st.image_error ? `image error: ${st.image_error}` : (st.saved ? "loaded saved annotation" : "new"),
         st.image_error ? "error" : "");
}

function go(delta) {
  const n = ui.info.count;
  const next = Math.min(n - 1, Math.max(0, ui.index + delta));
  if (next !== ui.index) load(next).catch((e) => status(`error: ${e.message}`, "error"));
}

// ------------------------------------------------------------------ set-up
function onKey(ev) {
  if (ev.target.tagName === "SELECT" || (ev.target.tagName === "INPUT" && ev.target.type !== "range"
      && ev.target.type !== "checkbox" && ev.target.type !== "radio")) return;
  const k = ev.key;
  if ((ev.ctrlKey || ev.metaKey) && k === "s") { ev.preventDefault(); doSave(); return; }
  if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
  const actions = {
    ArrowRight: () => go(1), n: () => go(1), ArrowLeft: () => go(-1), p: () => go(-1),
    "]": () => { selectJoint(ui.joint + 1); render(); }, "[": () => { selectJoint(ui.joint - 1); render(); },
    f: doFit, e: doEstimate, s: doSave, r: () => doReset(false), R: () => doReset(true),
    o: () => { $("overlay").checked = !$("overlay").checked; ui.overlay = $("overlay").checked; render(); },
    h: () => { ui.side = ui.side === "right" ? "left" : "right"; $("side").value = ui.side; syncSliders(); render(); },
    a: () => setVerdict("accepted"), x: () => setVerdict("rejected"),
    Delete: removeJoint, Backspace: removeJoint,
  };
  if (actions[k]) { ev.preventDefault(); actions[k](); }
}

function removeJoint() {
  hand().keypoints_2d[ui.joint] = null;
  markDirty();
  render();
}

async function main() {
  ui.info = await api("GET", "/api/info");
  const sel = $("joint");
  ui.info.joints.forEach((name, k) => {
    const o = document.createElement("option");
    o.value = String(k); o.textContent = `${k} ${name}`;
    sel.appendChild(o);
  });
  sel.addEventListener("change", () => { ui.joint = Number(sel.value); render(); });
  $("side").addEventListener("change", () => { ui.side = $("side").value; syncSliders(); render(); });
  $("present").addEventListener("change", () => {
    hand().present = $("present").checked; markDirty();
    if (hand().present) requestForward(); else render();
  });
  $("overlay").addEventListener("change", () => { ui.overlay = $("overlay").checked; render(); });
  $("prev").addEventListener("click", () => go(-1));
  $("next").addEventListener("click", () => go(1));
  $("fit").addEventListener("click", doFit);
  $("estimate").addEventListener("click", doEstimate);
  $("reset").addEventListener("click", (ev) => doReset(ev.shiftKey));
  $("save").addEventListener("click", doSave);
  $("clear-joint").addEventListener("click", removeJoint);
  for (const el of document.querySelectorAll("input[name=verdict]")) {
    el.addEventListener("change", () => setVerdict(el.value || null));
  }
  for (const c of [$("view"), $("zoom")]) c.addEventListener("mousedown", onDown);
  window.addEventListener("mousemove", onMove);
  window.addEventListener("mouseup", onUp);
  document.addEventListener("keydown", onKey);
  window.addEventListener("beforeunload", (ev) => { if (ui.dirty) { ev.preventDefault(); ev.returnValue = ""; } });
  buildSliders();
  await load(0);
  document.body.dataset.ready = "1";
}

main().catch((e) => status(`error: ${e.message}`, "error"));
