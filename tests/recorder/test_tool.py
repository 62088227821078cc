"""The extension tool: its tip marker is seen like a hand marker, and only the left hand holds it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from sensorimotor.errors import UsageError
from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.world.nao import REST_POSE, build_mjcf
from sensorimotor.recorder.world.world import World
from sensorimotor.recorder.loop.session import BabbleConfig
from sensorimotor.recorder.perception.vision import Camera

SECONDS = 20.0


def effector_detections(path: Path, effector: str) -> tuple[int, float]:
    """Frames where `effector` is detected, counted from the logged observations, and the largest estimate error (m)."""
    count, worst = 0, 0.0
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, _c, _m, obs in reader.iter_decoded_messages(topics=[S.TOPIC_MARKERS]):
            for mk in obs.markers:
                if mk.id == effector and mk.detected:
                    count += 1
                    est = np.array([mk.x, mk.y, mk.z])
                    true = np.array([mk.x_true, mk.y_true, mk.z_true])
                    worst = max(worst, float(np.linalg.norm(est - true)))
    return count, worst


@pytest.mark.parametrize("seed", [1, 2])
def test_tool_session_sees_its_tip_about_as_often_as_a_hand_session_sees_the_hand(record, seed):
    hand, _ = effector_detections(record(strategy="rw", duration=SECONDS, seed=seed), "hand_left")
    tip, worst = effector_detections(record(strategy="rw", duration=SECONDS, seed=seed, tool=True), "tool_tip")
    assert hand > 0
    # Before the tip marker faced back along the stick, RW tool sessions of these seeds saw it 0 times.
    assert tip >= hand / 2, (tip, hand)
    assert 0 < worst < 0.02  # real detections: the estimate lies within 2 cm of the tip


def test_tip_marker_faces_back_along_the_stick_and_is_not_hidden_by_the_tool():
    world = World(build_mjcf(tool=True))
    # Head looking a little down, left arm forward and down: the stick points away from the camera.
    world.set_pose(np.array([0.0, 0.2, 0.5, 0.2, 0.0, -0.1, *REST_POSE["right"]]))
    d = world.data
    normal = d.site("tool_tip").xmat.reshape(3, 3)[:, 2]
    stick = d.site("tool_tip").xpos - d.body("LTool").xpos
    np.testing.assert_allclose(normal, -stick / np.linalg.norm(stick), atol=1e-9)
    obs = Camera(world).observe(np.random.default_rng(0))
    i = world.marker_ids.index("tool_tip")
    assert obs.in_image[i] and obs.detected[i]


def test_the_tool_is_refused_on_the_right_arm():
    with pytest.raises(UsageError, match=r"^the extension tool is on the left hand: --tool needs --arm left, "
                                         r"got --arm right$"):
        BabbleConfig(arm="right", tool=True).validate()
