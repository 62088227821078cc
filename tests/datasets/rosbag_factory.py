"""ROS 2 bags of a known trajectory of a small URDF arm, written with the standard message definitions.

The arm: base_link -joint1 (z, at 0.1 m height)-> link1 -joint2 (z, 0.3 m along x)-> link2 -fixed 0.25 m-> tool0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

T0 = 1_700_000_000_000_000_000  # header stamps: Unix time (ns)
L1, L2, H = 0.3, 0.25, 0.1

URDF = """<?xml version="1.0"?>
<robot name="twolink">
  <link name="base_link"/><link name="link1"/><link name="link2"/><link name="tool0"/>
  <joint name="joint1" type="revolute"><parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1.5" upper="1.5" effort="1" velocity="2"/></joint>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="2"/></joint>
  <joint name="tool" type="fixed"><parent link="link2"/><child link="tool0"/><origin xyz="0.25 0 0"/></joint>
</robot>
"""

#: The same arm with the masses, inertias and box visuals our simulator needs (`record babble --robot-file`).
URDF_SIM = """<?xml version="1.0"?>
<robot name="twolink">
  <link name="base_link"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0"
    iyz="0"/></inertial><visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual></link>
  <link name="link1"><inertial><origin xyz="0.15 0 0"/><mass value="0.5"/><inertia ixx="0.001" iyy="0.004"
    izz="0.004" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></visual></link>
  <link name="link2"><inertial><origin xyz="0.125 0 0"/><mass value="0.3"/><inertia ixx="0.001" iyy="0.002"
    izz="0.002" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.125 0 0"/><geometry><box size="0.25 0.03 0.03"/></geometry></visual></link>
  <joint name="joint1" type="revolute"><parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-1.5" upper="1.5" effort="1" velocity="2"/></joint>
  <joint name="joint2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="1" velocity="2"/></joint>
</robot>
"""

_TIME = "================================================================================\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = ("================================================================================\nMSG: std_msgs/Header\n"
           "builtin_interfaces/Time stamp\nstring frame_id\n" + _TIME)
JOINT_STATE = ("std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n"
               + _HEADER)
TF_MESSAGE = (
    "geometry_msgs/TransformStamped[] transforms\n"
    "================================================================================\nMSG: geometry_msgs/TransformStamped\n"
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
    "================================================================================\nMSG: geometry_msgs/Transform\n"
    "Vector3 translation\nQuaternion rotation\n"
    "================================================================================\nMSG: geometry_msgs/Vector3\n"
    "float64 x\nfloat64 y\nfloat64 z\n"
    "================================================================================\nMSG: geometry_msgs/Quaternion\n"
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n" + _HEADER)
STRING = "string data\n"
POSE_STAMPED = (
    "std_msgs/Header header\nPose pose\n"
    "================================================================================\nMSG: geometry_msgs/Pose\n"
    "Point position\nQuaternion orientation\n"
    "================================================================================\nMSG: geometry_msgs/Point\n"
    "float64 x\nfloat64 y\nfloat64 z\n"
    "================================================================================\nMSG: geometry_msgs/Quaternion\n"
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n" + _HEADER)


def q_true(t: np.ndarray) -> np.ndarray:
    """(n, 2) joint positions (rad) at t (s from the start)."""
    return np.column_stack([0.8 * np.sin(2 * np.pi * 0.3 * t), 0.6 * np.sin(2 * np.pi * 0.5 * t + 0.4)])


def hand_true(t: np.ndarray) -> np.ndarray:
    """(n, 3) tool0 position in base_link (m): forward kinematics of `q_true`."""
    q = q_true(t)
    a = q[:, 0] + q[:, 1]
    return np.column_stack([L1 * np.cos(q[:, 0]) + L2 * np.cos(a), L1 * np.sin(q[:, 0]) + L2 * np.sin(a),
                            np.full(len(t), H)])


SHELF = (0.5, -0.2, 0.3)  # m, the static object's position in base_link


def cup_true(t: np.ndarray) -> np.ndarray:
    """(n, 3) the moving object's position in base_link (m): a straight line at 0.1 m/s."""
    return np.column_stack([np.full(len(t), 0.4), 0.1 * t - 0.1, np.full(len(t), 0.05)])


