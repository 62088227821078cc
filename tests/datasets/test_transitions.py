"""Feature sets and transitions line up with the frames (rows checked by hand)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from logfactory import write_log

from sensorimotor.datasets import FEATURE_SETS, ConvertConfig, convert, open_dataset
from sensorimotor.errors import FeatureError, UsageError

LEFT = [2, 3, 4, 5]  # LShoulderPitch, LShoulderRoll, LElbowYaw, LElbowRoll in the joint vector
RIGHT = [6, 7, 8, 9]


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("tr")
    va = write_log(folder / "a.mcap", n=40, seed=1, markers=("hand_left", "hand_right", "object_0"),
                   events=[(10, "start", "approach", "object_0", 0), (25, "end", "approach", "object_0", 0)])
    vb = write_log(folder / "b.mcap", n=30, seed=2, arm="right")
    report = convert(ConvertConfig((folder / "a.mcap", folder / "b.mcap"), folder / "ds"))
    sa, sb = (f.session for f in report.files)
    return open_dataset(folder / "ds"), {sa: (va, LEFT, 0), sb: (vb, RIGHT, 1)}


def _expected_rows(v, k: int, eff: int) -> list[int]:
    det = v.detected[:, eff]
    return [t for t in range(k, len(det)) if det[t - k:t + 1].all()]


@pytest.mark.parametrize("k", [1, 2, 4])
def test_hand_xyz_arm_joints_line_up(synthetic, k: int) -> None:
    ds, logs = synthetic
    tr = ds.transitions("hand_xyz", "arm_joints", history=k)
    n_expected = sum(len(_expected_rows(v, k, eff)) for v, _, eff in logs.values())
    assert tr.state_hist.shape == (n_expected, k, 3)
    assert tr.motor_prev.shape == (n_expected, 4) and tr.state_next.shape == (n_expected, 3)
    assert tr.state_names == ("x", "y", "z") and len(tr) == n_expected
    for sid, (v, arm, eff) in logs.items():
        rows = np.flatnonzero(tr.session == sid)
        assert tr.frame[rows].tolist() == _expected_rows(v, k, eff)
        for r in rows[:5]:
            t = tr.frame[r]
            assert np.array_equal(tr.state_next[r], v.xyz[t, eff])
            for j in range(k):
                assert np.array_equal(tr.state_hist[r, j], v.xyz[t - k + j, eff])  # oldest first
            assert np.array_equal(tr.motor_prev[r], v.pos[t, arm])  # configuration set as motor: at t
    X, y = tr.forward_xy()
    assert X.shape == (n_expected, 3 * k + 4) and not np.isnan(X).any()


def test_history_zero_is_the_body_map(synthetic) -> None:
    ds, logs = synthetic
    tr = ds.transitions("hand_xyz", "arm_joints", history=0)
    assert tr.state_hist.shape == (len(tr), 0, 3)
    assert len(tr) == sum(int(v.detected[:, eff].sum()) for v, _, eff in logs.values())


def test_motor_sets_by_hand(synthetic) -> None:
    ds, logs = synthetic
    sid, (v, arm, eff) = next(iter(logs.items()))
    where = f"session = '{sid}'"
    fps = 25.0
    for name, expected in {
        "joint_displacement": lambda t: v.pos[t, arm] - v.pos[t - 1, arm],
        "joint_velocity": lambda t: v.vel[t, arm],
        "arm_targets": lambda t: v.cmd[t - 1, arm],
        "hand_displacement": lambda t: v.xyz[t, eff] - v.xyz[t - 1, eff],
        "hand_velocity": lambda t: (v.xyz[t, eff] - v.xyz[t - 1, eff]) * fps,
    }.items():
        tr = ds.transitions("hand_xyz", name, history=1, where=where)
        assert len(tr) > 5 and tr.motor_prev.shape[1] == FEATURE_SETS[name].dims
        for r in range(5):
            assert np.allclose(tr.motor_prev[r], expected(tr.frame[r]), rtol=0, atol=1e-12), name


def test_hand_object(synthetic) -> None:
    ds, logs = synthetic
    sid, (v, arm, eff) = next(iter(logs.items()))
    tr = ds.transitions("hand_object", "hand_velocity", history=1, object="object_0", where=f"session = '{sid}'")
    assert tr.state_next.shape[1] == 4 and len(tr) > 0
    t = tr.frame[0]
    h, o = v.xyz[t, eff], v.xyz[t, 2]
    r = o - h
    d = np.linalg.norm(r)
    d_prev = np.linalg.norm(v.xyz[t - 1, 2] - v.xyz[t - 1, eff])
    expected = [d, d - d_prev, np.arctan2(r[2], np.hypot(r[0], r[1])), np.arctan2(r[1], r[0])]
    assert np.allclose(tr.state_next[0], expected, atol=1e-12)
    tr2 = ds.transitions("hand_object_d+arm_joints", "joint_displacement", history=2, object="object_0",
                         where=f"session = '{sid}'")
    assert tr2.state_hist.shape[1:] == (2, 6)
    with pytest.raises(FeatureError, match="object"):
        ds.transitions("hand_object", "hand_velocity", history=1)


def test_where_filters_sessions_and_segments(synthetic) -> None:
    ds, logs = synthetic
    tr = ds.transitions("hand_xyz", "arm_joints", history=1, where="arm = 'right' AND behaviour = 'rw'")
    assert set(tr.session) == {list(logs)[1]}
    tr = ds.transitions("hand_xyz", "arm_joints", history=1, where="action = 'approach'")
    assert len(tr) > 0 and tr.frame.min() >= 11 and tr.frame.max() < 25  # whole window inside [10, 25)
    with pytest.raises(UsageError, match="unknown column 'strategyy'.*available columns are.*behaviour"):
        ds.transitions("hand_xyz", "arm_joints", history=1, where="strategyy = 'rw'")


def test_no_gaps_and_undetected(synthetic) -> None:
    ds, logs = synthetic
    tr = ds.transitions("hand_xyz", "arm_joints", history=2)
    for sid, (v, _, eff) in logs.items():
        for t in tr.frame[tr.session == sid]:
            assert v.detected[t - 2:t + 1, eff].all()
    all_rows = ds.transitions("hand_xyz", "arm_joints", history=2, detected_only=False)
    assert len(all_rows) == sum(len(v.t) - 2 for v, _, _ in logs.values())


def test_unknown_set_lists_valid(synthetic) -> None:
    ds, _ = synthetic
    with pytest.raises(FeatureError, match="valid sets are hand_xyz, arm_joints"):
        ds.transitions("hand", "arm_joints")


def test_real_recording_transitions(dataset_path: Path) -> None:
    ds = open_dataset(dataset_path)
    tr = ds.transitions("hand_xyz+arm_joints", "joint_velocity", history=4, where="arm = 'left'")
    assert tr.state_hist.shape[1:] == (4, 7) and len(tr) > 20
    row = ds.session_row(tr.session[0])
    assert row["arm"] == "left"
