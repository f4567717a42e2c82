// Real-browser tests of `relight studio`: playwright-core drives Debian's headless Chromium
// (WebGL2 on SwiftShader) against the real binary and the real library.
//
//   node studio.test.mjs [BINARY]            (default ../../target/debug/relight)
//   env: STUDIO_SCREENSHOT=path, STUDIO_SPEED_PHOTO=path (and STUDIO_SPEED_RUNS=n: uploads in a fresh server and browser)
//
// Each check can fail: it measures pixels, not that code ran.
import { spawn, execFileSync } from 'node:child_process';
import { mkdtempSync, readFileSync, writeFileSync, existsSync, rmSync } from 'node:fs';
import { tmpdir } from 'node:os';
import { join, resolve, dirname } from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

const here = dirname(fileURLToPath(import.meta.url));
const root = resolve(here, '..', '..');
const bin = resolve(process.argv[2] || join(root, 'target', 'debug', 'relight'));
// The committed sample photo (no reference data needed).
const astronaut = join(root, 'data', 'astronaut.png');
for (const [what, p] of [['the relight binary', bin], ['the test photo', astronaut], ['chromium', '/usr/bin/chromium']]) {
  if (!existsSync(p)) { console.error(`FAIL: ${what} is missing: ${p}`); process.exit(1); }
}

const work = mkdtempSync(join(tmpdir(), 'relight-studio-test-'));
let failures = 0;
const results = [];
function check(name, ok, detail) {
  results.push({ name, ok, detail });
  console.log(`${ok ? 'ok  ' : 'FAIL'} ${name}${detail ? ` — ${detail}` : ''}`);
  if (!ok) failures++;
}

// ---------- the server ----------
function startServer(args = []) {
  return new Promise((res, rej) => {
    const p = spawn(bin, ['studio', ...args], { stdio: ['ignore', 'pipe', 'pipe'], env: { ...process.env, RUST_BACKTRACE: '0' } });
    let out = '', err = '';
    const timer = setTimeout(() => rej(new Error(`no URL from relight studio in 60 s: ${err}`)), 60000);
    p.stdout.on('data', (d) => {
      out += d;
      const m = out.match(/(http:\/\/\S+\?token=[0-9a-f]{64})/);
      if (m) { clearTimeout(timer); res({ proc: p, url: m[1], stderr: () => err }); }
    });
    p.stderr.on('data', (d) => { err += d; });
    p.on('exit', (code) => { clearTimeout(timer); rej(new Error(`relight studio exited (${code}): ${err}`)); });
  });
}

async function stopServer(s) {
  const done = new Promise((r) => s.proc.once('exit', (code, sig) => r({ code, sig })));
  s.proc.kill('SIGINT');
  const t = setTimeout(() => s.proc.kill('SIGKILL'), 10000);
  const r = await done;
  clearTimeout(t);
  return r;
}

// ---------- helpers in the page ----------
// Mean sRGB value of a rectangle of the preview (preview pixels).
const regionMean = (img, [x0, y0, w, h]) => {
  let s = 0, n = 0;
  for (let y = Math.round(y0); y < Math.round(y0 + h); y++) {
    for (let x = Math.round(x0); x < Math.round(x0 + w); x++) {
      const o = (y * img.width + x) * 4;
      s += img.data[o] + img.data[o + 1] + img.data[o + 2]; n += 3;
    }
  }
  return s / n;
};

async function readPreview(page) {
  return page.evaluate(() => { const r = window.studio.read(); return { width: r.width, height: r.height, data: Array.from(r.data) }; });
}

// Decodes image bytes in the page without colour management and returns RGBA.
async function decodeInPage(page, bytes) {
  return page.evaluate(async (b64) => {
    const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const bmp = await createImageBitmap(new Blob([bin]), { colorSpaceConversion: 'none', premultiplyAlpha: 'none' });
    const c = new OffscreenCanvas(bmp.width, bmp.height);
    const ctx = c.getContext('2d', { willReadFrequently: true });
    ctx.drawImage(bmp, 0, 0);
    const d = ctx.getImageData(0, 0, bmp.width, bmp.height);
    return { width: d.width, height: d.height, data: Array.from(d.data) };
  }, Buffer.from(bytes).toString('base64'));
}

function maxDiff(a, b) {
  if (a.width !== b.width || a.height !== b.height) return { max: Infinity, where: 'size differs' };
  let max = 0, at = -1, over = 0;
  for (let i = 0; i < a.data.length; i++) {
    if (i % 4 === 3) continue;
    const d = Math.abs(a.data[i] - b.data[i]);
    if (d > max) { max = d; at = i; }
    if (d > 2) over++;
  }
  const px = at >> 2;
  return { max, over, where: `x ${px % a.width}, y ${Math.floor(px / a.width)}: ${a.data[at]} vs ${b.data[at]}` };
}

async function waitLoads(page, n) {
  await page.waitForFunction((k) => window.studio && window.studio.loads >= k, n, { timeout: 120000 });
}

