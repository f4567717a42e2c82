#version 300 es
// The paper's ratio image, per pixel (Wen, Liu & Huang eq. 8 and 13):
//   I'(p) = I(p) * E'(n(p)) / E(n(p))
// in linear light, blended through the soft face mask, then back to sRGB. E is the photo's
// estimated radiance environment map (eq. 16), E' the one being edited; both are 9 x RGB
// spherical-harmonic coefficients in the project's order and constants. The sRGB curve, the
// guard on E and the clamps mirror crates/relit and crates/photo, so this preview matches
// `relight apply` with the same lighting within 2/255.
precision highp float;
precision highp int;

uniform highp sampler2D uPhoto;        // RGBA8, top row first, sRGB-encoded
uniform highp sampler2DArray uMaps;    // RGBA32F, one layer per face over its window: normal xyz, mask
// RGBA32F, three layers per face (3f, 3f + 1, 3f + 2): the folds' crease guide (the smooth
// surface's normal, how much of a crease) and feature guide (normal, share), crates/ratio's
// FoldGuide; what the albedo bound judges a pixel by (rgb, and a = 1 where there is one), its
// LocalMean::reference: the brighter of the pixel and the local mean of its kind.
uniform highp sampler2DArray uFolds;
uniform highp sampler2DArray uSkin;    // RG32F, one layer per face: share of skin (where the bound applies), the photo's highlight
// RGBA32F, one layer per face with its own shadows (relight::ShadowPlanes::pixels): the mask that
// fades the relief (0: the smooth ratio), the share of the photo's light the pixel receives
// (v_old), the pixel's place on the occlusion grid (cell coordinates, centres at integers).
uniform highp sampler2DArray uShade;
// RGBA32F, one layer per face: its occlusion grid, 3 texels a cell: the hidden transfer O
// (relight_shape::Occlusion, 9 floats) and in the last float the new dominant light's share of
// the cell (relight_shape::Occlusion::light).
uniform highp sampler2DArray uCells;
// Per face (row f of a float texture: a uniform array was slower on SwiftShader): texels 0-8 E (the photo's estimate), 9-17 E' (the edited lighting), 18 the
// guard floor on E (rgb, crates/relit) and the albedo bound (a, bound_ratio), 19 the window in
// preview pixels (x0, y0, w, h), 20 whether the face is edited, 21 the highlights' guard floor on
// L = E / A_l (rgb) and the limit of their ratio (a), 22 and 23 the steady colour of E and of E'
// (rgb, -1 where the map has no light; one over the sum of its front means in a); 24 the
// shadows' model for E' (x: 0 none, 1 the order-2 transfer, 2 the dominant light; y, z: the
// grid's columns and rows; w: the least share the ratio divides by), 25 the dominant light's
// direction (xyz) and strength, channels summed (w).
uniform highp sampler2D uFaceData;
#define DATA(i, f) texelFetch(uFaceData, ivec2((i), (f)), 0)
uniform int uFaces;
uniform ivec4 uBounds;                 // x0, y0, x1, y1 around every edited face's window
uniform int uHeight;                   // preview height
uniform float uSplit;                  // columns left of this show the original (before/after)

out vec4 outColor;

const float C00 = 0.2820948;
const float C1 = 0.4886025;
const float C2 = 1.0925484;
const float C20 = 0.31539157;
const float C22 = 0.5462742;

// A map's 9 coefficients (texels base..base+8 of face f's row), fetched once per face and pixel.
void coefficients(int f, int base, out vec3 c[9]) {
  for (int i = 0; i < 9; i++) c[i] = DATA(base + i, f).rgb;
}

// The three bands of a map at n (l = 0, 1, 2), in the project's order and constants.
void bands(vec3 c[9], vec3 n, out vec3 b0, out vec3 b1, out vec3 b2) {
  b0 = c[0] * C00;
  b1 = c[1] * (C1 * n.y) + c[2] * (C1 * n.z) + c[3] * (C1 * n.x);
  b2 = c[4] * (C2 * n.x * n.y) + c[5] * (C2 * n.y * n.z)
     + c[6] * (C20 * (3.0 * n.z * n.z - 1.0))
     + c[7] * (C2 * n.x * n.z) + c[8] * (C22 * (n.x * n.x - n.y * n.y));
}

