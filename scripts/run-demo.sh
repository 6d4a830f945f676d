#!/usr/bin/env bash
# The main job, from a fresh machine: builds basepush and runs the open-loop rollout
# of the shipped example scenario (the closed-loop demo replaces it once it exists).
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo >/dev/null || { echo "cargo not found: install Rust (rustup) first" >&2; exit 1; }
./scripts/install-deps.sh
out="${1:-rollout-out}"
mkdir -p "$out"
cargo run --release --locked -p basepush-tools --bin basepush -- rollout \
  --scenario config/scenarios/tiago-box.toml \
  --commands config/scenarios/tiago-box-commands.csv \
  --out "$out/tiago-box.csv"
echo "rollout written to $out/tiago-box.csv"
