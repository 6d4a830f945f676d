#!/usr/bin/env bash
# The main job, from a fresh machine: builds basepush (release) and runs `basepush demo`:
# basepush-sim and basepushd as real processes over iceoryx2 on the shipped scenario,
# one goal, a summary on the terminal, and the plot + summary.json in the out dir.
# Usage: scripts/run-demo.sh [OUT_DIR] [extra `basepush demo` flags, e.g. --mode lockstep]
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo >/dev/null || { echo "cargo not found: install Rust (rustup) first" >&2; exit 1; }
./scripts/install-deps.sh
out="${1:-basepush-demo}"
shift || true
# The demo starts the two binaries found next to `basepush`, so all three are built.
cargo build --release --locked -p basepush-tools --bin basepush \
  -p basepush-hal --bin basepush-sim -p basepush-daemon --bin basepushd
exec ./target/release/basepush demo --scenario config/scenarios/tiago-box.toml --out "$out" "$@"
