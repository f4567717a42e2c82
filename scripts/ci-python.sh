#!/usr/bin/env bash
# The Python package the way a user installs it, then its tests; called by .ci/run.
# `pip install ./crates/python` builds the extension with maturin (release) in a fresh
# virtualenv; the tests compare it bit for bit with the CLI (RELIGHT_BIN, default
# target/debug/relight, which the Rust tests built) and run the Ray example on a local cluster.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/ci-venv
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q './crates/python[test,ray]'
export RELIGHT_BIN="${RELIGHT_BIN:-target/debug/relight}"
"$venv/bin/python" -m pytest crates/python/tests -q
echo "-- what Python adds to a 1-megapixel photo (a benchmark: printed, not checked)"
"$venv/bin/python" crates/python/bench/overhead.py --runs 9
