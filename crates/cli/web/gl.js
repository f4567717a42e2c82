// relight studio: the real-time preview. A WebGL2 fragment shader (relight.frag) computes the
// paper's ratio image I' = I * E'(n) / E(n) (eq. 8 / 13) per pixel from the photo texture, the
// face's normal + mask texture and two sets of 9 x RGB coefficients.
'use strict';

// crates/relit's guard: per channel, E is clamped below by 2% of the old map's mean over the
// front hemisphere (C00 c0 + C1 c2 / 2), and never below 1e-6.
const RELIT_GUARD = 0.02;
function relitFloor(old) {
  return [0, 1, 2].map((c) => Math.max(RELIT_GUARD * (0.2820948 * old[0][c] + 0.5 * 0.4886025 * old[2][c]), 1e-6));
}

class Preview {
  constructor(canvas, vertSrc, fragSrc) {
    const gl = canvas.getContext('webgl2', {
      preserveDrawingBuffer: true, antialias: false, premultipliedAlpha: false, alpha: false,
    });
    if (!gl) throw new Error('this browser has no WebGL2: the live preview needs it');
    this.gl = gl;
    this.canvas = canvas;
    this.prog = this.program(vertSrc, fragSrc);
    this.vao = gl.createVertexArray();
    this.u = {};
    for (const n of ['uPhoto', 'uMaps', 'uWindow', 'uHeight', 'uOld', 'uNew', 'uSplit', 'uFloor', 'uMaxAlbedo', 'uSkin']) {
      this.u[n] = gl.getUniformLocation(this.prog, n);
    }
    this.photoTex = null;
    this.mapsTex = null;
    this.skinTex = null;
    this.window = [0, 0, 0, 0];
    this.width = 0;
    this.height = 0;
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

  texture(internal, format, type, w, h, data) {
    const gl = this.gl;
    const t = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, t);
    // Texels are read with texelFetch only: no filtering, no mipmaps.
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
    gl.texImage2D(gl.TEXTURE_2D, 0, internal, w, h, 0, format, type, data);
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

  // `skin`: the share of skin per texel and `maxAlbedo` the face's bound on implausible
  // brightening there (crates/relit's bound_ratio), null when it has none.
  setFace(window, texels, skin, maxAlbedo) {
    const gl = this.gl;
    if (this.mapsTex) gl.deleteTexture(this.mapsTex);
    if (this.skinTex) gl.deleteTexture(this.skinTex);
    this.window = window;
    this.maxAlbedo = maxAlbedo == null ? 1e30 : maxAlbedo;
    const [, , w, h] = window;
    this.mapsTex = this.texture(gl.RGBA32F, gl.RGBA, gl.FLOAT, Math.max(w, 1), Math.max(h, 1),
      w * h > 0 ? texels : new Float32Array(4));
    this.skinTex = this.texture(gl.R32F, gl.RED, gl.FLOAT, Math.max(w, 1), Math.max(h, 1),
      w * h > 0 && skin.length === w * h ? skin : new Float32Array(Math.max(w * h, 1)));
  }

  // Draws the preview: `old` the photo's estimate, `now` the edited lighting; columns left of
  // `split` (preview pixels) show the original photo.
  draw(old, now, split) {
    const gl = this.gl;
    if (!this.photoTex || !this.mapsTex) return;
    gl.viewport(0, 0, this.width, this.height);
    gl.useProgram(this.prog);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.photoTex);
    gl.uniform1i(this.u.uPhoto, 0);
    gl.activeTexture(gl.TEXTURE1);
    gl.bindTexture(gl.TEXTURE_2D, this.mapsTex);
    gl.uniform1i(this.u.uMaps, 1);
    gl.activeTexture(gl.TEXTURE2);
    gl.bindTexture(gl.TEXTURE_2D, this.skinTex);
    gl.uniform1i(this.u.uSkin, 2);
    gl.uniform4i(this.u.uWindow, ...this.window);
    gl.uniform1i(this.u.uHeight, this.height);
    gl.uniform3fv(this.u.uOld, new Float32Array(old.flat()));
    gl.uniform3fv(this.u.uNew, new Float32Array(now.flat()));
    gl.uniform1f(this.u.uSplit, split);
    gl.uniform3fv(this.u.uFloor, new Float32Array(relitFloor(old)));
    gl.uniform1f(this.u.uMaxAlbedo, this.maxAlbedo);
    gl.bindVertexArray(this.vao);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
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
