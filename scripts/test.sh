#!/usr/bin/env bash
# Runs every test of the project, from a fresh machine: installs what is missing first.
#   scripts/test.sh            everything (format, lints, wasm builds, unit, system and browser tests)
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/tools.sh

ensure_wasm_target
log "format"
cargo fmt --all -- --check
log "lints"
cargo clippy --workspace --all-targets -- -D warnings
log "the pure crates build for wasm32"
cargo build -p featherlift-core -p featherlift-protocol --target wasm32-unknown-unknown
log "tests"
cargo test --workspace
