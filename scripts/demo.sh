#!/usr/bin/env bash
# The main job on the embedded default: set up, synthesize the sample drone video of a
# signalized intersection with its ground truth (once), ingest it into data/urbanflow.db
# (stabilization, classical detection, tracking, road frame, maneuvers and pairs; a
# second run finds it ingested already), train a small prediction model on it (once), then
# serve the database over HTTP until Ctrl-C.
# Set URBANFLOW_DEMO_NO_SERVE=1 to stop after the ingest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
OUT=${1:-data/sample/four_way_seed7}
DB=${URBANFLOW_DB:-data/urbanflow.db}
if [ ! -f "$OUT/video.mp4" ] || [ ! -f "$OUT/site.json" ]; then
  ./target/debug/urbanflow-ingest synth --scenario four_way --seed 7 --seconds 20 --out "$OUT"
fi
./target/debug/urbanflow truth summary "$OUT"
./target/debug/urbanflow-ingest run "$OUT/video.mp4" --site "$OUT/site.json" --db "$DB" --data-dir data
./target/debug/urbanflow db info --db "$DB"
# A prediction model from the sample's pairs (once, and again when this build cannot load
# the one recorded: its features changed), so that the prediction endpoints and
# the viewer's overlay answer: a demonstration only, trained on one short recording; a
# real model needs many recordings (docs/prediction.md).
if ! ./target/debug/urbanflow models --db "$DB" --check >/dev/null 2>&1; then
  ./target/debug/urbanflow train --db "$DB" --out data/models \
    || echo "no prediction model (the sample has too few pairs); the prediction endpoints answer 503"
fi
if [ -z "${URBANFLOW_DEMO_NO_SERVE:-}" ]; then
  echo "serving $DB (Ctrl-C stops): the viewer is http://127.0.0.1:8080/"
  echo "  the API: http://127.0.0.1:8080/api/v1/recordings/1/tracks?maneuver=TL"
  echo "  and http://127.0.0.1:8080/api/v1/recordings/1/export/ngsim"
  exec ./target/debug/urbanflow-api --db "$DB" --data-dir data --listen 127.0.0.1:8080
fi
