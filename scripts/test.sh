#!/usr/bin/env bash
# Runs every test of UrbanFlow after the set-up (idempotent). This is the README's test
# command, and what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo test --workspace --all-targets --quiet "$@"
# The viewer in headless Chromium against a server on a synthetic recording
# (screenshots in target/viewer-screenshots/).
(cd api/web && node --test tests/)
