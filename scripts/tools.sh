# Sourced by scripts/run.sh and scripts/test.sh: installs what a fresh machine lacks.
# Tools the project builds itself (wasm-bindgen-cli, npm's binaryen) live in a cache folder outside
# the work tree, so fresh clones on the same machine reuse them; nothing is downloaded from outside
# the package registries.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
TOOLS=${FEATHERLIFT_TOOLS_DIR:-${XDG_CACHE_HOME:-$HOME/.cache}/featherlift-tools}
export PATH="$TOOLS/bin:$PATH"

log() { printf '\033[1m==> [%4d s] %s\033[0m\n' "$SECONDS" "$*" >&2; }

ensure_wasm_target() {
  if ! rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown; then
    log "installing the wasm32-unknown-unknown target"
    rustup target add wasm32-unknown-unknown
  fi
}

# wasm-bindgen-cli must match the wasm-bindgen version in Cargo.lock exactly.
wasm_bindgen_version() {
  awk '/^name = "wasm-bindgen"$/{getline; gsub(/version = |"/,""); print; exit}' "$ROOT/Cargo.lock"
}

ensure_wasm_bindgen() {
  local want; want=$(wasm_bindgen_version)
  [ -n "$want" ] || { log "no wasm-bindgen in Cargo.lock"; return 1; }
  if [ "$(wasm-bindgen --version 2>/dev/null | awk '{print $2}')" != "$want" ]; then
    log "installing wasm-bindgen-cli $want into $TOOLS (about 2 minutes, once)"
    # No --locked: the CLI's own lockfile pins a crate version this registry index lacks.
    cargo install wasm-bindgen-cli --version "$want" --root "$TOOLS" --no-default-features
  fi
}

ensure_wasm_opt() {
  # Never Debian's binaryen (108): it breaks wasm-bindgen output. npm's 132 works.
  if [ ! -x "$TOOLS/node_modules/.bin/wasm-opt" ]; then
    if command -v npm >/dev/null 2>&1; then
      log "installing binaryen@132 (wasm-opt) from npm into $TOOLS"
      npm install --prefix "$TOOLS" --no-save --no-audit --no-fund binaryen@132 >/dev/null
    fi
  fi
}

ensure_nextest() {
  if ! command -v cargo-nextest >/dev/null 2>&1; then
    log "installing cargo-nextest into $TOOLS (the test runner, once)"
    cargo install cargo-nextest --locked --root "$TOOLS"
  fi
}

# The OPC UA test's client (server/app/tests/opcua/): Python asyncua in a venv of its own.
ASYNCUA_VERSION=2.1.0
ensure_asyncua() {
  local venv="$TOOLS/opcua-venv"
  if ! "$venv/bin/python" -c "import asyncua" >/dev/null 2>&1; then
    log "installing Python asyncua $ASYNCUA_VERSION into $venv (the OPC UA test's client, once)"
    rm -rf "$venv"
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check "asyncua==$ASYNCUA_VERSION"
  fi
}

ensure_promtool() {
  # Prometheus's own checker of /metrics. Only the promtool binary is taken out of Debian's
  # prometheus package (no server installed, no service started).
  if [ ! -x "$TOOLS/bin/promtool" ]; then
    log "installing promtool from Debian's prometheus package into $TOOLS (the metrics test, once)"
    local work; work=$(mktemp -d)
    local sudo=""; [ "$(id -u)" = 0 ] || sudo="sudo"
    (cd "$work" && { apt-get download prometheus >/dev/null 2>&1 \
        || { $sudo apt-get update -q >/dev/null && apt-get download prometheus >/dev/null; }; })
    dpkg-deb -x "$work"/prometheus_*.deb "$work/x"
    mkdir -p "$TOOLS/bin"
    cp "$work/x/usr/bin/promtool" "$TOOLS/bin/promtool"
    rm -rf "$work"
  fi
}

ensure_chromium() {
  # A CJK font too: the HMI switches to zh-CN, and screenshots must show the characters.
  if ! command -v chromium >/dev/null 2>&1 || ! command -v chromedriver >/dev/null 2>&1 \
      || ! fc-list 2>/dev/null | grep -qi 'wenquanyi\|noto sans cjk'; then
    log "installing Debian's chromium, chromium-driver and a CJK font (browser tests)"
    local sudo=""; [ "$(id -u)" = 0 ] || sudo="sudo"
    $sudo apt-get update -q >/dev/null
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q chromium chromium-driver fonts-wqy-microhei >/dev/null
  fi
}

ensure_brotli() {
  if ! command -v brotli >/dev/null 2>&1; then
    log "installing Debian's brotli (precompressed HMI bundle)"
    local sudo=""; [ "$(id -u)" = 0 ] || sudo="sudo"
    $sudo apt-get update -q >/dev/null
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q brotli >/dev/null
  fi
}

# Writes a .br and a .gz beside each of the bundle's wasm and JS files (static/pkg/ only: it is
# rebuilt whole, so a compressed copy can never be older than its source), which the server sends
# with Content-Encoding to browsers that accept them.
precompress_bundle() {
  ensure_brotli
  local f
  for f in "$ROOT"/static/pkg/*.wasm "$ROOT"/static/pkg/*.js; do
    [ -f "$f" ] || continue
    brotli --best --force --output="$f.br" "$f"
    gzip --best --no-name --force --keep "$f"
  done
}

# Builds the HMI bundle into static/pkg/ (release profile, optimised with wasm-opt when available).
build_web() {
  ensure_wasm_target
  ensure_wasm_bindgen
  log "building the HMI (web/ -> static/pkg/)"
  cargo build -p featherlift-web --target wasm32-unknown-unknown --profile wasm-release
  local target_dir; target_dir=$(cargo metadata --format-version 1 --no-deps 2>/dev/null \
    | sed -n 's/.*"target_directory":"\([^"]*\)".*/\1/p')
  target_dir=${target_dir:-${CARGO_TARGET_DIR:-$ROOT/target}}
  rm -rf "$ROOT/static/pkg"
  wasm-bindgen --target web --no-typescript --out-dir "$ROOT/static/pkg" --out-name web \
    "$target_dir/wasm32-unknown-unknown/wasm-release/featherlift_web.wasm"
  if [ "${WASM_OPT:-1}" = 1 ]; then
    ensure_wasm_opt
    if [ -x "$TOOLS/node_modules/.bin/wasm-opt" ]; then
      "$TOOLS/node_modules/.bin/wasm-opt" -Os --enable-reference-types --enable-bulk-memory \
        "$ROOT/static/pkg/web_bg.wasm" -o "$ROOT/static/pkg/web_bg.wasm.opt"
      mv "$ROOT/static/pkg/web_bg.wasm.opt" "$ROOT/static/pkg/web_bg.wasm"
    fi
  fi
  precompress_bundle
  log "HMI bundle: $(du -b "$ROOT/static/pkg/web_bg.wasm" | cut -f1) bytes of wasm, $(du -b "$ROOT/static/pkg/web_bg.wasm.br" | cut -f1) as br"
}