def _stamp(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def _tf(ns: int, parent: str, child: str, xyz, yaw: float) -> dict:
    return {"header": {"stamp": _stamp(ns), "frame_id": parent}, "child_frame_id": child,
            "transform": {"translation": dict(zip("xyz", map(float, xyz))),
                          "rotation": {"x": 0.0, "y": 0.0, "z": float(np.sin(yaw / 2)), "w": float(np.cos(yaw / 2))}}}


def joint_times(duration: float, seed: int, gap: tuple[float, float] | None = (2.0, 2.2),
                drop: float = 0.03) -> np.ndarray:
    """Sample times (s): intervals uniform in [1/105, 1/95] s, a fraction `drop` of single messages dropped and
    the messages in `gap` missing."""
    rng = np.random.default_rng(seed)
    dt = rng.uniform(1 / 105, 1 / 95, int(duration * 110))
    t = np.concatenate([[0.0], np.cumsum(dt)])
    t = t[t <= duration]
    keep = rng.random(len(t)) >= drop
    keep[0] = keep[-1] = True
    if gap is not None:
        keep &= ~((t > gap[0]) & (t < gap[1]))
    return t[keep]


def write_bag(path: Path, duration: float = 4.0, seed: int = 0, *, gap: tuple[float, float] | None = (2.0, 2.2),
              description: bool = True, log_offset_ns: int = 4_000_000, pose: bool = False,
              command: bool = False, objects: bool = False, labels: tuple[tuple[float, str], ...] = ()) -> Path:
    """One MCAP file: /joint_states (~100 Hz), /tf (30 Hz), /tf_static, /robot_description; log times
    `log_offset_ns` (plus up to 1 ms) after the header stamps.

    objects: also a moving frame "cup" (`cup_true`, in /tf) and a static "shelf" (`SHELF`, in /tf_static).
    labels: (s from the start, text) messages on /label (std_msgs/msg/String), at log time T0 + s.
    """
    from mcap_ros2.writer import Writer

    rng = np.random.default_rng(seed + 1)
    tj = joint_times(duration, seed, gap)
    tt = np.arange(0, duration + 1e-9, 1 / 30)
    events = [(t, "js") for t in tj] + [(t, "tf") for t in tt]
    events.sort(key=lambda e: e[0])
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=8 << 10)  # small chunks: a cut file keeps most of its data
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        tf = w.register_msgdef("tf2_msgs/msg/TFMessage", TF_MESSAGE)
        st = w.register_msgdef("std_msgs/msg/String", STRING)
        ps = w.register_msgdef("geometry_msgs/msg/PoseStamped", POSE_STAMPED)
        if description:
            w.write_message("/robot_description", st, {"data": URDF}, log_time=T0)
        static = [_tf(T0, "link2", "tool0", (L2, 0, 0), 0.0)]
        if objects:
            static.append(_tf(T0, "base_link", "shelf", SHELF, 0.5))
        w.write_message("/tf_static", tf, {"transforms": static}, log_time=T0)
        for at, text in labels:
            w.write_message("/label", st, {"data": text}, log_time=T0 + int(round(at * 1e9)))
        for t, kind in events:
            ns = T0 + int(round(t * 1e9))
            log = ns + log_offset_ns + int(rng.integers(0, 1_000_000))
            q = q_true(np.array([t]))[0]
            if kind == "js":
                w.write_message("/joint_states", js, {
                    "header": {"stamp": _stamp(ns), "frame_id": ""}, "name": ["joint2", "joint1"],
                    "position": [float(q[1]), float(q[0])], "velocity": [0.0, 0.0], "effort": [0.0, 0.0]},
                    log_time=log)
            else:
                trs = [_tf(ns, "base_link", "link1", (0, 0, H), q[0]), _tf(ns, "link1", "link2", (L1, 0, 0), q[1])]
                if objects:
                    trs.append(_tf(ns, "base_link", "cup", cup_true(np.array([t]))[0], 0.0))
                w.write_message("/tf", tf, {"transforms": trs}, log_time=log)
                if command:  # the target in force: the trajectory 20 ms ahead, at the tf's rate
                    c = q_true(np.array([t + 0.02]))[0]
                    w.write_message("/joint_command", js, {
                        "header": {"stamp": _stamp(ns), "frame_id": ""}, "name": ["joint1", "joint2"],
                        "position": [float(c[0]), float(c[1])], "velocity": [], "effort": []}, log_time=log)
                if pose:  # the hand's pose as a PoseStamped topic, at the tf's rate
                    x = hand_true(np.array([t]))[0]
                    w.write_message("/hand_pose", ps, {
                        "header": {"stamp": _stamp(ns), "frame_id": "base_link"},
                        "pose": {"position": dict(zip("xyz", map(float, x))),
                                 "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}, log_time=log)
        w.finish()
    return path


MAPPING = """
[joint_states]
topic = "/joint_states"
[transforms]
topics = ["/tf", "/tf_static"]
[effector]
frame = "tool0"
base = "base_link"
[robot]
name = "twolink"
description_topic = "/robot_description"
[time]
source = "header"
"""


def write_rosbags(folder: Path, duration: float = 1.0, *, commands: bool = False,
                  pose_frame: str | None = None) -> Path:
    """A rosbag2 folder written by `rosbags` (pure Python, its own CDR serializer and definitions): /joint_states
    and /tf at 100 Hz from `q_true`, header stamps = log times; `commands`: /cmd_traj (JointTrajectory, joints in
    reverse order) and /cmd_array (Float64MultiArray, joints in URDF order), both the trajectory 20 ms ahead;
    `pose_frame`: /hand_pose (PoseStamped of `hand_true`) with that header frame_id."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    with Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        js = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
        tf = w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=ts)
        if commands:
            traj = w.add_connection("/cmd_traj", "trajectory_msgs/msg/JointTrajectory", typestore=ts)
            arr = w.add_connection("/cmd_array", "std_msgs/msg/Float64MultiArray", typestore=ts)
        if pose_frame is not None:
            ps = w.add_connection("/hand_pose", "geometry_msgs/msg/PoseStamped", typestore=ts)
        for t in np.arange(0, duration, 0.01):
            ns = T0 + int(round(t * 1e9))
            q = q_true(np.array([t]))[0]
            stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            head = T["std_msgs/msg/Header"](stamp=stamp, frame_id="")
            msg = T["sensor_msgs/msg/JointState"](header=head, name=["joint1", "joint2"], position=q,
                                                  velocity=np.zeros(2), effort=np.zeros(2))
            w.write(js, ns, ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            trs = []
            for parent, child, xyz, yaw in (("base_link", "link1", (0, 0, H), q[0]),
                                            ("link1", "tool0", (L1, 0, 0), q[1])):
                h = T["std_msgs/msg/Header"](stamp=stamp, frame_id=parent)
                tr = T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=xyz[0], y=xyz[1], z=xyz[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=np.sin(yaw / 2), w=np.cos(yaw / 2)))
                trs.append(T["geometry_msgs/msg/TransformStamped"](header=h, child_frame_id=child, transform=tr))
            w.write(tf, ns, ts.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms=trs), "tf2_msgs/msg/TFMessage"))
            if commands:
                c = q_true(np.array([t + 0.02]))[0]
                pt = T["trajectory_msgs/msg/JointTrajectoryPoint"](
                    positions=c[::-1].copy(), velocities=np.zeros(0), accelerations=np.zeros(0),
                    effort=np.zeros(0), time_from_start=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=20_000_000))
                m = T["trajectory_msgs/msg/JointTrajectory"](header=head, joint_names=["joint2", "joint1"], points=[pt])
                w.write(traj, ns, ts.serialize_cdr(m, "trajectory_msgs/msg/JointTrajectory"))
                lay = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
                m = T["std_msgs/msg/Float64MultiArray"](layout=lay, data=c.copy())
                w.write(arr, ns, ts.serialize_cdr(m, "std_msgs/msg/Float64MultiArray"))
            if pose_frame is not None:
                x = hand_true(np.array([t]))[0]
                pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x[0], y=x[1], z=x[2]),
                                                   orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0,
                                                                                                 w=1.0))
                h = T["std_msgs/msg/Header"](stamp=stamp, frame_id=pose_frame)
                w.write(ps, ns, ts.serialize_cdr(T["geometry_msgs/msg/PoseStamped"](header=h, pose=pose),
                                                 "geometry_msgs/msg/PoseStamped"))
    return folder
