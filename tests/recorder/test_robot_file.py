"""Robots from URDF/MJCF files (`--robot-file`, `--effector`): what is made of a file, every bad input as one
line naming the file and the choices, and a third-party arm recorded end to end (FK of /tf against MuJoCo's own)."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.errors import InputFileError, UsageError
from sensorimotor.recorder import robot_file as RF
from sensorimotor.recorder import schemas as S
from sensorimotor.recorder.log_reader import open_session

LCR = Path(__file__).resolve().parents[1] / "data" / "low_cost_robot" / "low_cost_robot.urdf"
runner = CliRunner()


def run(*args: object):
    return runner.invoke(app, [str(a) for a in args])


def write_box_stl(path: Path, half: tuple[float, float, float]) -> None:
    """A binary STL of a box of half sizes `half` (m) centred on (0.1, 0, 0) (12 triangles)."""
    c = np.array([0.1, 0.0, 0.0])
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float) * half + c
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6),
             (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    rows = np.zeros(12, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]))
    rows["v"] = v[np.array(faces)]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b" " * 80 + np.uint32(12).tobytes() + rows.tobytes())


def urdf(joint2: str = 'type="revolute"', mesh: str = "meshes/link.stl", velocity: str = 'velocity="1.5"') -> str:
    """A 2-link arm: `shoulder` (revolute, limits ±1, the file's speed) and `elbow` (`joint2`), a mesh on link1."""
    return f"""<?xml version="1.0"?>
<robot name="Test Arm">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/>
    </inertial></link>
  <link name="link1">
    <inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
      <inertia ixx="0.001" iyy="0.002" izz="0.003" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="{mesh}"/></geometry></collision>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.05 0 0"/><mass value="0.2"/>
      <inertia ixx="0.0001" iyy="0.0002" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="link1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="5" {velocity}/></joint>
  <joint name="elbow" {joint2}><parent link="link1"/><child link="link2"/><origin xyz="0.2 0 0"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="0.1 0 0"/></joint>
</robot>
"""


@pytest.fixture
def arm(tmp_path) -> Path:
    write_box_stl(tmp_path / "meshes" / "link.stl", (0.1, 0.02, 0.03))
    path = tmp_path / "arm.urdf"
    path.write_text(urdf())
    return path


def test_a_urdf_becomes_a_robot_with_the_files_facts_and_the_stated_defaults(arm):
    robot = RF.load_robot_file(arm)
    spec = robot.spec
    assert spec.name == "test_arm" and spec.joint_names == ("shoulder", "elbow")
    shoulder, elbow = spec.joints
    assert (shoulder.lower, shoulder.upper, shoulder.max_speed) == (-1.0, 1.0, 1.5)  # the file's limits and speed
    assert (elbow.lower, elbow.upper) == RF.DEFAULT_RANGE and elbow.max_speed == RF.DEFAULT_MAX_SPEED  # continuous
    assert spec.effector_links == ("tip",)  # the last link of the longest chain
    assert spec.babble_ranges[0] == pytest.approx((-1 + 0.1, 1 - 0.1))  # 5% of the range off each end
    m = mujoco.MjModel.from_xml_string(robot.mjcf)
    assert m.nmesh == 0  # the session's MJCF compiles without the mesh files
    box = [g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body("link1").id][0]
    assert m.geom_type[box] == mujoco.mjtGeom.mjGEOM_BOX
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.geom_quat[box])  # MuJoCo turns a mesh to its principal axes: the box turns too
    extent = np.abs(rot.reshape(3, 3)) @ m.geom_size[box]
    np.testing.assert_allclose(extent, (0.1, 0.02, 0.03), atol=1e-6)  # the mesh's bounding box, in the link
    np.testing.assert_allclose(m.geom_pos[box], (0.1, 0, 0), atol=1e-6)
    # the added servo: critically damped at SERVO_HZ on the joint's inertia at rest (an oracle from the URDF's
    # numbers: the shoulder turns link1 (izz + m r^2) and link2 (izz + m r^2, r = 0.2 + 0.05) about z)
    inertia = 0.003 + 0.5 * 0.1**2 + 0.0003 + 0.2 * 0.25**2
    kp = inertia * (2 * math.pi * RF.SERVO_HZ) ** 2
    a = m.actuator("shoulder")
    assert m.actuator_gainprm[a.id, 0] == pytest.approx(kp, rel=1e-3)
    assert m.actuator_biasprm[a.id, 2] == pytest.approx(-2 * math.sqrt(kp * inertia), rel=1e-3)
    np.testing.assert_allclose(m.actuator_ctrlrange[a.id], (-1, 1))