// ---------- issue 17: what a person meets next ----------
// A Radiance .hdr written by hand (flat RGBE scanlines): a dim sky and a small sun on the +x
// horizon (u = 3/4 of the lat-long map is +x, the image's right).
function sunHdr() {
  const W = 64, H = 32;
  const head = Buffer.from(`#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y ${H} +X ${W}\n`, 'ascii');
  const px = Buffer.alloc(W * H * 4);
  for (let y = 0; y < H; y++) {
    for (let x = 0; x < W; x++) {
      const o = (y * W + x) * 4;
      const sun = Math.abs(x - 48) <= 2 && y >= 12 && y <= 16;
      // 205/256 · 2^-3 ≈ 0.1 for the sky, 255/256 · 2^6 ≈ 64 for the sun.
      if (sun) { px[o] = px[o + 1] = px[o + 2] = 255; px[o + 3] = 134; } else { px[o] = px[o + 1] = px[o + 2] = 205; px[o + 3] = 125; }
    }
  }
  return Buffer.concat([head, px]);
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
// A preset chosen the way a person does: a click on its thumbnail (the panel scrolled to it,
// then back where it was, as a person scrolls back up to the sliders).
async function choosePreset(page, value) {
  const top = await page.evaluate(() => document.getElementById('panel').scrollTop);
  await page.click(`#presets button[data-preset="${value}"]`);
  await page.evaluate((t) => { document.getElementById('panel').scrollTop = t; }, top);
}

// Where a range input's thumb sits for `value`, on the screen.
async function thumbAt(page, handle, value) {
  // A person scrolls the panel to the slider before dragging it.
  await handle.scrollIntoViewIfNeeded();
  const b = await handle.boundingBox();
  const { min, max } = await handle.evaluate((el) => ({ min: Number(el.min), max: Number(el.max) }));
  // Chromium's thumb is about 16 px wide: its centre runs from 8 px to width − 8 px.
  const x = b.x + 8 + ((value - min) / (max - min)) * (b.width - 16);
  return [x, b.y + b.height / 2];
}

async function sphereBlack(page) {
  return page.evaluate(() => {
    const c = document.getElementById('sphere');
    const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    let black = 0;
    for (let y = 0; y < c.height; y++) {
      for (let x = 0; x < c.width; x++) {
        const u = ((x + 0.5) / c.width) * 2 - 1, v = ((y + 0.5) / c.height) * 2 - 1;
        if (u * u + v * v > 0.9) continue; // inside the disc, away from the handle rings' edge
        const o = (y * c.width + x) * 4;
        if (d[o] < 6 && d[o + 1] < 6 && d[o + 2] < 6) black++;
      }
    }
    return black;
  });
}

async function issue17(page, { server, info, bbox, halves, exportedLighting, exportedLook, context, unauthorized }) {
  const [bx, by, bw, bh] = bbox;
  const faceRegion = [bx + 0.2 * bw, by + 0.25 * bh, 0.6 * bw, 0.5 * bh];
  const st = () => page.evaluate(() => JSON.parse(JSON.stringify(window.studio.state)));
  const undoDepth = () => page.evaluate(() => document.getElementById('undo').disabled ? 0 : 1);

  // ---- Broken: the light's brightness slider can be dragged ----
  await choosePreset(page, 'light:loop');
  await page.waitForFunction(() => window.studio.state.lights.length === 1);
  await sleep(100);
  const slider = page.locator('#lights .intensity').first();
  const handle = await slider.elementHandle();
  const v0 = (await st()).lights[0].intensity;
  const lookBefore = await readPreview(page);
  const [tx, ty] = await thumbAt(page, handle, v0);
  const target = v0 * 0.3;
  const [ex] = await thumbAt(page, handle, target);
  await page.mouse.move(tx, ty);
  await page.mouse.down();
  let kept = true, focused = true;
  for (let k = 1; k <= 10; k++) {
    await page.mouse.move(tx + ((ex - tx) * k) / 10, ty);
    await sleep(20);
    const r = await handle.evaluate((el) => ({ connected: el.isConnected, focus: document.activeElement === el }));
    kept = kept && r.connected; focused = focused && r.focus;
  }
  const midDrag = (await st()).lights[0].intensity;
  await page.mouse.up();
  await sleep(100);
  const v1 = (await st()).lights[0].intensity;
  const lookAfter = await readPreview(page);
  const darker = regionMean(lookBefore, faceRegion) - regionMean(lookAfter, faceRegion);
  const label = await page.locator('#lights .light').first().locator('output').first().textContent();
  check('a light’s brightness slider follows a real mouse drag to the end (its row is kept, focus too)',
    kept && focused && Math.abs(v1 - target) < 0.08 * Math.max(v0, 1) && Math.abs(midDrag - v1) < 0.05 && darker > 3,
    `kept ${kept}, focused ${focused}, ${v0.toFixed(2)} → ${v1.toFixed(2)} (aimed at ${target.toFixed(2)}), label “${label}”, face ${darker.toFixed(1)} darker`);
  await page.click('#undo');
  await sleep(100);
  const back = await st();
  check('the whole drag is one undo step', Math.abs(back.lights[0].intensity - v0) < 1e-9, `after undo ${back.lights[0].intensity.toFixed(3)} (was ${v0.toFixed(3)})`);

  // ---- Broken: presets stay inside the sliders' ranges ----
  const outOfRange = [];
  for (const name of ['butterfly', 'loop', 'rembrandt', 'split', 'rim']) {
    await choosePreset(page, `light:${name}`);
    await sleep(80);
    const r = await page.evaluate(() => ({
      s: window.studio.state,
      shown: [...document.querySelectorAll('#lights .intensity')].map((e) => ({ v: Number(e.value), max: Number(e.max) })),
      amb: Number(document.getElementById('ambient').value),
    }));
    r.s.lights.forEach((l, i) => {
      const sh = r.shown[i];
      if (!sh || l.intensity > sh.max || Math.abs(sh.v - l.intensity) > 0.006) outOfRange.push(`${name}[${i}] ${l.intensity.toFixed(2)} shown ${sh ? sh.v : '?'} of ${sh ? sh.max : '?'}`);
    });
    if (Math.abs(r.amb - r.s.ambient) > 0.006) outOfRange.push(`${name} ambient ${r.s.ambient} shown ${r.amb}`);
  }
  check('every preset sets values its sliders can show (rim included)', outOfRange.length === 0, outOfRange.join('; ') || 'all shown as set');

  // ---- Broken: after Ctrl+Z a focused slider shows the value it went back to ----
  await choosePreset(page, 'light:loop');
  await sleep(80);
  const amb = page.locator('#ambient');
  const ambH = await amb.elementHandle();
  const a0 = (await st()).ambient;
  const look0 = await readPreview(page);
  {
    const [ax, ay] = await thumbAt(page, ambH, a0);
    const [ax1] = await thumbAt(page, ambH, 0.8);
    await page.mouse.move(ax, ay);
    await page.mouse.down();
    await page.mouse.move(ax1, ay, { steps: 6 });
    await page.mouse.up();
  }
  await sleep(80);
  const a1 = (await st()).ambient;
  const focusDrag = await page.evaluate(() => document.activeElement.id);
  await page.keyboard.press('Control+z');
  await sleep(150);
  const shownAfterUndo = Number(await amb.inputValue());
  const stillFocused = await page.evaluate(() => document.activeElement.id);
  const lookUndo = await readPreview(page);
  const dz = maxDiff(lookUndo, look0);
  const outUndo = await page.textContent('#ambient-out');
  check('Ctrl+Z on a focused slider moves the slider back with the light', a1 > a0 + 0.2 && Math.abs(shownAfterUndo - a0) < 0.006 && focusDrag === 'ambient' && stillFocused === 'ambient' && dz.max <= 1 && outUndo.includes(String(Math.round(100 * a0))),
    `ambient ${a0.toFixed(2)} → ${a1.toFixed(2)}, after Ctrl+Z state ${(await st()).ambient.toFixed(2)} slider ${shownAfterUndo} (“${outUndo}”), focus #${stillFocused}, preview diff ${dz.max}`);

  // ---- Unclear: double-click resets a slider ----
  await page.fill('#ambient', '0.4');
  await page.dispatchEvent('#ambient', 'change');
  await amb.scrollIntoViewIfNeeded();
  const ab = await amb.boundingBox();
  await page.mouse.dblclick(ab.x + ab.width * 0.8, ab.y + ab.height / 2);
  await sleep(150);
  const aReset = (await st()).ambient;
  const lookReset = await readPreview(page);
  await page.evaluate(() => { const s = JSON.parse(JSON.stringify(window.studio.state)); s.ambient = 0; window.studio.setState(s); });
  await sleep(80);
  const dr = maxDiff(lookReset, await readPreview(page));
  check('a double-click on a slider puts it back to its default (and the light with it)', aReset === 0 && Number(await amb.inputValue()) === 0 && dr.max === 0,
    `ambient ${aReset}, slider ${await amb.inputValue()}, preview vs fill 0: ${dr.max}`);

  // ---- Unclear: every slider has a name and a value with its unit ----
  await page.click('#addlight');
  await sleep(100);
  const unlabelled = await page.evaluate(() => [...document.querySelectorAll('#panel input[type=range]')].filter((el) => {
    const lab = el.closest('label');
    const name = lab && lab.querySelector('span');
    const out = lab && lab.querySelector('output');
    return !(name && name.textContent.trim() && out && /(%|°|px|mired|hard)/.test(out.textContent) && lab.title);
  }).map((el) => el.id || el.className));
  const jargon = await page.evaluate(() => {
    const h = document.querySelector('header');
    const text = h.innerText + ' ' + document.getElementById('refbox').innerText;
    const bad = ['Back', 'repair', 'symmetric', 'nothing'].filter((w) => new RegExp(`\\b${w}\\b`).test(text));
    const untitled = [...h.querySelectorAll('label, button')].filter((e) => !e.title).map((e) => e.textContent.trim());
    return { bad, untitled };
  });
  check('every slider shows its name, value and unit, with a tooltip', unlabelled.length === 0, unlabelled.join(', ') || 'all labelled');
  check('the toolbar speaks plainly, with tooltips', jargon.bad.length === 0 && jargon.untitled.length === 0, `jargon: ${jargon.bad.join(', ') || 'none'}; without tooltip: ${jargon.untitled.join(', ') || 'none'}`);

  // ---- Missing: a light's softness ----
  await choosePreset(page, 'light:split');
  await sleep(100);
  const hard = halves(await readPreview(page));
  const soft = await page.locator('#lights .softness').first().elementHandle();
  const [sx0, sy0] = await thumbAt(page, soft, 0);
  const [sx1] = await thumbAt(page, soft, 60);
  await page.mouse.move(sx0, sy0);
  await page.mouse.down();
  await page.mouse.move(sx1, sy0, { steps: 8 });
  await page.mouse.up();
  await sleep(100);
  const softness = (await st()).lights[0].softness;
  const softLook = halves(await readPreview(page));
  check('dragging a light’s softness softens its shadow side (less contrast across the face)',
    softness > 40 && (softLook.left - softLook.right) < (hard.left - hard.right) - 3,
    `softness ${softness}°, contrast ${(hard.left - hard.right).toFixed(1)} → ${(softLook.left - softLook.right).toFixed(1)}`);

  // ---- Broken: the HDR turn works without uploading again ----
  await page.setInputFiles('#hdr', { name: 'sun.hdr', mimeType: 'application/octet-stream', buffer: sunHdr() });
  await page.waitForFunction(() => window.studio.hdrs >= 1 || document.getElementById('status').classList.contains('error'), null, { timeout: 30000 });
  await sleep(100);
  const sunRight = halves(await readPreview(page));
  await page.fill('#hdryaw', '180');
  await page.press('#hdryaw', 'Tab');
  await page.waitForFunction(() => window.studio.hdrs >= 2 || document.getElementById('status').classList.contains('error'), null, { timeout: 30000 });
  await sleep(100);
  const sunLeft = halves(await readPreview(page));
  check('turning an HDR by 180° moves its sun to the other side, without uploading it again',
    sunRight.right > sunRight.left + 8 && sunLeft.left > sunLeft.right + 8,
    `yaw 0: left ${sunRight.left.toFixed(1)} right ${sunRight.right.toFixed(1)}; yaw 180: left ${sunLeft.left.toFixed(1)} right ${sunLeft.right.toFixed(1)} ${await page.textContent('#status')}`);
  // …and after a reload, without the file: the environment's coefficients are in the edit.
  await page.reload();
  await page.waitForFunction(() => window.studio && window.studio.ready && window.studio.photo, null, { timeout: 60000 });
  await sleep(200);
  const hdrReloaded = halves(await readPreview(page));
  await page.fill('#hdryaw', '0');
  await page.press('#hdryaw', 'Tab');
  await page.waitForFunction(() => window.studio.hdrs >= 1 || document.getElementById('status').classList.contains('error'), null, { timeout: 30000 });
  await sleep(100);
  const turnedBack = halves(await readPreview(page));
  check('…and after a reload, without the file: the sun turns back to the right',
    Math.abs(hdrReloaded.left - sunLeft.left) < 1 && turnedBack.right > turnedBack.left + 8 && Math.abs(turnedBack.right - sunRight.right) < 3,
    `after the reload left ${hdrReloaded.left.toFixed(1)} right ${hdrReloaded.right.toFixed(1)}; turned to 0: left ${turnedBack.left.toFixed(1)} right ${turnedBack.right.toFixed(1)} ${await page.textContent('#status')}`);

  // ---- Broken: a strong "brighter" stroke leaves no black outline and no black crescent ----
  await choosePreset(page, 'estimate');
  await sleep(100);
  await page.check('#brush');
  await page.selectOption('#effect', 'brighter');
  await page.fill('#strength', '1');
  const pre = await readPreview(page);
  const blackBefore = await sphereBlack(page);
  const ov = await page.locator('#preview').boundingBox();
  const toScreen = (x, y) => [ov.x + (x / info.preview.width) * ov.width, ov.y + (y / info.preview.height) * ov.height];
  const brushes = await page.evaluate(() => window.studio.brushes);
  for (const [fx, fy0, fy1] of [[0.25, 0.45, 0.7], [0.3, 0.5, 0.68]]) {
    let [px, py] = toScreen(bx + fx * bw, by + fy0 * bh);
    await page.mouse.move(px, py);
    await page.mouse.down();
    [px, py] = toScreen(bx + fx * bw, by + fy1 * bh);
    await page.mouse.move(px, py, { steps: 8 });
    await page.mouse.up();
  }
  await page.waitForFunction((n) => window.studio.brushes >= n + 2 || document.getElementById('status').classList.contains('error'), brushes, { timeout: 30000 });
  await page.uncheck('#brush');
  await sleep(100);
  const postB = await readPreview(page);
  const blackAfter = await sphereBlack(page);
  // Pixels of the face window that went much darker (a dark outline), and how much brighter the cheek got.
  const [wx, wy, ww, wh] = info.faces[0].window;
  let darkened = 0, inFace = 0;
  for (let y = wy; y < wy + wh; y++) {
    for (let x = wx; x < wx + ww; x++) {
      const o = (y * postB.width + x) * 4;
      const a = pre.data[o] + pre.data[o + 1] + pre.data[o + 2], b = postB.data[o] + postB.data[o + 1] + postB.data[o + 2];
      if (a > 60) { inFace++; if (b < 0.5 * a) darkened++; }
    }
  }
  const cheek = regionMean(postB, [bx + 0.2 * bw, by + 0.5 * bh, 0.12 * bw, 0.15 * bh]) - regionMean(pre, [bx + 0.2 * bw, by + 0.5 * bh, 0.12 * bw, 0.15 * bh]);
  check('strong “brighter” strokes brighten the cheek and darken no part of the face to black',
    cheek > 4 && darkened <= 0.002 * inFace, `cheek +${cheek.toFixed(1)}, ${darkened} of ${inFace} face pixels lost half their value`);
  check('…and leave no black crescent on the lit sphere', blackAfter <= blackBefore, `black pixels inside the sphere ${blackBefore} → ${blackAfter}`);

  // ---- Missing: preset thumbnails that show which is active ----
  {
    const thumbs = await page.evaluate(() => [...document.querySelectorAll('#presets button')].map((b) => {
      const c = b.querySelector('canvas');
      const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
      let left = 0, right = 0, all = 0;
      for (let i = 0; i < d.length; i += 4) {
        const v = d[i] + d[i + 1] + d[i + 2], x = (i / 4) % c.width;
        all += v;
        if (x < c.width / 2) left += v; else right += v;
      }
      return { value: b.dataset.preset, left, right, all, data: Array.from(d) };
    }));
    const thumb = Object.fromEntries(thumbs.map((t) => [t.value, t]));
    const distinct = thumbs.every((a, i) => thumbs.every((b, j) => i === j || a.data.some((v, k) => Math.abs(v - b.data[k]) > 8)));
    check('every preset has its own lit-sphere thumbnail (split and rembrandt lit from the left, butterfly even)',
      thumbs.length >= 7 && distinct && thumb['light:split'].left > 2 * thumb['light:split'].right
        && thumb['light:rembrandt'].left > 1.2 * thumb['light:rembrandt'].right
        && Math.abs(thumb['light:butterfly'].left - thumb['light:butterfly'].right) < 0.05 * thumb['light:butterfly'].all,
      `${thumbs.length} thumbnails, distinct ${distinct}; left/right split ${(thumb['light:split'].left / thumb['light:split'].right).toFixed(2)}, rembrandt ${(thumb['light:rembrandt'].left / thumb['light:rembrandt'].right).toFixed(2)}, butterfly ${(thumb['light:butterfly'].left / thumb['light:butterfly'].right).toFixed(2)}`);
    const pressed = () => page.evaluate(() => [...document.querySelectorAll('#presets button')]
      .filter((b) => b.getAttribute('aria-pressed') === 'true').map((b) => b.dataset.preset + (b.classList.contains('edited') ? ' (edited)' : '')));
    await choosePreset(page, 'estimate');
    await sleep(100);
    const before = await readPreview(page);
    await choosePreset(page, 'light:split');
    await sleep(150);
    const lit = await readPreview(page);
    const p1 = await pressed();
    const ambient = page.locator('#ambient');
    await ambient.focus();
    await page.keyboard.press('ArrowRight');
    await page.keyboard.press('ArrowRight');
    await sleep(150);
    const p2 = await pressed();
    await page.click('#undo');
    await page.click('#undo');
    await sleep(150);
    const p3 = await pressed();
    const face = [bx + 0.1 * bw, by + 0.25 * bh, 0.35 * bw, 0.5 * bh];
    const changed = Math.abs(regionMean(lit, face) - regionMean(before, face));
    check('a click on a thumbnail lights the photo, presses that thumbnail only, marks it edited after a change and not after undo',
      p1.join() === 'light:split' && p2.join() === 'light:split (edited)' && p3.join() === 'light:split' && changed > 3,
      `pressed [${p1}] → after the fill slider [${p2}] → after undo [${p3}]; the face's left side changed by ${changed.toFixed(1)}`);
  }

  // ---- Missing: a lighting file loads back ----
  await choosePreset(page, 'estimate');
  await sleep(80);
  await page.setInputFiles('#lightfile', exportedLighting);
  await page.waitForFunction(() => /lighting loaded/.test(document.getElementById('status').textContent) || document.getElementById('status').classList.contains('error'), null, { timeout: 30000 });
  await sleep(100);
  const reloaded = maxDiff(await readPreview(page), exportedLook);
  check('the exported lighting file loads back to the look it was exported from', reloaded.max <= 1, `max diff ${reloaded.max} (${reloaded.where}) ${await page.textContent('#status')}`);

  // ---- Broken: a reload keeps the photo and the edit ----
  await choosePreset(page, 'light:rembrandt');
  await page.fill('#ambient', '0.5');
  await page.dispatchEvent('#ambient', 'change');
  await sleep(100);
  const editState = await st();
  const editLook = await readPreview(page);
  const loads = await page.evaluate(() => window.studio.loads);
  await page.reload();
  await page.waitForFunction(() => window.studio && window.studio.ready, null, { timeout: 60000 });
  const restored = await page.evaluate(() => window.studio.loads >= 1 && window.studio.photo ? JSON.parse(JSON.stringify(window.studio.state)) : null);
  const afterReload = restored ? maxDiff(await readPreview(page), editLook) : { max: Infinity };
  check('a reload brings back the photo and the edit (undo too)', restored && JSON.stringify(restored) === JSON.stringify(editState) && afterReload.max === 0 && await undoDepth() === 1,
    `${loads} load(s) before; state ${restored ? 'restored' : 'lost'}; preview diff ${afterReload.max}`);
  await page.click('#undo');
  await sleep(100);
  check('…and Ctrl+Z after the reload undoes the last edit', Math.abs((await st()).ambient - editState.ambient) > 0.01, `ambient ${(await st()).ambient}`);

  // ---- Broken: /favicon.ico ----
  const origin = new URL(server.url).origin;
  const fav = await fetch(`${origin}/favicon.ico`);
  const after401 = unauthorized.filter((u) => u !== server.url.replace(/\?token=\w+/, ''));
  check('/favicon.ico answers without the token, and the page meets no 401', fav.status === 200 && /svg/.test(fav.headers.get('content-type')) && after401.length === 0,
    `favicon ${fav.status} ${fav.headers.get('content-type')}; 401s: ${after401.join(', ') || 'none'}`);

  // ---- Broken: the preview follows the window's size ----
  // A photo opened in a narrow window gets a small preview; widened, the window shows it larger
  // and fetches a sharper one (the analysis is not redone, the edit is kept).
  await page.setViewportSize({ width: 560, height: 430 });
  await sleep(200);
  const nl = await page.evaluate(() => window.studio.loads);
  await page.setInputFiles('#open', astronaut);
  await waitLoads(page, nl + 1);
  await choosePreset(page, 'light:rembrandt');
  await sleep(100);
  const narrow = await page.evaluate(() => ({ p: window.studio.photo.preview, r: document.getElementById('preview').getBoundingClientRect().width, sh: window.studio.finalSh() }));
  const resizes = await page.evaluate(() => window.studio.resizes);
  await page.setViewportSize({ width: 1280, height: 860 });
  await page.waitForFunction((n) => window.studio.resizes > n, resizes, { timeout: 30000 }).catch(() => {});
  await sleep(200);
  const wide = await page.evaluate(() => ({ p: window.studio.photo.preview, r: document.getElementById('preview').getBoundingClientRect().width, sh: window.studio.finalSh() }));
  await choosePreset(page, 'estimate');
  await sleep(100);
  const wideLook = await readPreview(page);
  const sharp = maxDiff(wideLook, await decodeInPage(page, readFileSync(astronaut)));
  const shot = await decodeInPage(page, await page.locator('#preview').screenshot());
  const shotMean = regionMean(shot, [0, 0, shot.width, shot.height]);
  const texMean = regionMean(wideLook, [0, 0, wide.p.width, wide.p.height]);
  check('a photo opened in a narrow window, widened, shows larger and at full resolution, edit kept',
    narrow.p.width < info.preview.width && wide.r > 1.5 * narrow.r && wide.p.width === info.preview.width && sharp.max <= 1 && Math.abs(shotMean - texMean) < 8 && JSON.stringify(narrow.sh) === JSON.stringify(wide.sh),
    `narrow: ${narrow.p.width} px preview shown ${narrow.r.toFixed(0)} px wide; wide: ${wide.p.width} px shown ${wide.r.toFixed(0)} px; vs the photo ${sharp.max}; screen mean ${shotMean.toFixed(1)} vs ${texMean.toFixed(1)}`);

  // ---- Missing: face boxes to click (a photo of two) ----
  const pair = await page.evaluate(async () => {
    const token = document.querySelector('meta[name="relight-token"]').content;
    const p = window.studio.photo.preview;
    const res = await fetch(`/api/photo/${window.studio.photo.id}/preview`, { headers: { 'x-relight-token': token } });
    const img = new ImageData(new Uint8ClampedArray(await res.arrayBuffer()), p.width, p.height);
    const c = new OffscreenCanvas(p.width * 2, p.height);
    const ctx = c.getContext('2d');
    ctx.putImageData(img, 0, 0);
    ctx.putImageData(img, p.width, 0);
    const u = new Uint8Array(await (await c.convertToBlob({ type: 'image/png' })).arrayBuffer());
    let s = ''; for (const b of u) s += String.fromCharCode(b);
    return btoa(s);
  });
  const nLoads = await page.evaluate(() => window.studio.loads);
  await page.setInputFiles('#open', { name: 'pair.png', mimeType: 'image/png', buffer: Buffer.from(pair, 'base64') });
  await waitLoads(page, nLoads + 1);
  const two = await page.evaluate(() => window.studio.photo);
  if (two.faces.length < 2) {
    check('a photo of two shows a box on each face to click', false, `${two.faces.length} face(s) found in the pair`);
  } else {
    const k = two.preview.factor;
    const ov2 = await page.locator('#preview').boundingBox();
    const boxPx = (f) => f.bbox.map((v) => v / k);
    const at = (x, y) => [ov2.x + (x / two.preview.width) * ov2.width, ov2.y + (y / two.preview.height) * ov2.height];
    // The boxes are drawn: the overlay has yellow on the selected box's top edge.
    const [b0x, b0y, b0w] = boxPx(two.faces[0]);
    const edge = await page.evaluate(([x, y, w]) => {
      const o = document.getElementById('overlay');
      const [ox, oy, s] = window.studio.toOverlay([x, y]);
      x = ox; y = oy; w *= s;
      const d = o.getContext('2d').getImageData(Math.round(x), Math.round(y) - 1, Math.round(w), 3).data;
      let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] > 200 && d[i + 1] > 150 && d[i + 2] < 120 && d[i + 3] > 100) n++;
      return n;
    }, [b0x, b0y, b0w]);
    await choosePreset(page, 'estimate');
    const before2 = await readPreview(page);
    const [c1x, c1y, c1w, c1h] = boxPx(two.faces[1]);
    const [clx, cly] = at(c1x + c1w / 2, c1y + c1h / 2);
    await page.mouse.click(clx, cly);
    await page.waitForFunction(() => document.getElementById('face').value === '1', null, { timeout: 10000 }).catch(() => {});
    await choosePreset(page, 'light:split');
    await sleep(150);
    const after2 = await readPreview(page);
    const [f0x, f0y, f0w, f0h] = boxPx(two.faces[0]);
    const r0 = [f0x + 0.2 * f0w, f0y + 0.3 * f0h, 0.6 * f0w, 0.4 * f0h];
    const r1 = [c1x + 0.2 * c1w, c1y + 0.3 * c1h, 0.6 * c1w, 0.4 * c1h];
    const ch0 = Math.abs(regionMean(after2, r0) - regionMean(before2, r0));
    const ch1 = Math.abs(halves2(after2, r1) - halves2(before2, r1));
    check('a photo of two shows a box on each face; a click on one relights that face only',
      edge > 0.5 * b0w && (await page.inputValue('#face')) === '1' && ch1 > 8 && ch0 < 0.5,
      `${two.faces.length} faces, ${edge} yellow pixels on box 1’s edge, face ${await page.inputValue('#face')} selected, other face changed ${ch0.toFixed(2)}, clicked face's sides ${ch1.toFixed(1)}`);
  }
}

