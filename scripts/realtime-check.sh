#!/usr/bin/env bash
# Real-time behaviour, measured where it belongs: the benches, run as the cell is deployed
# (SCHED_FIFO where the system grants it), each judged against its target. The gating test suite
# judges behaviour, not the host; this script judges the host and the build together.
#
#   bash scripts/realtime-check.sh [SECONDS]      (default 30 s per bench)
#
# Targets (docs/performance.md):
#   cell cycle compute, guiding, snapshot reader running   p99.9 <= 1000 us, 0 late cycles (> 1 ms)
#   RSI reply latency seen by the emulated controller      p99.9 <= 200 us, 0 late replies
#   Net F/T stream at 7000 Hz                              0 records lost
# Exits non-zero naming every target that was missed. Needs CAP_SYS_NICE for SCHED_FIFO (root,
# or `ulimit -r`); without it the benches run on normal scheduling and the script says so.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
priority=50
failed=()

fifo() {
  if chrt -f "$priority" true 2>/dev/null; then
    chrt -f "$priority" "$@"
  else
    echo "WARNING: SCHED_FIFO $priority refused here; running on normal scheduling" >&2
    "$@"
  fi
}

# The path of a bench binary, built with the release-like bench profile.
bench_binary() {
  local package=$1 bench=$2
  cargo bench -p "$package" --bench "$bench" --no-run --message-format=json 2>/dev/null \
    | sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | grep "/$bench-" | tail -1
}

# value KEY TEXT: the number after KEY= or KEY (first match) in TEXT.
value() { grep -oE "$1[= ]+[0-9.]+" <<<"$2" | head -1 | grep -oE '[0-9.]+$'; }

judge() { # judge LABEL VALUE LIMIT
  if awk -v v="$2" -v l="$3" 'BEGIN { exit !(v <= l) }'; then
    printf '  ok    %-44s %10s <= %s\n' "$1" "$2" "$3"
  else
    printf '  FAIL  %-44s %10s >  %s\n' "$1" "$2" "$3"
    failed+=("$1 = $2 (target <= $3)")
  fi
}

echo "== cell cycle (featherlift-cell, bench cycle)"
bin=$(bench_binary featherlift-cell cycle)
out=$(fifo "$bin")
echo "$out"
judge "cell cycle compute p99.9 (us)" "$(value 'p99.9' "$out")" 1000
judge "cell late cycles" "$(value 'late cycles \(> 1 ms\):' "$out")" 0

echo "== RSI reply latency (featherlift-emulator, bench rsi_latency, $seconds s)"
bin=$(bench_binary featherlift-emulator rsi_latency)
out=$(fifo "$bin" --duration-s "$seconds")
echo "$out"
emulator_line=$(grep 'emulator send->reply' <<<"$out")
judge "RSI reply p99.9 (us)" "$(value 'p99.9' "$emulator_line")" 200
judge "RSI late replies" "$(value 'late' "$(grep '^late=' <<<"$out")")" 0

echo "== Net F/T stream (featherlift-emulator, bench netft_stream, $seconds s)"
bin=$(bench_binary featherlift-emulator netft_stream)
out=$(fifo "$bin" --duration-s "$seconds")
echo "$out"
judge "Net F/T records lost" "$(value 'lost' "$out")" 0

if [ ${#failed[@]} -gt 0 ]; then
  echo "realtime-check: ${#failed[@]} target(s) missed:"
  printf '  %s\n' "${failed[@]}"
  exit 1
fi
echo "realtime-check: every target met"
