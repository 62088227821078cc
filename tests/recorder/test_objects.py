"""Objects as parts: where they start (over 100 seeds: on the table, never inside it or the robot, seen by the head
camera), and how they appear in the log (/tf, the URDF, /vision/markers, the session's metadata)."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory as Ros2Decoders

from sensorimotor.recorder.log import schemas as S
from sensorimotor.recorder.behaviours.actions import episode_plan
from sensorimotor.recorder.behaviours.demonstration import DEMONSTRATOR, DemoConfig, DemonstrationBehaviour
from sensorimotor.recorder.behaviours.exploration import ExplorationBehaviour, ExploreConfig
from sensorimotor.recorder.loop.frame_loop import build_world, record
from sensorimotor.recorder.log.log_reader import open_session
from sensorimotor.recorder.behaviours.objects import MARKER_TILT, Table, aim_head, quat_z_to
from sensorimotor.recorder.perception.vision import Camera


def _distance(m, d, g1: int, g2: int) -> float:
    return float(mujoco.mj_geomDistance(m, d, g1, g2, 1.0, None))


def _start_state(behaviour, seed: int):
    """The world as the frame loop starts it: reset with the seed's behaviour generator, then the start pose."""
    world = build_world(behaviour)
    rng_behaviour, _ = np.random.default_rng(seed).spawn(2)
    setup = behaviour.reset(world, rng_behaviour)
    world.set_pose(setup.q0)
    return world, setup


def _check_start(world, names: tuple[str, ...]) -> None:
    m, d = world.model, world.data
    table = m.geom("table").id
    torso = m.body("torso").id
    robot = [g for g in range(m.ngeom) if m.body_rootid[m.geom_bodyid[g]] == torso]
    tbl = Table()
    for i, name in enumerate(names):
        g = m.geom(name).id
        # resting on the board: touching it, not sunk into it, not floating; over the board
        assert abs(_distance(m, d, g, table)) < 1e-6, name
        centre = d.geom_xpos[g]
        assert tbl.front < centre[0] < tbl.front + tbl.depth and abs(centre[1]) < tbl.width / 2
        assert min(_distance(m, d, g, r) for r in robot) > 0.0, name  # clear of every geom of the robot
        for other in names[i + 1:]:
            assert _distance(m, d, g, m.geom(other).id) > 0.0


def test_objects_start_on_the_table_clear_of_the_robot_and_seen_over_100_seeds():
    demo = DemonstrationBehaviour(DemoConfig(episodes=1, objects=2))
    looked = 0
    for seed in range(100):
        world, _ = _start_state(demo, seed)
        _check_start(world, ("object_1", "object_2"))
        camera = Camera(world)
        for name in ("object_1", "object_2"):  # each object's marker is seen when the head looks at it
            q = aim_head(world, camera, world.data.xpos[world.body(name)], world.rest_pose())
            world.set_pose(q)
            obs = camera.observe(np.random.default_rng(0))
            looked += bool(obs.detected[world.marker_ids.index(name)])
    assert looked == 200