// Issue 17: a drag redraws within one frame (16.7 ms) of the shader's own cost, event → pixels.
// The pointer moves from `from` to `to` in `n` steps; each waits for its frame to be drawn and
// the pipeline to settle before the next (a software-GL frame outlasts a mouse's event interval,
// and events queued behind frames would time the queue, not the page), and each is paired with
// one frame of the shader alone drawn just after it (`studio.frameCost`: the load of a shared
// machine drifts within seconds). The medians of both are compared.
async function timedDrag(page, from, to, n = 16) {
  const settle = () => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => setTimeout(r, 10))));
  await page.evaluate(() => { window.studio.measure = true; window.studio.timings.eventToFrame = []; window.studio.timings.parts = []; });
  const alone = [];
  await page.mouse.move(...from);
  await page.mouse.down();
  for (let k = 1; k <= n; k++) {
    const f0 = await page.evaluate(() => window.studio.frames);
    await page.mouse.move(from[0] + ((to[0] - from[0]) * k) / n, from[1] + ((to[1] - from[1]) * k) / n);
    await page.waitForFunction((f) => window.studio.frames > f, f0, { timeout: 10000 }).catch(() => {});
    await settle();
    alone.push(await page.evaluate(() => window.studio.frameCost()));
    await settle();
  }
  await page.mouse.up();
  await sleep(150);
  const r = await page.evaluate(() => {
    window.studio.measure = false;
    const e = window.studio.timings.eventToFrame.slice().sort((x, y) => x - y);
    const med = (k) => window.studio.timings.parts.map((p) => p[k]).sort((x, y) => x - y)[window.studio.timings.parts.length >> 1];
    return { n: e.length, median: e[e.length >> 1], max: e[e.length - 1], parts: [0, 1, 2].map(med) };
  });
  alone.sort((x, y) => x - y);
  r.shader = alone[alone.length >> 1];
  r.ok = r.n >= 8 && r.median <= r.shader + 1000 / 60;
  r.detail = `${r.n} events drawn: event → pixels median ${r.median.toFixed(1)} ms (max ${r.max.toFixed(1)}; medians: event → frame start ${r.parts[0].toFixed(1)}, page ${r.parts[1].toFixed(1)}, GPU ${r.parts[2].toFixed(1)}); the shader alone ${r.shader.toFixed(1)} ms a frame (median of ${alone.length}, one after each drag frame; SwiftShader, software GL)`;
  return r;
}

// Yellow ring pixels of the light markers on the overlay within `r` preview pixels of (x, y).
async function ringPixels(page, [x, y], r) {
  return page.evaluate(([x, y, r]) => {
    const o = document.getElementById('overlay');
    // The overlay is the view's, at screen resolution: preview pixels mapped onto it.
    const [ox, oy, s] = window.studio.toOverlay([x, y]);
    x = ox; y = oy; r *= s;
    const x0 = Math.max(0, Math.round(x - r)), y0 = Math.max(0, Math.round(y - r));
    const w = Math.min(o.width - x0, Math.round(2 * r)), h = Math.min(o.height - y0, Math.round(2 * r));
    const d = o.getContext('2d').getImageData(x0, y0, w, h).data;
    let n = 0;
    for (let i = 0; i < d.length; i += 4) if (d[i] > 200 && d[i + 1] > 150 && d[i + 2] < 120 && d[i + 3] > 150) n++;
    return n;
  }, [x, y, r]);
}

