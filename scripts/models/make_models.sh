#!/usr/bin/env bash
# Re-creates models/mediapipe/ from the registry packages named in its PROVENANCE (models/README.md):
#   PyPI  mediapipe==0.10.21 (CPython 3.11 manylinux wheel): the short-range detector, the face
#         mesh, the two selfie segmentation models (person matte, 256x256 and landscape 144x256),
#         and the landmark index sets of face_mesh_connections.py;
#   npm   @mediapipe/face_detection@0.4.1657300184: the dense full-range detector;
#   npm   @mediapipe/face_mesh@0.4.1657299874: the canonical face mesh (a protobuf inside the
#         packed assets file).
# The .tflite files are checked against pinned sha256 sums, then converted to ONNX with tf2onnx
# 1.17.0 at opset 13 (needs tensorflow-cpu, a large one-time install). The ONNX conversion is
# numerically stable but not byte-identical between runs, so the .onnx files are compared by
# running them, not by hash (see docs/notes/face-detect.md). The selfie segmentation models end in
# MediaPipe's custom op Convolution2DTransposeBias and use HARD_SWISH, which tf2onnx at opset 13
# leaves unconverted: convert_selfie.py converts them with tf2onnx and rewrites those nodes to
# builtin ONNX ops (see its docstring and docs/notes/matte.md); check_selfie.py compares the result
# with MediaPipe's Python SelfieSegmentation (a separate venv with mediapipe, not run here). The two
# selfie models are then also written as tract NNEF archives (the embedded form) by
# crates/head/examples/export_nnef.rs; crates/head/tests/matte.rs checks them against the ONNX.
#
# usage: scripts/models/make_models.sh [OUT_DIR]      (default: models/mediapipe of this repo)
#        SKIP_ONNX=1 scripts/models/make_models.sh    (everything but the tensorflow step)
# Needs: python3.11 with venv, pip, npm, sha256sum, unzip, tar; network access to PyPI and npm.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
out="${1:-$repo/models/mediapipe}"
work="${WORK:-$(mktemp -d /tmp/relight-models.XXXXXX)}"
mkdir -p "$out" "$work"
echo "work folder: $work" >&2
cd "$work"

# --- registry packages --------------------------------------------------------------------
python3 -m venv venv
venv/bin/pip install -q --upgrade pip
venv/bin/pip download -q --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
    --python-version 3.11 -d wheel mediapipe==0.10.21
unzip -q -o wheel/mediapipe-0.10.21-*.whl \
    mediapipe/modules/face_detection/face_detection_short_range.tflite \
    mediapipe/modules/face_landmark/face_landmark.tflite \
    mediapipe/modules/selfie_segmentation/selfie_segmentation.tflite \
    mediapipe/modules/selfie_segmentation/selfie_segmentation_landscape.tflite \
    mediapipe/python/solutions/face_mesh_connections.py \
    mediapipe-0.10.21.dist-info/LICENSE -d wheel/x
npm pack --silent @mediapipe/face_detection@0.4.1657300184 >/dev/null
npm pack --silent @mediapipe/face_mesh@0.4.1657299874 >/dev/null
mkdir -p npm/fd npm/fm
tar xzf mediapipe-face_detection-0.4.1657300184.tgz -C npm/fd
tar xzf mediapipe-face_mesh-0.4.1657299874.tgz -C npm/fm

cp wheel/x/mediapipe/modules/face_detection/face_detection_short_range.tflite .
cp wheel/x/mediapipe/modules/face_landmark/face_landmark.tflite .
cp wheel/x/mediapipe/modules/selfie_segmentation/selfie_segmentation.tflite .
cp wheel/x/mediapipe/modules/selfie_segmentation/selfie_segmentation_landscape.tflite .
cp npm/fd/package/face_detection_full_range.tflite .

# --- pinned sums of the model files as published -----------------------------------------
cat > tflite.sha256 <<'SUMS'
bbff11cebd1eb27a1e004cae0b0e63ec8c551cbf34a4451148b4908b8db3eca8  face_detection_short_range.tflite
1055cb9d4a9ca8b8c688902a3a5194311138ba256bcc94e336d8373a5f30c814  face_landmark.tflite
99bf9494d84f50acc6617d89873f71bf6635a841ea699c17cb3377f9507cfec3  face_detection_full_range.tflite
9ee168ec7c8f2a16c56fe8e1cfbc514974cbbb7e434051b455635f1bd1462f5c  selfie_segmentation.tflite
a77d03f4659b9f6b6c1f5106947bf40e99d7655094b6527f214ea7d451106edd  selfie_segmentation_landscape.tflite
SUMS
sha256sum -c tflite.sha256

# --- canonical mesh and landmark regions (deterministic: compared byte for byte) ------------
venv/bin/python "$here/extract_geometry.py" \
    --packed npm/fm/package/face_mesh_solution_packed_assets.data \
    --loader npm/fm/package/face_mesh_solution_packed_assets_loader.js \
    --connections wheel/x/mediapipe/python/solutions/face_mesh_connections.py \
    --out "$out"

# --- tflite -> onnx ------------------------------------------------------------------------
if [ "${SKIP_ONNX:-0}" != 1 ]; then
    venv/bin/pip install -q tensorflow-cpu==2.22.* tf2onnx==1.17.0
    for m in face_detection_short_range face_detection_full_range face_landmark; do
        venv/bin/python -m tf2onnx.convert --opset 13 --tflite "$m.tflite" --output "$out/$m.onnx"
    done
    for m in selfie_segmentation selfie_segmentation_landscape; do
        venv/bin/python "$here/convert_selfie.py" "$m.tflite" "$out/$m.onnx"
    done
    # The person matte's models are embedded as tract NNEF of the decluttered graph (loads in
    # half the time): written from the ONNX files just made, by the project's own exporter.
    (cd "$repo" && cargo run --release -p relight-head --example export_nnef -- "$out")
fi
cp wheel/x/mediapipe-0.10.21.dist-info/LICENSE "$out/LICENSE"
echo "models written to $out" >&2
