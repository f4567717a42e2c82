// relight studio: the real-time preview. A WebGL2 fragment shader (relight.frag) computes the
// paper's ratio image I' = I * E'(n) / E(n) (eq. 8 / 13) per pixel from the photo texture, every
// face's normal + mask texture (one layer each) and two sets of 9 x RGB coefficients per face,
// the edited faces one after the other, as `relight apply` relights the faces it finds.
'use strict';

// crates/relit's guard: per channel, E is clamped below by 2% of the old map's mean over the
// front hemisphere (C00 c0 + C1 c2 / 2), and never below 1e-6.
const RELIT_GUARD = 0.02;
// A map's mean over the front hemisphere (z > 0) per channel (crates/ratio's front_mean).
function frontMean(sh) {
  return [0, 1, 2].map((c) => 0.2820948 * sh[0][c] + 0.5 * 0.4886025 * sh[2][c]);
}
function relitFloor(old) {
  return frontMean(old).map((m) => Math.max(RELIT_GUARD * m, 1e-6));
}
// crates/ratio's highlights: a highlight is relit by L'(r) / L(r) at the mirror direction r, with
// L = E / A_l per band (A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4), both guarded by relitFloor(L),
// at most MAX_SPECULAR_RATIO.
const MAX_SPECULAR_RATIO = 4;
const A_HAT = [Math.PI, 2 * Math.PI / 3, 2 * Math.PI / 3, 2 * Math.PI / 3, Math.PI / 4, Math.PI / 4, Math.PI / 4, Math.PI / 4, Math.PI / 4];
function lightingOf(e) {
  return e.map((row, k) => row.map((v) => v / A_HAT[k]));
}

// crates/ratio's steady colour (RatioOptions::steady_colour): a map's colour is its light's mean
// over the sphere, 0 where the map goes below 0 (relight_sh::plausible::clamped_mean, over the
// same 2048 Fibonacci directions), over the sum of its channels; its level is one over the sum
// of its front means (0 without light in front).
const STEADY_SAMPLES = 2048;
let steadyDirections = null;
// [r, g, b] of the colour, or null for a map without light.
function steadyColour(sh) {
  if (!steadyDirections) {
    const golden = Math.PI * (3 - Math.sqrt(5));
    steadyDirections = Array.from({ length: STEADY_SAMPLES }, (_, i) => {
      const z = 1 - 2 * (i + 0.5) / STEADY_SAMPLES, r = Math.sqrt(Math.max(1 - z * z, 0));
      return [r * Math.cos(golden * i), r * Math.sin(golden * i), z];
    });
  }
  const sum = [0, 0, 0];
  for (const d of steadyDirections) SH.evalSh(sh, d).forEach((v, c) => { sum[c] += Math.max(v, 0); });
  const total = sum[0] + sum[1] + sum[2];
  return total / STEADY_SAMPLES > 1e-6 ? sum.map((v) => v / total) : null;
}
function steadyLevel(sh) {
  const f = frontMean(sh).reduce((a, v) => a + Math.max(v, 0), 0);
  return f > 1e-6 ? 1 / f : 0;
}