// Issue 17, item 1: a click on the face puts a light there, its ring can be dragged; the same
// state as the ball (undo, export, reload); event → pixels timed like the ball's drag.
async function lightOnPhoto(page, { info, bbox, halves }) {
  const [bx, by, bw, bh] = bbox;
  const st = () => page.evaluate(() => JSON.parse(JSON.stringify(window.studio.state)));
  await choosePreset(page, 'estimate');
  await sleep(100);
  await page.locator('#overlay').scrollIntoViewIfNeeded();
  const ov = await page.locator('#preview').boundingBox();
  const toScreen = (x, y) => [ov.x + (x / info.preview.width) * ov.width, ov.y + (y / info.preview.height) * ov.height];
  const plain = await readPreview(page);
  const h0 = halves(plain);
  // Down on the image-left cheek, a short drag further left, up.
  const a = [bx + 0.3 * bw, by + 0.5 * bh], a1 = [bx + 0.22 * bw, by + 0.5 * bh];
  await page.mouse.move(...toScreen(...a));
  await page.mouse.down();
  await page.mouse.move(...toScreen(...a1), { steps: 5 });
  await page.mouse.up();
  await sleep(150);
  const s1 = await st();
  const look1 = await readPreview(page);
  const h1 = halves(look1);
  const ringAt1 = await ringPixels(page, a1, 14);
  check('a click and drag on the face puts a light there: that side brightens, a ring marks it under the pointer',
    s1.lights.length === 1 && s1.lights[0].dir[0] < -0.2 && (h1.left - h0.left) > 5 && (h1.left - h0.left) > (h1.right - h0.right) + 3 && ringAt1 > 20,
    `${s1.lights.length} light(s), direction [${s1.lights[0] ? s1.lights[0].dir.map((v) => v.toFixed(2)) : '-'}], left +${(h1.left - h0.left).toFixed(1)} right +${(h1.right - h0.right).toFixed(1)}, ${ringAt1} ring pixels at the pointer`);

  // The ring dragged to the other cheek, timed event → pixels.
  const b = [bx + 0.78 * bw, by + 0.5 * bh];
  const r = await timedDrag(page, toScreen(...a1), toScreen(b[0], a1[1]));
  const s2 = await st();
  const look2 = await readPreview(page);
  const h2 = halves(look2);
  const ringAt2 = await ringPixels(page, b, 14), ringLeft = await ringPixels(page, a1, 6);
  check('dragging the ring to the other cheek moves the same light there (the lit side follows, the ring too)',
    s2.lights.length === 1 && s2.lights[0].dir[0] > 0.2 && h2.right > h1.right + 5 && h2.left < h1.left - 5 && ringAt2 > 20 && ringLeft === 0,
    `${s2.lights.length} light(s), direction [${s2.lights[0].dir.map((v) => v.toFixed(2))}], left ${h1.left.toFixed(1)} → ${h2.left.toFixed(1)}, right ${h1.right.toFixed(1)} → ${h2.right.toFixed(1)}; ring pixels at the new place ${ringAt2}, at the old ${ringLeft}`);
  check('a drag on the photo redraws within one frame (16.7 ms) of the shader’s own cost (median event → pixels)',
    r.ok, r.detail);
  studioLog.photoDrag = r;

  // The same light as the ball's: its ring on the ball moved too, and the export is the preview.
  const sh = await page.evaluate(() => window.studio.finalSh());
  const exp = await exportRgba(page, info.id, [{ face: 0, sh }]);
  const d = maxDiff(look2, exp);
  check('after a drag on the photo the export equals the preview within 2/255', d.max <= 2, `max diff ${d.max}, ${d.over} values over 2 (${d.where})`);
  studioLog.photoDragExport = d.max;
  // The photo's highlights: the shader re-renders them for the new light as the export does
  // (crates/ratio's relight_highlights). Over the face's highlight pixels the preview is the
  // export, and differs from an export that scales them by the diffuse ratio.
  const hl = await page.evaluate(async (id) => {
    const token = document.querySelector('meta[name="relight-token"]').content;
    const res = await fetch(`/api/photo/${id}/face/0/maps`, { headers: { 'x-relight-token': token } });
    const a = new Float32Array(await res.arrayBuffer());
    const w = Number(res.headers.get('x-width')), h = Number(res.headers.get('x-height'));
    const c = w * h, at = [];
    for (let i = 0; i < c; i++) if (a[5 * c + i] > 0 && a[4 * i + 3] >= 1) at.push(i);
    return { w, at };
  }, info.id);
  const win = info.faces[0].window;
  const expScaled = await exportRgba(page, info.id, [{ face: 0, sh }], { highlights: 'scale' });
  let onHl = 0, offHl = 0;
  for (const i of hl.at) {
    const p = 4 * ((win[1] + Math.floor(i / hl.w)) * look2.width + win[0] + (i % hl.w));
    for (let ch = 0; ch < 3; ch++) {
      onHl = Math.max(onHl, Math.abs(look2.data[p + ch] - exp.data[p + ch]));
      offHl = Math.max(offHl, Math.abs(look2.data[p + ch] - expScaled.data[p + ch]));
    }
  }
  check('the photo’s highlights are re-rendered by the preview as by the export (and not scaled like the diffuse light)',
    hl.at.length >= 20 && onHl <= 2 && offHl > 2,
    `${hl.at.length} highlight pixels inside the face: preview vs export max ${onHl}, vs an export with --highlights scale max ${offHl}`);

  // Undo: the drag of the ring, then the light placed; redo both.
  await page.click('#undo');
  await sleep(120);
  const u1 = maxDiff(await readPreview(page), look1);
  await page.click('#undo');
  await sleep(120);
  const u2 = maxDiff(await readPreview(page), plain);
  const n2 = (await st()).lights.length;
  await page.click('#redo');
  await page.click('#redo');
  await sleep(120);
  const r2 = maxDiff(await readPreview(page), look2);
  check('undo takes back the ring’s drag, then the light placed on the photo; redo puts both back',
    u1.max <= 1 && u2.max <= 1 && n2 === 0 && r2.max <= 1, `after undo: ${u1.max}, after a second undo: ${u2.max} (${n2} lights), after redo ×2: ${r2.max}`);

  // A reload: the light and its ring are back where they were.
  await page.reload();
  await page.waitForFunction(() => window.studio && window.studio.ready && window.studio.photo, null, { timeout: 60000 });
  await sleep(200);
  const rl = maxDiff(await readPreview(page), look2);
  const ringBack = await ringPixels(page, b, 14);
  check('…and after a reload the light and its ring are where they were dragged', rl.max === 0 && ringBack > 20, `preview diff ${rl.max}, ${ringBack} ring pixels`);
}

// A preset's light is marked where a person looks for it: on the face. With the whole head's
// maps in, the nearest normal to Rembrandt's key light (up and to the side) lies on the collar or
// the helmet ring as often as on the face; the ring goes inside the face's box.
async function presetRingOnFace(page) {
  const nr = await page.evaluate(() => window.studio.regions);
  if (await page.$eval('#region', (e) => e.value) !== 'head') {
    await page.selectOption('#region', 'head');
    await page.waitForFunction((n) => window.studio.regions > n, nr, { timeout: 120000 });
  }
  await choosePreset(page, 'light:rembrandt');
  await sleep(150);
  const m = await page.evaluate(() => window.studio.lightMarkers());
  const [bx, by, bw, bh] = m.box;
  const inside = m.rings.filter((r) => !r.behind && r.x >= bx && r.x <= bx + bw && r.y >= by && r.y <= by + bh).length;
  check('a preset’s light is marked on the face (Rembrandt, the whole head relit: its ring inside the face’s box)',
    m.rings.length >= 1 && inside === m.rings.length,
    `${m.rings.length} ring(s) at ${m.rings.map((r) => `${r.x.toFixed(0)},${r.y.toFixed(0)}`).join(' ')}; face box ${m.box.map((v) => v.toFixed(0)).join(',')}`);
}

// Two astronauts side by side at full size (1024 × 512): a photo of two faces.
async function pairPng(page) {
  return page.evaluate(async (b64) => {
    const bin = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
    const bmp = await createImageBitmap(new Blob([bin]), { colorSpaceConversion: 'none', premultiplyAlpha: 'none' });
    const c = new OffscreenCanvas(bmp.width * 2, bmp.height);
    const ctx = c.getContext('2d');
    ctx.drawImage(bmp, 0, 0);
    ctx.drawImage(bmp, bmp.width, 0);
    const u = new Uint8Array(await (await c.convertToBlob({ type: 'image/png' })).arrayBuffer());
    let s = ''; for (const b of u) s += String.fromCharCode(b);
    return btoa(s);
  }, readFileSync(astronaut).toString('base64'));
}

async function openBuffer(page, name, b64) {
  const n = await page.evaluate(() => window.studio.loads);
  await page.setInputFiles('#open', { name, mimeType: 'image/png', buffer: Buffer.from(b64, 'base64') });
  await waitLoads(page, n + 1);
  await sleep(150);
  return page.evaluate(() => window.studio.photo);
}

