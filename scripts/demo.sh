#!/usr/bin/env bash
# The main job on the embedded defaults: record two babbling sessions (one to train on, one to test on),
# convert them, train a pair, evaluate it, and write a replay .rrd of the test session with the overlay.
set -euo pipefail
SM=${SENSORIMOTOR:-sensorimotor}
OUT=${OUT:-out/demo}
mkdir -p "$OUT"
step() { printf '\n== %s\n' "$*"; }

step "1/6 record: left arm, random walk, 10 simulated minutes to train on"
$SM record babble --arm left --strategy rw --duration 10m --seed 0 -o "$OUT/train.mcap" --force
step "2/6 record: the same arm, another seed, 2 simulated minutes to test on"
$SM record babble --arm left --strategy rw --duration 2m --seed 3 -o "$OUT/test.mcap" --force
$SM inspect "$OUT/test.mcap"

step "3/6 convert both into one Parquet dataset"
rm -rf "$OUT/ds"
$SM convert "$OUT/train.mcap" "$OUT/test.mcap" -o "$OUT/ds"
$SM dataset validate "$OUT/ds"
$SM dataset info "$OUT/ds"

step "4/6 train a kNN pair on the training session: hand position <-> arm joints (the body map)"
$SM train "$OUT/ds" --state hand_xyz --motor arm_joints --history 0 --backend knn --k 5 \
  --where "source_file = 'train.mcap'" --split time -o "$OUT/pair" --force

step "5/6 evaluate it on the test session (forward, inverse->forward, executed on the robot)"
$SM evaluate "$OUT/pair" "$OUT/ds" --where "source_file = 'test.mcap'" --execute
# The learning curve: forward and simulation error as the knowledge base grows (held-out part of the training set)
$SM evaluate "$OUT/pair" "$OUT/ds" --where "source_file = 'train.mcap'" --learning-curve -o "$OUT/curve" --force --quiet

step "6/6 replay the test session with the pair's predictions overlaid"
$SM replay "$OUT/test.mcap" --pair "$OUT/pair" -o "$OUT/test.rrd" --force

printf '\noutputs:\n'
printf '  recordings  %s\n' "$OUT/train.mcap" "$OUT/test.mcap"
printf '  dataset     %s\n' "$OUT/ds"
printf '  pair        %s\n' "$OUT/pair"
printf '  curve       %s\n' "$OUT/curve/learning_curve.png"
printf '  replay      %s   (open with: .venv/bin/rerun %s)\n' "$OUT/test.rrd" "$OUT/test.rrd"