// The face's own shadows (crates/ratio's shadow module, relight::ShadowPlanes). The new map's
// dominant light (DominantLight::of): the direction where the map is brightest over the front
// half of a 2048-point Fibonacci lattice (channels summed), and per channel the least squares
// fit of a + b max(w . d, 0) there; null for a map without light in front.
const DOMINANT_SAMPLES = 1024;
let dominantDirections = null;
function dominantLight(sh) {
  if (!dominantDirections) {
    const n = 2 * DOMINANT_SAMPLES, golden = Math.PI * (3 - Math.sqrt(5));
    dominantDirections = Array.from({ length: DOMINANT_SAMPLES }, (_, i) => {
      const z = 1 - 2 * (i + 0.5) / n, r = Math.sqrt(Math.max(1 - z * z, 0));
      return [Math.fround(r * Math.cos(golden * i)), Math.fround(r * Math.sin(golden * i)), Math.fround(z)];
    });
  }
  const values = dominantDirections.map((w) => SH.evalSh(sh, w));
  let best = 0, top = -Infinity;
  values.forEach((e, i) => {
    const g = e[0] + e[1] + e[2];
    // The last of equal maxima, as Rust's Iterator::max_by.
    if (g >= top) { top = g; best = i; }
  });
  if (!(top > -Infinity)) return null;
  const d = dominantDirections[best];
  let s1 = 0, sc = 0, scc = 0;
  const se = [0, 0, 0], sce = [0, 0, 0];
  dominantDirections.forEach((w, i) => {
    const c = Math.max(w[0] * d[0] + w[1] * d[1] + w[2] * d[2], 0);
    s1 += 1; sc += c; scc += c * c;
    for (let ch = 0; ch < 3; ch++) { se[ch] += values[i][ch]; sce[ch] += c * values[i][ch]; }
  });
  const det = s1 * scc - sc * sc;
  if (Math.abs(det) < 1e-12) return null;
  const beta = [0, 1, 2].map((ch) => Math.max((s1 * sce[ch] - sc * se[ch]) / det, 0));
  const sum = beta[0] + beta[1] + beta[2];
  return sum > 0 ? { direction: d, strength: sum } : null;
}
// How much of a distant light from `d` reaches each cell of a face's occlusion grid
// (relight_shape::Occlusion::light): 1 above the cell's horizon along d's azimuth (linear between
// the two nearest azimuths) by more than the penumbra, 0 below it by as much, a smooth step
// between; 1 everywhere for a light straight from the front.
function lightShares(grid, d) {
  const cells = grid.cols * grid.rows, out = new Float32Array(cells), az = grid.azimuths;
  const flat = Math.hypot(d[0], d[1]);
  if (flat < 1e-4) return out.fill(1);
  const turn = 2 * Math.PI, elevation = Math.atan2(d[2], flat);
  const phi = ((Math.atan2(d[1], d[0]) % turn) + turn) % turn;
  const k = (phi / turn) * az, k0 = Math.floor(k) % az, t = k - Math.floor(k), k1 = (k0 + 1) % az;
  const soft = Math.max(grid.penumbra, 1e-3);
  for (let c = 0; c < cells; c++) {
    const h0 = grid.horizons[c * az + k0], h1 = grid.horizons[c * az + k1];
    const u = Math.min(Math.max(((elevation - (h0 + t * (h1 - h0))) / soft) * 0.5 + 0.5, 0), 1);
    out[c] = u * u * (3 - 2 * u);
  }
  return out;
}

// The pixels no edited face covers are the photo's own: a plain copy draws them (on SwiftShader
// the ratio's shader costs 8-10x as much per pixel even where it only copies), and the ratio's
// shader runs only over the box around the edited faces' windows (a scissor). Both write the
// same texel for an untouched pixel, so the frame is the same as the ratio's shader alone.
const COPY_FRAG = `#version 300 es
precision highp float;
uniform highp sampler2D uPhoto;
uniform int uHeight;
out vec4 outColor;
void main() {
  outColor = vec4(texelFetch(uPhoto, ivec2(int(gl_FragCoord.x), uHeight - 1 - int(gl_FragCoord.y)), 0).rgb, 1.0);
}`;

class Preview {
  constructor(canvas, vertSrc, fragSrc) {
    const gl = canvas.getContext('webgl2', {
      preserveDrawingBuffer: true, antialias: false, premultipliedAlpha: false, alpha: false,
    });
    if (!gl) throw new Error('this browser has no WebGL2: the live preview needs it');
    this.gl = gl;
    this.canvas = canvas;
    this.prog = this.program(vertSrc, fragSrc);
    this.u = {};
    for (const n of ['uPhoto', 'uMaps', 'uSkin', 'uFolds', 'uShade', 'uCells', 'uFaceData', 'uFaces', 'uBounds', 'uHeight', 'uSplit']) {
      this.u[n] = gl.getUniformLocation(this.prog, n);
    }
    this.copy = this.program(vertSrc, COPY_FRAG);
    this.cu = { uPhoto: gl.getUniformLocation(this.copy, 'uPhoto'), uHeight: gl.getUniformLocation(this.copy, 'uHeight') };
    this.vao = gl.createVertexArray();
    this.photoTex = null;
    this.mapsTex = null;
    this.skinTex = null;
    this.foldsTex = null;
    this.shadeTex = null;
    this.cellsTex = null;
    this.cellsKey = null;
    this.dataTex = null;
    this.faces = [];
    this.width = 0;
    this.height = 0;
    // Tests: the ratio's shader over the whole canvas instead (the frame must be the same).
    this.whole = false;
  }

