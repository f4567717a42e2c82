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
  let faceTexels = null;   // Float32Array of [nx, ny, nz, mask] over the face window
  let file = null;         // the open photo's File, to re-estimate with another back mode
  let preview = null;      // Preview (gl.js)
  let selectedLight = -1;
  let showOriginal = false;
  let activeSlider = null; // the slider being dragged: the only control syncControls leaves alone
  let hdrFile = null;      // the last HDR uploaded (File), to turn it again without a new upload

  // The edited map, in the order and units of `relight edit` (relight::target::edited):
  // rotation, warmth (mired), ambient, lights; ambient and light intensities are in units of the
  // face's mean brightness and carry its skin tint, so a white light stays white on any skin.
  function finalSh(s = state) {
    let sh = SH.rotate(s.base, SH.envRotation(s.yaw, s.pitch));
    if (s.warmth) sh = SH.scaleRgb(sh, SH.warmthFactors(s.warmth));
    const f = photo ? photo.faces[faceIdx] : { tint: [1, 1, 1], level: 1 };
    if (s.ambient) sh = SH.add(sh, SH.scaleRgb(SH.ambient(s.ambient * f.level), f.tint));
    for (const l of s.lights) {
      const unit = SH.light(l.dir, [1, 1, 1], 1, l.softness || 0);
      const peak = Math.max(SH.evalSh(unit, SH.normalize(l.dir))[0], 1e-6);
      const k = (l.intensity * f.level) / peak;
      sh = SH.add(sh, SH.scaleRgb(unit, [0, 1, 2].map((c) => k * l.color[c] * f.tint[c])));
    }
    return sh;
  }
  function estimate() { return photo ? photo.faces[faceIdx].sh : SH.zero(); }

  // Every committed change goes through here: it can be undone.
  function commit(next) {
    undo.push(JSON.stringify(state));
    if (undo.length > 200) undo.shift();
    redo.length = 0;
    state = next;
    save();
    refresh();
  }
  function undoStep() {
    if (!undo.length) return;
    redo.push(JSON.stringify(state));
    state = JSON.parse(undo.pop());
    save();
    refresh();
  }
  function redoStep() {
    if (!redo.length) return;
    undo.push(JSON.stringify(state));
    state = JSON.parse(redo.pop());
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
        t: Date.now(), face: faceIdx, state, undo: undo.slice(-50), redo: redo.slice(-50),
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
    const sh = finalSh();
    if (preview && photo) {
      const split = showOriginal ? preview.width + 1 : ($('split').checked ? Number($('splitpos').value) * preview.width : 0);
      preview.draw(estimate(), sh, split);
      drawOverlay();
    }
    drawSphere(sh);
    syncControls(sh);
    studio.frames++;
    // Event → frame: from the pointer event that changed the light to its pixels drawn (the
    // GPU waited for only while a test measures: a readback stalls the pipeline).
    if (pendingEvent !== null) {
      if (studio.measure && preview) {
        preview.finish();
        studio.timings.eventToFrame.push(performance.now() - pendingEvent);
      }
      pendingEvent = null;
    }
  }
  let pendingEvent = null; // timeStamp of the first pointer event not yet drawn

  // The lit sphere: E'(n) on a unit sphere seen from the camera (or from behind).
  const sphereCanvas = $('sphere');
  const sctx = sphereCanvas.getContext('2d');
  const sphereImg = sctx.createImageData(sphereCanvas.width, sphereCanvas.height);
  const srgb = (v) => 255 * SH.linearToSrgb(v);
  function sphereDir(u, v) {
    // (u, v) in [-1, 1], v up; the visible hemisphere faces the viewer of the sphere.
    const r2 = u * u + v * v;
    if (r2 > 1) return null;
    const z = Math.sqrt(1 - r2);
    return $('viewback').checked ? [-u, v, -z] : [u, v, z];
  }
  // E'(n) × `gain` over the disc of `img` (ImageData), seen from the front or (`back`) behind.
  function paintSphere(img, sh, back, gain = 1) {
    const W = img.width, H = img.height, d = img.data;
    for (let y = 0; y < H; y++) {
      for (let x = 0; x < W; x++) {
        const o = (y * W + x) * 4;
        const u = ((x + 0.5) / W) * 2 - 1, v = 1 - ((y + 0.5) / H) * 2, r2 = u * u + v * v;
        if (r2 > 1) { d[o] = d[o + 1] = d[o + 2] = 0; d[o + 3] = 255; continue; }
        const z = Math.sqrt(1 - r2);
        const e = SH.evalSh(sh, back ? [-u, v, -z] : [u, v, z]);
        d[o] = srgb(gain * e[0]); d[o + 1] = srgb(gain * e[1]); d[o + 2] = srgb(gain * e[2]); d[o + 3] = 255;
      }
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
  function drawOverlay() {
    octx.clearRect(0, 0, overlay.width, overlay.height);
    if (photo && photo.faces.length > 1 && !showOriginal) {
      // Line widths in screen pixels, whatever the preview's scale on screen.
      const r = overlay.getBoundingClientRect();
      const px = r.width > 0 ? overlay.width / r.width : 1;
      faceBoxes().forEach(([bx, by, bw, bh], i) => {
        const sel = i === faceIdx;
        octx.setLineDash(sel ? [] : [4 * px, 3 * px]);
        octx.lineWidth = (sel ? 2 : 1) * px;
        octx.strokeStyle = sel ? 'rgba(255,210,74,0.95)' : 'rgba(255,255,255,0.7)';
        octx.strokeRect(bx, by, bw, bh);
        octx.setLineDash([]);
        octx.fillStyle = sel ? 'rgba(255,210,74,0.95)' : 'rgba(255,255,255,0.8)';
        octx.font = `${Math.round(12 * px)}px system-ui, sans-serif`;
        octx.fillText(String(i + 1), bx + 3 * px, by + 13 * px);
      });
    }
    if ($('split').checked && !showOriginal) {
      const x = Number($('splitpos').value) * overlay.width;
      octx.strokeStyle = 'rgba(255,255,255,0.8)';
      octx.lineWidth = Math.max(1, overlay.width / 600);
      octx.beginPath(); octx.moveTo(x, 0); octx.lineTo(x, overlay.height); octx.stroke();
    }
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
  function syncControls(sh) {
    $('rotation').textContent = `turned ${Math.round(state.yaw)}° sideways, ${Math.round(state.pitch)}° up/down`;
    // Every control shows the state, undo included; only the slider being dragged is left alone.
    for (const b of bound) {
      const v = b.get(state);
      if (b.el !== activeSlider) b.el.value = v;
      b.out.textContent = b.fmt(v);
    }
    if (state.hdr && document.activeElement !== $('hdryaw')) $('hdryaw').value = state.hdr.yaw;
    $('undo').disabled = !undo.length;
    $('redo').disabled = !redo.length;
    markPreset();
    $('export').disabled = !photo;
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
        c.out.textContent = c.fmt(v);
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
  function faceMean(sh) {
    if (!faceTexels) return 1;
    let s = 0, n = 0;
    for (let i = 0; i < faceTexels.length; i += 4) {
      if (faceTexels[i + 3] < 0.5) continue;
      const e = SH.evalSh(sh, [faceTexels[i], faceTexels[i + 1], faceTexels[i + 2]]);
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
      b.setAttribute('aria-pressed', String(on));
      b.classList.toggle('edited', on && edited);
    }
  }
  drawPresetThumbs();
  // An HDR preset turned by `yaw` degrees (as `relight apply ENV --yaw`), as `relight apply ENV
  // --intensity auto` makes it: tinted by the skin, then the face's mean kept.
  function hdrPresetBase(name, yaw) {
    const f = photo ? photo.faces[faceIdx] : { tint: [1, 1, 1] };
    return hdrTurnedBase(SH.scaleRgb(HDR_PRESETS[name], f.tint), yaw);
  }
  // An HDR environment's coefficients at yaw 0 (tinted by the skin) turned by `yaw` degrees and
  // scaled to keep the face's mean (`--intensity auto`). The turn is exact on the 9 coefficients,
  // so an uploaded HDR turns without being uploaded again, also after a reload (they are kept
  // in the state).
  function hdrTurnedBase(sh0, yaw) {
    const target = faceMean(estimate());
    const sh = SH.rotate(sh0, SH.rotY(yaw));
    return SH.scaleRgb(sh, Array(3).fill(target / faceMean(sh)));
  }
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

  async function openPhoto(f) {
    const t0 = performance.now();
    status(`analysing ${f.name}…`, 'busy');
    try {
      const back = $('back').value;
      const res = await api(`/api/photo?back=${encodeURIComponent(back)}&side=${sideForWindow()}&name=${encodeURIComponent(f.name)}`, { method: 'POST', body: f });
      const info = await res.json();
      file = f;
      await showPhoto(info, t0);
    } catch (e) {
      fail(`cannot open ${f.name}`, e);
    }
  }

  async function loadPreview(info) {
    const res = await api(`/api/photo/${info.id}/preview`);
    const rgba = new Uint8Array(await res.arrayBuffer());
    photo = info;
    preview.setPhoto(info.preview.width, info.preview.height, rgba);
    overlay.width = info.preview.width;
    overlay.height = info.preview.height;
    fitPreview();
  }

  // `restore`: put back the edit saved for this photo (a reload), if there is one.
  async function showPhoto(info, t0, restore = false) {
    await loadPreview(info);
    try { localStorage.setItem(LAST_KEY, info.id); } catch (_) { /* no storage: no restore */ }
    const sel = $('face');
    sel.textContent = '';
    info.faces.forEach((fc, i) => {
      const b = fc.bbox.map(Math.round);
      const o = new Option(`${i + 1} of ${info.faces.length}`, i);
      o.title = `${b[2]}×${b[3]} pixels at ${b[0]}, ${b[1]}`;
      sel.add(o);
    });
    const kept = restore ? saved(info.id) : null;
    const face = kept && kept.face < info.faces.length ? kept.face : 0;
    sel.value = face;
    await selectFace(face, true);
    if (kept) {
      state = kept.state;
      undo.length = 0; undo.push(...(kept.undo || []));
      redo.length = 0; redo.push(...(kept.redo || []));
      drawNow();
    }
    preview.finish();
    studio.timings.firstPreviewMs = performance.now() - t0;
    $('hint').textContent = `${info.width}×${info.height}, preview ${info.preview.width}×${info.preview.height}`;
    status(kept ? `${info.name || 'photo'}: your edit is back` : `${info.faces.length} face${info.faces.length > 1 ? 's' : ''} found; first preview in ${Math.round(studio.timings.firstPreviewMs)} ms`);
    studio.photo = info;
    studio.loads++;
  }

  async function loadFaceMaps(i) {
    const res = await api(`/api/photo/${photo.id}/face/${i}/maps`);
    // [nx, ny, nz, mask] per texel, then the skin plane (one float per texel).
    const all = new Float32Array(await res.arrayBuffer());
    const [, , fw, fh] = photo.faces[i].window;
    faceTexels = all.subarray(0, 4 * fw * fh);
    preview.setFace(photo.faces[i].window, faceTexels, all.subarray(4 * fw * fh), photo.faces[i].max_albedo);
  }

  async function selectFace(i, resetLighting) {
    faceIdx = i;
    $('face').value = i;
    await loadFaceMaps(i);
    drawPresetThumbs();
    if (resetLighting) {
      undo.length = 0; redo.length = 0;
      state = fresh(photo.faces[i].sh);
    } else {
      commit(fresh(photo.faces[i].sh));
    }
    drawNow();
  }
  $('face').addEventListener('change', () => selectFace(Number($('face').value), false).catch((e) => fail('cannot select the face', e)));
  $('back').addEventListener('change', () => { if (file) openPhoto(file); });

  // The preview fills the space it has (keeping the photo's shape, up to 100 %: one photo pixel
  // per device pixel), on every window resize; when the window grew past the preview's
  // resolution, a sharper preview is fetched (the analysis is not redone, the edit is kept).
  function fitPreview() {
    if (!photo) return;
    const view = $('view'), hint = $('hint');
    const aw = Math.max(view.clientWidth - 16, 32);
    const ah = Math.max(view.clientHeight - 16 - hint.offsetHeight - 16, 32);
    const pw = photo.preview.width, ph = photo.preview.height;
    const full = photo.preview.factor / (devicePixelRatio || 1);
    const k = Math.min(aw / pw, ah / ph, full);
    const c = $('preview');
    c.style.width = `${Math.max(1, Math.floor(pw * k))}px`;
    c.style.height = `${Math.max(1, Math.floor(ph * k))}px`;
    drawOverlay();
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
      await loadFaceMaps(faceIdx);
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
      const res = await api(`/api/photo/${photo.id}/face/${faceIdx}/reference?keep=${keep}&back=${$('back').value}`, { method: 'POST', body: f });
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
    const r = overlay.getBoundingClientRect();
    return [((ev.clientX - r.left) / r.width) * overlay.width, ((ev.clientY - r.top) / r.height) * overlay.height];
  }
  $('brush').addEventListener('change', () => overlay.classList.toggle('brush', $('brush').checked));
  // A click on a face's box edits that face (when not painting).
  overlay.addEventListener('click', (ev) => {
    if ($('brush').checked || !photo || photo.faces.length < 2) return;
    const i = faceAt(toPreviewPx(ev));
    if (i >= 0 && i !== faceIdx) selectFace(i, false).catch((e) => fail('cannot select the face', e));
  });
  overlay.addEventListener('pointermove', (ev) => {
    if (stroke || $('brush').checked || !photo || photo.faces.length < 2) { overlay.classList.remove('pick'); return; }
    overlay.classList.toggle('pick', faceAt(toPreviewPx(ev)) >= 0);
  });
  overlay.addEventListener('pointerdown', (ev) => {
    if (!$('brush').checked || !photo) return;
    const r = overlay.getBoundingClientRect();
    // The radius slider is in screen pixels; the server wants preview pixels.
    const radius = (Number($('radius').value) * overlay.width) / r.width;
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
  });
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
    status(`relighting ${photo.width}×${photo.height}…`, 'busy');
    try {
      const sh = finalSh();
      const res = await api(`/api/photo/${photo.id}/face/${faceIdx}/export`, {
        method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ sh, repair: $('repair').value }),
      });
      const fileName = (r, fallback) => ((r.headers.get('content-disposition') || '').match(/filename="([^"]+)"/) || [null, fallback])[1];
      const name = fileName(res, 'relit.png');
      download(await res.blob(), name);
      // The lighting file: `relight apply PHOTO lighting.json --intensity 1` makes the same photo.
      const lf = await api(`/api/photo/${photo.id}/face/${faceIdx}/lighting`, {
        method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ sh }),
      });
      const lname = fileName(lf, 'lighting.json');
      download(await lf.blob(), lname);
      status(`exported ${name} and ${lname}`);
    } catch (e) { fail('cannot export', e); }
  }
  $('export').addEventListener('click', exportNow);

  // ---------- for tests and measurements ----------
  const studio = {
    frames: 0, loads: 0, brushes: 0, resizes: 0, hdrs: 0, timings: { eventToFrame: [] }, measure: false, lastError: null, photo: null,
    get state() { return state; },
    finalSh: () => finalSh(),
    estimate: () => estimate(),
    read: () => { drawNow(); return preview.read(); },
    setState: (s) => commit(s),
    // Draws `n` frames with changing yaw and returns ms per frame (GPU included).
    benchmark: (n) => {
      const t0 = performance.now();
      for (let i = 0; i < n; i++) {
        preview.draw(estimate(), SH.rotate(state.base, SH.envRotation(i * 3, 0)), 0);
        preview.finish();
      }
      return (performance.now() - t0) / n;
    },
  };
  window.studio = studio;

  // ---------- start ----------
  (async () => {
    try {
      const [vs, fs] = await Promise.all([getText(`/assets/relight.vert?token=${TOKEN}`), getText(`/assets/relight.frag?token=${TOKEN}`)]);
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
      studio.ready = true;
    } catch (e) { fail('cannot start the editor', e); }
  })();
})();
