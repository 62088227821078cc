"""What a replay reads: one `SessionData` per session, from an MCAP log or from a dataset session.

Both readers give the same arrays, so the scene code does not care where a session came from:

- MCAP (DESIGN §4): body poses straight from `/tf`, joints from `/robot/joint_states` and
  `/robot/joint_command`, markers from `/vision/markers`, segment events, `/log`, optional `/camera/image`,
  the MJCF attachment and the `session` metadata.
- dataset (DESIGN §5): frames and markers tables; body poses by forward kinematics (`mj_kinematics`) of the
  stored joint positions with the MJCF from ``models/<mjcf_sha256>.xml``; segments from ``segments.parquet``.

No Rerun here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.errors import InputFileError, UsageError
from sensorimotor.loads import parse_json
from sensorimotor.recorder.log import schemas as S

@dataclass
class SessionData:
    """One session's recorded data as arrays (n frames, J joints, M markers, B bodies without `world`).

    Attributes:
        session: session id (``<kind>-<12 hex of the source sha256>``, as in datasets).
        meta: the `session` metadata (str -> str; kind, arm, effector, fps, vision JSON, ...).
        fps: frames per second.
        frame: (n,) int64 frame indices; t_ns: (n,) int64 simulated time (ns from the start).
        joints: (J,) names; q, cmd: (n, J) measured and commanded positions (rad), NaN where absent.
        markers: (M,) ids; detected, in_image: (n, M) bool; uv: (n, M, 2) px; xyz, xyz_true: (n, M, 3) m,
            torso frame, NaN where not detected.
        bodies: (B,) (parent, child) frame ids; body_trans (n, B, 3) m, body_quat (n, B, 4) xyzw, child in
            parent; None when absent.
        mjcf: the MJCF text.
        segments: (start_frame, end_frame excl., action, target, episode) per labelled segment.
        log: (t_ns, level name, text) per `/log` line.
        images: (t_ns (k,), payloads, media type) of `/camera/image`, or None.
        saliency: an attention session's `/attention/saliency` (`replay.egosphere.Saliency`; from a dataset:
            its `attention` table and dataset.json's node directions), or None.
    """

    session: str
    meta: dict[str, str]
    fps: float
    frame: np.ndarray
    t_ns: np.ndarray
    joints: tuple[str, ...]
    q: np.ndarray
    cmd: np.ndarray
    markers: tuple[str, ...]
    detected: np.ndarray
    in_image: np.ndarray
    uv: np.ndarray
    xyz: np.ndarray
    xyz_true: np.ndarray
    bodies: tuple[tuple[str, str], ...]
    body_trans: np.ndarray | None
    body_quat: np.ndarray | None
    mjcf: str
    segments: list[tuple[int, int, str, str, int]] = field(default_factory=list)
    log: list[tuple[int, str, str]] = field(default_factory=list)
    images: tuple[np.ndarray, list[bytes], str] | None = None
    saliency: Any = None

    @property
    def n(self) -> int:
        return int(len(self.frame))

    @property
    def effector(self) -> str | None:
        return self.meta.get("effector") or None

    @property
    def intrinsics(self) -> dict[str, float] | None:
        """fx, fy, cx, cy (px), width, height (px) of the camera, from the `vision` metadata."""
        try:
            v = parse_json(self.meta.get("vision") or "{}")
        except ValueError:
            return None
        need = ("fx", "fy", "cx", "cy")
        if not all(k in v for k in need):
            return None
        return {k: float(v[k]) for k in need} | {"width": float(v.get("width", 320)),
                                                  "height": float(v.get("height", 240))}


def check_mcap(path: Path) -> None:
    """Raise InputFileError (one line) for a missing, empty, unreadable or non-MCAP file."""
    if not path.exists():
        raise InputFileError(f"{path}: no such file or dataset folder")
    if not path.is_file():
        raise InputFileError(f"{path}: not a file")
    try:
        with open(path, "rb") as f:
            head = f.read(len(S.MCAP_MAGIC))
    except OSError as exc:
        raise InputFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if not head:
        raise InputFileError(f"{path}: empty file (0 bytes)")
    if head != S.MCAP_MAGIC:
        raise InputFileError(f"{path}: neither an MCAP file (bad magic bytes) nor a dataset folder")


_LEVELS = {0: "TRACE", 1: "DEBUG", 2: "INFO", 3: "WARN", 4: "ERROR", 5: "CRITICAL"}


def load_mcap(path: Path | str) -> SessionData:
    """Read a session log into arrays (through the project's one reader of session files).

    Raises:
        InputFileError: not an MCAP, truncated, damaged, foreign (missing our topics), or without the MJCF.
    """
    from sensorimotor.datasets.format import session_id  # the datasets' rule: a replayed MCAP and its dataset
    from sensorimotor.paths import file_sha256           # session share an id
    from sensorimotor.recorder.log.log_reader import SegmentTracker, open_session
    from sensorimotor.replay.egosphere import TOPIC as TOPIC_SALIENCY
    from sensorimotor.replay.egosphere import load_saliency

    path = Path(path)
    check_mcap(path)
    tf: list[Any] = []
    js: list[Any] = []
    cmd: list[Any] = []
    mk: list[Any] = []
    logs: list[tuple[int, str, str]] = []
    img_t: list[int] = []
    img_data: list[bytes] = []
    img_fmt = "jpeg"
    saliency: list[tuple[int, bytes]] = []
    tracker = SegmentTracker()
    wanted = (S.TOPIC_TF, S.TOPIC_JOINT_STATES, S.TOPIC_JOINT_COMMAND, S.TOPIC_MARKERS, S.TOPIC_EVENTS,
              S.TOPIC_LOG, S.TOPIC_CAMERA_IMAGE, TOPIC_SALIENCY)
    reader = open_session(path, decode=wanted, hint="; `sensorimotor convert --recover` salvages the readable part "
                          "into a dataset, which replay reads")
    by_topic = {S.TOPIC_TF: tf, S.TOPIC_JOINT_STATES: js, S.TOPIC_JOINT_COMMAND: cmd, S.TOPIC_MARKERS: mk}
    for m in reader.messages():
        t = m.topic
        if t in by_topic:
            by_topic[t].append(m.msg)
        elif t == S.TOPIC_EVENTS:
            tracker.event(m.msg)
        elif t == S.TOPIC_LOG:
            logs.append((m.log_time, _LEVELS.get(int(m.msg.level), "INFO"), m.msg.message))
        elif t == S.TOPIC_CAMERA_IMAGE:
            img_t.append(m.log_time)
            img_data.append(bytes(m.msg.data))
            img_fmt = m.msg.format or img_fmt
        elif t == TOPIC_SALIENCY:
            saliency.append((m.log_time, m.msg))
    if reader.session is None:
        raise InputFileError(f"{path}: not a sensorimotor session log (no {S.METADATA_SESSION!r} metadata)")
    meta = reader.session.encode()
    raw = reader.attachments.get(S.ATTACHMENT_MJCF)
    if raw is None:
        raise InputFileError(f"{path}: the log has no {S.ATTACHMENT_MJCF} attachment (the robot's MJCF)")
    try:
        mjcf = raw.decode()
    except UnicodeDecodeError:
        raise InputFileError(f"{path}: the {S.ATTACHMENT_MJCF} attachment is not UTF-8 text") from None
    n = min(len(tf), len(js), len(mk))
    if n == 0:
        raise InputFileError(f"{path}: the log holds no frames")
    fps = reader.session.fps
    frame = np.array([int(m.frame) for m in mk[:n]], dtype=np.int64)
    t_ns = np.array([m.timestamp.seconds * 10**9 + m.timestamp.nanos for m in mk[:n]], dtype=np.int64)
    joints = tuple(j.name for j in js[0].joints)
    q = np.array([[j.position for j in m.joints] for m in js[:n]], dtype=np.float64)
    c = np.full_like(q, np.nan)
    for i, m in enumerate(cmd[:n]):
        if len(m.joints) == len(joints):
            c[i] = [j.position for j in m.joints]
    markers = tuple(o.id for o in mk[0].markers)
    rows = np.array([[(o.detected, o.in_image, o.u, o.v, o.x, o.y, o.z, o.x_true, o.y_true, o.z_true)
                      for o in m.markers] for m in mk[:n]], dtype=np.float64).reshape(n, len(markers), 10)
    bodies = tuple((tr.parent_frame_id, tr.child_frame_id) for tr in tf[0].transforms)
    tq = np.array([[(tr.translation.x, tr.translation.y, tr.translation.z, tr.rotation.x, tr.rotation.y,
                     tr.rotation.z, tr.rotation.w) for tr in m.transforms] for m in tf[:n]],
                  dtype=np.float64).reshape(n, len(bodies), 7)
    segments = [(sg.start, sg.end, sg.action or "", sg.target or "", sg.episode or 0)
                for sg in tracker.finish(int(frame[-1]) + 1)]
    images = (np.array(img_t, dtype=np.int64), img_data, f"image/{img_fmt}") if img_data else None
    sid = session_id(reader.session.kind, file_sha256(path))
    return SessionData(sid, meta, fps, frame, t_ns, joints, q, c, markers, rows[..., 0] > 0.5, rows[..., 1] > 0.5,
                       rows[..., 2:4], rows[..., 4:7], rows[..., 7:10], bodies, tq[..., :3], tq[..., 3:], mjcf,
                       sorted(segments), logs, images, load_saliency(path, meta, saliency))


def _ragged(column: Any, width: int) -> np.ndarray:
    """(n, width) float64 of a list column, NaN rows where the value is null or of another length."""
    out = np.full((len(column), width), np.nan)
    for i, v in enumerate(column.to_pylist()):
        if v is not None and len(v) == width:
            out[i] = v
    return out


def load_dataset_session(dataset: Any, session: str) -> SessionData:
    """Read one dataset session into arrays, with body poses by forward kinematics.

    Args:
        dataset: an open `sensorimotor.datasets.Dataset`.
        session: its session id.

    Raises:
        UsageError: unknown session (the message lists the available ids).
        InputFileError: the session's MJCF is missing from ``models/``.
    """
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.replay.geometry import forward_kinematics, load_model

    ids = dataset.session_ids
    if session not in ids:
        raise UsageError(f"unknown session {session!r} in dataset {str(dataset.root)!r}: available sessions "
                         f"are {', '.join(ids) or 'none'}")
    row = dataset.session_row(session)
    sha = row.get("mjcf_sha256")
    # Checked: a 64-hex name resolved inside the dataset (a `models` link leading elsewhere is refused).
    mjcf_path = dataset.model_file(session) if sha else Path(dataset.root) / "models" / "?.xml"
    if not sha or not mjcf_path.is_file():
        raise InputFileError(f"{mjcf_path}: the MJCF of session {session} is missing from the dataset")
    mjcf = mjcf_path.read_text()
    from sensorimotor.datasets import format as fmt

    # The session's robots and their columns, as the dataset names them (dataset.json; `robots` of the row).
    named = dataset.info.robots
    robots = [r for r in named if r in (row.get("robots") or [])] or [r for r in named][:1]
    position = {r: fmt.robot_columns(named, r)["joint_position"] for r in robots}
    command = {r: fmt.robot_columns(named, r)["joint_command"] for r in robots}
    f = dataset.frames(session, ["t", "frame", *position.values(), *command.values(), "mocap_pos",
                                 "mocap_quat"]).sort_by("frame")
    frame = f.column("frame").to_numpy().astype(np.int64)
    t_ns = f.column("t").to_numpy().astype(np.int64)
    joints = tuple(j for r in robots for j in named[r]["joints"])
    q = np.hstack([fsl_to_numpy(f.column(position[r]), len(named[r]["joints"])) for r in robots])
    c = np.hstack([fsl_to_numpy(f.column(command[r]), len(named[r]["joints"])) for r in robots])
    markers = tuple(row.get("markers") or ())
    n, m = len(frame), len(markers)
    det = np.zeros((n, m), bool)
    inimg = np.zeros((n, m), bool)
    uv = np.full((n, m, 2), np.nan)
    xyz = np.full((n, m, 3), np.nan)
    xyz_true = np.full((n, m, 3), np.nan)
    mt = dataset.markers(session)
    if len(mt):
        pos = np.searchsorted(frame, mt.column("frame").to_numpy())
        ok = (pos < n) & (frame[np.minimum(pos, n - 1)] == mt.column("frame").to_numpy())
        ids_col = mt.column("marker").to_numpy(zero_copy_only=False)
        col = np.array([markers.index(i) if i in markers else -1 for i in ids_col])
        ok &= col >= 0
        r, k = pos[ok], col[ok]
        det[r, k] = mt.column("detected").to_numpy(zero_copy_only=False)[ok]
        inimg[r, k] = mt.column("in_image").to_numpy(zero_copy_only=False)[ok]
        uv[r, k, 0] = mt.column("u").to_numpy(zero_copy_only=False)[ok]
        uv[r, k, 1] = mt.column("v").to_numpy(zero_copy_only=False)[ok]
        xyz[r, k] = fsl_to_numpy(mt.column("xyz"), 3)[ok]
        xyz_true[r, k] = fsl_to_numpy(mt.column("xyz_true"), 3)[ok]
    model = load_model(mjcf)
    import mujoco

    # the joint columns are in each robot's joint order; the qpos address of each joint is looked up by name.
    addr = np.array([model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in joints])
    mocap_pos = mocap_quat = None
    if model.nmocap:
        mocap_pos = _ragged(f.column("mocap_pos"), model.nmocap * 3).reshape(len(frame), model.nmocap, 3)
        mocap_quat = _ragged(f.column("mocap_quat"), model.nmocap * 4).reshape(len(frame), model.nmocap, 4)
    trans, quat = forward_kinematics(model, addr, q, mocap_pos, mocap_quat)
    from sensorimotor.replay.geometry import robot_geometry

    geo = robot_geometry(model)
    bodies = tuple((geo.names[geo.parents[b]], geo.names[b]) for b in range(1, len(geo.names)))
    seg = dataset.segments
    segments = []
    for s in seg.to_pylist():
        if s["session"] == session and (s.get("action") or s.get("target")):
            segments.append((int(s["start_frame"]), int(s["end_frame"]), s.get("action") or "",
                             s.get("target") or "", int(s.get("episode") or 0)))
    meta = {k: ("" if v is None else str(v).lower() if isinstance(v, bool) else str(v))
            for k, v in row.items() if not isinstance(v, list)}
    cam = dataset.camera(session).sort_by("t")
    images = None
    if cam.num_rows:
        images = (cam.column("t").to_numpy().astype(np.int64), cam.column("data").to_pylist(),
                  f"image/{cam.column('format')[0].as_py()}")
    from sensorimotor.replay.egosphere import saliency_from_dataset

    return SessionData(session, meta, float(row.get("fps") or 25.0), frame, t_ns, joints, q, c, markers, det,
                       inimg, uv, xyz, xyz_true, bodies, trans, quat, mjcf, sorted(segments), [], images,
                       saliency_from_dataset(dataset, session, meta))
