// relight studio: the lighting language in the browser (mirrors crates/sh).
//
// Real spherical harmonics l <= 2 with the Ramamoorthi & Hanrahan (2001) constants, in the
// project order (0,0), (1,-1), (1,0), (1,1), (2,-2), (2,-1), (2,0), (2,1), (2,2); camera frame
// x right, y up, z toward the viewer. Coefficients (9 rows of [r, g, b]) are those of a radiance
// environment map (Wen, Liu & Huang eq. 16): E(n) = sum_i c_i Y_i(n), 1.0 = photo white.
'use strict';

const SH = (() => {
  const C00 = 0.2820948, C1 = 0.4886025, C2 = 1.0925484, C20 = 0.31539157, C22 = 0.5462742;
  // Lambert kernel per band (eq. 14-15): a distant light's radiance map is A_l * Y_lm(d).
  const A = [Math.PI, (2 * Math.PI) / 3, Math.PI / 4];
  const BAND = [0, 1, 1, 1, 2, 2, 2, 2, 2];

  function basis(n) {
    const [x, y, z] = n;
    return [C00, C1 * y, C1 * z, C1 * x, C2 * x * y, C2 * y * z, C20 * (3 * z * z - 1), C2 * x * z,
      C22 * (x * x - y * y)];
  }

  function zero() { return Array.from({ length: 9 }, () => [0, 0, 0]); }
  function clone(sh) { return sh.map((r) => r.slice()); }

  function evalSh(sh, n) {
    const b = basis(n);
    const out = [0, 0, 0];
    for (let i = 0; i < 9; i++) for (let c = 0; c < 3; c++) out[c] += b[i] * sh[i][c];
    return out;
  }

  function add(a, b) { return a.map((r, i) => r.map((v, c) => v + b[i][c])); }
  function scaleRgb(sh, k) { return sh.map((r) => r.map((v, c) => v * k[c])); }

  function normalize(v) {
    const l = Math.hypot(v[0], v[1], v[2]) || 1;
    return [v[0] / l, v[1] / l, v[2] / l];
  }

  // A distant light from direction d: E(n) ~ intensity * colour * max(n.d, 0) (eq. 14-16).
  // `softness` > 0 (degrees) makes it a round area light of that angular radius with the same
  // power, as relight_sh::lights::Light::Disc: its bands are the directional light's times the
  // cap's zonal factors pi sin^2(a) / Omega (l = 1) and pi cos(a) sin^2(a) / Omega (l = 2),
  // Omega = 2 pi (1 - cos a).
  function capFactors(softness) {
    if (!(softness > 0)) return [1, 1, 1];
    const a = (Math.min(softness, 180) * Math.PI) / 180, s = Math.sin(a), c = Math.cos(a);
    const omega = 2 * Math.PI * (1 - c);
    return [1, (Math.PI * s * s) / omega, (Math.PI * c * s * s) / omega];
  }
  function light(d, color, intensity, softness = 0) {
    const b = basis(normalize(d));
    const z = capFactors(softness);
    return b.map((bi, i) => color.map((c) => A[BAND[i]] * z[BAND[i]] * bi * c * intensity));
  }

  // A uniform environment that adds `level` to E everywhere.
  function ambient(level) {
    const s = zero();
    s[0] = [level / C00, level / C00, level / C00];
    return s;
  }

  // Warmth in mired (+ warmer), as relight_sh::lights::warmth_factors: each channel times
  // blackbody(T') / blackbody(6504 K), 1/T' = 1/6504 + mired 1e-6, renormalized to keep luminance.
  const LUMA = [0.2126, 0.7152, 0.0722];
  function blackbody(kelvin) {
    const t = Math.min(Math.max(kelvin, 2000), 20000);
    const x = t <= 4000
      ? -0.2661239e9 / t ** 3 - 0.2343589e6 / t ** 2 + 0.8776956e3 / t + 0.17991
      : -3.0258469e9 / t ** 3 + 2.1070379e6 / t ** 2 + 0.2226347e3 / t + 0.24039;
    const y = t <= 2222 ? -1.1063814 * x ** 3 - 1.3481102 * x * x + 2.18555832 * x - 0.20219683
      : t <= 4000 ? -0.9549476 * x ** 3 - 1.37418593 * x * x + 2.09137015 * x - 0.16748867
        : 3.081758 * x ** 3 - 5.8733867 * x * x + 3.75112997 * x - 0.37001483;
    const cx = x / y, cy = 1, cz = (1 - x - y) / y;
    const r = 3.2404542 * cx - 1.5371385 * cy - 0.4985314 * cz;
    const g = -0.969266 * cx + 1.8760108 * cy + 0.041556 * cz;
    const b = 0.0556434 * cx - 0.2040259 * cy + 1.0572252 * cz;
    const l = LUMA[0] * r + LUMA[1] * g + LUMA[2] * b;
    return [r / l, g / l, b / l];
  }
  function warmthFactors(mired) {
    if (!Number.isFinite(mired) || mired === 0) return [1, 1, 1];
    const m0 = 1e6 / 6504, m1 = Math.max(m0 + mired, 1e6 / 20000);
    const a = blackbody(6504), b = blackbody(1e6 / m1);
    const f = [b[0] / a[0], b[1] / a[1], b[2] / a[2]];
    const l = LUMA[0] * f[0] + LUMA[1] * f[1] + LUMA[2] * f[2];
    return [f[0] / l, f[1] / l, f[2] / l];
  }

  // sRGB colour (0..1, as a colour picker gives it) to linear light, as `relight edit` reads #rrggbb.
  function srgbToLinear(v) { return v <= 0.04045 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; }
  // Linear light to the sRGB value 0..1 (clamped), the inverse: for the lit sphere and colour pickers.
  function linearToSrgb(v) {
    v = Math.min(Math.max(v, 0), 1);
    return v <= 0.0031308 ? 12.92 * v : 1.055 * v ** (1 / 2.4) - 0.055;
  }

  // 3x3 rotation matrices (row-major), camera frame.
  function rotY(deg) {
    const t = (deg * Math.PI) / 180, c = Math.cos(t), s = Math.sin(t);
    return [[c, 0, s], [0, 1, 0], [-s, 0, c]];
  }
  function rotX(deg) {
    const t = (deg * Math.PI) / 180, c = Math.cos(t), s = Math.sin(t);
    return [[1, 0, 0], [0, c, -s], [0, s, c]];
  }
  function matMul(a, b) {
    return a.map((row) => [0, 1, 2].map((j) => row[0] * b[0][j] + row[1] * b[1][j] + row[2] * b[2][j]));
  }
  function matVec(m, v) { return m.map((r) => r[0] * v[0] + r[1] * v[1] + r[2] * v[2]); }
  function transpose(m) { return [0, 1, 2].map((i) => [m[0][i], m[1][i], m[2][i]]); }

  // Rotation of band-limited functions: f'(n) = f(R^T n), so a light at d moves to R d. Each band
  // is closed under rotation, so sampling it at a few spread directions and solving a small least
  // squares problem gives the rotated coefficients exactly (up to rounding).
  const SAMPLES = (() => {
    const out = [], N = 24, g = Math.PI * (3 - Math.sqrt(5));
    for (let k = 0; k < N; k++) {
      const y = 1 - (2 * (k + 0.5)) / N, r = Math.sqrt(1 - y * y);
      out.push([Math.cos(g * k) * r, y, Math.sin(g * k) * r]);
    }
    return out;
  })();
  const BANDS = [[0], [1, 2, 3], [4, 5, 6, 7, 8]];
  function solve(a, b) {
    const n = b.length;
    a = a.map((r) => r.slice()); b = b.slice();
    for (let c = 0; c < n; c++) {
      let p = c;
      for (let r = c + 1; r < n; r++) if (Math.abs(a[r][c]) > Math.abs(a[p][c])) p = r;
      [a[c], a[p]] = [a[p], a[c]]; [b[c], b[p]] = [b[p], b[c]];
      for (let r = c + 1; r < n; r++) {
        const f = a[r][c] / a[c][c];
        for (let k = c; k < n; k++) a[r][k] -= f * a[c][k];
        b[r] -= f * b[c];
      }
    }
    const x = new Array(n).fill(0);
    for (let r = n - 1; r >= 0; r--) {
      let s = b[r];
      for (let k = r + 1; k < n; k++) s -= a[r][k] * x[k];
      x[r] = s / a[r][r];
    }
    return x;
  }
  function rotate(sh, R) {
    const Rt = transpose(R);
    const out = zero();
    out[0] = sh[0].slice();
    for (const idx of BANDS.slice(1)) {
      const M = SAMPLES.map((d) => { const b = basis(d); return idx.map((i) => b[i]); });
      const MR = SAMPLES.map((d) => { const b = basis(matVec(Rt, d)); return idx.map((i) => b[i]); });
      const MtM = idx.map((_, i) => idx.map((_, j) => M.reduce((s, row) => s + row[i] * row[j], 0)));
      for (let c = 0; c < 3; c++) {
        const vals = MR.map((row) => row.reduce((s, v, j) => s + v * sh[idx[j]][c], 0));
        const rhs = idx.map((_, i) => M.reduce((s, row, k) => s + row[i] * vals[k], 0));
        const x = solve(MtM, rhs);
        idx.forEach((i, j) => { out[i][c] = x[j]; });
      }
    }
    return out;
  }

  // The environment rotation the sphere drag controls: yaw about y, then pitch about x.
  function envRotation(yaw, pitch) { return matMul(rotX(pitch), rotY(yaw)); }

  return {
    C00, basis, zero, clone, evalSh, add, scaleRgb, normalize, light, ambient, warmthFactors, srgbToLinear, linearToSrgb,
    rotY, rotX, matMul, matVec, rotate, envRotation,
  };
})();