// E(n).
vec3 evalSh(vec3 c[9], vec3 n) {
  vec3 b0, b1, b2;
  bands(c, n, b0, b1, b2);
  return b0 + b1 + b2;
}

// The lighting L = E / A_l (eq. 15 inverted) of a map at direction d.
vec3 evalLight(vec3 c[9], vec3 d) {
  const float PI = 3.14159265;
  vec3 b0, b1, b2;
  bands(c, d, b0, b1, b2);
  return b0 / PI + b1 / (2.0 * PI / 3.0) + b2 / (PI / 4.0);
}

// crates/ratio's steady colour (RatioOptions::steady_colour), on the two maps' guarded values
// at a normal: where the photo's light is weak and its green out of line, or the new light all
// but dark and saturated, both toward their own colours; then no channel of either far below
// the others (OUT_OF_LINE); E at least its floor again.
const vec3 WEAK_LIGHT = vec3(0.03, 0.1, 0.3);
const vec2 ODD_GREEN = vec2(1.0, 1.22);
const float OUT_OF_LINE = 0.1;
const vec2 SATURATED = vec2(0.25, 0.5);
float below(float e0, float e1, float v) { return 1.0 - smoothstep(e0, e1, v); }
float maxOf(vec3 v) { return max(max(v.r, v.g), v.b); }
float minOf(vec3 v) { return min(min(v.r, v.g), v.b); }
float sumOf(vec3 v) { return v.r + v.g + v.b; }
float oddGreen(vec3 c, vec3 e) {
  vec3 r = e / max(c, vec3(1e-6));
  float under = min(r.r, r.b) / max(r.g, 1e-12), over = r.g / max(max(r.r, r.b), 1e-12);
  return max(max(under, over), 1.0);
}
float spread(vec3 c, vec3 e) {
  vec3 r = e / max(c, vec3(1e-6));
  float hi = maxOf(r);
  return hi > 1e-20 ? minOf(r) / hi : 1.0;
}
vec3 inLine(vec3 c, vec3 e) { return max(e, OUT_OF_LINE * maxOf(e / max(c, vec3(1e-6))) * c); }
vec3 toward(vec3 c, vec3 e, float t) { return e + t * (sumOf(e) * c - e); }
// The ratio of the guarded E' (at least 0) over the guarded E (at least floorE), steadied.
vec3 steadiedRatio(int f, vec3 E, vec3 E2, vec3 floorE) {
  vec4 so = DATA(22, f), sn = DATA(23, f);
  if (so.a <= 0.0 || so.r < 0.0) return E2 / E;
  bool hasNew = sn.r >= 0.0;
  float level = sumOf(E) * so.a, level2 = sumOf(E2) * sn.a;
  float weak = below(WEAK_LIGHT.y, WEAK_LIGHT.z, level) * (1.0 - below(WEAK_LIGHT.x, WEAK_LIGHT.y, level));
  float odd = 1.0 - below(ODD_GREEN.x, ODD_GREEN.y, oddGreen(so.rgb, E));
  float dark = below(WEAK_LIGHT.x, WEAK_LIGHT.y, level2);
  float faint = (hasNew && sn.a > 0.0) ? dark * below(SATURATED.x, SATURATED.y, spread(sn.rgb, E2)) : 0.0;
  float t = max(weak * odd * (1.0 - dark), faint);
  if (hasNew) E2 = inLine(sn.rgb, toward(sn.rgb, E2, t));
  return E2 / max(inLine(so.rgb, toward(so.rgb, E, t)), floorE);
}

// crates/ratio's ratio at a normal: max(E', 0) / max(E, floor), steadied, as the preview's own
// ratio.
vec3 ratioAt(int f, vec3 co[9], vec3 cn[9], vec3 n, vec3 floorE) {
  return steadiedRatio(f, max(evalSh(co, n), floorE), max(evalSh(cn, n), vec3(0.0)), floorE);
}

