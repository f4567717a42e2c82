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
  const fresh = (base) => ({ base: SH.clone(base), yaw: 0, pitch: 0, lights: [], ambient: 0, warmth: 0 });
  let state = fresh(SH.zero());
  const undo = [], redo = [];
  let photo = null;        // the server's answer for the open photo
  let faceIdx = 0;
  let faceTexels = null;   // Float32Array of [nx, ny, nz, mask] over the face window
  let file = null;         // the open photo's File, to re-estimate with another back mode
  let preview = null;      // Preview (gl.js)
  let selectedLight = -1;
  let showOriginal = false;

  // The edited map, in the order and units of `relight edit` (relight::target::edited):
  // rotation, warmth (mired), ambient, lights; ambient and light intensities are in units of the
  // face's mean brightness and carry its skin tint, so a white light stays white on any skin.
  function finalSh(s = state) {
    let sh = SH.rotate(s.base, SH.envRotation(s.yaw, s.pitch));
    if (s.warmth) sh = SH.scaleRgb(sh, SH.warmthFactors(s.warmth));
    const f = photo ? photo.faces[faceIdx] : { tint: [1, 1, 1], level: 1 };
    if (s.ambient) sh = SH.add(sh, SH.scaleRgb(SH.ambient(s.ambient * f.level), f.tint));
    for (const l of s.lights) {
      const unit = SH.light(l.dir, [1, 1, 1], 1);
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
    refresh();
  }
  function undoStep() {
    if (!undo.length) return;
    redo.push(JSON.stringify(state));
    state = JSON.parse(undo.pop());
    refresh();
  }
  function redoStep() {
    if (!redo.length) return;
    undo.push(JSON.stringify(state));
    state = JSON.parse(redo.pop());
    refresh();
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
  }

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
  function drawSphere(sh) {
    const W = sphereCanvas.width, H = sphereCanvas.height, d = sphereImg.data;
    for (let y = 0; y < H; y++) {
      for (let x = 0; x < W; x++) {
        const o = (y * W + x) * 4;
        const n = sphereDir(((x + 0.5) / W) * 2 - 1, 1 - ((y + 0.5) / H) * 2);
        if (!n) { d[o] = d[o + 1] = d[o + 2] = 0; d[o + 3] = 255; continue; }
        const e = SH.evalSh(sh, n);
        d[o] = srgb(e[0]); d[o + 1] = srgb(e[1]); d[o + 2] = srgb(e[2]); d[o + 3] = 255;
      }
    }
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

  // The overlay: the split line and the brush stroke being painted.
  const overlay = $('overlay');
  const octx = overlay.getContext('2d');
  let stroke = null;
  function drawOverlay() {
    octx.clearRect(0, 0, overlay.width, overlay.height);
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
    $('rotation').textContent = `yaw ${Math.round(state.yaw)}°, pitch ${Math.round(state.pitch)}°`;
    if (document.activeElement !== $('ambient')) $('ambient').value = state.ambient;
    if (document.activeElement !== $('warmth')) $('warmth').value = state.warmth;
    $('undo').disabled = !undo.length;
    $('redo').disabled = !redo.length;
    $('export').disabled = !photo;
    renderLights();
    renderCoeffs(sh);
  }

  let lightsKey = '';
  function renderLights() {
    const key = JSON.stringify([state.lights.map((l) => [l.color, l.intensity]), selectedLight]);
    if (key === lightsKey) return;
    lightsKey = key;
    const box = $('lights');
    box.textContent = '';
    state.lights.forEach((l, i) => {
      const div = document.createElement('div');
      div.className = 'light' + (i === selectedLight ? ' selected' : '');
      const col = document.createElement('input');
      col.type = 'color';
      col.value = '#' + l.color.map((c) => Math.round(255 * SH.linearToSrgb(c)).toString(16).padStart(2, '0')).join('');
      col.addEventListener('change', () => {
        const hex = col.value;
        const next = copy();
        next.lights[i].color = [1, 3, 5].map((k) => SH.srgbToLinear(parseInt(hex.slice(k, k + 2), 16) / 255));
        commit(next);
      });
      const dim = document.createElement('input');
      dim.type = 'range'; dim.min = 0; dim.max = 3; dim.step = 0.02; dim.value = l.intensity;
      dim.className = 'intensity';
      let before = null;
      dim.addEventListener('pointerdown', () => { before = JSON.stringify(state); });
      dim.addEventListener('input', () => { state.lights[i].intensity = Number(dim.value); refresh(); });
      dim.addEventListener('change', () => {
        const now = copy();
        if (before) state = JSON.parse(before);
        before = null;
        commit(now);
      });
      const del = document.createElement('button');
      del.textContent = 'Remove';
      del.addEventListener('click', () => {
        const next = copy();
        next.lights.splice(i, 1);
        selectedLight = -1;
        commit(next);
      });
      const label = document.createElement('span');
      label.textContent = `Light ${i + 1} `;
      label.addEventListener('click', () => { selectedLight = i; lightsKey = ''; refresh(); });
      div.append(label, col, dim, del);
      box.append(div);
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

  // Sliders: live while dragging, one undo step per drag.
  function slider(id, field) {
    const el = $(id);
    let before = null;
    el.addEventListener('pointerdown', () => { before = JSON.stringify(state); });
    el.addEventListener('input', () => {
      if (!before) before = JSON.stringify(state);
      state[field] = Number(el.value);
      refresh();
    });
    el.addEventListener('change', () => {
      const now = copy();
      state = JSON.parse(before || JSON.stringify(state));
      before = null;
      commit(now);
    });
  }
  slider('ambient', 'ambient');
  slider('warmth', 'warmth');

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
    n.lights.push({ dir: SH.normalize([-0.5, 0.4, 0.75]), color: [1, 1, 1], intensity: 0.5 });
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
  const presetSel = $('preset');
  for (const name of Object.keys(LIGHT_PRESETS)) presetSel.add(new Option(name, 'light:' + name));
  for (const name of Object.keys(HDR_PRESETS)) presetSel.add(new Option(name + ' (HDR)', 'hdr:' + name));
  presetSel.add(new Option('estimated (the photo’s own)', 'estimate'));
  function applyPreset(value) {
    if (!value) return;
    const target = faceMean(estimate());
    let next;
    if (value === 'estimate') next = fresh(estimate());
    else if (value.startsWith('hdr:')) {
      // As `relight apply ENV --intensity auto`: tinted by the skin, then the face's mean kept.
      const f = photo ? photo.faces[faceIdx] : { tint: [1, 1, 1] };
      const sh = SH.scaleRgb(HDR_PRESETS[value.slice(4)], f.tint);
      next = fresh(SH.scaleRgb(sh, Array(3).fill(target / faceMean(sh))));
    } else {
      const p = LIGHT_PRESETS[value.slice(6)];
      next = fresh(SH.zero());
      next.lights = p.lights.map((l) => ({ ...l, dir: SH.normalize(l.dir) }));
      next.ambient = p.ambient;
      const k = target / faceMean(finalSh(next));
      next.lights.forEach((l) => { l.intensity *= k; });
      next.ambient *= k;
    }
    selectedLight = -1;
    commit(next);
  }
  presetSel.addEventListener('change', () => { applyPreset(presetSel.value); presetSel.value = ''; });

  // ---------- photos ----------
  async function openPhoto(f) {
    const t0 = performance.now();
    status(`analysing ${f.name}…`, 'busy');
    try {
      const back = $('back').value;
      // The preview at screen resolution: the longest side the preview canvas can show
      // (style.css: 100vw − 300 px by 100vh − 90 px) in device pixels. Export stays full size.
      const side = Math.ceil(Math.max(innerWidth - 300, innerHeight - 90, 256) * (devicePixelRatio || 1));
      const res = await api(`/api/photo?back=${encodeURIComponent(back)}&side=${side}`, { method: 'POST', body: f });
      const info = await res.json();
      file = f;
      await showPhoto(info, t0);
    } catch (e) {
      fail(`cannot open ${f.name}`, e);
    }
  }

  async function showPhoto(info, t0) {
    const res = await api(`/api/photo/${info.id}/preview`);
    const rgba = new Uint8Array(await res.arrayBuffer());
    photo = info;
    preview.setPhoto(info.preview.width, info.preview.height, rgba);
    overlay.width = info.preview.width;
    overlay.height = info.preview.height;
    const sel = $('face');
    sel.textContent = '';
    info.faces.forEach((fc, i) => {
      const b = fc.bbox.map(Math.round);
      sel.add(new Option(`${i + 1} of ${info.faces.length} (${b[2]}×${b[3]} at ${b[0]},${b[1]})`, i));
    });
    await selectFace(0, true);
    preview.finish();
    studio.timings.firstPreviewMs = performance.now() - t0;
    $('hint').textContent = `${info.width}×${info.height}, preview ${info.preview.width}×${info.preview.height}`;
    status(`${info.faces.length} face${info.faces.length > 1 ? 's' : ''} found; first preview in ${Math.round(studio.timings.firstPreviewMs)} ms`);
    studio.photo = info;
    studio.loads++;
  }

  async function selectFace(i, resetLighting) {
    faceIdx = i;
    const res = await api(`/api/photo/${photo.id}/face/${i}/maps`);
    // [nx, ny, nz, mask] per texel, then the skin plane (one float per texel).
    const all = new Float32Array(await res.arrayBuffer());
    const [, , fw, fh] = photo.faces[i].window;
    faceTexels = all.subarray(0, 4 * fw * fh);
    preview.setFace(photo.faces[i].window, faceTexels, all.subarray(4 * fw * fh), photo.faces[i].max_albedo);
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
  async function lightWithHdr(f) {
    if (!photo) return status('open a photo first, then light it with an HDR', 'error');
    status(`projecting ${f.name}…`, 'busy');
    try {
      const yaw = Number($('hdryaw').value) || 0;
      const res = await api(`/api/photo/${photo.id}/face/${faceIdx}/hdr?yaw=${yaw}&intensity=auto`, { method: 'POST', body: f });
      const { sh } = await res.json();
      selectedLight = -1;
      commit(fresh(sh));
      status(`lit by ${f.name} (yaw ${yaw}°)`);
    } catch (e) { fail(`cannot use ${f.name}`, e); }
  }

  const isHdr = (f) => /\.(hdr|exr)$/i.test(f.name);
  $('open').addEventListener('change', (e) => { const f = e.target.files[0]; e.target.value = ''; if (f) (isHdr(f) ? lightWithHdr(f) : openPhoto(f)); });
  $('reference').addEventListener('change', (e) => { const f = e.target.files[0]; e.target.value = ''; if (f) copyLight(f); });
  $('hdr').addEventListener('change', (e) => { const f = e.target.files[0]; e.target.value = ''; if (f) lightWithHdr(f); });

  // Drops: an HDR lights the photo; a photo dropped on "Copy light" lends its light; any other
  // photo is opened.
  document.addEventListener('dragover', (e) => e.preventDefault());
  document.addEventListener('drop', (e) => {
    e.preventDefault();
    const f = e.dataTransfer.files[0];
    if (!f) return;
    if (isHdr(f)) lightWithHdr(f);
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
  overlay.addEventListener('pointerup', async () => {
    if (!stroke) return;
    const s = stroke;
    status('solving the brush…', 'busy');
    try {
      const res = await api(`/api/photo/${photo.id}/face/${faceIdx}/brush`, {
        method: 'POST', headers: { 'content-type': 'application/json' },
        body: JSON.stringify({ sh: finalSh(), strokes: [s] }),
      });
      const { sh } = await res.json();
      commit(fresh(sh));
      status('brush applied');
      studio.brushes++;
    } catch (e) { fail('cannot apply the brush', e); }
    stroke = null;
    drawOverlay();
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
      const disp = res.headers.get('content-disposition') || '';
      const name = (disp.match(/filename="([^"]+)"/) || [null, 'relit.png'])[1];
      download(await res.blob(), name);
      // The lighting file: `relight apply PHOTO lighting.json --intensity 1` makes the same photo.
      const lf = await api(`/api/photo/${photo.id}/face/${faceIdx}/lighting`, {
        method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ sh }),
      });
      download(await lf.blob(), 'lighting.json');
      status(`exported ${name} and lighting.json`);
    } catch (e) { fail('cannot export', e); }
  }
  $('export').addEventListener('click', exportNow);

  // ---------- for tests and measurements ----------
  const studio = {
    frames: 0, loads: 0, brushes: 0, timings: {}, lastError: null, photo: null,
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
      const init = await (await api('/api/initial')).json();
      if (init) await showPhoto(init, performance.now());
      studio.ready = true;
    } catch (e) { fail('cannot start the editor', e); }
  })();
})();
