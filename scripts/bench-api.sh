#!/usr/bin/env bash
# Benchmarks urbanflow-api against Datasette on the same SQLite file, and the NGSIM
# export against `sqlite3 -csv` (see the doc comment of bench/src/main.rs, the crate
# urbanflow-bench, for what is measured and how).
#
#   scripts/bench-api.sh [DB] [urbanflow-api-bench options...]
#
# DB defaults to data/bench.db; the other arguments go to the bench as they are, e.g.
#   scripts/bench-api.sh data/bench.db --seconds 5 --connections 32 --json
#
# Installs Datasette from PyPI into .cache/venv when it is missing (and Debian's
# python3-venv and sqlite3 when those are), builds the release binaries, then runs the
# bench. Safe to run again: each step is skipped when already done.
set -euo pipefail
cd "$(dirname "$0")/.."

DB=data/bench.db
if [ $# -gt 0 ] && [[ "$1" != --* ]]; then
  DB=$1
  shift
fi
VENV=.cache/venv
APT_PACKAGES=(python3-venv sqlite3)

log() { printf '[bench-api] %s\n' "$*" >&2; }

if [ ! -f "$DB" ]; then
  if [ "$DB" != data/bench.db ]; then
    log "no database at $DB"
    exit 1
  fi
  # 32 synthetic recordings of 10 minutes from their truth: about 16.8 million points,
  # 2 GiB, some 11 minutes on 2 cores.
  log "building $DB from synthetic recordings (urbanflow-ingest synth-db)"
  cargo build --quiet -p urbanflow-ingest
  target/debug/urbanflow-ingest synth-db --scenario four_way --recordings 32 --seconds 600 \
    --db "$DB" --data-dir data/bench-data
fi

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  log "installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if [ ! -x "$VENV/bin/datasette" ]; then
  log "installing Datasette into $VENV"
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install -q datasette
else
  log "Datasette present: $("$VENV/bin/datasette" --version)"
fi

log "building the release binaries"
cargo build --release --quiet -p urbanflow-api -p urbanflow-cli -p urbanflow-bench --bins

exec target/release/urbanflow-api-bench --db "$DB" --data-dir "${DATA_DIR:-data/bench-data}" \
  --server target/release/urbanflow-api \
  --urbanflow target/release/urbanflow \
  --datasette "$VENV/bin/datasette" \
  "$@"
