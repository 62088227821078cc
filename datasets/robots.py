"""A dataset's robots, as its `dataset.json` names them: each robot's joint names and the columns holding its joint
vectors (`robots` {robot: {"joints": [...], "columns": [...]}}). The dataset's columns come from here, never from
a list of robots in the code; the robots of formats 1 and 2 are frozen here (`legacy_robots`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

from sensorimotor.errors import DatasetError

INFO_FILE = "dataset.json"
JOINT_QUANTITIES = ("joint_position", "joint_velocity", "joint_effort", "joint_command")

#: The robots formats 1 and 2 knew, frozen here (their datasets do not name them, or name exactly these): the
#: recorder's robots may change without making those datasets unreadable.
LEGACY_NAO_JOINTS = ("HeadYaw", "HeadPitch", "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll",
                     "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll")
LEGACY_PUMA_JOINTS = ("PumaWaist", "PumaShoulder", "PumaElbow", "PumaWristRoll", "PumaWristPitch", "PumaFlange")
#: The Nao: the robot that learns; its columns are unprefixed (`joint_position`, ...).
NAO = "nao"

#: Robot and joint names a dataset may hold (as the session metadata allows them).
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]{0,63}$")
MAX_ROBOTS = 64
MAX_JOINTS = 256

#: robot -> {"joints": [names], "columns": [one column per JOINT_QUANTITIES]}, as in dataset.json.
Robots = dict[str, dict[str, list[str]]]


def robot_prefix(robot: str) -> str:
    """Column prefix of a robot's joint vectors: none for the Nao (the robot that learns), `<robot>_` otherwise
    (lowercase, characters other than letters, digits and ``_`` as ``_``)."""
    return "" if robot == NAO else re.sub(r"[^a-z0-9_]", "_", robot.lower()) + "_"


def robot_entry(robot: str, joints: Sequence[str]) -> dict[str, list[str]]:
    """dataset.json's entry of one robot: its joint names and the columns holding its joint vectors."""
    return {"joints": list(joints), "columns": [robot_prefix(robot) + q for q in JOINT_QUANTITIES]}


def robot_columns(robots: Robots, robot: str) -> dict[str, str]:
    """quantity (``joint_position`` ...) -> the column holding it for `robot`."""
    return dict(zip(JOINT_QUANTITIES, robots[robot]["columns"]))


def joint_columns(robots: Robots) -> tuple[str, ...]:
    """Every joint-vector column of a dataset's frames, its robots in order."""
    return tuple(c for r in robots.values() for c in r["columns"])


def order_robots(robots: Robots) -> Robots:
    """The canonical robot order: the Nao first, then by name (so merge and convert agree)."""
    return {r: robots[r] for r in sorted(robots, key=lambda r: (r != NAO, r))}


def union_robots(a: Robots, b: Robots, where: str) -> Robots:
    """The robots of both; a robot in both must have the same joints (else DatasetError naming it and both)."""
    out = dict(a)
    prefixes = {robot_prefix(r): r for r in a}
    for robot, entry in b.items():
        if robot in out:
            if out[robot]["joints"] != entry["joints"]:
                raise DatasetError(f"{where}: robot {robot!r} has joints {', '.join(entry['joints'])}, but the "
                                   f"dataset's {robot!r} has {', '.join(out[robot]['joints'])}: one name, one robot")
            continue
        other = prefixes.get(robot_prefix(robot))
        if other is not None:
            raise DatasetError(f"{where}: robots {other!r} and {robot!r} would share the columns "
                               f"{robot_prefix(robot)}*: rename one")
        out[robot] = entry
        prefixes[robot_prefix(robot)] = robot
    if len(out) > MAX_ROBOTS:
        raise DatasetError(f"{where}: {len(out)} robots, more than a dataset holds ({MAX_ROBOTS})")
    return order_robots(out)


def legacy_robots(version: int) -> Robots:
    """The robots of every format-`version` (1 or 2) dataset: those its code knew."""
    robots = {NAO: robot_entry(NAO, LEGACY_NAO_JOINTS)}
    if version >= 2:
        robots["puma"] = robot_entry("puma", LEGACY_PUMA_JOINTS)
    return robots


def parse_robots(value: Any) -> Robots:
    """dataset.json's `robots`, checked entry by entry (each message names the robot and the field)."""
    where = f"{INFO_FILE}: robots"
    if not isinstance(value, dict):
        raise DatasetError(f"{where} must be an object robot -> {{joints, columns}}, got {_short(value)}")
    if len(value) > MAX_ROBOTS:
        raise DatasetError(f"{where}: {len(value)} robots, more than a dataset holds ({MAX_ROBOTS})")
    out: Robots = {}
    for robot, entry in value.items():
        if not _NAME.fullmatch(robot):
            raise DatasetError(f"{where}: robot name {_short(robot)} is not a name (letters, digits, _ . -)")
        if not isinstance(entry, dict) or set(entry) != {"joints", "columns"}:
            raise DatasetError(f"{where}: robot {robot!r} must be an object with exactly joints and columns, got "
                               f"{_short(entry)}")
        joints = entry["joints"]
        if not isinstance(joints, list) or not 1 <= len(joints) <= MAX_JOINTS \
                or not all(isinstance(j, str) and _NAME.fullmatch(j) for j in joints) or len(set(joints)) != len(joints):
            raise DatasetError(f"{where}: robot {robot!r} joints must be 1 to {MAX_JOINTS} distinct names, got "
                               f"{_short(joints)}")
        want = robot_entry(robot, joints)["columns"]
        if entry["columns"] != want:
            raise DatasetError(f"{where}: robot {robot!r} columns must be {want}, got {_short(entry['columns'])}")
        out[robot] = robot_entry(robot, joints)
    if not out:
        raise DatasetError(f"{where} is empty: a dataset names the robots whose joints it holds")
    prefixes = [robot_prefix(r) for r in out]
    if len(set(prefixes)) != len(prefixes):
        raise DatasetError(f"{where}: two robots share one column prefix ({', '.join(out)})")
    return order_robots(out)



def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
