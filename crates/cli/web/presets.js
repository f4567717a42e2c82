// relight studio: lighting presets. Portrait setups are lights (editable after choosing);
// environments are 9 x RGB radiance-map coefficients projected from CC0 HDRIs (Poly Haven via
// @pmndrs/assets, ../shared/data/hdr/pmndrs) with crates/sh; HDR_PRESETS is in hdr_presets.js
// (generated and checked by a test in crates/cli/src/studio/tests.rs). Directions: camera frame, x right, y up, z to the viewer.
'use strict';

const LIGHT_PRESETS = {
  // Key light high and in front: a butterfly-shaped shadow under the nose.
  butterfly: { lights: [{ dir: [0, 0.62, 0.78], color: [1, 1, 1], intensity: 1 }], ambient: 0.12 },
  // Key 30-40 degrees to the side and above: the nose's shadow makes a small loop.
  loop: { lights: [{ dir: [-0.5, 0.42, 0.76], color: [1, 1, 1], intensity: 1 }], ambient: 0.12 },
  // Key about 60 degrees to the side, above: a lit triangle on the far cheek.
  rembrandt: { lights: [{ dir: [-0.8, 0.45, 0.4], color: [1, 1, 1], intensity: 1 }], ambient: 0.08 },
  // Key at 90 degrees: half the face in shadow.
  split: { lights: [{ dir: [-1, 0.05, 0.02], color: [1, 1, 1], intensity: 1 }], ambient: 0.05 },
  // Lights behind the subject on both sides, a soft front fill.
  rim: {
    lights: [
      { dir: [-0.75, 0.3, -0.6], color: [1, 1, 1], intensity: 1.2 },
      { dir: [0.75, 0.3, -0.6], color: [1, 1, 1], intensity: 1.2 },
    ],
    ambient: 0.15,
  },
};