def test_an_mjcf_keeps_its_position_servos_and_gets_the_missing_ones(tmp_path):
    write_box_stl(tmp_path / "assets" / "l.stl", (0.05, 0.01, 0.01))
    corners = [(x, y, z) for x in (0, 0.1) for y in (-0.01, 0.01) for z in (-0.01, 0.01)]
    faces = [(1, 2, 4), (1, 4, 3), (5, 7, 8), (5, 8, 6), (1, 5, 6), (1, 6, 2), (3, 4, 8), (3, 8, 7), (1, 3, 7),
             (1, 7, 5), (2, 6, 8), (2, 8, 4)]
    (tmp_path / "assets" / "b.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in corners)
                                               + "".join(f"f {a} {b} {c}\n" for a, b, c in faces))
    path = tmp_path / "arm.xml"
    path.write_text("""<mujoco model="mj_arm"><compiler meshdir="assets"/>
      <asset><mesh name="l" file="l.stl"/><mesh name="b" file="b.obj"/></asset>
      <worldbody><body name="a"><joint name="j1" axis="0 0 1" range="-2 2"/><geom type="mesh" mesh="l"/>
        <body name="b" pos="0.1 0 0"><joint name="j2" axis="0 1 0" range="-1 1"/>
          <geom type="mesh" mesh="b"/></body></body></worldbody>
      <actuator><position name="servo1" joint="j1" kp="50"/><motor name="m2" joint="j2"/></actuator></mujoco>""")
    robot = RF.load_robot_file(path)
    m = mujoco.MjModel.from_xml_string(robot.mjcf)
    assert robot.spec.joint_names == ("j1", "j2") and robot.spec.effector_links == ("b",)
    assert m.nu == 2 and m.actuator_gainprm[m.actuator("j1").id, 0] == 50  # the file's servo, named after j1
    assert m.actuator_biastype[m.actuator("j2").id] == mujoco.mjtBias.mjBIAS_AFFINE  # the motor gave way
    assert m.nmesh == 0 and m.nbody == 3  # the OBJ mesh became a box too
    np.testing.assert_allclose(np.abs(robot.marker_pos), (0.1, 0.01, 0.01), atol=1e-6)  # a far corner of link b


