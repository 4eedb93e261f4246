#!/usr/bin/env bash
# Starts Featherlift on the simulated cell: builds the HMI and the server, then serves
# http://127.0.0.1:8080/ (see config/default.toml). Extra arguments go to the server.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/tools.sh

build_web
log "starting the server on the simulated cell"
exec cargo run --release -p featherlift -- "$@"
