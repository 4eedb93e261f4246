#!/usr/bin/env bash
# Runs every cargo-fuzz target in fuzz/ for a given time each, from its seed corpus.
#
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET ...]     (default 30 s, all targets)
#   bash scripts/fuzz.sh --tools                               (only install what it needs)
#
# Installs what it needs (the nightly toolchain, cargo-fuzz) when missing. New inputs the fuzzer
# finds go to a scratch corpus, never into the seed corpus in the repository; a crash stops the
# run with the failing target's name and leaves its reproducer in fuzz/artifacts/<target>/.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! rustup toolchain list | grep -q '^nightly'; then
    echo "== installing the nightly toolchain (cargo-fuzz needs it)"
    rustup toolchain install nightly --profile minimal
fi
if ! command -v cargo-fuzz >/dev/null; then
    echo "== installing cargo-fuzz"
    cargo install cargo-fuzz --locked
fi
[ "${1:-}" = --tools ] && exit 0

seconds="${1:-30}"
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(rob_parser sen_parser rdt_record api_bodies ws_messages)
fi

# FEATHERLIFT_FUZZ_TARGET_DIR: the build folder (default fuzz/target).
target_dir=()
[ -n "${FEATHERLIFT_FUZZ_TARGET_DIR:-}" ] && target_dir=(--target-dir "$FEATHERLIFT_FUZZ_TARGET_DIR")
scratch="$(mktemp -d)"
trap 'rm -rf "$scratch"' EXIT
cd fuzz
echo "== building the fuzz targets (at ${SECONDS} s)"
cargo +nightly fuzz build "${target_dir[@]}"
for target in "${targets[@]}"; do
    mkdir -p "$scratch/$target"
    echo "== fuzzing $target for $seconds s (at ${SECONDS} s)"
    if ! cargo +nightly fuzz run "${target_dir[@]}" "$target" "$scratch/$target" "corpus/$target" -- \
        -max_total_time="$seconds" -print_final_stats=1 >"$scratch/$target.log" 2>&1; then
        tail -40 "$scratch/$target.log"
        echo "fuzz target $target FAILED (reproducer in fuzz/artifacts/$target/)"
        exit 1
    fi
    grep -E 'stat::number_of_executed_units|Done [0-9]+ runs' "$scratch/$target.log" | tail -1
done
echo "fuzzing: ${#targets[@]} targets, $seconds s each, no crash (done at ${SECONDS} s)"