  program(vs, fs) {
    const gl = this.gl;
    const compile = (type, src) => {
      const s = gl.createShader(type);
      gl.shaderSource(s, src);
      gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error('shader: ' + gl.getShaderInfoLog(s));
      return s;
    };
    const p = gl.createProgram();
    gl.attachShader(p, compile(gl.VERTEX_SHADER, vs));
    gl.attachShader(p, compile(gl.FRAGMENT_SHADER, fs));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error('shader link: ' + gl.getProgramInfoLog(p));
    return p;
  }

  params(target) {
    const gl = this.gl;
    // Texels are read with texelFetch only: no filtering, no mipmaps.
    gl.texParameteri(target, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(target, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    gl.texParameteri(target, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(target, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
  }

  texture(internal, format, type, w, h, data) {
    const gl = this.gl;
    const t = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, t);
    this.params(gl.TEXTURE_2D);
    gl.texImage2D(gl.TEXTURE_2D, 0, internal, w, h, 0, format, type, data);
    return t;
  }

  layers(internal, format, w, h, n, data) {
    const gl = this.gl;
    const t = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, t);
    this.params(gl.TEXTURE_2D_ARRAY);
    gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, internal, w, h, n, 0, format, gl.FLOAT, data);
    return t;
  }

  setPhoto(w, h, rgba) {
    const gl = this.gl;
    if (this.photoTex) gl.deleteTexture(this.photoTex);
    this.canvas.width = w;
    this.canvas.height = h;
    this.width = w;
    this.height = h;
    this.photoTex = this.texture(gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, w, h, rgba);
  }

  // Every face: `window` [x0, y0, w, h] in this preview's pixels, `texels` [nx, ny, nz, mask],
  // `skin` (the share of pixels the ratio's bound applies to) and `highlights` (the photo's
  // specular highlight, linear, re-rendered for the new light), `crease` and `feature` (the
  // folds' guides, 4 floats a texel: crates/ratio's FoldGuide) and `local` (the albedo bound's
  // reference, r, g, b and 1 where there is one: crates/ratio's LocalMean::reference) over it,
  // `maxAlbedo` the face's bound on implausible brightening (crates/relit's bound_ratio), null
  // when it has none; with the face's own shadows, `shade` (relight::ShadowPlanes::pixels: the
  // fade, the photo's light's share, the place on the grid) and `grid` (the face's occlusion
  // grid: cols, rows, azimuths, penumbra, leastVisible, occlusion (9 floats a cell), horizons,
  // mode 'soft' or 'hard'). One texture layer per face, as large as the largest window.
  setFaces(faces) {
    const gl = this.gl;
    for (const t of [this.mapsTex, this.skinTex, this.foldsTex, this.shadeTex, this.cellsTex]) if (t) gl.deleteTexture(t);
    this.cellsTex = null;
    this.cellsKey = null;
    this.faces = faces.map((f) => ({ window: f.window, maxAlbedo: f.maxAlbedo == null ? 1e30 : f.maxAlbedo, grid: f.grid || null }));
    const n = Math.max(faces.length, 1);
    const lw = Math.max(1, ...faces.map((f) => f.window[2]));
    const lh = Math.max(1, ...faces.map((f) => f.window[3]));
    // skin: two floats a texel, [share of skin, highlight].
    const maps = new Float32Array(lw * lh * 4 * n), skin = new Float32Array(lw * lh * 2 * n);
    // folds: three layers a face, the crease guide, the feature guide, the bound's local mean.
    const folds = new Float32Array(lw * lh * 4 * 3 * n);
    // shade: one layer a face with shadows (a 1x1 layer when none has).
    const shaded = faces.some((f) => f.grid && f.shade);
    const [sw, sh] = shaded ? [lw, lh] : [1, 1];
    const shade = new Float32Array(sw * sh * 4 * n);
    faces.forEach((f, i) => {
      const [, , w, h] = f.window;
      if (!(w * h > 0) || f.texels.length < 4 * w * h) return;
      const hl = f.highlights && f.highlights.length === w * h ? f.highlights : null;
      const cr = f.crease && f.crease.length === 4 * w * h ? f.crease : null;
      const fe = f.feature && f.feature.length === 4 * w * h ? f.feature : null;
      const lo = f.local && f.local.length === 4 * w * h ? f.local : null;
      for (let y = 0; y < h; y++) {
        maps.set(f.texels.subarray(4 * y * w, 4 * (y + 1) * w), 4 * (i * lw * lh + y * lw));
        if (cr) folds.set(cr.subarray(4 * y * w, 4 * (y + 1) * w), 4 * (3 * i * lw * lh + y * lw));
        if (fe) folds.set(fe.subarray(4 * y * w, 4 * (y + 1) * w), 4 * ((3 * i + 1) * lw * lh + y * lw));
        if (lo) folds.set(lo.subarray(4 * y * w, 4 * (y + 1) * w), 4 * ((3 * i + 2) * lw * lh + y * lw));
        if (shaded && f.grid && f.shade && f.shade.length === 4 * w * h) shade.set(f.shade.subarray(4 * y * w, 4 * (y + 1) * w), 4 * (i * lw * lh + y * lw));
        const o = 2 * (i * lw * lh + y * lw);
        for (let x = 0; x < w; x++) {
          if (f.skin.length === w * h) skin[o + 2 * x] = f.skin[y * w + x];
          if (hl) skin[o + 2 * x + 1] = hl[y * w + x];
        }
      }
    });
    this.mapsTex = this.layers(gl.RGBA32F, gl.RGBA, lw, lh, n, maps);
    this.skinTex = this.layers(gl.RG32F, gl.RG, lw, lh, n, skin);
    this.foldsTex = this.layers(gl.RGBA32F, gl.RGBA, lw, lh, 3 * n, folds);
    this.shadeTex = this.layers(gl.RGBA32F, gl.RGBA, sw, sh, n, shade);
  }

  // The occlusion grids of every face as one texture, a layer a face: a row of cells is
  // 3 texels a cell of O (9 floats, then the light's share of the cell for the hard model),
  // redone when a hard model's light moves (`key`).
  setCells(lights, key) {
    const gl = this.gl;
    if (this.cellsTex && key === this.cellsKey) return;
    // The new light's share of each cell, only when that light moved (`lights[i]`: face i's
    // dominant light's direction, where it casts its shadow).
    const shares = this.faces.map((f, i) => (f.grid && lights[i] ? lightShares(f.grid, lights[i]) : null));
    if (this.cellsTex) gl.deleteTexture(this.cellsTex);
    const n = Math.max(this.faces.length, 1);
    const cw = Math.max(1, ...this.faces.map((f) => (f.grid ? f.grid.cols : 0)));
    const ch = Math.max(1, ...this.faces.map((f) => (f.grid ? f.grid.rows : 0)));
    const data = new Float32Array(3 * cw * ch * 4 * n);
    this.faces.forEach((f, i) => {
      const g = f.grid;
      if (!g) return;
      for (let c = 0; c < g.cols * g.rows; c++) {
        const o = 4 * (i * 3 * cw * ch + Math.floor(c / g.cols) * 3 * cw + 3 * (c % g.cols));
        data.set(g.occlusion.subarray(9 * c, 9 * c + 9), o);
        data[o + 11] = shares[i] ? shares[i][c] : 1;
      }
    });
    this.cellsTex = this.layers(gl.RGBA32F, gl.RGBA, 3 * cw, ch, n, data);
    this.cellsKey = key;
  }

  // Draws the preview: `faces[i]` = {old: the photo's estimate, now: the edited lighting, on:
  // whether the face is edited (the others are left as they are, as in the export)}; columns
  // left of `split` (preview pixels) show the original photo.
  draw(faces, split) {
    const gl = this.gl;
    if (!this.photoTex || !this.mapsTex) return;
    const n = Math.min(faces.length, this.faces.length);
    // Per face, one row of 26 texels: E (9), E' (9), the guard floor and bound, the window, on,
    // the highlights' guard floor and limit, the steady colour of E and of E' (rgb, the level
    // in a; a colour of -1 where there is none), the shadows' model for E' (0 none, 1 the
    // order-2 transfer, 2 the dominant light), the grid's columns and rows and the least share,
    // and the dominant light's direction and strength (channels summed).
    // (A uniform array was slower on SwiftShader: 84 against 55 ms a frame at 512².)
    const ROW = 26;
    const data = new Float32Array(ROW * 4 * Math.max(n, 1));
    // The dominant light's direction where a face casts its shadow (the cells' shares follow it).
    const lights = [], keys = [];
    // The box around every edited face's window: the pixels outside it skip the faces' loop.
    const bounds = [1e9, 1e9, -1, -1];
    for (let i = 0; i < n; i++) {
      const f = faces[i], o = ROW * 4 * i;
      if (f.on) {
        const [x, y, w, h] = this.faces[i].window;
        bounds[0] = Math.min(bounds[0], x); bounds[1] = Math.min(bounds[1], y);
        bounds[2] = Math.max(bounds[2], x + w); bounds[3] = Math.max(bounds[3], y + h);
      }
      for (let k = 0; k < 9; k++) {
        data.set(f.old[k], o + 4 * k);
        data.set(f.now[k], o + 4 * (9 + k));
      }
      data.set(relitFloor(f.old), o + 4 * 18);
      data[o + 4 * 18 + 3] = this.faces[i].maxAlbedo;
      data.set(this.faces[i].window, o + 4 * 19);
      data[o + 4 * 20] = f.on ? 1 : 0;
      data.set(relitFloor(lightingOf(f.old)), o + 4 * 21);
      data[o + 4 * 21 + 3] = MAX_SPECULAR_RATIO;
      [f.old, f.now].forEach((sh, k) => {
        data.set(steadyColour(sh) || [-1, -1, -1], o + 4 * (22 + k));
        data[o + 4 * (22 + k) + 3] = steadyLevel(sh);
      });
      const g = this.faces[i].grid;
      if (g && f.on) {
        const light = g.mode === 'hard' ? dominantLight(f.now) : null;
        data.set([light ? 2 : 1, g.cols, g.rows, g.leastVisible], o + 4 * 24);
        if (light) {
          data.set([...light.direction, light.strength], o + 4 * 25);
          lights[i] = light.direction;
          keys[i] = light.direction.join(',');
        }
      }
    }
    const { prog, u } = this;
    gl.viewport(0, 0, this.width, this.height);
    gl.bindVertexArray(this.vao);
    // The box within the canvas and right of the split (column x shows the original while
    // x + 0.5 < split, as the shader's own test).
    const x0 = Math.max(0, bounds[0], Math.ceil(split - 0.5)), x1 = Math.min(this.width, bounds[2]);
    const y0 = Math.max(0, bounds[1]), y1 = Math.min(this.height, bounds[3]);
    if (!this.whole) {
      gl.activeTexture(gl.TEXTURE0);
      gl.bindTexture(gl.TEXTURE_2D, this.photoTex);
      gl.useProgram(this.copy);
      gl.uniform1i(this.cu.uPhoto, 0);
      gl.uniform1i(this.cu.uHeight, this.height);
      gl.drawArrays(gl.TRIANGLES, 0, 3);
      // Nothing edited in sight: done.
      if (bounds[2] < 0 || x1 <= x0 || y1 <= y0) return;
    }
    // The cells first: making their texture binds it on the active unit, which must not be
    // one of the shader's (it took the folds' unit for the frame after every setFaces).
    gl.activeTexture(gl.TEXTURE0);
    this.setCells(lights, keys.join(';'));
    gl.useProgram(prog);
    const bind = (unit, target, tex, name) => {
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(target, tex);
      gl.uniform1i(u[name], unit);
    };
    bind(0, gl.TEXTURE_2D, this.photoTex, 'uPhoto');
    bind(1, gl.TEXTURE_2D_ARRAY, this.mapsTex, 'uMaps');
    bind(2, gl.TEXTURE_2D_ARRAY, this.skinTex, 'uSkin');
    bind(4, gl.TEXTURE_2D_ARRAY, this.foldsTex, 'uFolds');
    bind(5, gl.TEXTURE_2D_ARRAY, this.shadeTex, 'uShade');
    bind(6, gl.TEXTURE_2D_ARRAY, this.cellsTex, 'uCells');
    if (this.dataTex) gl.deleteTexture(this.dataTex);
    this.dataTex = this.texture(gl.RGBA32F, gl.RGBA, gl.FLOAT, ROW, Math.max(n, 1), data);
    bind(3, gl.TEXTURE_2D, this.dataTex, 'uFaceData');
    gl.uniform1i(u.uFaces, n);
    gl.uniform4i(u.uBounds, ...(bounds[2] < 0 ? [0, 0, 0, 0] : bounds));
    gl.uniform1i(u.uHeight, this.height);
    gl.uniform1f(u.uSplit, split);
    if (!this.whole) {
      gl.enable(gl.SCISSOR_TEST);
      gl.scissor(x0, this.height - y1, x1 - x0, y1 - y0);
    }
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    gl.disable(gl.SCISSOR_TEST);
  }

  // Draws both programs once on a 1×1 photo with one edited face and waits for it: SwiftShader
  // compiles a program at its first draw, which would otherwise fall on the first photo's first
  // preview and the first edit. Leaves the preview as it was before (no photo).
  warmUp() {
    const gl = this.gl, { width, height } = this.canvas;
    this.setPhoto(1, 1, new Uint8Array([128, 128, 128, 255]));
    const guide = new Float32Array([0, 0, 1, 0.5]);
    this.setFaces([{ window: [0, 0, 1, 1], texels: new Float32Array([0, 0, 1, 1]), skin: new Float32Array([1]),
      highlights: new Float32Array([0.1]), crease: guide, feature: guide, local: new Float32Array([0.5, 0.5, 0.5, 1]),
      maxAlbedo: 1 }]);
    const sh = [[1, 1, 1], [0, 0, 0], [0.5, 0.5, 0.5], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]];
    this.draw([{ old: sh, now: sh.map((c) => c.map((v) => 0.8 * v)), on: true }], 0);
    this.finish();
    for (const t of [this.photoTex, this.mapsTex, this.skinTex, this.foldsTex, this.shadeTex, this.cellsTex, this.dataTex]) gl.deleteTexture(t);
    this.photoTex = this.mapsTex = this.skinTex = this.foldsTex = this.shadeTex = this.cellsTex = this.dataTex = null;
    this.cellsKey = null;
    this.faces = [];
    this.width = this.height = 0;
    this.canvas.width = width;
    this.canvas.height = height;
  }

  // The preview's pixels, RGBA, top row first (for tests and the export check).
  read() {
    const gl = this.gl;
    const { width: w, height: h } = this;
    const buf = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, buf);
    const out = new Uint8Array(w * h * 4);
    for (let y = 0; y < h; y++) out.set(buf.subarray((h - 1 - y) * w * 4, (h - y) * w * 4), y * w * 4);
    return { width: w, height: h, data: out };
  }

  // Waits for the GPU (SwiftShader: the CPU) to finish the last draw.
  finish() {
    const px = new Uint8Array(4);
    this.gl.readPixels(0, 0, 1, 1, this.gl.RGBA, this.gl.UNSIGNED_BYTE, px);
  }
}

