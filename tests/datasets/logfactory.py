"""Tiny session logs written with the recorder's log contract, for tests (not a second recorder).

The values are random but deterministic from `seed`; `write_log` returns them so tests can compare what
comes out of the dataset with what went into the MCAP file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from google.protobuf.timestamp_pb2 import Timestamp
from mcap_protobuf.writer import Writer

from sensorimotor.recorder import schemas as log

JOINTS = ("HeadYaw", "HeadPitch", "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll",
          "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll")
MJCF = ("<mujoco model='nao'><worldbody><body name='torso'>"
        + "".join(f"<body name='b{i}'><joint name='{j}' type='hinge'/></body>" for i, j in enumerate(JOINTS))
        + "</body></worldbody></mujoco>").encode()


@dataclass
class LogValues:
    """What `write_log` wrote: (n, 10) joint arrays, (n, m, 3) marker xyz, (n, m) detected."""

    t: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    eff: np.ndarray
    cmd: np.ndarray | None
    xyz: np.ndarray
    xyz_true: np.ndarray
    uv: np.ndarray
    detected: np.ndarray
    markers: tuple[str, ...]
    events: list[tuple[int, str, str, str, int]] = field(default_factory=list)


def make_values(n: int, markers: tuple[str, ...], seed: int, commands: bool = True,
                detect_rate: float = 0.8) -> LogValues:
    rng = np.random.default_rng(seed)
    fps = 25
    t = (np.arange(n) * (10**9 // fps)).astype(np.int64)
    pos = np.cumsum(rng.normal(0, 0.02, (n, 10)), axis=0)
    vel = rng.normal(0, 0.5, (n, 10))
    eff = rng.normal(0, 0.1, (n, 10))
    cmd = pos + rng.normal(0, 0.01, (n, 10)) if commands else None
    m = len(markers)
    xyz_true = 0.2 + np.cumsum(rng.normal(0, 0.005, (n, m, 3)), axis=0)
    detected = rng.random((n, m)) < detect_rate
    xyz = np.where(detected[..., None], xyz_true + rng.normal(0, 0.001, (n, m, 3)), np.nan)
    uv = rng.uniform(0, 320, (n, m, 2))
    return LogValues(t, pos, vel, eff, cmd, xyz, xyz_true, uv, detected, markers)


def _ts(t: int) -> Timestamp:
    return Timestamp(seconds=int(t) // 10**9, nanos=int(t) % 10**9)


def write_log(path: Path, *, n: int = 50, kind: str = "babble", arm: str = "left", behaviour: str = "rw",
              seed: int = 0, markers: tuple[str, ...] = ("hand_left", "hand_right"), effector: str | None = None,
              commands: bool = True, finish: bool = True, flush_every: int = 25, tf: bool = True,
              events: list[tuple[int, str, str, str, int]] | None = None, values: LogValues | None = None,
              extra_metadata: dict[str, str] | None = None, joint_order: tuple[int, ...] | None = None,
              raw_markers: dict[int, bytes] | None = None) -> LogValues:
    """Write a session log of `n` frames at 25 fps; `finish=False` leaves it like a killed recorder's.

    `events` are (frame, "start"|"end", action, target, episode); `joint_order` permutes the joints inside
    the joint messages (indices into JOINTS); `raw_markers` replaces the `/vision/markers` payload of the
    given frames (not frame 0, which registers the channel) by raw bytes, for crafted messages.
    """
    order = joint_order or tuple(range(len(JOINTS)))
    v = values or make_values(n, markers, seed, commands)
    v.events = list(events or [])
    effector = effector or (f"hand_{arm}" if arm else markers[0])
    ev_by_frame: dict[int, list] = {}
    for e in v.events:
        ev_by_frame.setdefault(e[0], []).append(e)
    f = open(path, "wb")
    w = Writer(f, chunk_size=1 << 20)
    meta = {"kind": kind, "behaviour": behaviour, "params": json.dumps({"step_deg": 10}), "arm": arm,
            "robot": "nao", "effector": effector, "tool": "false", "seed": str(seed), "fps": "25",
            "timestep": "0.002", "duration_requested": str(n / 25), "package_version": "0.1.0",
            "mjcf_sha256": "ab" * 32, "wall_clock_start": "2026-01-01T00:00:00Z",
            "markers": json.dumps(list(markers)), "joints": json.dumps(list(JOINTS)),
            "robots": json.dumps({"nao": list(JOINTS)}), "vision": json.dumps({"mode": "geometric"}), "format": log.LOG_FORMAT}
    meta.update(extra_metadata or {})
    w.add_metadata(log.METADATA_SESSION, meta)
    w.add_attachment(create_time=0, log_time=0, name=log.ATTACHMENT_MJCF, media_type=log.MJCF_MEDIA_TYPE,
                             data=MJCF)
    for i in range(n):
        t = int(v.t[i])
        for e in ev_by_frame.get(i, []):
            w.write_message(log.TOPIC_EVENTS, log.SegmentEvent(timestamp=_ts(t), frame=i, event=e[1], action=e[2],
                                                               target=e[3], episode=e[4]), log_time=t, publish_time=t)
        js = JointStates(timestamp=_ts(t))
        for k in order:
            js.joints.add(name=JOINTS[k], position=v.pos[i, k], velocity=v.vel[i, k], effort=v.eff[i, k])
        w.write_message(log.TOPIC_JOINT_STATES, js, log_time=t, publish_time=t)
        jc = JointStates(timestamp=_ts(t))
        if v.cmd is not None:
            for k in order:
                jc.joints.add(name=JOINTS[k], position=v.cmd[i, k])
        w.write_message(log.TOPIC_JOINT_COMMAND, jc, log_time=t, publish_time=t)
        mo = log.MarkerObservations(timestamp=_ts(t), frame_id="torso", frame=i)
        for k, mid in enumerate(v.markers):
            x, y, z = v.xyz[i, k]
            xt, yt, zt = v.xyz_true[i, k]
            mo.markers.add(id=mid, detected=bool(v.detected[i, k]), in_image=bool(v.detected[i, k]),
                           u=v.uv[i, k, 0], v=v.uv[i, k, 1], x=x, y=y, z=z, x_true=xt, y_true=yt, z_true=zt)
        if raw_markers and i in raw_markers:
            w._writer.add_message(w._channels[log.TOPIC_MARKERS], log_time=t, data=raw_markers[i], publish_time=t)
        else:
            w.write_message(log.TOPIC_MARKERS, mo, log_time=t, publish_time=t)
        if tf:
            ft = FrameTransforms()
            tr = ft.transforms.add(parent_frame_id="world", child_frame_id="torso")
            tr.timestamp.CopyFrom(_ts(t))
            tr.rotation.w = 1.0
            w.write_message(log.TOPIC_TF, ft, log_time=t, publish_time=t)
        if flush_every and (i + 1) % flush_every == 0:
            w._writer.flush()
    if finish:
        w.add_metadata(log.METADATA_SESSION_END, {"interrupted": "false", "frames": str(n),
                                                   "duration_recorded": str(n / 25), "detections": "0"})
        w.finish()
    # else: like a kill -9: the open chunk dies with the process; the file ends after the last flush.
    f.close()
    return v
