// relight studio: the editor. Plain JS, no framework, no build step.
//
// The lighting being edited is a small state: a base environment (the photo's estimate, a preset,
// another photo's light, an HDR, a brush solve or typed coefficients), its rotation (the sphere
// drag), lights, ambient and warmth. Its 9 x RGB coefficients E' go to the shader, which shows
// the ratio image I * E'(n) / E(n) (Wen, Liu & Huang eq. 8 / 13) live. Heavy work is the server's:
// the analysis of each photo (eq. 16), the brush's least squares and the full-resolution export.
'use strict';

(() => {
  const TOKEN = document.querySelector('meta[name="relight-token"]').content;
  const $ = (id) => document.getElementById(id);

  // ---------- server ----------
  async function api(path, opts = {}) {
    const res = await fetch(path, { ...opts, headers: { ...(opts.headers || {}), 'x-relight-token': TOKEN } });
    if (!res.ok) {
      let msg = `${res.status} ${res.statusText}`;
      try {
        const j = await res.json();
        if (j && j.error) msg = j.error;
      } catch (_) { /* not JSON: keep the status line */ }
      throw new Error(msg);
    }
    return res;
  }
  async function getText(path) { return (await api(path)).text(); }

  // ---------- status line ----------
  function status(msg, kind = '') {
    const s = $('status');
    s.textContent = msg;
    s.title = msg;
    s.className = kind;
  }
  function fail(what, e) {
    status(`${what}: ${e.message || e}`, 'error');
    studio.lastError = `${what}: ${e.message || e}`;
  }

  // ---------- state ----------
  // `hdr`: the HDR environment the base came from ({kind: 'upload' | 'preset', name, yaw}), so
  // that the "Turn the HDR" field can turn it again; null for any other base.
  // `preset`: the preset the lighting started from ({value, json: the state as the preset set it}),
// for its thumbnail to show it active (and "edited" once changed since); null for any other base.
const fresh = (base) => ({ base: SH.clone(base), yaw: 0, pitch: 0, lights: [], ambient: 0, warmth: 0, hdr: null, preset: null });
  // A light's brightness, in units of the face's mean brightness: the slider's range, which
  // presets and lighting files are kept inside.
  const MAX_INTENSITY = 8;
  const AMBIENT_RANGE = [-0.5, 1];
  const clamp = (v, lo, hi) => Math.min(Math.max(v, lo), hi);
  let state = fresh(SH.zero());
  const undo = [], redo = [];
  let photo = null;        // the server's answer for the open photo
  let faceIdx = 0;
  // Every face keeps its own edit: edits[i] is face i's state (`state` is edits[faceIdx]); a
  // face whose edit is its own estimate untouched is not relit, in the preview as in the export.
  let edits = [];
  let freshJson = [];      // JSON of each face's untouched state
  let faceMaps = [];       // per face {texels: [nx, ny, nz, mask] over its window, skin}
  let faceTexels = null;   // faceMaps[faceIdx].texels
  let mapsGen = 0;         // counts the maps loaded (the light rings are found again on new maps)
  let preview = null;      // Preview (gl.js)
  let selectedLight = -1;
  let showOriginal = false;
  let activeSlider = null; // the slider being dragged: the only control syncControls leaves alone
  let hdrFile = null;      // the last HDR uploaded (File), to turn it again without a new upload
  const shaders = {};      // the shaders' sources (for the detail's second canvas)

  // The edited map, in the order and units of `relight edit` (relight::target::edited):
  // rotation, warmth (mired), ambient, lights; ambient and light intensities are in units of the
  // face's mean brightness and carry its skin tint, so a white light stays white on any skin.
  function finalSh(s = state, i = faceIdx) {
    let sh = SH.rotate(s.base, SH.envRotation(s.yaw, s.pitch));
    if (s.warmth) sh = SH.scaleRgb(sh, SH.warmthFactors(s.warmth));
    const f = photo && photo.faces[i] ? photo.faces[i] : { tint: [1, 1, 1], level: 1 };
    if (s.ambient) sh = SH.add(sh, SH.scaleRgb(SH.ambient(s.ambient * f.level), f.tint));
    for (const l of s.lights) {
      const unit = SH.light(l.dir, [1, 1, 1], 1, l.softness || 0);
      const peak = Math.max(SH.evalSh(unit, SH.normalize(l.dir))[0], 1e-6);
      const k = (l.intensity * f.level) / peak;
      sh = SH.add(sh, SH.scaleRgb(unit, [0, 1, 2].map((c) => k * l.color[c] * f.tint[c])));
    }
    return sh;
  }
  function estimate(i = faceIdx) { return photo && photo.faces[i] ? photo.faces[i].sh : SH.zero(); }
  const editOf = (i) => (i === faceIdx ? state : edits[i]);
  // Edited: changed from the face's own estimate (the "photo" preset chosen is not a change).
  const isEdited = (i) => !!editOf(i) && JSON.stringify({ ...editOf(i), preset: null }) !== freshJson[i];

  // Every committed change goes through here: it can be undone. One history for the photo; each
  // step names the face(s) it changed (their states before), and undoing it shows that face.
  function commit(next) {
    pushUndo({ face: faceIdx, states: { [faceIdx]: JSON.stringify(state) } });
    state = next;
    edits[faceIdx] = state;
    save();
    refresh();
  }
  function pushUndo(step) {
    undo.push(step);
    if (undo.length > 200) undo.shift();
    redo.length = 0;
  }
  // Puts `step`'s states back and returns the step that takes them away again.
  function restoreStep(step) {
    const back = { face: step.face, states: {} };
    for (const [k, json] of Object.entries(step.states)) {
      const i = Number(k);
      if (!photo || i >= photo.faces.length) continue;
      back.states[i] = JSON.stringify(editOf(i) || fresh(estimate(i)));
      edits[i] = JSON.parse(json);
    }
    if (photo && step.face !== faceIdx && step.face < photo.faces.length) { showFace(step.face); drawPresetThumbs(); }
    state = edits[faceIdx] || fresh(estimate());
    edits[faceIdx] = state;
    return back;
  }
  function undoStep() {
    if (!undo.length) return;
    redo.push(restoreStep(undo.pop()));
    save();
    refresh();
  }
  function redoStep() {
    if (!redo.length) return;
    undo.push(restoreStep(redo.pop()));
    save();
    refresh();
  }

  // ---------- what survives a reload ----------
  // The open photo's id and, per photo, the edit (face, lighting, undo and redo) in
  // localStorage: a reload finds the photo on the server again and puts the edit back.
  const LAST_KEY = 'relight.last';
  const EDIT_PREFIX = 'relight.edit.';
  const KEEP_EDITS = 20;
  function save() {
    if (!photo) return;
    try {
      localStorage.setItem(EDIT_PREFIX + photo.id, JSON.stringify({
        t: Date.now(), face: faceIdx, state, edits: edits.map((e, i) => (isEdited(i) ? e : null)), undo: undo.slice(-50), redo: redo.slice(-50),
      }));
      // Forget the oldest edits beyond KEEP_EDITS photos.
      const keys = Object.keys(localStorage).filter((k) => k.startsWith(EDIT_PREFIX));
      if (keys.length > KEEP_EDITS) {
        const t = (k) => { try { return JSON.parse(localStorage.getItem(k)).t || 0; } catch (_) { return 0; } };
        keys.sort((a, b) => t(a) - t(b)).slice(0, keys.length - KEEP_EDITS).forEach((k) => localStorage.removeItem(k));
      }
    } catch (_) { /* storage full or disabled: the edit still works, it just won't survive a reload */ }
  }
  function saved(id) {
    try {
      const v = JSON.parse(localStorage.getItem(EDIT_PREFIX + id));
      return v && v.state && Array.isArray(v.state.base) ? v : null;
    } catch (_) { return null; }
  }
  const copy = () => JSON.parse(JSON.stringify(state));

  // ---------- drawing ----------
  let frameQueued = false;
  function refresh() {
    if (frameQueued) return;
    frameQueued = true;
    requestAnimationFrame(() => { frameQueued = false; drawNow(); });
  }
  function drawNow() {
    const t0 = performance.now();
    const sh = finalSh();
    if (preview && photo) {
      const split = showOriginal ? preview.width + 1 : ($('split').checked ? Number($('splitpos').value) * preview.width : 0);
      const list = faceList();
      preview.draw(list, split);
      drawDetail(list, split);
      drawOverlay();
    }
    drawSphere(sh);
    syncControls(sh);
    studio.frames++;
    // Event → frame: from the pointer event that changed the light to its pixels drawn (the
    // GPU waited for only while a test measures: a readback stalls the pipeline).
    if (pendingEvent !== null) {
      if (studio.measure && preview) {
        const t1 = performance.now();
        preview.finish();
        const t2 = performance.now();
        studio.timings.eventToFrame.push(t2 - pendingEvent);
        // Where the time went: event → this frame's start, the page's work, the GPU's.
        studio.timings.parts.push([t0 - pendingEvent, t1 - t0, t2 - t1]);
      }
      pendingEvent = null;
    }
  }
  let pendingEvent = null; // timeStamp of the first pointer event not yet drawn
  // What the shader draws: every face's estimate and edited lighting, and whether it is edited.
  function faceList() {
    return photo.faces.map((f, i) => ({ old: f.sh, now: isEdited(i) ? finalSh(editOf(i), i) : f.sh, on: isEdited(i) }));
  }
  // The faces the export relights: the edited ones.
  function exportList() {
    return photo.faces.map((_, i) => i).filter(isEdited).map((i) => ({ face: i, sh: finalSh(editOf(i), i) }));
  }

  // The lit sphere: E'(n) on a unit sphere seen from the camera (or from behind).
  const sphereCanvas = $('sphere');
  const sctx = sphereCanvas.getContext('2d');
  const sphereImg = sctx.createImageData(sphereCanvas.width, sphereCanvas.height);
  function sphereDir(u, v) {
    // (u, v) in [-1, 1], v up; the visible hemisphere faces the viewer of the sphere.
    const r2 = u * u + v * v;
    if (r2 > 1) return null;
    const z = Math.sqrt(1 - r2);
    return $('viewback').checked ? [-u, v, -z] : [u, v, z];
  }
  // A ball's pixels do not change with the light, only E' does: each pixel's 9 basis values
  // (0 outside the disc) are computed once per size and side, and a frame is 27 multiply-adds
  // a pixel (a drag redraws the ball every frame).
  const sphereBases = new Map();
  function sphereBasis(W, H, back) {
    const key = `${W}x${H}${back ? 'b' : 'f'}`;
    let b = sphereBases.get(key);
    if (!b) {
      b = new Float64Array(W * H * 9);
      for (let y = 0; y < H; y++) {
        for (let x = 0; x < W; x++) {
          const u = ((x + 0.5) / W) * 2 - 1, v = 1 - ((y + 0.5) / H) * 2, r2 = u * u + v * v;
          if (r2 > 1) continue;
          const z = Math.sqrt(1 - r2);
          b.set(SH.basis(back ? [-u, v, -z] : [u, v, z]), (y * W + x) * 9);
        }
      }
      sphereBases.set(key, b);
    }
    return b;
  }
  // Linear light to 8-bit sRGB without a power a pixel: SRGB_STEPS[k] is the linear value where
  // 255·linearToSrgb(v) reaches k − ½ (the rounding ImageData makes); a table over 4096 bins of
  // [0, 1] gives the value at each bin's start, and a step or two up finds v's.
  const SRGB_STEPS = Float64Array.from({ length: 257 }, (_, k) => (k === 0 ? -Infinity : k === 256 ? Infinity : SH.srgbToLinear((k - 0.5) / 255)));
  const SRGB_BINS = 4096;
  const SRGB_BIN = Uint8Array.from({ length: SRGB_BINS }, (_, i) => {
    let k = 0;
    while (i / SRGB_BINS >= SRGB_STEPS[k + 1]) k++;
    return k;
  });
  function srgb8(v) {
    if (!(v > 0)) return 0;
    if (v >= 1) return 255;
    let k = SRGB_BIN[(v * SRGB_BINS) | 0];
    while (v >= SRGB_STEPS[k + 1]) k++;
    return k;
  }
  // E'(n) × `gain` over the disc of `img` (ImageData), seen from the front or (`back`) behind.
  function paintSphere(img, sh, back, gain = 1) {
    const W = img.width, H = img.height, d = img.data, b = sphereBasis(W, H, back);
    const [r0, r1, r2, r3, r4, r5, r6, r7, r8] = sh.map((c) => gain * c[0]);
    const [g0, g1, g2, g3, g4, g5, g6, g7, g8] = sh.map((c) => gain * c[1]);
    const [b0, b1, b2, b3, b4, b5, b6, b7, b8] = sh.map((c) => gain * c[2]);
    for (let o = 0, q = 0; o < d.length; o += 4, q += 9) {
      const y0 = b[q];
      if (y0 === 0) { d[o] = d[o + 1] = d[o + 2] = 0; d[o + 3] = 255; continue; }
      const y1 = b[q + 1], y2 = b[q + 2], y3 = b[q + 3], y4 = b[q + 4], y5 = b[q + 5], y6 = b[q + 6], y7 = b[q + 7], y8 = b[q + 8];
      d[o] = srgb8(r0 * y0 + r1 * y1 + r2 * y2 + r3 * y3 + r4 * y4 + r5 * y5 + r6 * y6 + r7 * y7 + r8 * y8);
      d[o + 1] = srgb8(g0 * y0 + g1 * y1 + g2 * y2 + g3 * y3 + g4 * y4 + g5 * y5 + g6 * y6 + g7 * y7 + g8 * y8);
      d[o + 2] = srgb8(b0 * y0 + b1 * y1 + b2 * y2 + b3 * y3 + b4 * y4 + b5 * y5 + b6 * y6 + b7 * y7 + b8 * y8);
      d[o + 3] = 255;
    }
  }
  function drawSphere(sh) {
    paintSphere(sphereImg, sh, $('viewback').checked);
    sctx.putImageData(sphereImg, 0, 0);
    // Light handles: where each light's direction meets the visible hemisphere.
    state.lights.forEach((l, i) => {
      const p = lightOnSphere(l.dir);
      sctx.beginPath();
      sctx.arc(p.x, p.y, 6, 0, 2 * Math.PI);
      sctx.lineWidth = i === selectedLight ? 3 : 1.5;
      sctx.strokeStyle = p.front ? '#ffd24a' : '#888';
      sctx.stroke();
    });
  }
  function lightOnSphere(dir) {
    const W = sphereCanvas.width, back = $('viewback').checked;
    const d = SH.normalize(dir);
    const u = back ? -d[0] : d[0];
    const front = back ? d[2] <= 0 : d[2] >= 0;
    return { x: ((u + 1) / 2) * W, y: ((1 - d[1]) / 2) * W, front };
  }

  // The overlay: the faces' boxes (several faces: click one to edit it), the split line and the
  // brush stroke being painted.
  const overlay = $('overlay');
  const octx = overlay.getContext('2d');
  let stroke = null;
  // Face boxes in preview pixels.
  function faceBoxes() {
    if (!photo) return [];
    const k = photo.preview.factor;
    return photo.faces.map((f) => f.bbox.map((v) => v / k));
  }
  function faceAt([x, y]) {
    // The smallest box under the point (boxes of a crowd can overlap).
    let best = -1, area = Infinity;
    faceBoxes().forEach(([bx, by, bw, bh], i) => {
      if (x >= bx && x <= bx + bw && y >= by && y <= by + bh && bw * bh < area) { best = i; area = bw * bh; }
    });
    return best;
  }
  // The overlay covers the part of the photo in sight (screen resolution, sharp at any zoom); it
  // draws in preview pixels through the preview's place on the screen, found from the view's
  // numbers, not the page's layout (no layout forced in a frame).
  function overlayTransform() {
    const d = overlay.width / Math.max(view.ow, 1e-9);
    return { s: view.scale * d, x: (view.x - view.ox) * d, y: (view.y - view.oy) * d };
  }
  let overlayKey = '';
  function drawOverlay() {
    // Drawn again only when what it shows changed (a turn of the light on the ball leaves it).
    const key = photo ? JSON.stringify([photo.id, mapsGen, overlay.width, overlay.height, view.scale, view.x, view.y,
      faceIdx, photo.faces.map((_, i) => isEdited(i)), showOriginal, $('split').checked && $('splitpos').value,
      state.lights.map((l) => l.dir), selectedLight, stroke && stroke.points.length]) : '';
    if (key === overlayKey && !stroke) return;
    overlayKey = key;
    octx.setTransform(1, 0, 0, 1, 0, 0);
    octx.clearRect(0, 0, overlay.width, overlay.height);
    if (!photo) return;
    const t = overlayTransform();
    octx.setTransform(t.s, 0, 0, t.s, t.x, t.y);
    if (photo && photo.faces.length > 1 && !showOriginal) {
      // Line widths in screen pixels, whatever the preview's scale on screen.
      const px = overlayScale();
      // The face edited: yellow; the other edited faces: solid blue; the untouched: dashed white.
      faceBoxes().forEach(([bx, by, bw, bh], i) => {
        const sel = i === faceIdx, ed = isEdited(i);
        const colour = sel ? 'rgba(255,210,74,0.95)' : ed ? 'rgba(94,200,255,0.95)' : 'rgba(255,255,255,0.7)';
        octx.setLineDash(sel || ed ? [] : [4 * px, 3 * px]);
        octx.lineWidth = (sel ? 2 : ed ? 1.5 : 1) * px;
        octx.strokeStyle = colour;
        octx.strokeRect(bx, by, bw, bh);
        octx.setLineDash([]);
        octx.fillStyle = colour;
        octx.font = `${Math.round(12 * px)}px system-ui, sans-serif`;
        octx.fillText(`${i + 1}${ed ? ' · edited' : ''}`, bx + 3 * px, by + 13 * px);
      });
    }
    if ($('split').checked && !showOriginal) {
      const x = Number($('splitpos').value) * photo.preview.width;
      octx.strokeStyle = 'rgba(255,255,255,0.8)';
      octx.lineWidth = 1.5 * overlayScale();
      octx.beginPath(); octx.moveTo(x, 0); octx.lineTo(x, photo.preview.height); octx.stroke();
    }
    drawLightMarkers();
    if (stroke && stroke.points.length) {
      octx.strokeStyle = 'rgba(255,210,74,0.6)';
      octx.lineWidth = 2 * stroke.radius;
      octx.lineCap = 'round';
      octx.lineJoin = 'round';
      octx.beginPath();
      stroke.points.forEach(([x, y], i) => (i ? octx.lineTo(x, y) : octx.moveTo(x, y)));
      if (stroke.points.length === 1) octx.lineTo(stroke.points[0][0] + 0.01, stroke.points[0][1]);
      octx.stroke();
    }
  }

  // ---------- controls ----------
  // A label's text set only when it changes: a drag syncs every control each frame, and a text
  // set again (even to the same words) is laid out and painted again.
  function setText(el, t) { if (el.textContent !== t) el.textContent = t; }
  function syncControls(sh) {
    setText($('rotation'), `turned ${Math.round(state.yaw)}° sideways, ${Math.round(state.pitch)}° up/down`);
    // Every control shows the state, undo included; only the slider being dragged is left alone.
    for (const b of bound) {
      const v = b.get(state);
      if (b.el !== activeSlider) b.el.value = v;
      setText(b.out, b.fmt(v));
    }
    if (state.hdr && document.activeElement !== $('hdryaw')) $('hdryaw').value = state.hdr.yaw;
    $('undo').disabled = !undo.length;
    $('redo').disabled = !redo.length;
    markPreset();
    $('export').disabled = !photo;
    $('applyall').disabled = !photo || photo.faces.length < 2;
    if (photo) {
      for (const o of $('face').options) {
        const t = o.dataset.label + (isEdited(Number(o.value)) ? ' · edited' : '');
        if (o.text !== t) o.text = t;
      }
    }
    renderLights();
    renderCoeffs(sh);
  }

  // The lights' rows are built when a light is added or removed, and otherwise updated in place,
  // so a slider keeps its drag and its focus while the light changes.
  const fmtPercent = (v) => `${Math.round(100 * v)} %`;
  const fmtSoft = (v) => (v > 0 ? `${Math.round(v)}°` : 'hard');
  function lightRow(i) {
    const div = document.createElement('div');
    div.className = 'light';
    const head = document.createElement('div');
    head.className = 'head';
    const label = document.createElement('span');
    label.className = 'name';
    label.textContent = `Light ${i + 1}`;
    label.title = 'Select this light (its ring on the ball turns bold)';
    label.addEventListener('click', () => { selectedLight = i; refresh(); });
    const col = document.createElement('input');
    col.type = 'color';
    col.title = 'Colour of the light';
    col.addEventListener('change', () => {
      const hex = col.value;
      const next = copy();
      next.lights[i].color = [1, 3, 5].map((k) => SH.srgbToLinear(parseInt(hex.slice(k, k + 2), 16) / 255));
      commit(next);
    });
    const del = document.createElement('button');
    del.textContent = 'Remove';
    del.title = 'Remove this light';
    del.addEventListener('click', () => {
      const next = copy();
      next.lights.splice(i, 1);
      selectedLight = -1;
      commit(next);
    });
    head.append(label, col, del);
    div.append(head);
    const add = (name, cls, title, attrs, get, set, fmt) => {
      const lab = document.createElement('label');
      lab.className = 'slider';
      lab.title = title + ' Double-click to reset.';
      const span = document.createElement('span');
      span.textContent = name;
      const out = document.createElement('output');
      const el = document.createElement('input');
      el.type = 'range';
      el.className = cls;
      Object.assign(el, attrs);
      el.defaultValue = attrs.value;
      lab.append(span, out, el);
      div.append(lab);
      bindSlider(el, out, (s) => get(s.lights[i]), (s, v) => set(s.lights[i], v), fmt, false);
      return { el, out, get, fmt };
    };
    div.controls = [
      add('Brightness', 'intensity', 'How bright the light is on the side of the face it faces, in % of the face’s brightness.',
        { min: 0, max: MAX_INTENSITY, step: 0.01, value: 0.5 }, (l) => l.intensity, (l, v) => { l.intensity = clamp(v, 0, MAX_INTENSITY); }, fmtPercent),
      add('Softness', 'softness', 'How large the light looks from the face (its angular radius): hard like the sun at 0°, soft like a big softbox at 40° or more.',
        { min: 0, max: 90, step: 1, value: 0 }, (l) => l.softness || 0, (l, v) => { l.softness = clamp(v, 0, 90); }, fmtSoft),
    ];
    div.colour = col;
    return div;
  }
  function renderLights() {
    const box = $('lights');
    if (box.children.length !== state.lights.length) {
      box.textContent = '';
      state.lights.forEach((_, i) => box.append(lightRow(i)));
    }
    state.lights.forEach((l, i) => {
      const row = box.children[i];
      row.classList.toggle('selected', i === selectedLight);
      const hex = '#' + l.color.map((c) => Math.round(255 * SH.linearToSrgb(c)).toString(16).padStart(2, '0')).join('');
      if (row.colour.value !== hex) row.colour.value = hex;
      for (const c of row.controls) {
        const v = c.get(l);
        if (c.el !== activeSlider) c.el.value = v;
        setText(c.out, c.fmt(v));
      }
    });
  }

  let coeffKey = '';
  function renderCoeffs(sh) {
    const t = $('coeffs');
    if (!t.rows.length) {
      const names = ['0,0', '1,−1', '1,0', '1,1', '2,−2', '2,−1', '2,0', '2,1', '2,2'];
      const head = t.insertRow();
      ['', 'R', 'G', 'B'].forEach((h) => { head.insertCell().textContent = h; });
      for (let i = 0; i < 9; i++) {
        const row = t.insertRow();
        row.insertCell().textContent = names[i];
        for (let c = 0; c < 3; c++) {
          const inp = document.createElement('input');
          inp.type = 'number'; inp.step = 0.01; inp.dataset.i = i; inp.dataset.c = c;
          inp.addEventListener('change', () => {
            const v = Number(inp.value);
            if (!Number.isFinite(v)) return;
            const cur = finalSh();
            cur[i][c] = v;
            // Typed coefficients become the new base; the edits that made the old one are folded in.
            commit(fresh(cur));
          });
          row.insertCell().append(inp);
        }
      }
    }
    const key = JSON.stringify(sh);
    if (key === coeffKey) return;
    coeffKey = key;
    for (const inp of t.querySelectorAll('input')) {
      if (document.activeElement === inp) continue;
      inp.value = sh[inp.dataset.i][inp.dataset.c].toFixed(4);
    }
  }

  // Sliders: live while dragging, one undo step per drag, double-click resets to the default.
  // `bound` lists the state sliders syncControls keeps up to date (the lights' are in their rows).
  const bound = [];
  function bindSlider(el, out, get, set, fmt, register = true) {
    let before = null;
    const show = () => { out.textContent = fmt(Number(el.value)); };
    el.addEventListener('pointerdown', () => { before = JSON.stringify(state); activeSlider = el; });
    el.addEventListener('pointerup', () => setTimeout(() => {
      // A click that did not move the value leaves no undo step.
      if (before && before === JSON.stringify(state)) before = null;
      if (activeSlider === el) activeSlider = null;
    }, 0));
    el.addEventListener('input', () => {
      if (!before) before = JSON.stringify(state);
      activeSlider = el;
      set(state, Number(el.value));
      show();
      refresh();
    });
    el.addEventListener('change', () => {
      activeSlider = null;
      // A change with no input before it, or back to where it started, is no undo step.
      if (!before || before === JSON.stringify(state)) { before = null; return; }
      const now = copy();
      state = JSON.parse(before);
      before = null;
      commit(now);
    });
    el.addEventListener('dblclick', () => {
      activeSlider = null;
      before = null;
      const next = copy();
      set(next, Number(el.defaultValue));
      commit(next);
    });
    if (register) bound.push({ el, out, get, fmt });
  }
  const signed = (v, digits = 0) => `${v > 0 ? '+' : v < 0 ? '−' : '±'}${Math.abs(v).toFixed(digits)}`;
  bindSlider($('ambient'), $('ambient-out'), (s) => s.ambient, (s, v) => { s.ambient = clamp(v, ...AMBIENT_RANGE); },
    (v) => `${signed(100 * v)} %`);
  bindSlider($('warmth'), $('warmth-out'), (s) => s.warmth, (s, v) => { s.warmth = v; },
    (v) => `${signed(v)} mired${v > 0 ? ' (warmer)' : v < 0 ? ' (cooler)' : ''}`);
  // Sliders that are settings, not lighting: a value label and double-click reset.
  function settingSlider(id, fmt, onInput = () => {}) {
    const el = $(id), out = $(id + '-out');
    const show = () => { out.textContent = fmt(Number(el.value)); };
    el.addEventListener('input', () => { show(); onInput(); });
    el.addEventListener('dblclick', () => { el.value = el.defaultValue; show(); onInput(); });
    show();
  }
  settingSlider('strength', (v) => `${Math.round(100 * v)} %`);
  settingSlider('radius', (v) => `${Math.round(v)} px`);
  settingSlider('splitpos', (v) => `${Math.round(100 * v)} %`, refresh);

  // ---------- the sphere: drag to rotate the environment or move a light ----------
  let drag = null;
  sphereCanvas.addEventListener('pointerdown', (ev) => {
    const r = sphereCanvas.getBoundingClientRect();
    const x = ((ev.clientX - r.left) / r.width) * sphereCanvas.width;
    const y = ((ev.clientY - r.top) / r.height) * sphereCanvas.height;
    const hit = state.lights.findIndex((l) => {
      const p = lightOnSphere(l.dir);
      return p.front && Math.hypot(p.x - x, p.y - y) < 10;
    });
    drag = { x: ev.clientX, y: ev.clientY, light: hit, before: JSON.stringify(state), yaw: state.yaw, pitch: state.pitch };
    if (hit >= 0) selectedLight = hit;
    sphereCanvas.setPointerCapture(ev.pointerId);
  });
  sphereCanvas.addEventListener('pointermove', (ev) => {
    if (!drag) return;
    if (pendingEvent === null) pendingEvent = ev.timeStamp;
    const r = sphereCanvas.getBoundingClientRect();
    if (drag.light >= 0) {
      let u = ((ev.clientX - r.left) / r.width) * 2 - 1;
      let v = 1 - ((ev.clientY - r.top) / r.height) * 2;
      const len = Math.hypot(u, v);
      if (len > 1) { u /= len; v /= len; }
      const z = Math.sqrt(Math.max(0, 1 - u * u - v * v));
      state.lights[drag.light].dir = $('viewback').checked ? [-u, v, -z] : [u, v, z];
    } else {
      // The sphere's width is 180 degrees of turn: the point under the pointer follows it.
      const flip = $('viewback').checked ? -1 : 1;
      state.yaw = drag.yaw + flip * ((ev.clientX - drag.x) / r.width) * 180;
      state.pitch = Math.max(-90, Math.min(90, drag.pitch + ((ev.clientY - drag.y) / r.height) * 180));
    }
    refresh();
  });
  const endDrag = () => {
    if (!drag) return;
    const now = copy();
    state = JSON.parse(drag.before);
    drag = null;
    commit(now);
  };
  sphereCanvas.addEventListener('pointerup', endDrag);
  sphereCanvas.addEventListener('pointercancel', endDrag);
  $('viewback').addEventListener('change', refresh);
  $('resetrot').addEventListener('click', () => { const n = copy(); n.yaw = 0; n.pitch = 0; commit(n); });
  $('addlight').addEventListener('click', () => {
    const n = copy();
    n.lights.push({ dir: SH.normalize([-0.5, 0.4, 0.75]), color: [1, 1, 1], intensity: 0.5, softness: 0 });
    selectedLight = n.lights.length - 1;
    commit(n);
  });

  // ---------- presets ----------
  // Mean of E over the face (the keep-brightness rule of `relight apply --intensity auto`).
  function faceMean(sh, face = faceIdx) {
    const t = faceMaps[face] ? faceMaps[face].texels : null;
    if (!t) return 1;
    let s = 0, n = 0;
    for (let i = 0; i < t.length; i += 4) {
      if (t[i + 3] < 0.5) continue;
      const e = SH.evalSh(sh, [t[i], t[i + 1], t[i + 2]]);
      s += e[0] + e[1] + e[2]; n++;
    }
    return n ? s / n : 1;
  }
  // The presets as buttons with a lit-sphere thumbnail each (auto exposed: the shape and colour
  // of the light, not its level); the one the lighting started from is pressed.
  const PRESETS = [
    ...Object.keys(LIGHT_PRESETS).map((n) => ({ value: 'light:' + n, label: n, title: `${n} lighting (lights you can then move)` })),
    ...Object.keys(HDR_PRESETS).map((n) => ({ value: 'hdr:' + n, label: n, title: `${n}: a real environment (HDR), turned by “Turn the HDR”` })),
    { value: 'estimate', label: 'photo', title: 'the photo’s own light, as estimated' },
  ];
  // A preset's lighting before any photo-dependent scaling (for its thumbnail).
  function presetSh(value) {
    if (value === 'estimate') return estimate();
    if (value.startsWith('hdr:')) return SH.rotate(HDR_PRESETS[value.slice(4)], SH.rotY(Number($('hdryaw').value) || 0));
    const p = LIGHT_PRESETS[value.slice(6)];
    let sh = SH.ambient(p.ambient);
    for (const l of p.lights) sh = SH.add(sh, SH.light(SH.normalize(l.dir), l.color, l.intensity, l.softness || 0));
    return sh;
  }
  const presetBox = $('presets');
  for (const p of PRESETS) {
    const b = document.createElement('button');
    b.type = 'button';
    b.dataset.preset = p.value;
    b.title = p.title;
    b.setAttribute('aria-pressed', 'false');
    const c = document.createElement('canvas');
    c.width = c.height = 44;
    const span = document.createElement('span');
    span.textContent = p.label;
    b.append(c, span);
    b.addEventListener('click', () => applyPreset(p.value));
    presetBox.append(b);
  }
  function drawPresetThumbs() {
    for (const b of presetBox.children) {
      const c = b.querySelector('canvas'), ctx = c.getContext('2d');
      const img = ctx.createImageData(c.width, c.height);
      const sh = presetSh(b.dataset.preset);
      // Auto exposure: the brightest normal facing the camera at 0.9.
      let peak = 0;
      for (let i = 0; i < 64; i++) {
        const t = (i / 64) * 2 * Math.PI, r = (i % 8) / 8;
        const n = [r * Math.cos(t), r * Math.sin(t), Math.sqrt(1 - r * r)];
        peak = Math.max(peak, ...SH.evalSh(sh, n));
      }
      paintSphere(img, sh, false, peak > 1e-9 ? 0.9 / peak : 1);
      ctx.putImageData(img, 0, 0);
    }
  }
  // The pressed preset: the one the lighting started from; "edited" once changed since.
  function markPreset() {
    const p = state.preset;
    const edited = p ? JSON.stringify({ ...state, preset: null }) !== p.json : false;
    for (const b of presetBox.children) {
      const on = !!p && b.dataset.preset === p.value;
      if (b.getAttribute('aria-pressed') !== String(on)) b.setAttribute('aria-pressed', String(on));
      b.classList.toggle('edited', on && edited);
    }
  }
  drawPresetThumbs();
  // An HDR preset turned by `yaw` degrees (as `relight apply ENV --yaw`), as `relight apply ENV
  // --intensity auto` makes it: tinted by the skin, then the face's mean kept.
  function hdrPresetBase(name, yaw, face = faceIdx) {
    const f = photo ? photo.faces[face] : { tint: [1, 1, 1] };
    return hdrTurnedBase(SH.scaleRgb(HDR_PRESETS[name], f.tint), yaw, face);
  }
  // An HDR environment's coefficients at yaw 0 (tinted by the skin) turned by `yaw` degrees and
  // scaled to keep the face's mean (`--intensity auto`). The turn is exact on the 9 coefficients,
  // so an uploaded HDR turns without being uploaded again, also after a reload (they are kept
  // in the state).
  function hdrTurnedBase(sh0, yaw, face = faceIdx) {
    const target = faceMean(estimate(face), face);
    const sh = SH.rotate(sh0, SH.rotY(yaw));
    return SH.scaleRgb(sh, Array(3).fill(target / faceMean(sh, face)));
  }

  // "Apply to all faces": the lighting of the face edited, given to every face in its own units
  // (the lights, fill and warmth are in each face's brightness and skin tint already; the base
  // map is carried over by the ratio of the faces' tint × brightness; an HDR is projected again
  // for each face). One undo step.
  function lightingFor(src, from, to) {
    const a = photo.faces[from], b = photo.faces[to];
    const next = JSON.parse(JSON.stringify(src));
    const k = [0, 1, 2].map((c) => (b.tint[c] * b.level) / Math.max(a.tint[c] * a.level, 1e-9));
    next.base = SH.scaleRgb(src.base, k);
    if (src.hdr && src.hdr.kind === 'preset') next.base = hdrPresetBase(src.hdr.name, src.hdr.yaw, to);
    else if (src.hdr && src.hdr.sh0) {
      next.hdr.sh0 = SH.scaleRgb(src.hdr.sh0, [0, 1, 2].map((c) => b.tint[c] / Math.max(a.tint[c], 1e-9)));
      next.base = hdrTurnedBase(next.hdr.sh0, src.hdr.yaw, to);
    }
    if (src.preset) {
      const untouched = JSON.stringify({ ...src, preset: null }) === src.preset.json;
      next.preset = { value: src.preset.value, json: untouched ? JSON.stringify({ ...next, preset: null }) : '' };
    }
    return next;
  }
  function applyToAll() {
    if (!photo || photo.faces.length < 2) return;
    const step = { face: faceIdx, states: {} };
    photo.faces.forEach((_, j) => {
      if (j === faceIdx) return;
      step.states[j] = JSON.stringify(edits[j] || fresh(estimate(j)));
      edits[j] = lightingFor(state, faceIdx, j);
    });
    pushUndo(step);
    save();
    refresh();
    status(`the lighting of face ${faceIdx + 1} is on all ${photo.faces.length} faces`);
  }
  $('applyall').addEventListener('click', applyToAll);
  function applyPreset(value) {
    if (!value) return;
    const target = faceMean(estimate());
    let next;
    if (value === 'estimate') next = fresh(estimate());
    else if (value.startsWith('hdr:')) {
      const yaw = Number($('hdryaw').value) || 0;
      next = fresh(hdrPresetBase(value.slice(4), yaw));
      next.hdr = { kind: 'preset', name: value.slice(4), yaw };
    } else {
      const p = LIGHT_PRESETS[value.slice(6)];
      next = fresh(SH.zero());
      next.lights = p.lights.map((l) => ({ softness: 0, ...l, dir: SH.normalize(l.dir) }));
      next.ambient = p.ambient;
      const k = target / faceMean(finalSh(next));
      // Kept inside the sliders' ranges, so every number a preset sets can be seen and dragged.
      next.lights.forEach((l) => { l.intensity = clamp(l.intensity * k, 0, MAX_INTENSITY); });
      next.ambient = clamp(next.ambient * k, ...AMBIENT_RANGE);
    }
    next.preset = { value, json: JSON.stringify({ ...next, preset: null }) };
    selectedLight = -1;
    commit(next);
  }

  // ---------- photos ----------
  // The preview's longest side for this window: the most the preview area can show (the
  // window less the panel and the toolbar) in device pixels. Export stays full size.
  const sideForWindow = () => Math.ceil(Math.max(innerWidth - 300, innerHeight - 90, 256) * (devicePixelRatio || 1));

  // A photo opens in two steps: a quick analysis (the faces, their estimates and the face's own
  // maps: the first preview, which the light can already be dragged on), then the region asked
  // for with the highlight and fold planes (`completion`), which replaces the maps and keeps
  // the edits. Until then the preview relights the face alone, as `--highlights scale --folds off`.
  let completion = null;
  async function openPhoto(f) {
    const t0 = performance.now();
    status(`analysing ${f.name}…`, 'busy');
    try {
      const back = $('back').value, shadows = $('shadows').value;
      // The region chosen for the last photo, if one was; else the server's (the library's) default.
      wantedRegion = $('region').value || null;
      const res = await api(`/api/photo?back=${encodeURIComponent(back)}&shadows=${encodeURIComponent(shadows)}&side=${sideForWindow()}&name=${encodeURIComponent(f.name)}&quick=1`, { method: 'POST', body: f });
      const info = await res.json();
      await showPhoto(info, t0);
    } catch (e) {
      fail(`cannot open ${f.name}`, e);
    }
  }
  // The faces' edits stay: an edit made on the face's own estimate moves to the new estimate
  // (its turn, lights, ambient and warmth kept); one whose light came from elsewhere (an HDR,
  // another photo, a lighting file) keeps it. The history starts again (its steps hold the old
  // estimates).
  async function reestimate(back, shadows) {
    const t0 = performance.now();
    const id = photo.id;
    const words = `${$('back').selectedOptions[0].text.toLowerCase()} behind the head, ${SHADOW_WORDS[shadows] || shadows}`;
    status(`reading the light again (${words})…`, 'busy');
    try {
      const info = await (await api(`/api/photo/${id}/back?back=${encodeURIComponent(back)}&shadows=${encodeURIComponent(shadows)}`, { method: 'POST' })).json();
      // Another photo was opened meanwhile: this answer is not for it.
      if (!photo || photo.id !== id) return;
      const old = photo.faces.map((f) => JSON.stringify(f.sh));
      const kept = info.faces.length === old.length ? edits.map((e, i) => {
        const ed = JSON.parse(JSON.stringify(editOf(i) || e));
        if (JSON.stringify(ed.base) === old[i]) ed.base = SH.clone(info.faces[i].sh);
        return ed;
      }) : null;
      await showPhoto(info, t0, false, kept ? { edits: kept, undo: [], redo: [], face: faceIdx } : null);
      if (kept) {
        save();
        status(`the light read again with ${words}; your edits are kept (${Math.round(performance.now() - t0)} ms)`);
      }
    } catch (e) {
      fail('cannot read the light again', e);
    }
  }
  let wantedRegion = null;
  const keptEdits = () => ({ edits: edits.map((e, i) => editOf(i) || e), undo: undo.slice(), redo: redo.slice(), face: faceIdx });
  // The second step for a photo shown from a quick analysis: the region's maps and the planes.
  function complete(info, t0) {
    const region = wantedRegion || info.default_region;
    const words = REGION_WORDS[region] || region;
    $('region').value = region;
    $('region').disabled = true;
    $('export').disabled = true;
    const first = $('status').textContent;
    status(`${first}; finding ${words}…`, 'busy');
    completion = (async () => {
      try {
        const next = await (await api(`/api/photo/${info.id}/region?region=${encodeURIComponent(region)}`, { method: 'POST' })).json();
        // Another photo was opened meanwhile: this one is not shown any more.
        if (!photo || photo.id !== info.id) return;
        await showPhoto(next, t0, false, keptEdits());
        status(`${first}; relighting ${words} (${Math.round(performance.now() - t0)} ms)`);
      } catch (e) {
        fail(`cannot find ${words}`, e);
        showRegions(photo);
      } finally {
        $('export').disabled = false;
        completion = null;
      }
    })();
  }

  async function loadPreview(info) {
    const res = await api(`/api/photo/${info.id}/preview`);
    const rgba = new Uint8Array(await res.arrayBuffer());
    // A new photo, or a preview of another size: fit it in the window again.
    if (!photo || photo.id !== info.id || photo.preview.width !== info.preview.width) view.fit = true;
    photo = info;
    preview.setPhoto(info.preview.width, info.preview.height, rgba);
    detail.ready = false;
    fitPreview();
  }

  // `restore`: put back the edit saved for this photo (a reload), if there is one.
  async function showPhoto(info, t0, restore = false, keepEdits = null) {
    if (!keepEdits) view.fit = true;
    // The maps come while the preview is shown.
    const maps = fetchFaceMaps(info);
    maps.catch(() => {});
    await loadPreview(info);
    try { localStorage.setItem(LAST_KEY, info.id); } catch (_) { /* no storage: no restore */ }
    showRegions(info);
    // The shadows the server's analysis models (a photo given on the command line, or found
    // again after a reload, says which).
    if (info.shadows) $('shadows').value = info.shadows;
    const sel = $('face');
    sel.textContent = '';
    info.faces.forEach((fc, i) => {
      const b = fc.bbox.map(Math.round);
      const o = new Option(`${i + 1} of ${info.faces.length}`, i);
      o.dataset.label = o.text;
      o.title = `${b[2]}×${b[3]} pixels at ${b[0]}, ${b[1]}`;
      sel.add(o);
    });
    const kept = restore ? saved(info.id) : null;
    const face = kept && kept.face < info.faces.length ? kept.face : 0;
    sel.value = face;
    edits = info.faces.map((f) => fresh(f.sh));
    freshJson = edits.map((e) => JSON.stringify(e));
    undo.length = 0; redo.length = 0;
    await loadFaceMaps(maps);
    if (keepEdits) {
      // The same photo with another region: the edits, their history and the face stay.
      edits = keepEdits.edits; undo.push(...keepEdits.undo); redo.push(...keepEdits.redo);
    }
    showFace(keepEdits ? Math.min(keepEdits.face, info.faces.length - 1) : face);
    if (kept) {
      // An edit saved before every face kept its own: the one face's state and plain history.
      const old = (h) => (typeof h === 'string' ? { face, states: { [face]: h } } : h);
      if (Array.isArray(kept.edits) && kept.edits.length === info.faces.length) kept.edits.forEach((e, i) => { if (e && Array.isArray(e.base)) edits[i] = e; });
      edits[face] = kept.state;
      state = kept.state;
      undo.push(...(kept.undo || []).map(old));
      redo.push(...(kept.redo || []).map(old));
    }
    // After a quick analysis the presets' thumbnails come after the first frame.
    if (info.complete !== false) drawPresetThumbs();
    drawNow();
    preview.finish();
    const ms = performance.now() - t0;
    if (info.complete === false) requestAnimationFrame(() => drawPresetThumbs());
    $('hint').textContent = `${info.width}×${info.height}, preview ${info.preview.width}×${info.preview.height}`;
    studio.photo = info;
    if (!keepEdits || info.complete === false) {
      // The first preview of a new photo; after a quick analysis the rest comes after.
      studio.timings.firstPreviewMs = ms;
      status(kept ? `${info.name || 'photo'}: your edit is back` : `${info.faces.length} face${info.faces.length > 1 ? 's' : ''} found; first preview in ${Math.round(ms)} ms`);
    }
    if (info.complete === false) {
      complete(info, t0);
      return;
    }
    studio.timings.completeMs = ms;
    studio.loads++;
  }

  // A face's planes over `c` texels from `o` bytes into `buf` (as the server's face_planes
  // writes them): [nx, ny, nz, mask] per texel, the skin and the highlight planes (one float per
  // texel each), then the folds' crease and feature guides, the albedo bound's local mean and
  // the shadows' plane (four floats per texel each).
  const PLANE_FLOATS = 22;
  function facePlanes(buf, o, c) {
    const f = new Float32Array(buf, o, PLANE_FLOATS * c);
    return {
      texels: f.subarray(0, 4 * c), skin: f.subarray(4 * c, 5 * c), highlights: f.subarray(5 * c, 6 * c),
      crease: f.subarray(6 * c, 10 * c), feature: f.subarray(10 * c, 14 * c), local: f.subarray(14 * c, 18 * c),
      shade: f.subarray(18 * c, 22 * c),
    };
  }
  // A face's occlusion grid as the server's /shadows sends it (null for a face without shadows).
  function shadowGrid(buf, mode) {
    const f = new Float32Array(buf);
    if (f.length < 5) return null;
    const [cols, rows, azimuths, penumbra, leastVisible] = f;
    const cells = cols * rows;
    if (f.length !== 5 + cells * (9 + azimuths)) return null;
    return {
      mode, cols, rows, azimuths, penumbra, leastVisible,
      occlusion: f.subarray(5, 5 + 9 * cells), horizons: f.subarray(5 + 9 * cells),
    };
  }

  // Every face's maps of the photo `info` (facePlanes), fetched, with its occlusion grid
  // (`grid`) where the faces have their own shadows.
  const fetchFaceMaps = (info) => Promise.all(info.faces.map(async (f, i) => {
    const [res, grid] = await Promise.all([
      api(`/api/photo/${info.id}/face/${i}/maps`),
      f.shadows ? api(`/api/photo/${info.id}/face/${i}/shadows`).then(async (r) => shadowGrid(await r.arrayBuffer(), f.shadows)) : null,
    ]);
    const [, , fw, fh] = f.window;
    return { ...facePlanes(await res.arrayBuffer(), 0, fw * fh), grid };
  }));
  // Every face's maps, given to the shader (`pending`: their fetch, already under way).
  async function loadFaceMaps(pending = null) {
    const id = photo.id;
    const all = await (pending || fetchFaceMaps(photo));
    if (!photo || photo.id !== id) return;
    mapsGen++;
    faceMaps = all;
    faceTexels = faceMaps[faceIdx] ? faceMaps[faceIdx].texels : null;
    preview.setFaces(photo.faces.map((f, i) => ({ window: f.window, ...all[i], maxAlbedo: f.max_albedo })));
  }

  // Shows face `i` for editing (its own edit kept; no history step).
  function showFace(i) {
    if (i !== faceIdx) selectedLight = -1;
    faceIdx = i;
    $('face').value = i;
    faceTexels = faceMaps[i] ? faceMaps[i].texels : null;
    state = edits[i] || fresh(estimate(i));
    edits[i] = state;
  }
  async function selectFace(i) {
    showFace(i);
    drawPresetThumbs();
    drawNow();
  }
  // "Relight: the face / the whole head / the person": the regions and the default are the
  // server's (the library's), the region is the photo's (its maps), the edits are kept.
  const REGION_WORDS = { face: 'the face', head: 'the whole head', person: 'the person' };
  const SHADOW_WORDS = { off: 'no cast shadows', soft: 'soft shadows', hard: 'shadows of the main light' };
  function showRegions(info) {
    const sel = $('region');
    if (!info.regions) return;
    if (sel.options.length !== info.regions.length) {
      sel.textContent = '';
      for (const r of info.regions) {
        const o = new Option(REGION_WORDS[r.name] || r.name, r.name);
        o.title = r.describe + (r.name === info.default_region ? ' (the default)' : '');
        sel.add(o);
      }
    }
    sel.value = info.region;
    sel.disabled = false;
  }
  $('region').addEventListener('change', async () => {
    if (!photo) return;
    const region = $('region').value, t0 = performance.now();
    wantedRegion = region;
    status(`finding ${REGION_WORDS[region] || region}…`, 'busy');
    try {
      const info = await (await api(`/api/photo/${photo.id}/region?region=${encodeURIComponent(region)}`, { method: 'POST' })).json();
      await showPhoto(info, t0, false, keptEdits());
      save();
      status(`relighting ${REGION_WORDS[info.region] || info.region}`);
      studio.regions++;
    } catch (e) { fail('cannot change what is relit', e); showRegions(photo); }
  });
  $('face').addEventListener('change', () => selectFace(Number($('face').value)).catch((e) => fail('cannot select the face', e)));
  // The light behind the head: the open photo's faces estimated again (the photo is not sent
  // again, so this works for the photo given on the command line and after a reload too).
  $('back').addEventListener('change', () => { if (photo) reestimate($('back').value, $('shadows').value); });
  $('shadows').addEventListener('change', () => { if (photo) reestimate($('back').value, $('shadows').value); });

  // ---------- zoom and pan ----------
  // The preview is shown at `view.scale` CSS pixels per preview pixel, its top left corner at
  // (view.x, view.y) in the view; "fit" fills the view (up to 100 %). 100 % is one photo pixel
  // per device pixel: when the preview has fewer pixels than that, the part of the photo in
  // sight is fetched at the resolution it needs (`/view`, up to full resolution) and drawn by
  // the same shader on a second canvas over the preview (`detail`).
  const view = { fit: true, scale: 1, x: 0, y: 0, ox: 0, oy: 0, ow: 1 };
  const ZOOMS = [10, 25, 33.33, 50, 66.67, 100, 150, 200, 300, 400, 800, 1600];
  const dpr = () => devicePixelRatio || 1;
  const BAR = 34; // the zoom bar and hint under the photo, CSS pixels
  function viewBox() {
    const v = $('view');
    return { w: Math.max(v.clientWidth, 32), h: Math.max(v.clientHeight - BAR, 32) };
  }
  const percentOf = (scale) => (photo ? (scale * dpr() * 100) / photo.preview.factor : 100);
  const scaleOf = (percent) => (photo ? ((percent / 100) * photo.preview.factor) / dpr() : 1);
  function fitScale() {
    const b = viewBox();
    return Math.min((b.w - 16) / photo.preview.width, (b.h - 16) / photo.preview.height, scaleOf(100));
  }
  function applyView() {
    if (!photo) return;
    const b = viewBox(), pw = photo.preview.width, ph = photo.preview.height;
    if (view.fit) view.scale = fitScale();
    const W = pw * view.scale, H = ph * view.scale;
    // Smaller than the view: centred; larger: no empty band at its sides.
    view.x = W <= b.w ? (b.w - W) / 2 : clamp(view.x, b.w - W, 0);
    view.y = H <= b.h ? (b.h - H) / 2 : clamp(view.y, b.h - H, 0);
    // On whole device pixels of the page (the view itself may start between two), so that
    // 100 % maps each photo pixel onto one screen pixel.
    const vr = $('view').getBoundingClientRect();
    view.x = Math.round((vr.left + view.x) * dpr()) / dpr() - vr.left;
    view.y = Math.round((vr.top + view.y) * dpr()) / dpr() - vr.top;
    const c = $('preview'), st = $('stage');
    c.style.width = `${W}px`;
    c.style.height = `${H}px`;
    // Placed by left / top, not a transform: a translated layer was resampled (up to 84/255 off
    // at 100 %, measured by the browser test).
    st.style.left = `${view.x}px`;
    st.style.top = `${view.y}px`;
    st.classList.toggle('pixels', percentOf(view.scale) > 100.5);
    // The overlay covers the part of the photo in sight, at screen resolution (a canvas the size
    // of the whole view would cost the compositor a frame's time on a software renderer).
    const vh = $('view').clientHeight;
    const ox0 = Math.max(0, view.x), oy0 = Math.max(0, view.y);
    const ox1 = Math.min(b.w, view.x + W), oy1 = Math.min(vh, view.y + H);
    Object.assign(view, { ox: ox0, oy: oy0, ow: Math.max(1, ox1 - ox0) });
    const o = overlay;
    Object.assign(o.style, { left: `${ox0}px`, top: `${oy0}px`, width: `${Math.max(1, ox1 - ox0)}px`, height: `${Math.max(1, oy1 - oy0)}px` });
    const ow = Math.max(1, Math.round((ox1 - ox0) * dpr())), oh = Math.max(1, Math.round((oy1 - oy0) * dpr()));
    if (o.width !== ow || o.height !== oh) { o.width = ow; o.height = oh; }
    const pct = percentOf(view.scale);
    $('zoomlevel').textContent = `${pct >= 10 ? Math.round(pct) : pct.toFixed(1)} %${view.fit ? ' (fit)' : ''}`;
    positionDetail();
    wantDetail();
    drawOverlay();
  }
  // Zoom to `percent` keeping the photo's point under (cx, cy) (view CSS pixels; default: the
  // view's centre) where it is.
  function zoomTo(percent, cx, cy) {
    if (!photo) return;
    const b = viewBox();
    if (cx === undefined) { cx = b.w / 2; cy = b.h / 2; }
    const lo = Math.min(percentOf(fitScale()), 100), p = clamp(percent, lo, 1600);
    const s2 = scaleOf(p);
    const ix = (cx - view.x) / view.scale, iy = (cy - view.y) / view.scale;
    view.fit = false;
    view.scale = s2;
    view.x = cx - ix * s2;
    view.y = cy - iy * s2;
    applyView();
    studio.zooms++;
  }
  function zoomStep(dir, cx, cy) {
    const p = percentOf(view.scale);
    const next = dir > 0 ? ZOOMS.find((z) => z > p * 1.01) : [...ZOOMS].reverse().find((z) => z < p / 1.01);
    if (next === undefined) return zoomTo(dir > 0 ? 1600 : 0, cx, cy);
    zoomTo(next, cx, cy);
  }
  function zoomFit() { view.fit = true; applyView(); studio.zooms++; }
  const fitPreview = applyView;
  $('zoomin').addEventListener('click', () => zoomStep(1));
  $('zoomout').addEventListener('click', () => zoomStep(-1));
  $('zoomfit').addEventListener('click', zoomFit);
  $('zoom100').addEventListener('click', () => zoomTo(100));
  $('view').addEventListener('wheel', (ev) => {
    if (!photo) return;
    ev.preventDefault();
    const r = $('view').getBoundingClientRect();
    // A notch of a mouse wheel (100) is about 1.25 ×; a touchpad's small steps zoom smoothly.
    const k = Math.exp(-clamp(ev.deltaY, -300, 300) * 0.00223);
    zoomTo(percentOf(view.scale) * k, ev.clientX - r.left, ev.clientY - r.top);
  }, { passive: false });
  $('hand').addEventListener('click', () => {
    const on = $('hand').getAttribute('aria-pressed') !== 'true';
    $('hand').setAttribute('aria-pressed', String(on));
    $('view').classList.toggle('panning', on || spaceDown);
  });
  // Panning: drag with the hand tool, with the space bar held, or with the middle button.
  let pan = null;
  overlay.addEventListener('pointerdown', (ev) => {
    if (!photo || !(panning() || ev.button === 1)) return;
    ev.preventDefault();
    pan = { x: ev.clientX, y: ev.clientY, vx: view.x, vy: view.y };
    overlay.setPointerCapture(ev.pointerId);
  });
  overlay.addEventListener('pointermove', (ev) => {
    if (!pan) return;
    view.fit = false;
    view.x = pan.vx + ev.clientX - pan.x;
    view.y = pan.vy + ev.clientY - pan.y;
    applyView();
  });
  const endPan = () => { if (pan) { pan = null; studio.pans++; } };
  overlay.addEventListener('pointerup', endPan);
  overlay.addEventListener('pointercancel', endPan);

  // The detail: the part of the photo in sight at the resolution the zoom needs.
  const detail = { preview: null, ready: false, gen: 0, timer: null, key: '' };
  function detailNeed() {
    if (!photo || photo.preview.factor <= 1) return null;
    // Only when the preview is shown visibly larger than its own pixels.
    if (view.scale * dpr() <= 1.1) return null;
    const p = percentOf(view.scale);
    const k = Math.max(1, Math.floor(100 / p + 1e-6));
    if (k >= photo.preview.factor) return null;
    const f = photo.preview.factor, b = viewBox();
    // What is in sight, in photo pixels, with a quarter more on every side for small pans.
    const x0 = (-view.x / view.scale) * f, y0 = (-view.y / view.scale) * f;
    const w = (b.w / view.scale) * f, h = (($('view').clientHeight) / view.scale) * f;
    const mx = w / 4, my = h / 4;
    let ax = Math.max(0, Math.floor(x0 - mx)), ay = Math.max(0, Math.floor(y0 - my));
    let bx = Math.min(photo.width, Math.ceil(x0 + w + mx)), by = Math.min(photo.height, Math.ceil(y0 + h + my));
    // The server's limit: 4096 pixels a side at this factor.
    const lim = 4000 * k;
    if (bx - ax > lim) { const c = (ax + bx) / 2; ax = Math.max(0, Math.floor(c - lim / 2)); bx = Math.min(photo.width, ax + lim); }
    if (by - ay > lim) { const c = (ay + by) / 2; ay = Math.max(0, Math.floor(c - lim / 2)); by = Math.min(photo.height, ay + lim); }
    if (bx <= ax || by <= ay) return null;
    return { k, x: ax, y: ay, w: bx - ax, h: by - ay, sight: [x0, y0, x0 + w, y0 + h] };
  }
  function wantDetail() {
    const need = detailNeed();
    if (!need) { detail.ready = false; positionDetail(); return; }
    // The detail in hand still covers what is in sight at this resolution: keep it.
    if (detail.ready && detail.k === need.k && detail.id === photo.id) {
      const f = detail.k, [sx0, sy0, sx1, sy1] = need.sight;
      const dx0 = detail.x0 * f, dy0 = detail.y0 * f, dx1 = (detail.x0 + detail.w) * f, dy1 = (detail.y0 + detail.h) * f;
      if (sx0 >= dx0 - 1 && sy0 >= dy0 - 1 && (Math.min(sx1, photo.width) <= dx1 + 1) && (Math.min(sy1, photo.height) <= dy1 + 1)) return;
    }
    clearTimeout(detail.timer);
    detail.timer = setTimeout(() => fetchDetail(need), 120);
  }
  async function fetchDetail(need) {
    const gen = ++detail.gen, id = photo.id;
    try {
      const res = await api(`/api/photo/${id}/view?x=${need.x}&y=${need.y}&w=${need.w}&h=${need.h}&factor=${need.k}`);
      const buf = await res.arrayBuffer();
      if (gen !== detail.gen || !photo || photo.id !== id) return;
      const h = (k) => Number(res.headers.get(k));
      const w = h('x-width'), ht = h('x-height'), n = h('x-faces');
      const rgba = new Uint8Array(buf, 0, w * ht * 4);
      let o = w * ht * 4;
      const faces = [];
      for (let i = 0; i < n; i++) {
        const win = Array.from(new Uint32Array(buf.slice(o, o + 16)));
        o += 16;
        const c = win[2] * win[3];
        faces.push({ window: win, ...facePlanes(buf, o, c), maxAlbedo: photo.faces[i].max_albedo, grid: faceMaps[i] ? faceMaps[i].grid : null });
        o += 4 * PLANE_FLOATS * c;
      }
      if (!detail.preview) detail.preview = new Preview($('detail'), shaders.vs, shaders.fs);
      detail.preview.setPhoto(w, ht, rgba);
      detail.preview.setFaces(faces);
      Object.assign(detail, { ready: true, id, k: h('x-factor'), x0: h('x-x0'), y0: h('x-y0'), w, h: ht });
      positionDetail();
      drawNow();
      studio.details++;
    } catch (e) { fail('cannot show this part of the photo at full size', e); }
  }
  function positionDetail() {
    const c = $('detail');
    if (!detail.ready || !photo || detail.id !== photo.id || !detailNeed()) { c.style.display = 'none'; return; }
    const k = (detail.k / photo.preview.factor) * view.scale; // CSS pixels per detail pixel
    c.style.display = 'block';
    c.style.left = `${detail.x0 * k}px`;
    c.style.top = `${detail.y0 * k}px`;
    c.style.width = `${detail.w * k}px`;
    c.style.height = `${detail.h * k}px`;
  }
  function drawDetail(list, split) {
    if (!detail.ready || !photo || detail.id !== photo.id || $('detail').style.display === 'none') return;
    detail.preview.draw(list, (split * photo.preview.factor) / detail.k - detail.x0);
  }
  let resizeTimer = null;
  async function sharpen() {
    if (!photo || photo.preview.factor <= 1) return;
    const want = sideForWindow();
    if (want <= Math.max(photo.preview.width, photo.preview.height) * 1.02) return;
    try {
      const info = await (await api(`/api/photo/${photo.id}/resize?side=${want}`, { method: 'POST' })).json();
      if (!photo || info.id !== photo.id) return;
      await loadPreview(info);
      await loadFaceMaps();
      studio.photo = info;
      studio.resizes++;
      $('hint').textContent = `${info.width}×${info.height}, preview ${info.preview.width}×${info.preview.height}`;
      drawNow();
    } catch (e) { fail('cannot resize the preview', e); }
  }
  addEventListener('resize', () => {
    fitPreview();
    clearTimeout(resizeTimer);
    resizeTimer = setTimeout(sharpen, 250);
  });

  async function copyLight(f) {
    if (!photo) return status('open a photo first, then copy another photo’s light onto it', 'error');
    status(`estimating the light of ${f.name}…`, 'busy');
    try {
      const keep = $('keep').value;
      const res = await api(`/api/photo/${photo.id}/face/${faceIdx}/reference?keep=${keep}&back=${$('back').value}&shadows=${$('shadows').value}`, { method: 'POST', body: f });
      const { sh } = await res.json();
      selectedLight = -1;
      commit(fresh(sh));
      status(`light copied from ${f.name}`);
    } catch (e) { fail(`cannot copy the light of ${f.name}`, e); }
  }
  // `keepEdits`: the HDR turned again (the lights, fill and warmth on top of it stay).
  async function lightWithHdr(f, yaw = Number($('hdryaw').value) || 0, keepEdits = false) {
    if (!photo) return status('open a photo first, then light it with an HDR', 'error');
    status(`projecting ${f.name}…`, 'busy');
    try {
      // The projection at yaw 0, tinted by the skin, unscaled: turned and scaled here.
      const res = await api(`/api/photo/${photo.id}/face/${faceIdx}/hdr?yaw=0&intensity=1`, { method: 'POST', body: f });
      const { sh } = await res.json();
      hdrFile = f;
      const base = hdrTurnedBase(sh, yaw);
      const next = keepEdits ? copy() : fresh(base);
      next.base = base;
      next.hdr = { kind: 'upload', name: f.name, yaw, sh0: sh };
      if (!keepEdits) selectedLight = -1;
      commit(next);
      studio.hdrs++;
      status(`lit by ${f.name} (turned ${yaw}°)`);
    } catch (e) { fail(`cannot use ${f.name}`, e); }
  }
  $('hdryaw').addEventListener('change', () => {
    drawPresetThumbs();
    const yaw = Number($('hdryaw').value) || 0;
    const h = state.hdr;
    if (!h) return status('the turn applies to the next HDR you choose or load');
    if (h.kind === 'preset' || h.sh0) {
      const next = copy();
      next.base = h.kind === 'preset' ? hdrPresetBase(h.name, yaw) : hdrTurnedBase(h.sh0, yaw);
      next.hdr.yaw = yaw;
      commit(next);
      studio.hdrs++;
      status(`${h.name} turned ${yaw}°`);
    } else if (hdrFile && hdrFile.name === h.name) lightWithHdr(hdrFile, yaw, true);
    else status(`load ${h.name} again to turn it (an HDR is not kept across a reload)`, 'error');
  });
  async function loadLightingFile(f) {
    if (!photo) return status('open a photo first, then load a lighting file for it', 'error');
    status(`reading ${f.name}…`, 'busy');
    try {
      const res = await api(`/api/photo/${photo.id}/face/${faceIdx}/light`, {
        method: 'POST', headers: { 'content-type': 'application/json' }, body: f,
      });
      const { sh } = await res.json();
      selectedLight = -1;
      commit(fresh(sh));
      status(`lighting loaded from ${f.name}`);
    } catch (e) { fail(`cannot load ${f.name}`, e); }
  }

  const isHdr = (f) => /\.(hdr|exr)$/i.test(f.name);
  $('open').addEventListener('change', (e) => { const f = e.target.files[0]; e.target.value = ''; if (f) (isHdr(f) ? lightWithHdr(f) : isLighting(f) ? loadLightingFile(f) : openPhoto(f)); });
  $('reference').addEventListener('change', (e) => { const f = e.target.files[0]; e.target.value = ''; if (f) copyLight(f); });
  $('hdr').addEventListener('change', (e) => { const f = e.target.files[0]; e.target.value = ''; if (f) lightWithHdr(f); });
  $('lightfile').addEventListener('change', (e) => { const f = e.target.files[0]; e.target.value = ''; if (f) loadLightingFile(f); });
  const isLighting = (f) => /\.json$/i.test(f.name);

  // Drops: an HDR lights the photo; a photo dropped on "Copy light" lends its light; any other
  // photo is opened.
  document.addEventListener('dragover', (e) => e.preventDefault());
  document.addEventListener('drop', (e) => {
    e.preventDefault();
    const f = e.dataTransfer.files[0];
    if (!f) return;
    if (isHdr(f)) lightWithHdr(f);
    else if (isLighting(f)) loadLightingFile(f);
    else if (e.target.closest && e.target.closest('#refbox, #spherebox')) copyLight(f);
    else openPhoto(f);
  });

  // Panning (space held, or the hand tool): see the zoom section; no light is placed then.
  let spaceDown = false;
  const panning = () => spaceDown || ($('hand') && $('hand').getAttribute('aria-pressed') === 'true');

  // ---------- lights placed on the photo ----------
  // A click on the face edited puts the selected light (or a new one) where the face's surface
  // faces it: the light's direction is the face's normal under the pointer (the maps the shader
  // reads), so the brightest spot lands where one clicked. Off the face's skin the direction comes
  // from the point's place in the face's box (its centre faces the camera, the box's edge is 90°
  // to the side, twice as far out is 150°: behind the head). A ring marks each light where its
  // direction meets the face and can be dragged again; it is the same light the ball moves.
  const MARKER_RADIUS = 8; // screen pixels
  function faceBoxOf(i) {
    const k = photo.preview.factor;
    return photo.faces[i].bbox.map((v) => v / k);
  }
  function dirAt([x, y]) {
    const [wx, wy, ww, wh] = photo.faces[faceIdx].window;
    const tx = Math.floor(x) - wx, ty = Math.floor(y) - wy;
    if (faceTexels && tx >= 0 && ty >= 0 && tx < ww && ty < wh) {
      const o = 4 * (ty * ww + tx);
      if (faceTexels[o + 3] >= 0.5) return SH.normalize([faceTexels[o], faceTexels[o + 1], faceTexels[o + 2]]);
    }
    const [bx, by, bw, bh] = faceBoxOf(faceIdx);
    const u = (x - (bx + bw / 2)) / (bw / 2), v = -(y - (by + bh / 2)) / (bh / 2);
    const r = Math.hypot(u, v);
    if (r <= 1) return SH.normalize([u, v, Math.sqrt(Math.max(0, 1 - r * r))]);
    const t = ((90 + 60 * Math.min(r - 1, 1)) * Math.PI) / 180;
    return [(u / r) * Math.sin(t), (v / r) * Math.sin(t), Math.cos(t)];
  }
  // Where a light's ring goes: where it was put on the photo, for a light placed or dragged
  // there; else the face's point whose normal is nearest its direction (within 10°), looked for
  // inside the face's box first (the whole head's surface faces every way, and a ring on the
  // collar or the hair is not where a person looks for the light on the face), then over the
  // rest of its maps; else the inverse of dirAt's box rule. `behind`: the light is behind the head.
  const markerCache = new Map(); // the search over the face's texels, once per direction
  const placedAt = new Map(); // face, photo and direction → the point it was put at
  const placedKey = (dir) => `${faceIdx} ${photo.id} ${dir.join()}`;
  function placeLight(i, p) {
    const dir = dirAt(p);
    state.lights[i].dir = dir;
    if (placedAt.size > 256) placedAt.clear();
    placedAt.set(placedKey(dir), { x: p[0], y: p[1], behind: dir[2] < 0 });
  }
  function markerAt(dir) {
    const placed = placedAt.get(placedKey(dir));
    if (placed) return placed;
    const key = `${faceIdx} ${photo.id} ${mapsGen} ${dir.join()}`;
    let at = markerCache.get(key);
    if (!at) {
      if (markerCache.size > 64) markerCache.clear();
      at = findMarker(dir);
      markerCache.set(key, at);
    }
    return at;
  }
  function findMarker(dir) {
    const d = SH.normalize(dir);
    const [wx, wy, ww, wh] = photo.faces[faceIdx].window;
    const [bx, by, bw, bh] = faceBoxOf(faceIdx);
    // The nearest normal over texels [x0, x1) × [y0, y1) of the window, if within 10°.
    // `step`: every texel in the box (a light put on the photo has its normal at one texel,
    // and the head's surface may face the same way a few texels off), every other one over a
    // large window.
    const nearest = (x0, y0, x1, y1, step) => {
      let best = -2, bi = -1;
      for (let ty = Math.max(0, y0); ty < Math.min(wh, y1); ty += step) {
        for (let tx = Math.max(0, x0); tx < Math.min(ww, x1); tx += step) {
          const o = 4 * (ty * ww + tx);
          if (faceTexels[o + 3] < 0.5) continue;
          const dot = faceTexels[o] * d[0] + faceTexels[o + 1] * d[1] + faceTexels[o + 2] * d[2];
          if (dot > best) { best = dot; bi = ty * ww + tx; }
        }
      }
      return bi >= 0 && best >= Math.cos((10 * Math.PI) / 180) ? { x: wx + (bi % ww) + 0.5, y: wy + Math.floor(bi / ww) + 0.5, behind: false } : null;
    };
    if (faceTexels) {
      const inBox = nearest(Math.floor(bx - wx), Math.floor(by - wy), Math.ceil(bx + bw - wx), Math.ceil(by + bh - wy), 1);
      const found = inBox || nearest(0, 0, ww, wh, ww * wh > 40000 ? 2 : 1);
      if (found) return found;
    }
    const s = Math.hypot(d[0], d[1]);
    let r = s;
    if (d[2] < 0) r = 1 + Math.min(((Math.acos(Math.max(-1, d[2])) * 180) / Math.PI - 90) / 60, 1);
    const ux = s > 1e-9 ? d[0] / s : 0, uy = s > 1e-9 ? d[1] / s : 0;
    return { x: bx + bw / 2 + ux * r * (bw / 2), y: by + bh / 2 - uy * r * (bh / 2), behind: d[2] < 0 };
  }
  // Preview pixels per screen pixel of the overlay.
  function overlayScale() { return 1 / Math.max(view.scale, 1e-9); }
  function drawLightMarkers() {
    if (!photo || showOriginal || !photo.faces[faceIdx]) return;
    const px = overlayScale();
    state.lights.forEach((l, i) => {
      const m = markerAt(l.dir);
      const sel = i === selectedLight;
      octx.setLineDash(m.behind ? [3 * px, 3 * px] : []);
      // A dark ring under a yellow one: seen on light and dark skin alike.
      for (const [w, c] of [[(sel ? 5 : 4) * px, 'rgba(0,0,0,0.55)'], [(sel ? 3 : 2) * px, m.behind ? 'rgba(255,210,74,0.6)' : 'rgb(255,210,74)']]) {
        octx.beginPath();
        octx.arc(m.x, m.y, MARKER_RADIUS * px, 0, 2 * Math.PI);
        octx.lineWidth = w;
        octx.strokeStyle = c;
        octx.stroke();
      }
      octx.setLineDash([]);
    });
  }
  function markerHit(p) {
    const px = overlayScale();
    let hit = -1, dist = Infinity;
    state.lights.forEach((l, i) => {
      const m = markerAt(l.dir);
      const d = Math.hypot(m.x - p[0], m.y - p[1]);
      if (d <= (MARKER_RADIUS + 6) * px && d < dist) { hit = i; dist = d; }
    });
    return hit;
  }
  let lightDrag = null;
  function onFace(p) {
    if (!photo || !photo.faces[faceIdx]) return false;
    const [bx, by, bw, bh] = faceBoxOf(faceIdx);
    const [cx, cy] = [bx + bw / 2, by + bh / 2];
    // The box and a margin around it (lights just off the face, or behind the head).
    return Math.abs(p[0] - cx) <= bw && Math.abs(p[1] - cy) <= bh;
  }
  function placingOk(ev) {
    return photo && !$('brush').checked && !panning(ev) && ev.button === 0;
  }
  overlay.addEventListener('pointerdown', (ev) => {
    if (!placingOk(ev) || pan) return;
    const p = toPreviewPx(ev);
    let hit = markerHit(p);
    if (hit < 0) {
      // A click on another face's box edits that face (the click handler); a click on the face
      // being edited places a light.
      const other = faceAt(p);
      if (photo.faces.length > 1 && other >= 0 && other !== faceIdx) return;
      if (!onFace(p)) return;
    }
    const before = JSON.stringify(state);
    if (hit < 0) {
      if (selectedLight >= 0 && selectedLight < state.lights.length) hit = selectedLight;
      else {
        // Its direction: placeLight's, below.
        state.lights.push({ dir: [0, 0, 1], color: [1, 1, 1], intensity: 0.5, softness: 0 });
        hit = state.lights.length - 1;
      }
    }
    selectedLight = hit;
    placeLight(hit, p);
    lightDrag = { light: hit, before, moved: false };
    overlay.setPointerCapture(ev.pointerId);
    if (pendingEvent === null) pendingEvent = ev.timeStamp;
    refresh();
  });
  overlay.addEventListener('pointermove', (ev) => {
    if (!lightDrag) return;
    if (pendingEvent === null) pendingEvent = ev.timeStamp;
    lightDrag.moved = true;
    placeLight(lightDrag.light, toPreviewPx(ev));
    refresh();
  });
  const endLightDrag = () => {
    if (!lightDrag) return;
    const now = copy();
    state = JSON.parse(lightDrag.before);
    lightDrag = null;
    suppressClick = true;
    setTimeout(() => { suppressClick = false; }, 0);
    commit(now);
    studio.photoDrags++;
  };
  let suppressClick = false;
  overlay.addEventListener('pointerup', endLightDrag);
  overlay.addEventListener('pointercancel', endLightDrag);

  // ---------- brush ----------
  function brushFactor() {
    const s = Number($('strength').value);
    switch ($('effect').value) {
      case 'brighter': return [1 + s, 1 + s, 1 + s];
      case 'darker': return [1 / (1 + s), 1 / (1 + s), 1 / (1 + s)];
      case 'warmer': return [1 + 0.5 * s, 1, 1 / (1 + 0.5 * s)];
      case 'cooler': return [1 / (1 + 0.5 * s), 1, 1 + 0.5 * s];
      default: {
        const hex = $('brushcolour').value;
        const c = [1, 3, 5].map((k) => parseInt(hex.slice(k, k + 2), 16) / 255 + 0.02);
        const m = (c[0] + c[1] + c[2]) / 3;
        return c.map((v) => Math.pow(v / m, s));
      }
    }
  }
  function toPreviewPx(ev) {
    const r = $('preview').getBoundingClientRect();
    return [((ev.clientX - r.left) / r.width) * photo.preview.width, ((ev.clientY - r.top) / r.height) * photo.preview.height];
  }
  $('brush').addEventListener('change', () => overlay.classList.toggle('brush', $('brush').checked));
  // A click on a face's box edits that face (when not painting).
  overlay.addEventListener('click', (ev) => {
    if (suppressClick || $('brush').checked || !photo || photo.faces.length < 2) return;
    const i = faceAt(toPreviewPx(ev));
    if (i >= 0 && i !== faceIdx) selectFace(i).catch((e) => fail('cannot select the face', e));
  });
  overlay.addEventListener('pointermove', (ev) => {
    const p = photo ? toPreviewPx(ev) : null;
    const brushing = stroke || $('brush').checked || !photo;
    overlay.classList.toggle('grab', !brushing && !lightDrag && markerHit(p) >= 0);
    overlay.classList.toggle('place', !brushing && !lightDrag && onFace(p) && !(photo.faces.length > 1 && faceAt(p) >= 0 && faceAt(p) !== faceIdx));
    if (brushing || photo.faces.length < 2) { overlay.classList.remove('pick'); return; }
    overlay.classList.toggle('pick', faceAt(p) >= 0 && faceAt(p) !== faceIdx);
  });
  overlay.addEventListener('pointerdown', (ev) => {
    if (!$('brush').checked || !photo || panning() || ev.button !== 0) return;
    // The radius slider is in screen pixels; the server wants preview pixels.
    const radius = Number($('radius').value) * overlayScale();
    stroke = { points: [toPreviewPx(ev)], radius, factor: brushFactor() };
    overlay.setPointerCapture(ev.pointerId);
    drawOverlay();
  });
  overlay.addEventListener('pointermove', (ev) => {
    if (!stroke) return;
    stroke.points.push(toPreviewPx(ev));
    drawOverlay();
  });
  // Strokes are solved one after the other, each on the lighting the one before it left: a
  // stroke begun while the previous one is still being solved is neither lost nor solved on
  // stale lighting.
  let brushQueue = Promise.resolve();
  overlay.addEventListener('pointerup', () => {
    if (!stroke) return;
    const s = stroke;
    stroke = null;
    drawOverlay();
    const face = faceIdx, id = photo.id;
    brushQueue = brushQueue.then(async () => {
      status('solving the brush…', 'busy');
      try {
        const res = await api(`/api/photo/${id}/face/${face}/brush`, {
          method: 'POST', headers: { 'content-type': 'application/json' },
          body: JSON.stringify({ sh: finalSh(), strokes: [s] }),
        });
        const { sh } = await res.json();
        if (photo && photo.id === id && faceIdx === face) {
          commit(fresh(sh));
          status('brush applied');
        }
        studio.brushes++;
      } catch (e) { fail('cannot apply the brush', e); }
    });
  });

  // ---------- compare ----------
  $('split').addEventListener('change', refresh);
  $('splitpos').addEventListener('input', refresh);
  const hold = (on) => { showOriginal = on; refresh(); };
  $('original').addEventListener('pointerdown', () => hold(true));
  $('original').addEventListener('pointerup', () => hold(false));
  $('original').addEventListener('pointerleave', () => hold(false));

  document.addEventListener('keydown', (e) => {
    if (e.target.tagName === 'INPUT' && e.target.type !== 'range' && e.target.type !== 'checkbox') return;
    if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === 'z') { e.preventDefault(); e.shiftKey ? redoStep() : undoStep(); }
    else if ((e.ctrlKey || e.metaKey) && e.key.toLowerCase() === 'y') { e.preventDefault(); redoStep(); }
    else if (e.key === 'b' || e.key === 'B') { showOriginal = !showOriginal; refresh(); }
    else if (e.ctrlKey || e.metaKey || e.altKey || (e.target.tagName === 'INPUT' && e.target.type === 'range')) { /* the slider's own keys */ }
    else if (e.key === '+' || e.key === '=') { e.preventDefault(); zoomStep(1); }
    else if (e.key === '-' || e.key === '_') { e.preventDefault(); zoomStep(-1); }
    else if (e.key === '0') { e.preventDefault(); zoomFit(); }
    else if (e.key === '1') { e.preventDefault(); zoomTo(100); }
    else if (e.key === ' ' && !e.repeat && !['BUTTON', 'SELECT', 'INPUT', 'SUMMARY'].includes(e.target.tagName)) {
      e.preventDefault();
      spaceDown = true;
      $('view').classList.add('panning');
    }
  });
  document.addEventListener('keyup', (e) => {
    if (e.key === ' ') { spaceDown = false; $('view').classList.toggle('panning', panning()); }
  });
  addEventListener('blur', () => { spaceDown = false; $('view').classList.toggle('panning', panning()); });
  $('undo').addEventListener('click', undoStep);
  $('redo').addEventListener('click', redoStep);

  // ---------- export ----------
  function download(blob, name) {
    const a = document.createElement('a');
    a.href = URL.createObjectURL(blob);
    a.download = name;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
  }
  async function exportNow() {
    if (!photo) return;
    // A photo still being completed is exported with the maps the preview will have.
    if (completion) await completion;
    const faces = exportList();
    status(`relighting ${photo.width}×${photo.height} (${faces.length} face${faces.length === 1 ? '' : 's'})…`, 'busy');
    try {
      const res = await api(`/api/photo/${photo.id}/export`, {
        method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ faces, repair: $('repair').value }),
      });
      const fileName = (r, fallback) => ((r.headers.get('content-disposition') || '').match(/filename="([^"]+)"/) || [null, fallback])[1];
      const name = fileName(res, 'relit.png');
      download(await res.blob(), name);
      // The lighting files: `relight apply PHOTO lighting.json --intensity 1 --face N` makes the
      // same face. One per edited face (the face shown when none is edited).
      const lit = faces.length ? faces : [{ face: faceIdx, sh: finalSh() }];
      const names = [];
      for (const { face, sh } of lit) {
        const lf = await api(`/api/photo/${photo.id}/face/${face}/lighting`, {
          method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ sh }),
        });
        let lname = fileName(lf, 'lighting.json');
        if (lit.length > 1) lname = lname.replace(/-lighting\.json$/, `-face${face + 1}-lighting.json`);
        download(await lf.blob(), lname);
        names.push(lname);
      }
      status(`exported ${name} and ${names.join(', ')}`);
    } catch (e) { fail('cannot export', e); }
  }
  $('export').addEventListener('click', exportNow);

  // ---------- for tests and measurements ----------
  const studio = {
    frames: 0, loads: 0, brushes: 0, photoDrags: 0, zooms: 0, pans: 0, details: 0, regions: 0, resizes: 0, hdrs: 0, timings: { eventToFrame: [], parts: [] }, measure: false, lastError: null, photo: null,
    get state() { return state; },
    finalSh: () => finalSh(),
    // Where each light's ring is drawn (preview pixels) and the face's box.
    lightMarkers: () => ({ box: faceBoxOf(faceIdx), rings: state.lights.map((l) => markerAt(l.dir)) }),
    estimate: () => estimate(),
    exportList: () => exportList(),
    edited: () => (photo ? photo.faces.map((_, i) => isEdited(i)) : []),
    get face() { return faceIdx; },
    read: () => { drawNow(); return preview.read(); },
    // Every face's maps fetched and given to the shader again (as a new region or a resize does).
    reloadMaps: () => loadFaceMaps(),
    // The frame as drawn (the photo copied, the ratio's shader over the edited faces' box)
    // against the ratio's shader over the whole canvas, with the split at `split`: where and by
    // how much they differ.
    compareRoutes: (split = 0) => {
      const list = faceList();
      preview.draw(list, split);
      const a = preview.read().data;
      preview.whole = true;
      preview.draw(list, split);
      const b = preview.read().data;
      preview.whole = false;
      drawNow();
      let max = 0, over = 0;
      for (let i = 0; i < a.length; i++) { const d = Math.abs(a[i] - b[i]); if (d > 0) over++; if (d > max) max = d; }
      return { max, over, edited: list.filter((f) => f.on).length };
    },
    // The detail shown at 100 % (or any zoom past the preview): its pixels and where they are.
    readDetail: () => {
      if (!detail.ready || $('detail').style.display === 'none') return null;
      drawNow();
      return { ...detail.preview.read(), x0: detail.x0, y0: detail.y0, k: detail.k };
    },
    get view() { return { ...view, percent: percentOf(view.scale) }; },
    // Preview pixels to the overlay canvas's pixels (tests read the boxes and rings there).
    toOverlay: ([x, y]) => { const t = overlayTransform(); return [t.x + x * t.s, t.y + y * t.s, t.s]; },
    setState: (s) => commit(s),
    // Draws `n` frames with changing yaw and returns ms per frame (GPU included).
    benchmark: (n) => {
      const t0 = performance.now();
      const list = faceList();
      for (let i = 0; i < n; i++) {
        list[faceIdx] = { old: estimate(), now: SH.rotate(state.base, SH.envRotation(i * 3, 0)), on: true };
        preview.draw(list, 0);
        drawDetail(list, 0);
        preview.finish();
        if (detail.ready) detail.preview.finish();
      }
      return (performance.now() - t0) / n;
    },
    // One frame of the shader alone as a drag draws it (in an animation frame, the GPU waited
    // for), under a light turned a little each time: ms. The browser test draws one after each
    // frame of a drag, so the machine's drifting load is in both.
    frameCost: () => new Promise((done) => requestAnimationFrame(() => {
      const t0 = performance.now();
      const list = faceList();
      list[faceIdx] = { old: estimate(), now: SH.rotate(state.base, SH.envRotation(3 * ++costTurn, 0)), on: true };
      preview.draw(list, 0);
      drawDetail(list, 0);
      preview.finish();
      if (detail.ready) detail.preview.finish();
      const ms = performance.now() - t0;
      // The photo's own light again, finished too (no work left to the drag's next frame).
      drawNow();
      preview.finish();
      done(ms);
    })),
  };
  let costTurn = 0;
  window.studio = studio;

  // ---------- start ----------
  (async () => {
    try {
      const [vs, fs] = await Promise.all([getText(`/assets/relight.vert?token=${TOKEN}`), getText(`/assets/relight.frag?token=${TOKEN}`)]);
      shaders.vs = vs; shaders.fs = fs;
      preview = new Preview($('preview'), vs, fs);
      drawSphere(finalSh());
      syncControls(finalSh());
      // A reload: the photo that was open, if the server still has it (with the edit saved for
      // it); else the photo given on the command line.
      let info = null, last = null;
      try { last = localStorage.getItem(LAST_KEY); } catch (_) { /* no storage */ }
      if (last && /^[0-9a-f]{32}$/.test(last)) {
        try { info = await (await api(`/api/photo/${last}`)).json(); } catch (_) { info = null; }
      }
      if (!info) info = await (await api('/api/initial')).json();
      if (info) await showPhoto(info, performance.now(), true);
      // No photo yet: the shaders compiled now rather than in the first photo's first preview.
      else preview.warmUp();
      studio.ready = true;
    } catch (e) { fail('cannot start the editor', e); }
  })();
})();