// The four cells around a place on face f's grid and the place between their centres, as
// relight_shape's Cells::corners.
void cellCorners(int f, vec2 at, out ivec2 c0, out ivec2 c1, out vec2 t) {
  vec4 g = DATA(24, f);
  c0 = ivec2(floor(at));
  c1 = min(c0 + 1, ivec2(int(g.y) - 1, int(g.z) - 1));
  t = at - vec2(c0);
}
vec4 cellTexel(int f, ivec2 c, int k) { return texelFetch(uCells, ivec3(3 * c.x + k, c.y, f), 0); }
// Texel k of the four corners, bilinear (top row first, as Occlusion::at).
vec4 cellMix(int f, ivec2 c0, ivec2 c1, vec2 t, int k) {
  vec4 a = cellTexel(f, c0, k), b = cellTexel(f, ivec2(c1.x, c0.y), k);
  vec4 d = cellTexel(f, ivec2(c0.x, c1.y), k), e = cellTexel(f, c1, k);
  vec4 top = a + t.x * (b - a), bottom = d + t.x * (e - d);
  return top + t.y * (bottom - top);
}
// The share of E' a pixel with normal n receives under its face's relief faded by sd.x, as
// crates/relight's LightShares::at: the dominant light's (crates/ratio's lit_share) or the
// order-2 transfer's (visibility).
float shadowShare(int f, vec4 sd, vec3 n, vec3 cn[9]) {
  ivec2 c0, c1;
  vec2 t;
  cellCorners(f, sd.zw, c0, c1, t);
  if (DATA(24, f).x > 1.5) {
    vec4 l = DATA(25, f);
    float seen = 1.0 - sd.x * (1.0 - cellMix(f, c0, c1, t, 2).a);
    float full = sumOf(evalSh(cn, n));
    if (!(full > 0.0) || seen >= 1.0) return 1.0;
    float cosine = max(dot(n, l.xyz), 0.0);
    return clamp((full - l.w * cosine * (1.0 - max(seen, 0.0))) / full, 0.0, 1.0);
  }
  vec4 o0 = cellMix(f, c0, c1, t, 0) * sd.x, o1 = cellMix(f, c0, c1, t, 1) * sd.x;
  float o8 = cellMix(f, c0, c1, t, 2).r * sd.x;
  float y[9] = float[9](C00, C1 * n.y, C1 * n.z, C1 * n.x, C2 * n.x * n.y, C2 * n.y * n.z,
    C20 * (3.0 * n.z * n.z - 1.0), C2 * n.x * n.z, C22 * (n.x * n.x - n.y * n.y));
  float o[9] = float[9](o0.x, o0.y, o0.z, o0.w, o1.x, o1.y, o1.z, o1.w, o8);
  float full = 0.0, hidden = 0.0;
  for (int i = 0; i < 9; i++) {
    float c = sumOf(cn[i]);
    full += c * y[i];
    hidden += c * o[i];
  }
  if (!(full > 0.0) || hidden == 0.0) return 1.0;
  return clamp((full - hidden) / full, 0.0, 1.0);
}

float luma(vec3 c) { return dot(c, vec3(0.2126, 0.7152, 0.0722)); }

const float SPIKE = 1.5;               // crates/ratio's cavity::SPIKE

vec3 toLinear(vec3 c) {
  vec3 lo = c / 12.92;
  vec3 hi = pow((c + 0.055) / 1.055, vec3(2.4));
  return mix(hi, lo, vec3(lessThanEqual(c, vec3(0.04045))));
}

vec3 toSrgb(vec3 l) {
  l = clamp(l, 0.0, 1.0);
  vec3 lo = l * 12.92;
  vec3 hi = 1.055 * pow(l, vec3(1.0 / 2.4)) - 0.055;
  return mix(hi, lo, vec3(lessThanEqual(l, vec3(0.0031308))));
}

