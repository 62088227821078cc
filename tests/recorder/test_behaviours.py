"""A session kind is one behaviour plus its registry entry: a "hold still" kind defined here records, converts and
reads back through the one generic frame loop, with no other change anywhere."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pytest

from sensorimotor.datasets import ConvertConfig, convert, open_dataset
from sensorimotor.datasets.dataset import fsl_to_numpy
from sensorimotor.errors import UsageError
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.behaviours.behaviour import Action, Event, Setup
from sensorimotor.recorder.loop.frame_loop import record
from sensorimotor.recorder.perception.gaze import GazeConfig
from sensorimotor.recorder.log.log_reader import open_session
from sensorimotor.recorder.behaviours.registry import BEHAVIOURS
from sensorimotor.recorder.perception.vision import VisionConfig


@dataclass(frozen=True)
class HoldConfig:
    kind: ClassVar[str] = "hold"
    seconds: float = 2.0
    seed: int = 0
    fps: int = 25
    timestep: float = 0.002
    tool: bool = False
    vision: VisionConfig = field(default_factory=VisionConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)

    def validate(self) -> HoldConfig:
        return self


class HoldStill:
    """Both arms hold a pose; the head looks straight ahead (no tracking); one labelled segment."""

    POSE = (0.0, 0.3, 0.5, 0.2, -1.0, -0.8, 1.4, -0.2, 1.2, 0.5)

    def __init__(self, cfg: HoldConfig):
        self.cfg = cfg

    def parts(self):
        return []

    def reset(self, world, rng):
        self.q = np.array(self.POSE)
        self.frames = round(self.cfg.seconds * self.cfg.fps)
        return Setup(label="still", robot="nao", effector="hand_left", arm="left", q0=self.q, frames=self.frames,
                     params={"pose": list(self.POSE)}, track_effector=False)

    def step(self, t, frame, obs):
        events = [Event("start", "hold", "pose", 1)] if frame == 5 else []
        if frame == self.frames - 5:
            events = [Event("end", "hold", "pose", 1)]
        return Action(self.q, events)


def test_a_kind_is_a_behaviour_and_a_registry_entry(tmp_path):
    path = tmp_path / "hold.mcap"
    summary = record(HoldConfig(), path, registry={**BEHAVIOURS, "hold": HoldStill})
    assert summary.frames == 50 and not summary.interrupted
    reader = open_session(path, decode=(S.TOPIC_JOINT_STATES, S.TOPIC_JOINT_COMMAND))
    js, cmd = [], []
    for m in reader.messages():
        (js if m.topic == S.TOPIC_JOINT_STATES else cmd).append([j.position for j in m.msg.joints])
    assert reader.session.kind == "hold" and reader.session.behaviour == "still"
    assert reader.session.params["pose"] == list(HoldStill.POSE)
    np.testing.assert_array_equal(np.array(cmd), np.tile(HoldStill.POSE, (50, 1)))  # targets in force, every frame
    # the servos hold the pose (gravity sags it a little)
    assert np.abs(np.array(js) - HoldStill.POSE).max() < 0.05
    ds = tmp_path / "ds"
    report = convert(ConvertConfig((path,), ds))
    assert not report.failed, report.failed
    data = open_dataset(ds)
    sid = data.session_ids[0]
    assert sid.startswith("hold-")
    seg = data.segments.to_pylist()
    assert [(s["start_frame"], s["end_frame"], s["action"], s["target"], s["episode"]) for s in seg] == \
        [(5, 45, "hold", "pose", 1)]
    frames = data.frames(sid)
    assert frames.column("action").to_pylist() == [None] * 5 + ["hold"] * 40 + [None] * 5
    np.testing.assert_allclose(fsl_to_numpy(frames.column("joint_command"), 10), np.array(cmd))


def test_an_unknown_kind_is_one_line_with_the_choices(tmp_path):
    with pytest.raises(UsageError) as exc:
        record(HoldConfig(), tmp_path / "x.mcap")
    assert str(exc.value) == f"unknown session kind 'hold': choose one of {', '.join(BEHAVIOURS)}"
    assert not (tmp_path / "x.mcap").exists()
