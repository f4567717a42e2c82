#!/usr/bin/env bash
# Runs the library examples (crates/relight/examples) the way a user would; called by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
for ex in crates/relight/examples/*.rs; do
  [ -e "$ex" ] || continue
  name=$(basename "$ex" .rs)
  echo "-- example $name"
  cargo run -q -p relight --example "$name"
done
