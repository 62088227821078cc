"""`import-mapping`: a commented starting mapping from the topics and schemas a foreign log holds."""

from __future__ import annotations

import json
from pathlib import Path

from sensorimotor.datasets.ros_read import bag_files
from sensorimotor.errors import InputFileError

JOINT_TYPES = ("sensor_msgs/msg/JointState", "foxglove.JointStates")
COMMAND_TYPES = ("trajectory_msgs/msg/JointTrajectory", "std_msgs/msg/Float64MultiArray")
TF_TYPES = ("tf2_msgs/msg/TFMessage", "foxglove.FrameTransforms")
POSE_TYPES = ("geometry_msgs/msg/PoseStamped",)
STRING_TYPES = ("std_msgs/msg/String",)


def _scan(bags: list[Path]) -> tuple[dict[str, str], dict[str, str]]:
    """topic -> schema of every bag, and child -> parent of every tf frame seen."""
    from sensorimotor.recorder.log.log_reader import SessionReader

    topics: dict[str, str] = {}
    parents: dict[str, str] = {}
    for bag in bags:
        for f in bag_files(bag):
            first = SessionReader(f, recover=True, foreign=True).read_all()
            tf = [t for t, s in first.topics.items() if s in TF_TYPES]
            topics.update(first.topics)
            if not tf:
                continue
            reader = SessionReader(f, decode=tf, recover=True, foreign=True)
            for m in reader.messages():
                for tr in m.msg.transforms:
                    parent = tr.header.frame_id if hasattr(tr, "header") else tr.parent_frame_id
                    parents[tr.child_frame_id.lstrip("/")] = parent.lstrip("/")
    return topics, parents


def _q(text: str) -> str:
    """A TOML basic string of `text` (JSON's escapes are TOML's): a topic name never injects TOML."""
    return json.dumps(text)


def _c(text: str) -> str:
    """`text` fit for a TOML comment: printable, one line, bounded."""
    return "".join(ch if ch.isprintable() else "?" for ch in str(text))[:120]


def _pick(topics: dict[str, str], types: tuple[str, ...], prefer: str) -> list[str]:
    found = [t for t, s in sorted(topics.items()) if s in types]
    return sorted(found, key=lambda t: (prefer not in t, t))


def starting_mapping(bags: list[Path]) -> str:
    """The TOML text of a starting mapping for `bags`, each choice commented.

    Raises:
        InputFileError: no bag has joint states (naming the topics they have).
    """
    topics, parents = _scan(bags)
    names = _c(", ".join(str(b) for b in bags))
    joints = _pick(topics, JOINT_TYPES, "joint_states")
    if not joints:
        listed = _c(", ".join(f"{t} ({s})" for t, s in sorted(topics.items())) or "none")
        raise InputFileError(f"{names}: no joint states ({' or '.join(JOINT_TYPES)}); its topics: {listed}")
    lines = [f"# Starting mapping for {names} (written by `sensorimotor import-mapping`): edit, then",
             "#   sensorimotor convert BAG -o DS --mapping THIS.toml", "",
             "[joint_states]",
             f"topic = {_q(joints[0])}  # {_c(topics[joints[0]])}"
             + (f"; also seen: {_c(', '.join(joints[1:]))}" if joints[1:] else "; the only joint-state topic"),
             "# joints = [\"joint1\", \"joint2\"]  # default: every moving joint of the URDF", ""]
    cmds = _pick(topics, COMMAND_TYPES + JOINT_TYPES, "command")
    cmds = [c for c in cmds if c != joints[0]]
    if cmds:
        lines += ["[joint_commands]", f"topic = {_q(cmds[0])}  # {_c(topics[cmds[0]])}: the targets in force", ""]
    else:
        lines += ["# [joint_commands]  # no command topic found (optional)", ""]
    tfs = _pick(topics, TF_TYPES, "/tf")
    lines += ["[transforms]", "topics = [" + ", ".join(_q(t) for t in tfs) + "]"
              + ("  # every tf topic found" if tfs else "  # no tf topic found: the effector needs one"), ""]
    if parents:
        depth = {}
        for child in parents:
            d, cur = 0, child
            while cur in parents and d < 256:
                cur, d = parents[cur], d + 1
            depth[child] = (d, cur)
        leaf = max(sorted(depth), key=lambda c: depth[c][0])
        lines += ["[effector]", f"frame = {_q(leaf)}  # the end of the longest tf chain ({depth[leaf][0]} links)",
                  f"base = {_q(depth[leaf][1])}  # its root frame", ""]
    else:
        lines += ["# [effector]  # no tf frames found: name the hand frame and its base", "# frame = \"tool0\"",
                  "# base = \"base_link\"", ""]
    if parents:  # the frames off the effector's chain may be objects: offered, commented out
        chain, cur = set(), leaf
        while cur in parents and len(chain) < 256:
            chain.add(cur)
            cur = parents[cur]
        others = sorted(set(parents) - chain - {cur})[:20]
        if others:
            lines += ["# [objects]  # optional: tf frames of objects, each a marker (position in effector.base)",
                      "# frames = [" + ", ".join(_q(_c(o)) for o in others) + "]  # the other tf frames seen", ""]
    strings = [t for t in _pick(topics, STRING_TYPES, "label") if "robot_description" not in t]
    if strings:
        lines += ["# [segments]  # optional: labels \"action\" or \"action:target\" in force until the next message",
                  f"# topic = {_q(_c(strings[0]))}  # string topics seen: {_c(', '.join(strings))}",
                  "# csv = \"labels.csv\"  # or: start,end,action[,target][,episode] (s from the first frame)", ""]
    desc = [t for t in _pick(topics, STRING_TYPES, "robot_description") if "robot_description" in t]
    lines += ["[robot]", "name = \"robot\"  # the dataset's name for it (a-z, 0-9, _)"]
    if desc:
        lines.append(f"description_topic = {_q(desc[0])}  # the URDF, from the bag")
    else:
        lines.append("urdf = \"ROBOT.urdf\"  # no /robot_description in the bag: the URDF file (relative to this file)")
    lines += ["", "[time]", "source = \"header\"  # header stamps (\"log\": the bag's log time)", "",
              "[resample]", "fps = 0  # 0: the joint states' median rate", "gap = 0.05  # s without a sample = a gap",
              ""]
    return "\n".join(lines)