@pytest.mark.parametrize("case, message", [
    ("not xml", r"arm\.urdf: does not parse as XML \(.*\)$"),
    ("no robot", r"arm\.urdf: the root element is <html>: a URDF has <robot>, an MJCF <mujoco>$"),
    ("missing mesh", r"arm\.urdf: mesh 'meshes/gone\.stl' is missing \(looked for .*gone\.stl\)$"),
    ("outside", r"arm\.urdf: mesh '\.\./\.\./etc/x\.stl' is outside the file's folder .*$"),
    ("dae", r"arm\.urdf: mesh 'meshes/link\.dae' is \.dae: use \.stl, \.obj$"),
    ("no joint", r"arm\.urdf: the robot has no movable joint: a hinge \(revolute/continuous\) is needed, it has "
                 r"mjJNT_SLIDE$"),
    ("free", r"arm\.urdf: does not compile: Error: free joint can only be used on top level$"),  # MuJoCo's line
    ("builtin", r"arm\.urdf: its model name 'nao' is a built-in robot's: rename the model \(not nao, puma\)$"),
    ("bad name", r"arm\.urdf: joint name 'my joint' cannot be logged: use a letter, then letters, digits, _ \. -"),
    ("suffix", r"arm\.dae: not a robot description: use a URDF \(\.urdf\) or MJCF \(\.xml\) file$"),
    ("absent", r"nothere\.urdf: no such file$"),
])
def test_bad_files_are_one_line_naming_the_file_and_the_choices(arm, case, message):
    text = {"not xml": "<robot name='x'><link", "no robot": "<html/>",
            "missing mesh": urdf(mesh="meshes/gone.stl"), "outside": urdf(mesh="../../etc/x.stl"),
            "dae": urdf(mesh="meshes/link.dae"),
            "no joint": urdf().replace('type="revolute"', 'type="prismatic"')
                              .replace('<joint name="elbow" type="revolute">', '<joint name="elbow" type="fixed">'),
            "free": urdf().replace('<robot name="Test Arm">', '<robot name="Test Arm"><link name="ground"/>')
                          .replace("</robot>", '<joint name="float" type="floating"><parent link="ground"/>'
                                               '<child link="base"/></joint></robot>'),
            "builtin": urdf().replace('<robot name="Test Arm">', '<robot name="NAO">'),
            "bad name": urdf().replace('name="shoulder"', 'name="my joint"')}
    path = arm
    if case == "suffix":
        path = arm.with_suffix(".dae")
        path.write_text(urdf())
    elif case == "absent":
        path = arm.parent / "nothere.urdf"
    else:
        (arm.parent / "meshes" / "link.dae").write_text("dae")
        arm.write_text(text[case])
    with pytest.raises(InputFileError) as exc:
        RF.load_robot_file(path)
    assert "\n" not in str(exc.value) and re.search(message, str(exc.value)), str(exc.value)
    assert str(exc.value).startswith(str(path))


def test_an_mjcf_texture_file_is_left_out_and_never_read(tmp_path):
    path = tmp_path / "tex.xml"
    path.write_text('<mujoco model="t"><asset><texture name="wood" type="2d" file="/nonexistent/../etc/x.png"/>'
                    '<material name="m" texture="wood" rgba="0.5 0.4 0.3 1"/></asset><worldbody><body name="a">'
                    '<joint name="j" axis="0 0 1" range="-1 1"/><geom size="0.05" material="m"/></body>'
                    '</worldbody></mujoco>')
    robot = RF.load_robot_file(path)
    m = mujoco.MjModel.from_xml_string(robot.mjcf)
    assert m.ntex == 0 and "x.png" not in robot.mjcf
    np.testing.assert_allclose(m.mat_rgba[0], (0.5, 0.4, 0.3, 1), atol=1e-6)


def test_a_free_floating_robot_is_refused(tmp_path):
    path = tmp_path / "float.xml"
    path.write_text('<mujoco model="f"><worldbody><body name="a"><freejoint/><geom size="0.1"/>'
                    '<body name="b"><joint name="j" axis="0 0 1"/><geom size="0.05"/></body></body></worldbody></mujoco>')
    with pytest.raises(InputFileError, match=r"float\.xml: has a free joint: only fixed-base arms can be recorded$"):
        RF.load_robot_file(path)


def test_an_effector_that_is_not_a_link_lists_the_links(arm):
    with pytest.raises(UsageError, match=r"arm\.urdf: --effector 'hand' is not a link: links are base, link1, "
                                         r"link2, tip$"):
        RF.load_robot_file(arm, effector="hand")
    assert RF.load_robot_file(arm, effector="link1").spec.markers == ("link1_marker",)


