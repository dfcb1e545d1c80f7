#!/usr/bin/env bash
# The main job on the embedded default: set up, then synthesize the sample drone video
# of a signalized intersection with its ground truth, and say what was written.
# Later stages extend this to ingest the video and serve it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${1:-data/sample/four_way_seed7}
./target/debug/urbanflow-ingest synth --scenario four_way --seed 7 --seconds 20 --out "$OUT"
./target/debug/urbanflow truth summary "$OUT" >/dev/null
ls -l "$OUT" "$OUT/gt"
