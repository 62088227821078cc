#!/usr/bin/env bash
# How tests/data/datasets/format{1,2}/ and their expected transitions were made (run from the repository root
# with the venv installed: `bash tests/data/make_old_datasets.sh`). They are datasets written by earlier
# releases' code, kept so that tests/datasets/test_old_formats.py can check that every earlier format still opens
# and gives the same transitions as the code that wrote it.
#
# - format 2: written by commit 0d46ae9 (the last commit writing "sensorimotor-dataset/2", the parent of the
#   format-3 work) from three short sessions: Nao RW babbling (left arm, 3 s), kinesthetic teaching (right arm,
#   3 s) and a PUMA back-and-forth trajectory (1 cycle).
# - format 1: written by commit dc4ff3a (the parent of 2097f07, which introduced format 2) from two Nao babbling
#   sessions (RW left arm, IRW right arm, 3 s each; that commit's recorder had only `record babble`).
#   That commit's tree is checked out with `git worktree add` and run with this venv's packages (the sources
#   overlaid on PYTHONPATH ahead of the editable install).
# - <dataset>.<state>.<motor>.npz: the transitions (history 1) each dataset gave with the code that wrote it
#   (format 2's joint_velocity file over the Nao sessions only, where kind <> 'trajectory'; keys state_hist, motor_prev, state_next, session, frame).
set -euo pipefail
export MUJOCO_GL=egl
ROOT=$(pwd)
OUT=$ROOT/tests/data/datasets
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"; git worktree remove --force "$TMP/old" 2>/dev/null || true' EXIT
PY=$ROOT/.venv/bin/python

# run_at COMMIT ARGS...: the `sensorimotor` CLI of COMMIT's sources
run_at() {
  local commit=$1; shift
  local tree=$TMP/tree-$commit pkg=$TMP/pkg-$commit
  if [ ! -d "$pkg" ]; then
    git worktree add --detach "$tree" "$commit" >/dev/null 2>&1
    mkdir -p "$pkg/sensorimotor"
    for f in "$tree"/sensorimotor/*; do ln -s "$f" "$pkg/sensorimotor/"; done
    for p in recorder datasets training replay experiments; do ln -s "$tree/$p" "$pkg/sensorimotor/$p"; done
  fi
  PYTHONPATH=$pkg "$PY" -P -c 'import sys; from sensorimotor.cli import main; sys.argv[0] = "sensorimotor"; main()' "$@"
}

# expected COMMIT DATASET STATE MOTOR OUT.npz [WHERE]
expected() {
  local commit=$1 ds=$2 state=$3 motor=$4 out=$5 where=${6:-}
  PYTHONPATH=$TMP/pkg-$commit "$PY" -P - "$ds" "$state" "$motor" "$out" "$where" <<'PYEOF'
import sys
import numpy as np
from sensorimotor.datasets.dataset import open_dataset
ds, state, motor, out, where = sys.argv[1:]
tr = open_dataset(ds).transitions(state, motor, 1, where=where or None)
np.savez_compressed(out, state_hist=tr.state_hist, motor_prev=tr.motor_prev, state_next=tr.state_next,
                    session=tr.session.astype(str), frame=tr.frame)
print(out, len(tr))
PYEOF
}

rm -rf "$OUT/format1" "$OUT/format2"
mkdir -p "$OUT/format1" "$OUT/format2" "$TMP/logs"

C2=0d46ae9
run_at $C2 record babble --strategy rw --arm left --duration 3s --seed 1 -o "$TMP/logs/babble2.mcap" -q
run_at $C2 record teach --arm right --duration 3s --seed 2 -o "$TMP/logs/teach2.mcap" -q
run_at $C2 record trajectory --robot puma --cycles 1 --seed 3 -o "$TMP/logs/puma2.mcap" -q
run_at $C2 convert "$TMP/logs/babble2.mcap" "$TMP/logs/teach2.mcap" "$TMP/logs/puma2.mcap" -o "$OUT/format2/mixed" -q
expected $C2 "$OUT/format2/mixed" hand_xyz hand_displacement "$OUT/format2/mixed.hand_xyz.hand_displacement.npz"
expected $C2 "$OUT/format2/mixed" hand_xyz+arm_joints joint_velocity \
  "$OUT/format2/mixed.hand_xyz+arm_joints.joint_velocity.npz" "kind <> 'trajectory'"

C1=dc4ff3a
run_at $C1 record babble --strategy rw --arm left --duration 3s --seed 4 -o "$TMP/logs/babble1.mcap" -q
run_at $C1 record babble --strategy irw --arm right --duration 3s --seed 5 -o "$TMP/logs/babble1r.mcap" -q
run_at $C1 convert "$TMP/logs/babble1.mcap" "$TMP/logs/babble1r.mcap" -o "$OUT/format1/babble" -q
expected $C1 "$OUT/format1/babble" hand_xyz arm_joints "$OUT/format1/babble.hand_xyz.arm_joints.npz"

# The lock file is the writer's, not the data's.
rm -f "$OUT"/format*/*/.lock
for commit in $C2 $C1; do git worktree remove --force "$TMP/tree-$commit"; done
du -sh "$OUT"