// Issue 17, items 2–4: every face of a group photo edited and exported together; the region
// (face / whole head / person); zoom, pan and the view at 100 %.
async function groupPhoto(page, { downloadsDir }) {
  const pair = await pairPng(page);
  // A window wide enough for the pair at full resolution (factor 1): preview = export exactly.
  await page.setViewportSize({ width: 1400, height: 900 });
  await sleep(200);
  const two = await openBuffer(page, 'pair.png', pair);
  if (two.faces.length < 2 || two.preview.factor !== 1) {
    check('a photo of two faces opens at full resolution', false, `${two.faces.length} face(s), factor ${two.preview.factor}`);
    return;
  }
  const original = await readPreview(page);
  const box = (i) => two.faces[i].bbox;
  const inner = (i) => { const [x, y, w, h] = box(i); return [x + 0.2 * w, y + 0.3 * h, 0.6 * w, 0.4 * h]; };
  const side = (img, i) => halves2(img, inner(i));
  const regionDiff = (a, b, i) => {
    const [x, y, w, h] = box(i);
    let max = 0;
    for (let yy = Math.round(y); yy < Math.round(y + h); yy++) {
      for (let xx = Math.round(x); xx < Math.round(x + w); xx++) {
        const o = (yy * a.width + xx) * 4;
        for (let c = 0; c < 3; c++) max = Math.max(max, Math.abs(a.data[o + c] - b.data[o + c]));
      }
    }
    return max;
  };
  const ov = await page.locator('#preview').boundingBox();
  const prect = async () => page.evaluate(() => { const r = document.getElementById('preview').getBoundingClientRect(); return { x: r.left, y: r.top, w: r.width, h: r.height }; });
  let pr = await prect();
  const at = (x, y) => [pr.x + (x / two.preview.width) * pr.w, pr.y + (y / two.preview.height) * pr.h];
  void ov;

  // Face 1: split light from the image left (a preset). Face 2: clicked, then a light put on its
  // right cheek with a click on the photo.
  await choosePreset(page, 'light:split');
  await sleep(150);
  const lookA = await readPreview(page);
  const [x1, y1, w1, h1] = box(1);
  await page.mouse.click(...at(x1 + w1 / 2, y1 + 0.1 * h1));
  await page.waitForFunction(() => window.studio.face === 1, null, { timeout: 10000 }).catch(() => {});
  const selected = await page.evaluate(() => window.studio.face);
  await page.mouse.click(...at(x1 + 0.8 * w1, y1 + 0.5 * h1));
  await sleep(200);
  const lookB = await readPreview(page);
  const edited = await page.evaluate(() => window.studio.edited());
  const blueOnBox0 = await page.evaluate(([x, y, w]) => {
    const o = document.getElementById('overlay');
    const [ox, oy, s] = window.studio.toOverlay([x, y]);
    const d = o.getContext('2d').getImageData(Math.round(ox), Math.round(oy) - 2, Math.round(w * s), 5).data;
    let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] < 140 && d[i + 1] > 160 && d[i + 2] > 200 && d[i + 3] > 150) n++;
    return n;
  }, box(0));
  check('each face keeps its own lighting: face 1 stays relit while face 2 is edited, both shown at once',
    selected === 1 && edited.join() === 'true,true' && side(lookA, 0) > side(original, 0) + 10 && regionDiff(lookB, lookA, 0) <= 1
      && side(lookB, 1) < side(original, 1) - 5,
    `face ${selected + 1} selected, edited [${edited}], face 1 left−right ${side(original, 0).toFixed(1)} → ${side(lookB, 0).toFixed(1)} (changed by face 2’s edit: ${regionDiff(lookB, lookA, 0)}), face 2 ${side(original, 1).toFixed(1)} → ${side(lookB, 1).toFixed(1)}`);
  check('the face boxes show which faces are edited (face 1’s box is drawn solid blue while face 2 is selected)',
    blueOnBox0 > 0.5 * box(0)[2], `${blueOnBox0} blue pixels along face 1’s box`);

  // Export through the button: both faces relit; equal to the preview within 2/255.
  const downloads = [];
  const onDl = (d) => downloads.push(d);
  page.on('download', onDl);
  await page.click('#export');
  await page.waitForFunction(() => /exported/.test(document.getElementById('status').textContent) || document.getElementById('status').classList.contains('error'), null, { timeout: 60000 });
  await sleep(500);
  page.off('download', onDl);
  const files = {};
  for (const d of downloads) { const p = join(downloadsDir, d.suggestedFilename()); await d.saveAs(p); files[d.suggestedFilename()] = p; }
  const exp = files['pair-relit.png'] ? await decodeInPage(page, readFileSync(files['pair-relit.png'])) : { width: 0, height: 0, data: [] };
  const de = maxDiff(lookB, exp);
  check('Export relights every edited face: the downloaded photo equals the preview of both within 2/255 (and a lighting file per face)',
    de.max <= 2 && exp.width === 1024 && files['pair-face1-lighting.json'] && files['pair-face2-lighting.json'] && regionDiff(exp, original, 0) > 20 && regionDiff(exp, original, 1) > 20,
    `files ${Object.keys(files).join(', ')}; max diff ${de.max}, ${de.over} values over 2 (${de.where})`);
  studioLog.groupExport = de.max;
  // The frame drawn as the photo copied and the ratio's shader over the edited faces' box only
  // is the ratio's shader over the whole canvas, pixel for pixel (both faces edited; also with
  // the before/after split through face 2).
  const routes = await page.evaluate(() => [0, 0.6 * window.studio.photo.preview.width].map((s) => window.studio.compareRoutes(s)));
  check('the preview drawn over the edited faces only equals the ratio shader over the whole photo (max diff 0, with and without the split)',
    routes.every((r) => r.max === 0 && r.edited === 2), routes.map((r) => `${r.edited} edited, max diff ${r.max} in ${r.over} values`).join('; '));

  // One history for the photo: undo takes back face 2’s light, then face 1’s preset (showing face 1).
  await page.keyboard.press('Control+z');
  await sleep(150);
  const u1 = maxDiff(await readPreview(page), lookA);
  await page.keyboard.press('Control+z');
  await sleep(150);
  const u2 = maxDiff(await readPreview(page), original);
  const faceAfterUndo = await page.evaluate(() => window.studio.face);
  await page.keyboard.press('Control+Shift+z');
  await page.keyboard.press('Control+Shift+z');
  await sleep(150);
  const r2 = maxDiff(await readPreview(page), lookB);
  check('undo takes back the last face’s change first, then the other face’s (and shows that face); redo puts both back',
    u1.max <= 1 && u2.max <= 1 && faceAfterUndo === 0 && r2.max <= 1,
    `after undo ${u1.max}, after a second undo ${u2.max} (face ${faceAfterUndo + 1} shown), after redo ×2 ${r2.max}`);

  // Apply to all faces: face 2's light (from the right) on face 1 too; one undo step.
  await page.evaluate(() => window.studio.face === 1 || document.getElementById('face').value === '1');
  if ((await page.evaluate(() => window.studio.face)) !== 1) await page.selectOption('#face', '1');
  await page.click('#applyall');
  await sleep(200);
  const lookC = await readPreview(page);
  const states = await page.evaluate(() => {
    const e = JSON.parse(localStorage.getItem('relight.edit.' + window.studio.photo.id));
    return e.edits.map((s) => (s ? s.lights.map((l) => l.dir.map((v) => v.toFixed(4)).join()).join(';') : ''));
  });
  check('“Apply to all faces” gives face 1 the light of face 2 (from the right now, like face 2)',
    states[0] === states[1] && states[0] !== '' && side(lookC, 0) < side(original, 0) - 5 && regionDiff(lookC, lookB, 1) <= 1,
    `lights ${states.join(' | ')}; face 1 left−right ${side(lookB, 0).toFixed(1)} → ${side(lookC, 0).toFixed(1)}`);
  await page.click('#undo');
  await sleep(150);
  const ua = maxDiff(await readPreview(page), lookB);
  check('…as one undo step', ua.max <= 1, `after undo vs before: ${ua.max}`);
  await page.click('#redo');
  await sleep(150);

  // A reload: both faces' edits are back.
  await page.reload();
  await page.waitForFunction(() => window.studio && window.studio.ready && window.studio.photo, null, { timeout: 60000 });
  await sleep(300);
  const rl = maxDiff(await readPreview(page), lookC);
  check('a reload brings back every face’s edit', rl.max === 0 && (await page.evaluate(() => window.studio.edited().join())) === 'true,true', `preview diff ${rl.max}`);

  // ---- the region: face / whole head / person ----
  const reg = await page.evaluate(() => ({ shown: document.getElementById('region').value, photo: window.studio.photo.region, def: window.studio.photo.default_region, options: [...document.getElementById('region').options].map((o) => o.text), title: document.getElementById('region').closest('label').title }));
  check('“Relight: the face / the whole head / the person” starts at the server’s default region, in plain words with a tooltip',
    reg.shown === reg.def && reg.photo === reg.def && reg.options.join() === 'the face,the whole head,the person' && reg.title.length > 40,
    `shown ${reg.shown}, photo ${reg.photo}, default ${reg.def}, options ${reg.options.join(' / ')}`);
  // The hair above the forehead: outside the face's mask, inside the head's.
  const hair = (i) => { const [x, y, w, h] = box(i); return [x + 0.3 * w, Math.max(0, y - 0.12 * h), 0.4 * w, 0.1 * h]; };
  // From the face's region (the default may be another): its look, then the head's.
  let nr = await page.evaluate(() => window.studio.regions);
  let lookF = lookC;
  if (reg.shown !== 'face') {
    await page.selectOption('#region', 'face');
    await page.waitForFunction((n) => window.studio.regions > n || document.getElementById('status').classList.contains('error'), nr, { timeout: 120000 });
    await sleep(300);
    lookF = await readPreview(page);
    nr = await page.evaluate(() => window.studio.regions);
  }
  const hairFace = Math.abs(regionMean(lookF, hair(0)) - regionMean(original, hair(0)));
  await page.selectOption('#region', 'head');
  await page.waitForFunction((n) => window.studio.regions > n || document.getElementById('status').classList.contains('error'), nr, { timeout: 120000 });
  await sleep(300);
  const lookH = await readPreview(page);
  const hairHead = Math.abs(regionMean(lookH, hair(0)) - regionMean(original, hair(0)));
  const list = await page.evaluate(() => window.studio.exportList());
  const expH = await exportRgba(page, two.id, list);
  const dh = maxDiff(lookH, expH);
  const keptEdits = await page.evaluate(() => window.studio.edited().join());
  check('the whole head: the light reaches the hair above the forehead, edits kept, and the export equals the preview within 2/255',
    hairFace < 1 && hairHead > 3 && dh.max <= 2 && keptEdits === 'true,true',
    `hair changed by ${hairFace.toFixed(1)} with the face region, ${hairHead.toFixed(1)} with the head; export vs preview ${dh.max}, ${dh.over} over 2 (${dh.where}) ${expH.error || ''} ${await page.textContent('#status')}`);
  studioLog.headExport = dh.max;
  await page.selectOption('#region', 'face');
  await page.waitForFunction((n) => window.studio.regions > n + 1 || document.getElementById('status').classList.contains('error'), nr, { timeout: 120000 });
  await sleep(200);
  const backToFace = maxDiff(await readPreview(page), lookF);
  check('…and back to the face only: the same look as before', backToFace.max === 0, `diff ${backToFace.max}`);

  // ---- zoom, pan, 100 % ----
  // The pair in a window narrower than it: the preview has half its pixels (factor 2).
  await page.setViewportSize({ width: 1280, height: 860 });
  await sleep(200);
  const half = await openBuffer(page, 'pair.png', pair);
  await choosePreset(page, 'light:rembrandt');
  await sleep(150);
  const zoomText = () => page.textContent('#zoomlevel');
  const fitText = await zoomText();
  await page.evaluate(() => document.activeElement && document.activeElement.blur());
  const details = await page.evaluate(() => window.studio.details);
  await page.keyboard.press('1');
  await page.waitForFunction((n) => window.studio.details > n, details, { timeout: 30000 }).catch(() => {});
  await sleep(300);
  const v100 = await page.evaluate(() => window.studio.view);
  const text100 = await zoomText();
  // Screen pixels against the export at full resolution: one photo pixel per screen pixel.
  const expZ = await exportRgba(page, half.id, await page.evaluate(() => window.studio.exportList()));
  pr = await prect();
  const vb = await page.locator('#view').boundingBox();
  // Around face 1 (relit), on the screen: photo pixel (x, y) is at the preview's corner + (x, y).
  const [fbx, fby, fbw, fbh] = half.faces[0].bbox;
  const clip = { x: Math.round(pr.x + fbx + fbw / 2 - 100), y: Math.round(pr.y + fby + fbh / 2 - 80), width: 200, height: 160 };
  const shot = await decodeInPage(page, await page.screenshot({ clip }));
  // Where the overlay draws (the face boxes, the light's ring) the screen shows the overlay:
  // those pixels are left out, every other one is compared.
  const drawn = await page.evaluate((c) => {
    const o = document.getElementById('overlay'), r = o.getBoundingClientRect();
    const d = o.getContext('2d').getImageData(0, 0, o.width, o.height).data;
    const out = [];
    for (let y = 0; y < c.height; y++) {
      for (let x = 0; x < c.width; x++) {
        const ox = Math.floor(c.x + x - r.left), oy = Math.floor(c.y + y - r.top);
        out.push(ox >= 0 && oy >= 0 && ox < o.width && oy < o.height && d[(oy * o.width + ox) * 4 + 3] > 0 ? 1 : 0);
      }
    }
    return out;
  }, clip);
  const covered = drawn.reduce((a, b) => a + b, 0);
  let zmax = 0, zover = 0, zat = '';
  for (let y = 0; y < shot.height; y++) {
    for (let x = 0; x < shot.width; x++) {
      if (drawn[y * shot.width + x]) continue;
      const ix = Math.round(clip.x + x - pr.x), iy = Math.round(clip.y + y - pr.y);
      if (ix < 0 || iy < 0 || ix >= expZ.width || iy >= expZ.height) { zmax = Infinity; continue; }
      for (let c = 0; c < 3; c++) {
        const d = Math.abs(shot.data[(y * shot.width + x) * 4 + c] - expZ.data[(iy * expZ.width + ix) * 4 + c]);
        if (d > zmax) { zmax = d; zat = `screen ${x}, ${y} = photo ${ix}, ${iy}`; }
        if (d > 2) zover++;
      }
    }
  }
  const det = await page.evaluate(() => { const d = window.studio.readDetail(); return d && { width: d.width, height: d.height, x0: d.x0, y0: d.y0, k: d.k, data: Array.from(d.data) }; });
  let dmax = Infinity;
  if (det) {
    dmax = 0;
    for (let y = 0; y < det.height; y++) {
      for (let x = 0; x < det.width; x++) {
        for (let c = 0; c < 3; c++) dmax = Math.max(dmax, Math.abs(det.data[(y * det.width + x) * 4 + c] - expZ.data[((det.y0 + y) * expZ.width + det.x0 + x) * 4 + c]));
      }
    }
  }
  check('key 1 shows 100 %: the screen shows the photo’s own pixels, relit as the export, within 2/255 (preview 2× smaller than the photo)',
    half.preview.factor === 2 && covered < 0.2 * drawn.length && Math.abs(v100.percent - 100) < 0.01 && /^100 %/.test(text100) && /fit/.test(fitText) && zmax <= 2 && det && det.k === 1 && dmax <= 2,
    `factor ${half.preview.factor}; zoom “${fitText}” → “${text100}”; 200×160 screen pixels (${covered} under the boxes and ring left out) vs the export: max ${zmax} (${zover} over 2, ${zat}); the full-resolution part ${det ? `${det.width}×${det.height} at ${det.x0}, ${det.y0}` : 'missing'}: max ${dmax}`);
  studioLog.zoom100 = { screen: zmax, detail: dmax };

  // The wheel zooms about the pointer: the photo's point under it stays there.
  const cx = vb.x + vb.width * 0.4, cy = vb.y + (vb.height - 34) / 2;
  await page.mouse.move(cx, cy);
  const under = async () => page.evaluate(([x, y]) => {
    const r = document.getElementById('preview').getBoundingClientRect(), p = window.studio.photo.preview;
    return [((x - r.left) / r.width) * p.width, ((y - r.top) / r.height) * p.height];
  }, [cx, cy]);
  const u0 = await under();
  await page.mouse.wheel(0, -300);
  await sleep(200);
  const vW = await page.evaluate(() => window.studio.view);
  const uW = await under();
  check('the mouse wheel zooms in about the pointer (the photo’s point under it stays put)',
    vW.percent > 120 && Math.hypot(uW[0] - u0[0], uW[1] - u0[1]) < 0.75, `zoom ${v100.percent.toFixed(0)} → ${vW.percent.toFixed(0)} % (“${await zoomText()}”); point under the pointer ${u0.map((v) => v.toFixed(1))} → ${uW.map((v) => v.toFixed(1))}`);

  // Space + drag pans (no light placed); the hand tool pans too.
  const lights0 = (await page.evaluate(() => window.studio.state.lights.length));
  await page.evaluate(() => document.activeElement && document.activeElement.blur());
  await page.keyboard.down(' ');
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  await page.mouse.move(cx + 60, cy + 40, { steps: 5 });
  await page.mouse.up();
  await page.keyboard.up(' ');
  await sleep(100);
  const vP = await page.evaluate(() => window.studio.view);
  await page.click('#hand');
  await page.mouse.move(cx, cy);
  await page.mouse.down();
  await page.mouse.move(cx - 30, cy - 20, { steps: 5 });
  await page.mouse.up();
  await page.click('#hand');
  await sleep(100);
  const vH = await page.evaluate(() => window.studio.view);
  const lights1 = (await page.evaluate(() => window.studio.state.lights.length));
  check('space + drag and the hand tool move around the zoomed photo, and place no light',
    Math.abs(vP.x - vW.x - 60) < 1.5 && Math.abs(vP.y - vW.y - 40) < 1.5 && Math.abs(vH.x - vP.x + 30) < 1.5 && Math.abs(vH.y - vP.y + 20) < 1.5 && lights1 === lights0,
    `view ${vW.x.toFixed(0)},${vW.y.toFixed(0)} → space-drag ${vP.x.toFixed(0)},${vP.y.toFixed(0)} → hand ${vH.x.toFixed(0)},${vH.y.toFixed(0)}; lights ${lights0} → ${lights1}`);

  // − zooms out a step, 0 fits, the buttons too.
  await page.keyboard.press('-');
  await sleep(100);
  const vM = await page.evaluate(() => window.studio.view);
  await page.keyboard.press('0');
  await sleep(200);
  const vF = await page.evaluate(() => window.studio.view);
  const fitShown = await zoomText();
  await page.click('#zoomin');
  await sleep(100);
  const vI = await page.evaluate(() => window.studio.view);
  await page.click('#zoomfit');
  await sleep(100);
  const vF2 = await page.evaluate(() => window.studio.view);
  await page.click('#zoom100');
  await sleep(100);
  const v1002 = await page.evaluate(() => window.studio.view);
  check('− zooms out, 0 fits the photo again, + and the buttons (Fit, 100 %) zoom',
    vM.percent < vW.percent && vF.fit && /fit/.test(fitShown) && vI.percent > vF.percent && vF2.fit && Math.abs(v1002.percent - 100) < 0.01,
    `${vW.percent.toFixed(0)} % → − ${vM.percent.toFixed(0)} % → 0 “${fitShown}” → + ${vI.percent.toFixed(0)} % → Fit ${vF2.percent.toFixed(0)} % → 100 % ${v1002.percent.toFixed(0)} %`);
  await page.keyboard.press('0');
  // A view request past the limits gets one clear error.
  const bad = await page.evaluate(async (id) => {
    const token = document.querySelector('meta[name="relight-token"]').content;
    const r = await fetch(`/api/photo/${id}/view?x=0&y=0&w=99999999&h=10&factor=1`, { headers: { 'x-relight-token': token } });
    return { status: r.status, body: await r.text() };
  }, half.id);
  check('a view larger than the photo is refused with one clear line', bad.status === 400 && /w must be between/.test(bad.body), `${bad.status} ${bad.body}`);
}

