#!/usr/bin/env python3
"""Checks the converted selfie-segmentation ONNX models against MediaPipe's own Python solution.

Needs a venv with mediapipe==0.10.21, onnxruntime and opencv (mediapipe brings it). Photos are
decoded with OpenCV ignoring EXIF orientation (all the shared photos have orientation 1 or none),
alpha dropped.

1. Model resolution, like with like: the photo is box-resampled (cv2.INTER_AREA) to exactly the
   model's input size (256x256, or 256 wide x 144 high), so MediaPipe's ImageToTensorCalculator
   (stretch, keep_aspect_ratio false, values in [0, 1]) and its TensorsToSegmentationCalculator
   (activation NONE, resize to the input size) change nothing; MediaPipe's mask is compared with
   the ONNX output for the same tensor (u8 / 255).
2. End result at full resolution: MediaPipe on the whole photo, against the ONNX model run on the
   photo stretched to the model size as MediaPipe's CPU ImageToTensorCalculator does it (found by
   trying: corner-aligned bilinear warp, dst = src * mw / w, zero border; at 2x this picks every
   other pixel, no anti-aliasing) and its output resized back with cv2.INTER_LINEAR.
3. Writes the reference for the Rust test (--reference FILE): astronaut.png 2x2-box-averaged to
   256x256 (integer rounding (a+b+c+d+2)//4), and rows 56..200 of that (256x144) for the
   landscape model; MediaPipe's mask on every 8th pixel (y, x = 4, 12, ...).

usage: check_selfie.py --models DIR --photos DIR [--reference OUT.json] PHOTO...
"""
import argparse
import json
import os

import cv2
import mediapipe as mp
import numpy as np
import onnxruntime as ort

SIZES = {0: (256, 256), 1: (256, 144)}  # model_selection: (width, height)
NAMES = {0: "selfie_segmentation", 1: "selfie_segmentation_landscape"}


def read_rgb(path):
    im = cv2.imread(path, cv2.IMREAD_COLOR | cv2.IMREAD_IGNORE_ORIENTATION)
    return np.ascontiguousarray(im[:, :, ::-1])


def mediapipe_mask(rgb, sel):
    # a fresh solution per image: no state carried between images
    with mp.solutions.selfie_segmentation.SelfieSegmentation(model_selection=sel) as s:
        return s.process(rgb).segmentation_mask.astype(np.float32)


def onnx_mask(sess, rgb_model_size):
    x = (rgb_model_size.astype(np.float32) / 255.0)[None]
    return sess.run(None, {sess.get_inputs()[0].name: x})[0][0, :, :, 0]


def box2(rgb):
    a = rgb.astype(np.int32)
    h, w = a.shape[0] // 2 * 2, a.shape[1] // 2 * 2
    a = a[:h, :w]
    s = a[0::2, 0::2] + a[1::2, 0::2] + a[0::2, 1::2] + a[1::2, 1::2]
    return ((s + 2) // 4).astype(np.uint8)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--models", required=True)
    ap.add_argument("--photos", required=True)
    ap.add_argument("--reference")
    ap.add_argument("photo", nargs="+")
    a = ap.parse_args()
    sess = {s: ort.InferenceSession(os.path.join(a.models, NAMES[s] + ".onnx")) for s in SIZES}
    print("| photo | model | model-res max | model-res mean | full-res max | full-res mean |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in a.photo:
        rgb = read_rgb(os.path.join(a.photos, name))
        h, w = rgb.shape[:2]
        for sel, (mw, mh) in SIZES.items():
            small = cv2.resize(rgb, (mw, mh), interpolation=cv2.INTER_AREA)
            d1 = np.abs(mediapipe_mask(small, sel) - onnx_mask(sess[sel], small))
            # MediaPipe's OpenCV ImageToTensor maps the image's corners to the tensor's corners
            # (dst = src * mw / w, no half-pixel offset), bilinear, zero border
            warp = np.array([[mw / w, 0, 0], [0, mh / h, 0]], np.float64)
            lin = cv2.warpAffine(rgb, warp, (mw, mh), flags=cv2.INTER_LINEAR,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=0)
            ours = cv2.resize(onnx_mask(sess[sel], lin), (w, h), interpolation=cv2.INTER_LINEAR)
            d2 = np.abs(mediapipe_mask(rgb, sel) - ours)
            print(f"| {name} {w}x{h} | {NAMES[sel]} | {d1.max():.2e} | {d1.mean():.2e} "
                  f"| {d2.max():.2e} | {d2.mean():.2e} |")
    if a.reference:
        ast = box2(read_rgb(os.path.join(a.photos, "astronaut.png")))
        ref = {"source": "astronaut.png, 2x2 box average (a+b+c+d+2)//4 -> 256x256; landscape: "
                         "rows 56..200 of that -> 256x144; MediaPipe 0.10.21 SelfieSegmentation "
                         "segmentation_mask at y, x = 4, 12, 20, ... (every 8th pixel)"}
        for sel, (mw, mh) in SIZES.items():
            img = ast if sel == 0 else np.ascontiguousarray(ast[56:200])
            assert img.shape[:2] == (mh, mw)
            m = mediapipe_mask(img, sel)
            o = onnx_mask(sess[sel], img)
            print(f"reference {NAMES[sel]}: onnxruntime vs MediaPipe max {np.abs(m - o).max():.2e}")
            ref[NAMES[sel]] = {"width": mw // 8, "height": mh // 8,
                               "mask": [round(float(v), 6) for v in m[4::8, 4::8].ravel()]}
        with open(a.reference, "w") as f:
            json.dump(ref, f)
            f.write("\n")


if __name__ == "__main__":
    main()
