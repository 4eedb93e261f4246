#!/usr/bin/env bash
# Runs every test of the project, from a fresh machine: installs what is missing first
# (wasm target, wasm-bindgen-cli, npm binaryen, Debian chromium + chromium-driver + a CJK font).
#   format -> lints (the HMI and the pure crates it uses for wasm32 too) -> HMI bundle -> unit, system,
#   wire and browser tests (cargo-nextest) -> doctests
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/tools.sh

ensure_wasm_target
log "format"
cargo fmt --all -- --check
log "lints"
cargo clippy --workspace --all-targets -- -D warnings
# The HMI's lint for wasm32 also checks the pure crates it uses (featherlift-core, -protocol)
# for wasm32, and its bundle below compiles them there: they need no build of their own (a
# separate wasm32 build of them costs about a minute from a cold cache).
cargo clippy -p featherlift-web --target wasm32-unknown-unknown -- -D warnings
ensure_chromium
build_web
ensure_nextest
log "tests"
# Every test binary's tests side by side on the cores (cargo-nextest; .config/nextest.toml runs
# the four paper experiments together first and gives the browser tests both cores to
# themselves), then the doctests, which nextest does not run.
cargo nextest run --workspace --no-fail-fast
cargo test --workspace --doc