// The export of `faces` ([{face, sh}]) decoded in the page, repair off.
async function exportRgba(page, id, faces, extra = {}) {
  const png = await page.evaluate(async ({ id, faces, extra }) => {
    const token = document.querySelector('meta[name="relight-token"]').content;
    const res = await fetch(`/api/photo/${id}/export`, { method: 'POST', headers: { 'x-relight-token': token, 'content-type': 'application/json' }, body: JSON.stringify({ faces, repair: 'off', ...extra }) });
    if (!res.ok) return { error: `${res.status} ${await res.text()}` };
    const buf = new Uint8Array(await res.arrayBuffer());
    let s = ''; for (const b of buf) s += String.fromCharCode(b);
    return { png: btoa(s) };
  }, { id, faces, extra });
  if (png.error) return { width: 0, height: 0, data: [], error: png.error };
  return decodeInPage(page, Buffer.from(png.png, 'base64'));
}
const studioLog = {};

// The left-minus-right brightness of a rectangle (how one-sided its light is).
function halves2(img, [x, y, w, h]) {
  return regionMean(img, [x, y, w / 2, h]) - regionMean(img, [x + w / 2, y, w / 2, h]);
}

// ---- Issue 13: the face's folds bounded in the preview as in the export ----
// A light from below (the environment turned 120° about the horizontal axis) makes the ratio
// spike at the face's creases (under the nose, the lips' line); crates/ratio's bound_folds keeps
// them no brighter than the smooth surface around. Over the pixels the folds' guides cover, the
// preview is the export, and differs from an export without the bound (`folds: "off"`).
async function foldsFromBelow(context) {
  const srv = await startServer([astronaut]);
  const page = await context.newPage();
  try {
    await page.goto(srv.url);
    await page.waitForFunction(() => window.studio && window.studio.ready && window.studio.loads >= 1, null, { timeout: 120000 });
    const info = await page.evaluate(() => window.studio.photo);
    await page.evaluate(() => {
      const s = JSON.parse(JSON.stringify(window.studio.state));
      Object.assign(s, { yaw: 0, pitch: 120, lights: [], ambient: 0, warmth: 0 });
      window.studio.setState(s);
    });
    await sleep(100);
    const look = await readPreview(page);
    const sh = await page.evaluate(() => window.studio.finalSh());
    const exp = await exportRgba(page, info.id, [{ face: 0, sh }]);
    const off = await exportRgba(page, info.id, [{ face: 0, sh }], { folds: 'off' });
    const guided = await page.evaluate(async (id) => {
      const token = document.querySelector('meta[name="relight-token"]').content;
      const res = await fetch(`/api/photo/${id}/face/0/maps`, { headers: { 'x-relight-token': token } });
      const a = new Float32Array(await res.arrayBuffer());
      const w = Number(res.headers.get('x-width')), h = Number(res.headers.get('x-height'));
      const c = w * h, at = [];
      for (let i = 0; i < c; i++) {
        const crease = a[6 * c + 4 * i] !== 0 || a[6 * c + 4 * i + 1] !== 0 || a[6 * c + 4 * i + 2] !== 0;
        if ((crease || a[10 * c + 4 * i + 3] > 0) && a[4 * i + 3] >= 1) at.push(i);
      }
      return { w, at };
    }, info.id);
    const win = info.faces[0].window;
    let on = 0, unbounded = 0, lowered = 0;
    for (const i of guided.at) {
      const p = 4 * ((win[1] + Math.floor(i / guided.w)) * look.width + win[0] + (i % guided.w));
      let changed = false;
      for (let ch = 0; ch < 3; ch++) {
        on = Math.max(on, Math.abs(look.data[p + ch] - exp.data[p + ch]));
        const d = Math.abs(look.data[p + ch] - off.data[p + ch]);
        unbounded = Math.max(unbounded, d);
        if (d > 2) changed = true;
      }
      if (changed) lowered++;
    }
    const all = maxDiff(look, exp);
    check('under a light from below the preview bounds the face’s folds as the export does',
      guided.at.length > 1000 && on <= 2 && all.max <= 2 && unbounded > 2 && lowered >= 10,
      `${guided.at.length} pixels with a fold guide: preview vs export max ${on} (whole photo ${all.max}); vs an export with --folds off max ${unbounded}, ${lowered} pixels over 2`);
  } finally {
    await page.close();
    await stopServer(srv);
  }
}

// The "light behind the head" menu on the photo given on the command line: it did nothing there
// (the page could re-send only a photo it had opened itself); now the server estimates the open
// photo again. "The light's own" (back light) lights what is behind the head as the photo's
// ambient does; the preview of a turned light is then the export's.
async function backMenu(context) {
  const srv = await startServer([astronaut]);
  const page = await context.newPage();
  try {
    await page.goto(srv.url);
    await page.waitForFunction(() => window.studio && window.studio.ready && window.studio.loads >= 1, null, { timeout: 120000 });
    const before = await page.evaluate(() => window.studio.photo.faces[0]);
    // An edit first (the light turned 60°, more ambient): it stays, on the new estimate.
    await page.evaluate(() => {
      const s = JSON.parse(JSON.stringify(window.studio.state));
      Object.assign(s, { yaw: 60, ambient: 0.2 });
      window.studio.setState(s);
    });
    const n = await page.evaluate(() => window.studio.loads);
    await page.selectOption('#back', 'light');
    await waitLoads(page, n + 1);
    await sleep(150);
    const info = await page.evaluate(() => window.studio.photo);
    const after = info.faces[0];
    const behind = await page.evaluate(([a, b]) => [SH.evalSh(a, [0, 0, -1])[0], SH.evalSh(b, [0, 0, -1])[0]], [before.sh, after.sh]);
    const st = await page.evaluate(() => window.studio.state);
    const keptEdit = st.yaw === 60 && st.ambient === 0.2 && JSON.stringify(st.base) === JSON.stringify(after.sh);
    const look = await readPreview(page);
    const sh = await page.evaluate(() => window.studio.finalSh());
    const exp = await exportRgba(page, info.id, [{ face: 0, sh }]);
    const d = maxDiff(look, exp);
    const err = await page.evaluate(() => window.studio.lastError);
    check('the light-behind menu reads the light again for the photo given on the command line (the light’s own: light behind the head), the edit kept on the new estimate, its preview the export',
      before.back === 'dark' && after.back === 'light' && behind[1] > behind[0] + 0.05 && keptEdit && !exp.error && d.max <= 2 && !err,
      `back ${before.back} → ${after.back}; red E(−z) ${behind[0].toFixed(3)} → ${behind[1].toFixed(3)}; the edit (turn ${st.yaw}°, ambient ${st.ambient}) kept on the new estimate: ${keptEdit}; preview vs export max ${d.max} (${d.over} over 2)${exp.error ? `; export: ${exp.error}` : ''}${err ? `; error: ${err}` : ''}`);
  } finally {
    await page.close();
    await stopServer(srv);
  }
}

