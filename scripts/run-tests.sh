#!/usr/bin/env bash
# The whole test suite, from a fresh machine: installs what it needs, then runs
# formatting, lints and every test. This is what CI (.ci/run) runs.
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf '\n== %s\n' "$*"; }

# Incremental caches are 4 GB of a cold build and a one-shot run never reuses them;
# every cargo below (and the ones the integration tests start) inherits this.
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"

log "toolchain"
df -h . | tail -n 1
command -v cargo >/dev/null || { echo "cargo not found: install Rust (rustup) first" >&2; exit 1; }
rustup component add rustfmt clippy >/dev/null 2>&1 || true
cargo --version

log "system packages"
# systemd for `systemd-analyze verify` of the unit files.
./scripts/install-deps.sh systemd
# Debian's ROS 1 (roscore, rospy, message packages) for the Tiago bridge's end-to-end tests.
./scripts/install-ros.sh
# Eclipse Cyclone DDS for Python (a venv in bridge/.venv-dds) for the bridge's ROS 2 tests.
./scripts/install-cyclonedds.sh
# A C compiler for the C API's tests, and the venv of the Python perception package's
# tests (iceoryx2 0.10.0 from the Python package index, `pip install ./python`).
command -v cc >/dev/null || ./scripts/install-deps.sh gcc libc6-dev
./scripts/install-python-sdk.sh >/dev/null

log "cargo fmt --check"
cargo fmt --all -- --check

log "cargo clippy --all-targets -- -D warnings"
cargo clippy --workspace --all-targets --locked -- -D warnings

log "doc tests"
# First: some integration tests build the binaries they start (`cargo build -p …`),
# which can rebuild workspace rlibs with another feature set; rustdoc links against
# those rlibs, so the doc tests must not run after them.
cargo test --workspace --locked --exclude basepush-tests --doc
cargo test -p basepush-tests --locked --doc

log "unit and integration tests"
# Library and unit tests run in parallel; the process-level tests in tests/ share
# /dev/shm and run one at a time (each also uses its own service-name prefix).
cargo test --workspace --locked --exclude basepush-tests --lib --bins --tests
cargo test -p basepush-tests --locked --lib --bins --tests -- --test-threads=1

log "disk used by the build"
# CI's disk is finite: a build that grows past it fails as a link error, so say its size.
du -sh target 2>/dev/null || true
