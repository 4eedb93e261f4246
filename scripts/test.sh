#!/usr/bin/env bash
# Runs every test of the project, from a fresh machine: installs what is missing first
# (wasm target, wasm-bindgen-cli, npm binaryen, Debian chromium + chromium-driver + a CJK font,
# Python asyncua for the OPC UA test).
#   format -> test build, with the HMI bundle beside it -> unit, system, wire and browser tests
#   (cargo-nextest) -> doctests; the lints (the workspace, and the HMI for wasm32) run beside all
#   of it
#
# The tests mostly wait on the robot's cycle (the paper's experiments, the wire tests and the
# browser tests are paced in real time), so the CPU-bound lints run from the start beside the
# builds and the tests, at the lowest priority and in a target folder of their own (no wait on
# the tests' build lock); their verdict is printed and counted at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/tools.sh

ensure_wasm_target
log "format"
cargo fmt --all -- --check
target_root="${CARGO_TARGET_DIR:-$ROOT/target}"
lint_dir="$target_root/lint"
lint_log=$(mktemp)
lints() {
  # The HMI's lint for wasm32 also checks the pure crates it uses (featherlift-core, -protocol)
  # for wasm32, which the HMI bundle compiles there too: they need no lint of their own.
  CARGO_TARGET_DIR="$lint_dir" nice -n 19 cargo clippy --workspace --all-targets -- -D warnings \
    && CARGO_TARGET_DIR="$lint_dir" nice -n 19 \
      cargo clippy -p featherlift-web --target wasm32-unknown-unknown -- -D warnings
}
log "lints, beside the builds and the tests (log: $lint_log)"
(lints && log "lints finished") >"$lint_log" 2>&1 &
lint_pid=$!

ensure_chromium
ensure_wasm_bindgen
ensure_wasm_opt
ensure_nextest
ensure_asyncua
ensure_promtool
# The HMI bundle (one crate, fat LTO on one core for most of its time) builds beside the test
# build, in a target folder of its own (no wait on the test build's lock); the browser tests need
# it, so the tests start once both are done.
web_dir="$target_root/web"
web_log=$(mktemp)
log "HMI bundle, beside the test build (log: $web_log)"
(CARGO_TARGET_DIR="$web_dir" build_web && log "HMI bundle built") >"$web_log" 2>&1 &
web_pid=$!
log "test build"
cargo nextest run --workspace --no-run
if ! wait "$web_pid"; then
  tail -100 "$web_log"
  log "HMI bundle: FAILED"
  exit 1
fi
grep -a '==>' "$web_log" >&2 || true
rm -f "$web_log"

status=0
log "tests"
# Every test binary's tests side by side on the cores (cargo-nextest; .config/nextest.toml runs
# the four paper experiments together first and gives the browser tests both cores to
# themselves), then the doctests, which nextest does not run.
cargo nextest run --workspace --no-fail-fast || status=$?
cargo test --workspace --doc || status=$?

lint_status=0
wait "$lint_pid" || lint_status=$?
grep -a '==> .*lints finished' "$lint_log" >&2 || true
log "lints: $([ "$lint_status" = 0 ] && echo clean || echo FAILED)"
if [ "$lint_status" != 0 ]; then
  grep -v '^ *\(Checking\|Compiling\|Blocking\)' "$lint_log" | tail -200
  status=$lint_status
fi
rm -f "$lint_log"
exit "$status"