def test_exploration_starts_beside_an_object_clear_of_it_over_100_seeds():
    seen = 0
    for seed in range(100):
        n, arm = 1 + seed % 2, ("left", "right")[(seed // 2) % 2]
        behaviour = ExplorationBehaviour(ExploreConfig(duration=0.04, objects=n, arm=arm))
        world, setup = _start_state(behaviour, seed)
        names = tuple(f"object_{i}" for i in range(1, n + 1))
        _check_start(world, names)  # the arm starts in a starting configuration, near an object
        side = 1 if arm == "left" else -1
        assert all(side * world.data.xpos[world.body(o)][1] > 0 for o in names)  # on the exploring arm's side
        obs = Camera(world).observe(np.random.default_rng(0))
        ids = world.marker_ids
        hand = world.data.site_xpos[world.model.site(setup.effector).id]
        target = world.data.site_xpos[world.model.site(behaviour.first_target).id]
        assert np.linalg.norm(target - hand) < 0.065  # the hand starts close to the first episode's object
        seen += bool(obs.detected[ids.index(setup.effector)] and obs.detected[ids.index(behaviour.first_target)])
    assert seen == 100  # the head looks at the hand and sees the object beside it


def test_the_marker_plate_faces_the_robot():
    """Tilted 45° toward the robot: its normal points up and back toward the torso (the lesson of the tool tip,
    whose first marker faced away from the head)."""
    world = build_world(DemonstrationBehaviour(DemoConfig(objects=1, episodes=1)))
    world.set_pose(world.rest_pose())
    s = world.model.site("object_1").id
    normal = world.data.site_xmat[s].reshape(3, 3)[:, 2]  # the model's pose: the box unturned
    np.testing.assert_allclose(normal, [-np.sin(MARKER_TILT), 0.0, np.cos(MARKER_TILT)], atol=1e-5)
    for seed in range(10):  # placed: turned toward the torso's axis
        world, _ = _start_state(DemonstrationBehaviour(DemoConfig(objects=2, episodes=1)), seed)
        for name in ("object_1", "object_2"):
            n = world.data.site_xmat[world.model.site(name).id].reshape(3, 3)[:, 2]
            p = world.data.site_xpos[world.model.site(name).id]
            assert n[2] == pytest.approx(np.cos(MARKER_TILT), abs=1e-5)
            assert n[:2] @ -p[:2] / np.linalg.norm(n[:2]) / np.linalg.norm(p[:2]) > 0.9999
    for u in ([0, 0, 1], [1, 0, 0], [-0.3, 0.5, 0.8], [0, 0, -1]):
        q = quat_z_to(np.array(u, float))
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q)
        np.testing.assert_allclose(mat.reshape(3, 3)[:, 2], np.array(u) / np.linalg.norm(u), atol=1e-9)


def test_mixed_plans_every_combination_each_round():
    rng = np.random.default_rng(3)
    stream = episode_plan("mixed", ("object_1", "object_2"), rng)
    first = [next(stream) for _ in range(12)]
    assert sorted(first[:6]) == sorted(first[6:]) == sorted((a, t) for a in ("approach", "displace", "withdraw")
                                                            for t in ("object_1", "object_2"))
    assert first[:6] != first[6:]  # a new shuffle each round


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("objects") / "demo.mcap"
    record(DemoConfig(action="mixed", objects=2, episodes=6, seed=2), path)
    return path


def test_objects_are_in_tf_the_urdf_and_vision(demo_file):
    reader = open_session(demo_file, decode=(S.TOPIC_TF, S.TOPIC_MARKERS))
    frames, ids = set(), None
    for m in reader.messages():
        if m.topic == S.TOPIC_TF:
            frames.update(tr.child_frame_id for tr in m.msg.transforms)
        elif m.topic == S.TOPIC_MARKERS and ids is None:
            ids = [o.id for o in m.msg.markers]
    assert {"table", "object_1", "object_2", DEMONSTRATOR} <= frames
    assert ids == ["hand_left", "hand_right", "object_1", "object_2", DEMONSTRATOR]
    meta = reader.session
    assert meta.kind == "demo" and meta.effector == DEMONSTRATOR and meta.robot == "human" and meta.arm is None
    assert list(meta.markers) == ids
    assert set(meta.params["objects"]) == {"object_1", "object_2"}
    with open(demo_file, "rb") as f:  # the URDF is a ROS 2 string (CDR), for Rerun's and Foxglove's loaders
        ((_, _, _, urdf),) = make_reader(f, decoder_factories=[Ros2Decoders()]).iter_decoded_messages(
            topics=[S.TOPIC_ROBOT_DESCRIPTION])
    links = {link: urdf.data.split(f'<link name="{link}">')[1].split("</link>")[0]
             for link in ("table", "object_1", "object_2", DEMONSTRATOR)}
    assert '<box size="0.04 0.04 0.03"/>' in links["object_1"] and "<box size=" in links["table"]
    assert "<sphere" in links[DEMONSTRATOR]
    assert json.loads(json.dumps(meta.params["actions"])) == {"approach": 2, "displace": 2, "withdraw": 2}
