#!/usr/bin/env bash
# The README's quick start: build relight and relight the sample photo in data/.
# Needs only a Rust toolchain (1.95+) and the crates.io registry; installs nothing else.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "quickstart: cargo not found. Install Rust 1.95 or newer (https://rustup.rs: " \
       "curl --proto '=https' --tlsv1.2 -sSf https://sh.rustup.rs | sh), then run this again." >&2
  exit 1
fi

echo "== building relight (release; the first build takes several minutes)"
cargo build --release -p relight-cli
relight=target/release/relight

mkdir -p out
echo "== estimating the light on data/astronaut.png"
"$relight" estimate data/astronaut.png --json out/astronaut-estimate.json --force
echo "== turning the environment 40 degrees"
"$relight" rotate data/astronaut.png --yaw 40 -o out/astronaut-yaw40.png \
  --sphere out/astronaut-spheres.png --force
echo "== a strong warm light from the left on the whole head, the original beside it"
"$relight" edit data/astronaut.png --rotate 70 --add-light -1,0.3,0.5:#ffd2a0:1.0 --ambient -0.2 \
  --region head --beside -o out/astronaut-side-light.png --force
echo
echo "wrote out/astronaut-side-light.png (before | after), out/astronaut-yaw40.png, out/astronaut-spheres.png"
echo "and out/astronaut-estimate.json"