def test_the_cli_refuses_bad_robot_input_in_one_line(arm, tmp_path):
    out = tmp_path / "s.mcap"
    res = run("record", "babble", "--robot-file", arm, "--effector", "hand", "-o", out, "-q")
    assert res.exit_code == 2 and res.output.count("\n") == 1 and "is not a link: links are base" in res.output
    assert not out.exists()
    arm.write_text("<robot")
    res = run("record", "babble", "--robot-file", arm, "-o", out, "-q")
    assert res.exit_code == 1 and res.output.count("\n") == 1 and "does not parse as XML" in res.output
    res = run("record", "babble", "--effector", "tip", "-o", out, "-q")
    assert res.exit_code == 2 and "--effector is for a robot from a file" in res.output
    res = run("record", "babble", "--robot-file", arm, "--camera-pos", "1,x,2", "-o", out, "-q")
    assert res.exit_code == 2 and "invalid --camera-pos '1,x,2'" in res.output


def _compose_tf(frames: list[tuple[str, str, np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
    """World positions of every child frame from one /tf message's parent -> child transforms."""
    pose = {S.FRAME_WORLD: (np.zeros(3), np.eye(3))}
    todo = list(frames)
    while todo:
        rest = []
        for parent, child, t, q in todo:
            if parent not in pose:
                rest.append((parent, child, t, q))
                continue
            p, r = pose[parent]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, q)
            pose[child] = (p + r @ t, r @ rot.reshape(3, 3))
        assert len(rest) < len(todo)
        todo = rest
    return {k: v[0] for k, v in pose.items()}


@pytest.fixture(scope="module")
def lcr_session(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("lcr") / "lcr.mcap"
    res = run("record", "babble", "--robot-file", LCR, "--strategy", "rw", "--duration", "60s", "--seed", "2",
              "-o", out, "-q")
    assert res.exit_code == 0, res.output
    return out


def test_fk_of_the_logged_tf_agrees_with_mujocos_own_for_the_file(lcr_session):
    """Every link's position from /tf against MuJoCo compiling the original URDF (with its meshes) at the
    logged joint positions: < 1 mm."""
    text = LCR.read_text().replace("file://$(find low_cost_robot_description)/", f"{LCR.parent}/")
    text = text.replace('<robot name="low_cost_robot">', '<robot name="low_cost_robot"><mujoco><compiler '
                        'strippath="false" fusestatic="false"/></mujoco>')
    own = mujoco.MjModel.from_xml_string(text)
    data = mujoco.MjData(own)
    reader = open_session(lcr_session, decode=[S.TOPIC_TF, S.TOPIC_JOINT_STATES])
    states, tfs = [], []
    for msg in reader.messages():
        if msg.topic == S.TOPIC_JOINT_STATES:
            states.append({j.name: j.position for j in msg.msg.joints})
        else:
            tfs.append([(t.parent_frame_id, t.child_frame_id,
                         np.array([t.translation.x, t.translation.y, t.translation.z]),
                         np.array([t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z]))
                        for t in msg.msg.transforms])
    assert len(states) == len(tfs) == 1500
    links = [own.body(b).name for b in range(1, own.nbody)]
    worst = 0.0
    moved = set()
    for state, tf in list(zip(states, tfs))[::50]:
        for j in range(own.njnt):
            data.qpos[own.jnt_qposadr[j]] = state[own.joint(j).name]
        mujoco.mj_kinematics(own, data)
        logged = _compose_tf(tf)
        for link in links:
            worst = max(worst, float(np.linalg.norm(logged[link] - data.xpos[own.body(link).id])))
        moved.add(tuple(np.round(logged["gripper_moving_1"], 4)))
    assert worst < 1e-3 and len(moved) > 20  # the arm moved, and every link is where MuJoCo puts it


def test_a_third_party_arm_records_inspects_and_replays(lcr_session, tmp_path):
    res = run("inspect", lcr_session, "--json")
    assert res.exit_code == 0, res.output
    report = json.loads(res.output)
    session = report["session"]
    assert session["robot"] == "low_cost_robot" and session["effector"] == "gripper_moving_1_marker"
    assert session["robots"] == {"low_cost_robot": ["joint1", "joint2", "joint3", "joint4", "joint5",
                                                    "joint_gripper"]}
    assert session["params"]["robot_file"]["file"] == "low_cost_robot.urdf"
    assert report["frames"] == 1500 and report["detection_rate"] > 1.0  # the scene camera sees the marker
    out = tmp_path / "lcr.rrd"
    res = run("replay", lcr_session, "-o", out)
    assert res.exit_code == 0, res.output
    from rerun.chunk import RrdReader

    entities = set()
    for chunk in RrdReader(str(out)).stream():
        entities.add(chunk.entity_path)
    assert any(e.endswith("/gripper_moving_1") for e in entities) and any(e.endswith("/link3_1") for e in entities)


def test_teach_and_trajectory_run_on_the_third_party_arm(tmp_path):
    """The teacher's grip holds the arm's marker on its hand (a few mm), the trajectory's strokes are ±30 mm
    along x, and the scene camera sees the marker."""
    teach, traj = tmp_path / "teach.mcap", tmp_path / "traj.mcap"
    res = run("record", "teach", "--robot-file", LCR, "--duration", "20s", "--seed", "1", "-o", teach, "-q")
    assert res.exit_code == 0, res.output
    res = run("record", "trajectory", "--robot-file", LCR, "--cycles", "2", "--seed", "1", "-o", traj, "-q")
    assert res.exit_code == 0, res.output
    reader = open_session(teach, decode=[S.TOPIC_TF, S.TOPIC_MARKERS, S.TOPIC_JOINT_COMMAND])
    hand, marker, commands = [], [], 0
    for msg in reader.messages():
        if msg.topic == S.TOPIC_TF:
            t = next(t for t in msg.msg.transforms if t.child_frame_id == "teacher_hand")
            hand.append([t.translation.x, t.translation.y, t.translation.z])
        elif msg.topic == S.TOPIC_MARKERS:
            o = msg.msg.markers[0]
            marker.append([o.x_true, o.y_true, o.z_true])
        else:
            commands += len(msg.msg.joints)
    error = np.linalg.norm(np.array(hand) - np.array(marker), axis=1)
    assert commands == 0 and np.median(error) < 0.005 and np.ptp(np.array(marker), axis=0).max() > 0.05
    assert reader.session.robot == "low_cost_robot" and reader.session.kind == "teach"
    reader = open_session(traj, decode=[S.TOPIC_MARKERS])
    seen, x = [], []
    for msg in reader.messages():
        o = msg.msg.markers[0]
        seen.append(o.detected)
        x.append(o.x_true)
    centre = reader.session.params["centre"][0]
    # the ends within 3 mm: the servos settle within 1 mm of them, with a small overshoot on the way
    assert max(x) - centre == pytest.approx(0.03, abs=0.003) and centre - min(x) == pytest.approx(0.03, abs=0.003)
    assert np.mean(seen) > 0.9


def test_rerun_draws_the_arm_from_the_raw_file(lcr_session, tmp_path):
    """`/robot_description` (the URDF of the session's world) and `/tf` as Rerun's own MCAP loader reads them."""
    import shutil
    import subprocess
    import sys

    rerun = Path(sys.executable).parent / "rerun"
    if not rerun.exists():
        rerun = Path(shutil.which("rerun") or "rerun")
    out = tmp_path / "raw.rrd"
    subprocess.run([str(rerun), "mcap", "convert", str(lcr_session), "-o", str(out)], check=True,
                   capture_output=True, env={"CI": "true", "PATH": ""})
    from rerun.chunk import RrdReader

    child_frames: set[str] = set()
    geometry = set()
    for chunk in RrdReader(out).stream():
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/tf" and "Transform3D:child_frame" in batch.schema.names:
            for row in batch.column("Transform3D:child_frame").to_pylist():
                child_frames.update(row or [])
        if "/visual_geometries/" in chunk.entity_path:
            geometry.add(chunk.entity_path)
    assert {"base_link", "link1_1", "link4_1", "gripper_moving_1"} <= child_frames
    assert any("link3_1" in e for e in geometry) and any("gripper_static_1" in e for e in geometry)