// ---- Issue 15: the face's own shadows in the studio ----
// The shadows menu reads the light again with the face's relief (the edit kept); under a side
// light the preview casts the face's shadows as the export does, for both models (the dominant
// light's cast shadow and the order-2 transfer), and they change the face where the relief hides
// the new light (pixels the menu's "off" preview shows brighter).
async function shadowsMenu(context) {
  const srv = await startServer([astronaut]);
  const page = await context.newPage();
  try {
    await page.goto(srv.url);
    await page.waitForFunction(() => window.studio && window.studio.ready && window.studio.loads >= 1, null, { timeout: 120000 });
    await page.evaluate(() => {
      const s = JSON.parse(JSON.stringify(window.studio.state));
      Object.assign(s, { yaw: -55, pitch: 15 });
      window.studio.setState(s);
    });
    await sleep(100);
    const off = await readPreview(page);
    const info0 = await page.evaluate(() => window.studio.photo);
    for (const mode of ['hard', 'soft']) {
      const n = await page.evaluate(() => window.studio.loads);
      await page.selectOption('#shadows', mode);
      await waitLoads(page, n + 1);
      await sleep(150);
      const info = await page.evaluate(() => window.studio.photo);
      const st = await page.evaluate(() => window.studio.state);
      const look = await readPreview(page);
      const sh = await page.evaluate(() => window.studio.finalSh());
      const exp = await exportRgba(page, info.id, [{ face: 0, sh }]);
      const d = maxDiff(look, exp);
      // Darker than with shadows off by more than 8 levels (the estimate moves a little too).
      let darker = 0;
      for (let i = 0; i < look.data.length; i += 4) {
        const a = look.data[i] + look.data[i + 1] + look.data[i + 2], b = off.data[i] + off.data[i + 1] + off.data[i + 2];
        if (b - a > 24) darker++;
      }
      const err = await page.evaluate(() => window.studio.lastError);
      check(`the shadows menu (${mode}) reads the light again with the face's relief, the edit kept, and the preview casts the face's shadows as the export does`,
        info.shadows === mode && info.faces[0].shadows === mode && info.id === info0.id && st.yaw === -55 && !exp.error && d.max <= 2 && darker >= (mode === 'hard' ? 100 : 300) && !err,
        `shadows ${info.shadows} (face ${info.faces[0].shadows}), turn ${st.yaw}°; preview vs export max ${d.max} (${d.over} over 2, ${d.where}); ${darker} pixels darker than with shadows off${exp.error ? `; export: ${exp.error}` : ''}${err ? `; error: ${err}` : ''}`);
    }
  } finally {
    await page.close();
    await stopServer(srv);
  }
}

// ---- Broken: after 8 uploads a reload showed an empty editor ----
// A server started with a photo; nine more uploads (one more than it keeps); then a reload shows
// the last photo, and with the page's memory cleared, the photo given on the command line.
async function manyUploads(context) {
  const srv = await startServer([astronaut]);
  const page = await context.newPage();
  try {
    await page.goto(srv.url);
    await page.waitForFunction(() => window.studio && window.studio.ready && window.studio.loads >= 1, null, { timeout: 120000 });
    const first = await page.evaluate(() => window.studio.photo.id);
    const t0 = Date.now();
    for (let i = 0; i < 9; i++) {
      const n = await page.evaluate(() => window.studio.loads);
      await page.setInputFiles('#open', astronaut);
      await waitLoads(page, n + 1);
    }
    await choosePreset(page, 'light:split');
    await sleep(100);
    const look = await readPreview(page);
    const lastId = await page.evaluate(() => window.studio.photo.id);
    await page.reload();
    await page.waitForFunction(() => window.studio && window.studio.ready, null, { timeout: 60000 });
    const shown = await page.evaluate(() => window.studio.photo && window.studio.photo.id);
    const d = shown ? maxDiff(await readPreview(page), look) : { max: Infinity };
    check('after 9 uploads a reload shows the last photo with its edit', shown === lastId && d.max === 0, `shown ${shown ? shown.slice(0, 8) : 'nothing'}, preview diff ${d.max} (${((Date.now() - t0) / 1000).toFixed(0)} s of uploads)`);
    await page.evaluate(() => localStorage.clear());
    await page.reload();
    await page.waitForFunction(() => window.studio && window.studio.ready, null, { timeout: 60000 });
    const init = await page.evaluate(() => window.studio.photo && window.studio.photo.id);
    const d2 = init ? maxDiff(await readPreview(page), await decodeInPage(page, readFileSync(astronaut))) : { max: Infinity };
    check('…and, the page’s memory cleared, the photo given on the command line (still kept)', init === first && d2.max <= 1, `shown ${init ? init.slice(0, 8) : 'nothing'}, vs the photo ${d2.max}`);
  } finally {
    await page.close();
    await stopServer(srv);
  }
}

// The 12 MP first preview as a person meets it: a fresh server and a fresh browser, the photo
// opened `runs` times one after the other (the first is the session's first), each timed from
// the file chosen to the first relightable frame, and to the complete region.
async function speedUploads(photo, runs) {
  const srv = await startServer();
  const ctx = await chromium.launchPersistentContext(join(work, 'speed-profile'), {
    executablePath: '/usr/bin/chromium',
    headless: true,
    viewport: { width: 1280, height: 860 },
    args: ['--headless', '--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run'],
  });
  try {
    const page = ctx.pages()[0] || await ctx.newPage();
    await page.goto(srv.url);
    await page.waitForFunction(() => window.studio && window.studio.ready, null, { timeout: 60000 });
    // The server loads its models as it starts; a person takes a moment to pick a photo.
    await sleep(2000);
    const firsts = [];
    let t = null;
    for (let i = 0; i < runs; i++) {
      const n = await page.evaluate(() => window.studio.loads);
      await page.setInputFiles('#open', photo);
      await waitLoads(page, n + 1);
      t = await page.evaluate(() => ({ ms: window.studio.timings.firstPreviewMs, all: window.studio.timings.completeMs, p: window.studio.photo }));
      firsts.push(t.ms);
      console.log(`speed: ${t.p.width}×${t.p.height} upload ${i + 1}${i ? '' : ' (the session’s first)'} to first preview ${t.ms.toFixed(0)} ms, to ${t.p.region} with highlights and folds ${t.all.toFixed(0)} ms (preview ${t.p.preview.width}×${t.p.preview.height})`);
      await sleep(1000);
    }
    if (runs > 1) {
      const sorted = firsts.slice().sort((a, b) => a - b);
      console.log(`speed: first previews over ${runs} uploads ${sorted.map((x) => x.toFixed(0)).join(' ')} ms: median ${sorted[runs >> 1].toFixed(0)}, ${sorted.filter((x) => x <= 500).length} of ${runs} within 500 ms`);
    }
    const ms = await page.evaluate(() => window.studio.benchmark(5));
    console.log(`speed: shader ${ms.toFixed(1)} ms per frame at ${t.p.preview.width}×${t.p.preview.height}`);
  } finally {
    await ctx.close();
    await stopServer(srv);
  }
}

