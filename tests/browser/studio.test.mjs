// Real-browser tests of `relight studio`: playwright-core drives Debian's headless Chromium
// (WebGL2 on SwiftShader) against the real binary and the real library.
//
//   node studio.test.mjs [BINARY]            (default ../../target/debug/relight)
//   env: STUDIO_SCREENSHOT=path, STUDIO_SPEED_PHOTO=path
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
    await page.selectOption('#preset', 'light:split');
    await page.waitForFunction(() => window.studio.state.lights.length === 1);
    const before = halves(await readPreview(page));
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

    // ---- the preview matches the export and `relight apply` within 2/255 ----
    await page.selectOption('#preset', 'light:rembrandt');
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
    execFileSync(bin, ['apply', astronaut, lightPath, '--intensity', '1', '--repair', 'off', '--face', '0', '-o', cliOut], { stdio: 'pipe', env: { ...process.env, RUST_BACKTRACE: '0' } });
    const cliImg = await decodeInPage(page, readFileSync(cliOut));
    const d2 = maxDiff(shown, cliImg);
    check('shader preview = `relight apply` with the exported lighting file within 2/255', d2.max <= 2, `max diff ${d2.max}, ${d2.over} values over 2 (${d2.where})`);
    const changed = maxDiff(shown, original);
    check('the new lighting changed the face', changed.max > 20, `max change ${changed.max}`);

    // ---- brush: paint the left cheek brighter ----
    await page.selectOption('#preset', 'estimate');
    await page.check('#brush');
    await page.selectOption('#effect', 'brighter');
    await page.fill('#strength', '0.8');
    const [bx, by, bw, bh] = bbox;
    const region = [bx + 0.22 * bw, by + 0.45 * bh, 0.16 * bw, 0.2 * bh];
    const other = [bx + 0.62 * bw, by + 0.45 * bh, 0.16 * bw, 0.2 * bh];
    const pre = await readPreview(page);
    const ov = await page.locator('#overlay').boundingBox();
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
    const png = files['relit.png'] ? readFileSync(files['relit.png']) : Buffer.alloc(0);
    const isPng = png.subarray(1, 4).toString() === 'PNG';
    const w = isPng ? png.readUInt32BE(16) : 0, h = isPng ? png.readUInt32BE(20) : 0;
    check('export downloads relit.png at full resolution', isPng && w === info.width && h === info.height, `${Object.keys(files).join(', ')}; ${w}×${h}`);
    let lf = null;
    try { lf = JSON.parse(readFileSync(files['lighting.json'], 'utf8')); } catch (_) { /* checked below */ }
    check('export downloads a lighting file with 9 × RGB coefficients', lf && lf.version === 1 && lf.sh.length === 9 && lf.sh.every((r) => r.length === 3));

    // ---- the shader's cost (SwiftShader) ----
    const ms = await page.evaluate(() => window.studio.benchmark(20));
    const mp = (info.preview.width * info.preview.height) / 1e6;
    console.log(`speed: shader ${ms.toFixed(1)} ms per frame at ${info.preview.width}×${info.preview.height} = ${(ms / mp).toFixed(1)} ms per megapixel (SwiftShader); first preview ${firstMs.toFixed(0)} ms`);

    if (process.env.STUDIO_SPEED_PHOTO) {
      await page.setInputFiles('#open', process.env.STUDIO_SPEED_PHOTO);
      await waitLoads(page, 2);
      const t = await page.evaluate(() => ({ ms: window.studio.timings.firstPreviewMs, p: window.studio.photo }));
      console.log(`speed: ${t.p.width}×${t.p.height} upload to first preview ${t.ms.toFixed(0)} ms (preview ${t.p.preview.width}×${t.p.preview.height})`);
      const ms2 = await page.evaluate(() => window.studio.benchmark(5));
      console.log(`speed: shader ${ms2.toFixed(1)} ms per frame at ${t.p.preview.width}×${t.p.preview.height}`);
    }
    if (process.env.STUDIO_SCREENSHOT) {
      await page.selectOption('#preset', 'light:loop');
      await page.check('#split');
      await page.click('#addlight');
      // Show the lit sphere at the top of the panel (adding a light scrolls the panel down).
      await page.evaluate(() => document.querySelector('#panel').scrollTo(0, 0));
      await page.waitForTimeout(300);
      await page.screenshot({ path: process.env.STUDIO_SCREENSHOT });
    }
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
