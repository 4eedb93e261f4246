#!/usr/bin/env bash
# Runs every test of the project, from a fresh machine: installs what is missing first
# (wasm target, wasm-bindgen-cli, npm binaryen, Debian chromium + chromium-driver + a CJK font).
#   format -> lints -> pure crates for wasm32 -> HMI bundle -> unit, system, wire and browser tests
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/tools.sh

ensure_wasm_target
log "format"
cargo fmt --all -- --check
log "lints"
cargo clippy --workspace --all-targets -- -D warnings
cargo clippy -p featherlift-web --target wasm32-unknown-unknown -- -D warnings
log "the pure crates build for wasm32"
# (a check: the web crate's lint above already checked their dependencies for wasm32, and the
# HMI bundle below compiles them; this proves their default features build there too)
cargo check -p featherlift-core -p featherlift-protocol --target wasm32-unknown-unknown
ensure_chromium
build_web
log "tests"
cargo test --workspace