async function main() {
  const server = await startServer();
  console.log(`server: ${server.url.replace(/token=\w+/, 'token=…')}`);
  const profile = join(work, 'profile');
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: '/usr/bin/chromium',
    headless: true,
    acceptDownloads: true,
    viewport: { width: 1280, height: 860 },
    args: ['--headless', '--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
      '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run'],
  });
  const page = context.pages()[0] || await context.newPage();
  const consoleErrors = [];
  page.on('pageerror', (e) => consoleErrors.push(String(e)));
  // Every answer 401 the page gets (the deliberate request without the token is left out).
  const unauthorized = [];
  page.on('response', (r) => { if (r.status() === 401) unauthorized.push(r.url()); });
  try {
    // Without the token nothing is served.
    const noToken = await page.goto(server.url.replace(/\?token=\w+/, ''));
    check('the page needs the token', noToken.status() === 401, `status ${noToken.status()}`);

    await page.goto(server.url);
    await page.waitForFunction(() => window.studio && window.studio.ready, null, { timeout: 60000 });
    check('the editor starts (WebGL2 shader compiled)', !(await page.evaluate(() => window.studio.lastError)));

    // ---- a broken file gets a clear error ----
    await page.setInputFiles('#open', { name: 'broken.png', mimeType: 'image/png', buffer: Buffer.from('\x89PNG\r\n\x1a\nthis is not a png') });
    await page.waitForFunction(() => document.getElementById('status').classList.contains('error'), null, { timeout: 30000 });
    const errText = await page.textContent('#status');
    check('a broken upload shows one clear error line', /cannot open broken\.png: \S.*/i.test(errText) && !errText.includes('\n'), errText);

    // ---- load the photo ----
    await page.setInputFiles('#open', astronaut);
    await waitLoads(page, 1);
    const info = await page.evaluate(() => window.studio.photo);
    const firstMs = await page.evaluate(() => window.studio.timings.firstPreviewMs);
    check('astronaut.png loads with a face', info.faces.length >= 1 && info.preview.width === 512, `${info.faces.length} face(s), first preview ${firstMs.toFixed(0)} ms`);
    const bbox = info.faces[0].bbox;
    const halves = (img) => {
      const [x, y, w, h] = bbox;
      return { left: regionMean(img, [x + 0.1 * w, y + 0.3 * h, 0.3 * w, 0.4 * h]), right: regionMean(img, [x + 0.6 * w, y + 0.3 * h, 0.3 * w, 0.4 * h]) };
    };

    // ---- the estimated lighting reproduces the photo (E' = E: ratio 1) ----
    const original = await decodeInPage(page, readFileSync(astronaut));
    const same = maxDiff(await readPreview(page), original);
    check('with its own estimated light the preview is the photo', same.max <= 1, `max diff ${same.max} (${same.where})`);

    // ---- drag the sphere: the lit side follows the light ----
    await choosePreset(page, 'light:split');
    await page.waitForFunction(() => window.studio.state.lights.length === 1);
    const before = halves(await readPreview(page));
    await page.locator('#sphere').scrollIntoViewIfNeeded();
    const sphere = await page.locator('#sphere').boundingBox();
    const cy = sphere.y + sphere.height / 2;
    await page.mouse.move(sphere.x + 2, cy);
    await page.mouse.down();
    await page.mouse.move(sphere.x + sphere.width - 2, cy, { steps: 12 });
    await page.mouse.up();
    const yaw = await page.evaluate(() => window.studio.state.yaw);
    const after = halves(await readPreview(page));
    check('split light from the image left lights the left of the face', before.left > before.right + 10, `left ${before.left.toFixed(1)} right ${before.right.toFixed(1)}`);
    // Dragging either turns the environment (yaw) or, with a light under the pointer, moves that
    // light; either way the lit side must follow the pointer to the image's right.
    check('dragging the sphere across turns the light to the right side', after.right > after.left + 10,
      `yaw ${yaw.toFixed(0)}°, left ${after.left.toFixed(1)} right ${after.right.toFixed(1)}`);

    // ---- Broken: the first frame after new maps drew the folds from another texture ----
    // (the cells' texture, made in the draw, was bound on the folds' unit for that frame.) The
    // frame drawn right after the maps are given to the shader again is the frame after it.
    {
      const r = await page.evaluate(async () => {
        await window.studio.reloadMaps();
        const a = window.studio.read().data.slice(), b = window.studio.read().data;
        let max = 0, over = 0;
        for (let i = 0; i < a.length; i++) { const d = Math.abs(a[i] - b[i]); if (d > 0) over++; if (d > max) max = d; }
        return { max, over, edited: window.studio.edited().join() };
      });
      check('the first frame after new maps is the frame after it (each texture on its own unit)', r.edited === 'true' && r.max === 0,
        `face edited ${r.edited}; first vs second frame: max ${r.max}, ${r.over} values differ`);
    }

    // ---- Speed: a drag on the sphere redraws within one frame of the shader's cost ----
    {
      const r = await timedDrag(page, [sphere.x + sphere.width - 2, cy], [sphere.x + 2, cy]);
      check('a drag on the sphere redraws within one frame (16.7 ms) of the shader’s own cost (median event → pixels)',
        r.ok, r.detail);
      studioLog.sphereDrag = r;
    }

    // ---- the lit ball is E′ on the sphere: every pixel as the plain formula paints it ----
    {
      const r = await page.evaluate(() => {
        window.studio.read(); // draws a frame: the ball shows the current light
        const c = document.getElementById('sphere');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        const sh = window.studio.finalSh();
        const back = document.getElementById('viewback').checked;
        // The light handles' rings, left out (a ring is 6 px around its light's point).
        const rings = window.studio.state.lights.map((l) => {
          const n = SH.normalize(l.dir);
          return [(((back ? -n[0] : n[0]) + 1) / 2) * c.width, ((1 - n[1]) / 2) * c.width];
        });
        const want = new Uint8ClampedArray(3);
        let max = 0, n = 0, where = '';
        for (let y = 0; y < c.height; y++) {
          for (let x = 0; x < c.width; x++) {
            if (rings.some(([rx, ry]) => Math.hypot(x + 0.5 - rx, y + 0.5 - ry) < 10)) continue;
            const u = ((x + 0.5) / c.width) * 2 - 1, v = 1 - ((y + 0.5) / c.height) * 2, r2 = u * u + v * v;
            if (r2 > 1) {
              want.fill(0);
            } else {
              const z = Math.sqrt(1 - r2);
              const e = SH.evalSh(sh, back ? [-u, v, -z] : [u, v, z]);
              for (let k = 0; k < 3; k++) want[k] = 255 * SH.linearToSrgb(e[k]);
            }
            const o = (y * c.width + x) * 4;
            for (let k = 0; k < 3; k++) {
              const diff = Math.abs(d[o + k] - want[k]);
              if (diff > max) { max = diff; where = `x ${x}, y ${y}: ${d[o + k]} vs ${want[k]}`; }
            }
            n++;
          }
        }
        return { max, n, where, lights: rings.length };
      });
      check('the lit ball shows E′ on the sphere: every pixel as evaluating the map and encoding it to sRGB gives',
        r.n > 20000 && r.max === 0, `${r.n} pixels (${r.lights} light ring(s) left out): max diff ${r.max} (${r.where || '-'})`);
    }

    // ---- a light placed and dragged on the photo itself ----
    await lightOnPhoto(page, { info, bbox, halves });

    // ---- the preview matches the export and `relight apply` within 2/255 ----
    await choosePreset(page, 'light:rembrandt');
    await page.fill('#ambient', '0.2');
    await page.dispatchEvent('#ambient', 'change');
    const sh = await page.evaluate(() => window.studio.finalSh());
    const shown = await readPreview(page);
    const exported = await page.evaluate(async ({ id, sh }) => {
      const token = document.querySelector('meta[name="relight-token"]').content;
      const post = (p, body) => fetch(p, { method: 'POST', headers: { 'x-relight-token': token, 'content-type': 'application/json' }, body: JSON.stringify(body) });
      const img = await post(`/api/photo/${id}/face/0/export`, { sh, repair: 'off' });
      const light = await post(`/api/photo/${id}/face/0/lighting`, { sh });
      const buf = new Uint8Array(await img.arrayBuffer());
      let s = ''; for (const b of buf) s += String.fromCharCode(b);
      return { status: img.status, png: btoa(s), lighting: await light.text() };
    }, { id: info.id, sh });
    const exportImg = await decodeInPage(page, Buffer.from(exported.png, 'base64'));
    const d1 = maxDiff(shown, exportImg);
    check('shader preview = server export (repair off) within 2/255', exported.status === 200 && d1.max <= 2, `max diff ${d1.max}, ${d1.over} values over 2 (${d1.where})`);
    const lightPath = join(work, 'lighting.json');
    writeFileSync(lightPath, exported.lighting);
    const cliOut = join(work, 'cli.png');
    // The shader re-renders the highlights and bounds the folds as the command does by default.
    execFileSync(bin, ['apply', astronaut, lightPath, '--intensity', '1', '--repair', 'off', '--face', '0', '-o', cliOut], { stdio: 'pipe', env: { ...process.env, RUST_BACKTRACE: '0' } });
    const cliImg = await decodeInPage(page, readFileSync(cliOut));
    const d2 = maxDiff(shown, cliImg);
    check('shader preview = `relight apply` with the exported lighting file within 2/255', d2.max <= 2, `max diff ${d2.max}, ${d2.over} values over 2 (${d2.where})`);
    const changed = maxDiff(shown, original);
    check('the new lighting changed the face', changed.max > 20, `max change ${changed.max}`);

    // ---- brush: paint the left cheek brighter ----
    await choosePreset(page, 'estimate');
    await page.check('#brush');
    await page.selectOption('#effect', 'brighter');
    await page.fill('#strength', '0.8');
    const [bx, by, bw, bh] = bbox;
    const region = [bx + 0.22 * bw, by + 0.45 * bh, 0.16 * bw, 0.2 * bh];
    const other = [bx + 0.62 * bw, by + 0.45 * bh, 0.16 * bw, 0.2 * bh];
    const pre = await readPreview(page);
    const ov = await page.locator('#preview').boundingBox();
    const toScreen = (x, y) => [ov.x + (x / info.preview.width) * ov.width, ov.y + (y / info.preview.height) * ov.height];
    let [sx, sy] = toScreen(region[0] + region[2] / 2, region[1]);
    await page.mouse.move(sx, sy);
    await page.mouse.down();
    [sx, sy] = toScreen(region[0] + region[2] / 2, region[1] + region[3]);
    await page.mouse.move(sx, sy, { steps: 8 });
    await page.mouse.up();
    await page.waitForFunction(() => window.studio.brushes >= 1 || document.getElementById('status').classList.contains('error'), null, { timeout: 30000 });
    const post = await readPreview(page);
    const gain = regionMean(post, region) - regionMean(pre, region);
    const gainOther = regionMean(post, other) - regionMean(pre, other);
    check('a brighter stroke brightens the painted region', gain > 4 && gain > gainOther + 2,
      `painted +${gain.toFixed(1)}, other cheek ${gainOther >= 0 ? '+' : ''}${gainOther.toFixed(1)} (of 255) ${await page.textContent('#status')}`);
    await page.uncheck('#brush');

    // ---- undo restores the lighting before the stroke ----
    await page.click('#undo');
    const undone = maxDiff(await readPreview(page), pre);
    check('undo brings back the lighting before the stroke', undone.max <= 1, `max diff ${undone.max}`);
    await page.click('#redo');

    // ---- export: the relit photo and the lighting file ----
    const downloads = [];
    page.on('download', (d) => downloads.push(d));
    await page.click('#export');
    await page.waitForFunction(() => /exported/.test(document.getElementById('status').textContent) || document.getElementById('status').classList.contains('error'), null, { timeout: 60000 });
    await new Promise((r) => setTimeout(r, 500));
    const files = {};
    for (const d of downloads) { const p = join(work, d.suggestedFilename()); await d.saveAs(p); files[d.suggestedFilename()] = p; }
    const png = files['astronaut-relit.png'] ? readFileSync(files['astronaut-relit.png']) : Buffer.alloc(0);
    const isPng = png.subarray(1, 4).toString() === 'PNG';
    const w = isPng ? png.readUInt32BE(16) : 0, h = isPng ? png.readUInt32BE(20) : 0;
    check('export downloads astronaut-relit.png (named after the photo) at full resolution', isPng && w === info.width && h === info.height, `${Object.keys(files).join(', ')}; ${w}×${h}`);
    let lf = null;
    try { lf = JSON.parse(readFileSync(files['astronaut-lighting.json'], 'utf8')); } catch (_) { /* checked below */ }
    check('export downloads astronaut-lighting.json with 9 × RGB coefficients', lf && lf.version === 1 && lf.sh.length === 9 && lf.sh.every((r) => r.length === 3));

    // ---- issue 17: the second pass ----
    await issue17(page, { server, info, bbox, halves, exportedLighting: files['astronaut-lighting.json'], exportedLook: post, context, unauthorized });
    await groupPhoto(page, { downloadsDir: work });
    await manyUploads(context);
    await foldsFromBelow(context);
    await backMenu(context);
    await shadowsMenu(context);
    await presetRingOnFace(page);

    // ---- the shader's cost (SwiftShader) ----
    // (The photo open now: the pair at half size, the full-resolution part drawn over it.)
    const cur = await page.evaluate(() => ({ ms: window.studio.benchmark(20), p: window.studio.photo.preview, detail: !!window.studio.readDetail() }));
    const mp = (cur.p.width * cur.p.height) / 1e6;
    console.log(`speed: shader ${cur.ms.toFixed(1)} ms per frame at ${cur.p.width}×${cur.p.height}${cur.detail ? ' and the full-resolution part over it' : ''} = ${(cur.ms / mp).toFixed(1)} ms per preview megapixel (SwiftShader); astronaut first preview ${firstMs.toFixed(0)} ms`);

    if (process.env.STUDIO_SCREENSHOT) {
      // The pair (two faces) open, the whole head relit: a Rembrandt light on both faces, the
      // light's ring on the face.
      const nr = await page.evaluate(() => window.studio.regions);
      if (await page.$eval('#region', (e) => e.value) !== 'head') {
        await page.selectOption('#region', 'head');
        await page.waitForFunction((n) => window.studio.regions > n, nr, { timeout: 120000 });
      }
      await page.evaluate(() => document.activeElement && document.activeElement.blur());
      await page.keyboard.press('0');
      await choosePreset(page, 'light:rembrandt');
      await page.click('#applyall');
      // Show the lit sphere at the top of the panel (the clicks above scrolled it).
      await page.evaluate(() => document.querySelector('#panel').scrollTo(0, 0));
      await page.waitForTimeout(300);
      await page.screenshot({ path: process.env.STUDIO_SCREENSHOT });
    }
    if (process.env.STUDIO_SPEED_PHOTO) await speedUploads(process.env.STUDIO_SPEED_PHOTO, Math.max(1, Number(process.env.STUDIO_SPEED_RUNS || 1)));
    check('no uncaught errors in the page', consoleErrors.length === 0, consoleErrors.join('; '));
  } finally {
    await context.close();
    const stop = await stopServer(server);
    check('Ctrl-C (SIGINT) stops the server cleanly', stop.code === 0, `exit ${stop.code} ${stop.sig || ''}`);
    rmSync(work, { recursive: true, force: true });
  }
  console.log(`${results.length - failures} passed, ${failures} failed`);
  process.exit(failures ? 1 : 0);
}

main().catch((e) => { console.error(`FAIL: ${e.stack || e}`); process.exit(1); });
