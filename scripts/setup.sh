#!/usr/bin/env bash
# Installs what UrbanFlow needs on a fresh Debian 12 machine, idempotently, from the
# package registries only: Debian's OpenCV, clang and FFmpeg libraries and Chromium (the
# viewer's browser tests); the ONNX Runtime shared library out of the PyPI wheel into
# .cache/onnxruntime/; the OpenAPI validator into .cache/venv/; the viewer's npm
# packages (uPlot, embedded in urbanflow-api; playwright-core for the tests) into
# api/web/node_modules/; then builds the workspace. Safe to run again: each step is
# skipped when already done.
set -euo pipefail
cd "$(dirname "$0")/.."

ORT_VERSION=1.31.1
ORT_DIR=.cache/onnxruntime
APT_PACKAGES=(libopencv-dev libopencv-contrib-dev clang libclang-dev pkg-config python3-pip python3-venv unzip chromium fonts-dejavu-core)

log() { printf '[setup] %s\n' "$*" >&2; }

# Node.js and npm for the viewer, from Debian unless the machine has them already (e.g.
# from NodeSource, whose nodejs package would conflict with Debian's npm).
command -v npm >/dev/null 2>&1 || APT_PACKAGES+=(nodejs npm)

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  log "installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
else
  log "Debian packages present"
fi

if [ ! -f "$ORT_DIR/libonnxruntime.so.$ORT_VERSION" ]; then
  log "fetching ONNX Runtime $ORT_VERSION from the PyPI wheel"
  tmp=$(mktemp -d)
  trap 'rm -rf "$tmp"' EXIT
  python3 -m pip download --quiet --no-deps --only-binary=:all: --dest "$tmp" "onnxruntime==$ORT_VERSION"
  wheel=$(ls "$tmp"/onnxruntime-*.whl)
  mkdir -p "$ORT_DIR"
  unzip -q -o -j "$wheel" "onnxruntime/capi/libonnxruntime.so*" -d "$ORT_DIR"
  [ -f "$ORT_DIR/libonnxruntime.so.$ORT_VERSION" ] || { log "the wheel had no libonnxruntime.so.$ORT_VERSION"; exit 1; }
  ln -sf "libonnxruntime.so.$ORT_VERSION" "$ORT_DIR/libonnxruntime.so"
else
  log "ONNX Runtime $ORT_VERSION present in $ORT_DIR"
fi

# Python tools the tests use: the OpenAPI validator (checks api/openapi.rs's document).
VENV=.cache/venv
if [ ! -x "$VENV/bin/openapi-spec-validator" ]; then
  log "installing openapi-spec-validator into $VENV"
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --disable-pip-version-check "openapi-spec-validator==0.7.*"
else
  log "openapi-spec-validator present in $VENV"
fi

# The viewer's packages, at the versions package-lock.json pins (build.rs of urbanflow-api
# embeds uPlot from there).
WEB=api/web
if [ ! -f "$WEB/node_modules/.package-lock.json" ] || ! cmp -s "$WEB/package-lock.json" "$WEB/node_modules/.urbanflow-lock"; then
  log "installing the viewer's npm packages into $WEB/node_modules"
  (cd "$WEB" && npm ci --no-audit --no-fund --loglevel=error)
  cp "$WEB/package-lock.json" "$WEB/node_modules/.urbanflow-lock"
else
  log "viewer npm packages present in $WEB/node_modules"
fi

log "building the workspace (dev profile, dependencies optimised)"
cargo build --workspace --all-targets --quiet
log "done"
