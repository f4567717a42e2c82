#!/usr/bin/env bash
# The optional ONNX Runtime backend of the face models (relight-face feature `ort`); called by
# .ci/run. Installs the PyPI `onnxruntime` wheel into a fresh virtualenv only for its shared
# library, points RELIGHT_ORT_DYLIB at it and runs the backend's tests with the feature: the
# same outputs as tract within 1e-4, and one clear error when the library is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/ci-ort-venv
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q onnxruntime
lib=$("$venv/bin/python" - <<'PY'
import glob, os, onnxruntime
libs = sorted(glob.glob(os.path.join(os.path.dirname(onnxruntime.__file__), "capi", "libonnxruntime.so*")))
print(libs[0] if libs else "")
PY
)
if [ -z "$lib" ]; then
  echo "the onnxruntime wheel has no libonnxruntime.so" >&2
  exit 1
fi
export RELIGHT_ORT_DYLIB="$lib"
echo "RELIGHT_ORT_DYLIB=$RELIGHT_ORT_DYLIB"
cargo clippy -p relight-face --features ort --all-targets -- -D warnings
cargo test -p relight-face --features ort --test ort_backend --test ort_missing -- --nocapture
cargo clippy -p relight-head --features ort --all-targets -- -D warnings
cargo test -p relight-head --features ort --test ort_matte -- --nocapture
