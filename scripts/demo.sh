#!/usr/bin/env bash
# The main job on the embedded defaults: record -> (convert -> train -> replay as they land).
set -euo pipefail
SM=${SENSORIMOTOR:-sensorimotor}
OUT=${OUT:-out/demo}
mkdir -p "$OUT"
echo "== recording a babbling session (left arm, random walk, 60 s simulated)"
$SM record babble --arm left --strategy rw --duration 60s --seed 0 -o "$OUT/train.mcap" --force
$SM inspect "$OUT/train.mcap"
echo "outputs: $OUT/train.mcap"