void main() {
  ivec2 p = ivec2(int(gl_FragCoord.x), uHeight - 1 - int(gl_FragCoord.y));
  vec3 src = texelFetch(uPhoto, p, 0).rgb;
  vec3 outc = src;
  if (gl_FragCoord.x >= uSplit && p.x >= uBounds.x && p.y >= uBounds.y && p.x < uBounds.z && p.y < uBounds.w) {
    // The edited faces one after the other on the running pixel, in linear light, as
    // `relight apply` relights each face on the photo the one before left.
    vec3 I = vec3(0.0);
    bool touched = false;
    for (int f = 0; f < uFaces; f++) {
      ivec4 win = ivec4(DATA(19, f));
      ivec2 q = p - win.xy;
      if (q.x < 0 || q.y < 0 || q.x >= win.z || q.y >= win.w) continue;
      if (DATA(20, f).r < 0.5) continue;
      vec4 m = texelFetch(uMaps, ivec3(q, f), 0);
      if (m.a <= 0.0) continue;
      if (!touched) { I = toLinear(src); touched = true; }
      // As crates/relit: r = max(E', 0) / max(E, floor), bounded where it would brighten a pixel
      // past max(I, rho_max E') (bound_ratio); I' = I + m (I r - I), m <= 1.
      vec4 fl = DATA(18, f);
      vec3 co[9], cn[9];
      coefficients(f, 0, co);
      coefficients(f, 9, cn);
      vec3 E = max(evalSh(co, m.xyz), fl.rgb);
      vec3 E2 = max(evalSh(cn, m.xyz), vec3(0.0));
      float w = min(m.a, 1.0);
      vec3 ratio = steadiedRatio(f, E, E2, fl.rgb);
      if (DATA(24, f).x > 0.5) {
        // As crates/ratio's shadow_ratio: r * v_new / max(v_old, least share).
        vec4 sd = texelFetch(uShade, ivec3(q, f), 0);
        if (sd.x > 0.0) ratio *= shadowShare(f, sd, m.xyz, cn) / max(sd.y, DATA(24, f).w);
      }
      vec3 lit = I * ratio;
      vec2 sk = texelFetch(uSkin, ivec3(q, f), 0).rg;
      if (sk.g > 0.0) {
        // As crates/ratio's relight_highlights: per channel sp = min(highlight, I) is relit by
        // L'(r) / L(r) at the mirror direction r of the view about n, the rest by the ratio.
        vec3 n = m.xyz;
        vec3 r = vec3(2.0 * n.z * n.x, 2.0 * n.z * n.y, 2.0 * n.z * n.z - 1.0);
        vec4 lf = DATA(21, f);
        vec3 rs = min(max(evalLight(cn, r), lf.rgb) / max(evalLight(co, r), lf.rgb), vec3(lf.a));
        vec3 sp = max(min(vec3(sk.g), I), vec3(0.0));
        lit = (I - sp) * ratio + sp * rs;
      }
      // The bound judges the pixel by the brighter of itself and the local mean of its kind
      // (crates/ratio's LocalMean::reference):
      // r <= max(1, rho_max E' / mean), the pixel itself where there is none.
      float s = sk.r;
      vec4 lo = texelFetch(uFolds, ivec3(q, 3 * f + 2), 0);
      vec3 mean = lo.a > 0.0 ? lo.rgb : I;
      vec3 capped = I * max(vec3(1.0), fl.a * E2 / max(mean, vec3(1e-30)));
      lit = mix(lit, min(lit, mix(capped, lit, vec3(lessThanEqual(mean, vec3(0.0))))), s);
      // As crates/ratio's bound_folds, on the ratio so far (lit / I): a crease no brighter than
      // the smooth surface around it, a fold's feature than SPIKE x it (its share t).
      vec4 cg = texelFetch(uFolds, ivec3(q, 3 * f), 0);
      vec4 fg = texelFetch(uFolds, ivec3(q, 3 * f + 1), 0);
      if (cg.xyz != vec3(0.0) || fg.w > 0.0) {
        vec3 re = mix(ratio, lit / max(I, vec3(1e-30)), vec3(greaterThan(I, vec3(0.0))));
        if (cg.xyz != vec3(0.0)) {
          float rl = luma(re);
          float cap = max(luma(ratioAt(f, co, cn, cg.xyz, fl.rgb)), 0.0) * (SPIKE - (SPIKE - 1.0) * cg.w);
          if (rl > cap * (1.0 + 1e-4) && rl > 0.0) re *= cap / rl;
        }
        if (fg.w > 0.0) {
          float rl = luma(re);
          float cap = SPIKE * max(luma(ratioAt(f, co, cn, fg.xyz, fl.rgb)), 0.0);
          if (rl > 0.0 && rl > cap) re *= 1.0 - fg.w * (1.0 - cap / rl);
        }
        lit = I * re;
      }
      I = I + w * (lit - I);
    }
    if (touched) outc = toSrgb(I);
  }
  outColor = vec4(outc, 1.0);
}
