#!/usr/bin/env python3
"""Reference landmarks from MediaPipe's own Python face mesh, for the relight-face check
"the 468 landmarks match MediaPipe's face mesh on astronaut.png (mean error <= 1.0 px)".

Run once, in a throw-away virtual environment:

    python3.11 -m venv /tmp/mpvenv
    /tmp/mpvenv/bin/pip install mediapipe==0.10.21
    /tmp/mpvenv/bin/python scripts/reference/mediapipe_mesh.py \
        ../shared/data/faces/astronaut.png crates/face/tests/data/astronaut_mediapipe.json

Settings: static image mode, no refinement (468 points, not 478), at most one face, the default
detection confidence 0.5. MediaPipe returns normalized coordinates; this script writes image
pixels the way relight does: x * width, y * height, z * width (MediaPipe scales z like x).
"""
import json
import sys

import mediapipe as mp
import numpy as np
from PIL import Image


def main() -> int:
    if len(sys.argv) != 3:
        print("usage: mediapipe_mesh.py IMAGE OUT.json", file=sys.stderr)
        return 2
    src, out = sys.argv[1], sys.argv[2]
    rgb = np.asarray(Image.open(src).convert("RGB"))
    h, w = rgb.shape[:2]
    with mp.solutions.face_mesh.FaceMesh(
        static_image_mode=True,
        max_num_faces=1,
        refine_landmarks=False,
        min_detection_confidence=0.5,
    ) as mesh:
        result = mesh.process(rgb)
    if not result.multi_face_landmarks:
        print(f"no face found in {src}", file=sys.stderr)
        return 3
    lms = result.multi_face_landmarks[0].landmark
    points = [[p.x * w, p.y * h, p.z * w] for p in lms]
    doc = {
        "source": src.split("/")[-1],
        "width": w,
        "height": h,
        "generator": f"mediapipe {mp.__version__} FaceMesh(static_image_mode=True, "
        "max_num_faces=1, refine_landmarks=False, min_detection_confidence=0.5)",
        "units": "image pixels: x = x_norm * width, y = y_norm * height, z = z_norm * width",
        "landmarks": points,
    }
    with open(out, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"{len(points)} landmarks written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
