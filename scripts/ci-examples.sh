#!/usr/bin/env bash
# Runs the library examples (crates/relight/examples) the way a user would; called by .ci/run.
# Built with --workspace so that dependency features match the test build (no second build of tract).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build -q --workspace --examples
for ex in crates/relight/examples/*.rs; do
  [ -e "$ex" ] || continue
  name=$(basename "$ex" .rs)
  echo "-- example $name"
  "target/debug/examples/$name"
done
