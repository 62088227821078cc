"""`pointing` (thesis 3.3, Figs. 3.10–3.12): pointing gestures emerge from reaching with a babbled body map.

The left arm babbles (RW) for 30 simulated minutes with the head tracking the hand; the knowledge base pairs
each detected hand position (torso frame, the 3D map) or its pixel (the image-only 2D map) with the arm's four
joints. Objects are then shown out of reach, up to 1 m from the head; the 5-NN inverse of the 3D map gives the
arm configuration whose hand comes closest, on the hull of the reachable space — a pointing gesture. Executed in
the simulator, the angle between shoulder→hand and shoulder→target measures it (target: median ≤ 10°). The 2D
map cannot point: one image point stands for many arm (and neck) configurations (Fig. 3.10), shown by their
spread and by the angles its 5-NN commands give.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import pointing_figures as PF
from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Outcome, Run
from sensorimotor.training.backends import KnnParams

NAME = "pointing"
TITLE = "Pointing emerging from reaching with a babbled body map"
THESIS = "3.3, Figs. 3.10–3.12"
TARGET = "median angle between shoulder→hand and shoulder→target ≤ 10° for out-of-reach targets, and below the " \
         "nearest knowledge-base direction's; the 2D map's ambiguity shown"

#: The thesis' knowledge bases (Hafner and Schillaci, 2011): 30 min in Webots, 20 min on the real Nao.
THESIS_POINTS = {"webots_30min": 14068, "real_20min": 7531}


@dataclass(frozen=True)
class Config:
    """Every parameter of the experiment."""

    arm: str = "left"
    strategy: str = "rw"
    babbling_s: float = 1800.0
    session_s: float = 600.0
    first_seed: int = 3000
    #: The body map's k-NN, on the inputs' own units (plain Euclidean), as the thesis' knowledge base; the validate
    #: stage replaces its k (n_neighbors) by the best of `k_candidates`.
    knn: KnnParams = KnnParams(5, scale_inputs=False)
    n_targets: int = 200
    target_seed: int = 3999
    head_distance_m: tuple[float, float] = (0.30, 1.00)
    azimuth_deg: tuple[float, float] = (-20.0, 80.0)
    elevation_deg: tuple[float, float] = (-45.0, 20.0)
    min_shoulder_distance_m: float = 0.30
    min_x_m: float = 0.05
    target_angle_deg: float = 10.0
    ambiguity_px: float = 10.0
    ambiguity_mm: float = 20.0
    settle_s: float = 1.0
    #: The validate stage's targets are drawn with this seed (as many as `n_validate`), never a test target's.
    validate_seed: int = 3998
    n_validate: int = 100
    k_candidates: tuple[int, ...] = (1, 3, 5, 10)

    def sessions(self) -> int:
        return max(1, round(self.babbling_s / self.session_s))

    def seed_sets(self) -> dict[str, frozenset[int]]:
        """Seeds by role: the babbling sessions (train), the validation and the test targets' draws."""
        return {"train": frozenset(self.first_seed + i for i in range(self.sessions())),
                "validate": frozenset({self.validate_seed}), "test": frozenset({self.target_seed})}


def config(quick: bool = False, seed: int = 0) -> Config:
    base = 10_000 * seed
    if quick:
        return Config(babbling_s=240.0, session_s=120.0, n_targets=60, first_seed=base + 3000,
                      target_seed=base + 3999, validate_seed=base + 3998, n_validate=40)
    return Config(first_seed=base + 3000, target_seed=base + 3999, validate_seed=base + 3998)


def robot_points(arm: str) -> dict[str, np.ndarray]:
    """Fixed points of the robot (torso frame, m): the shoulder of `arm` and the neck (HeadYaw axis)."""
    import mujoco

    from sensorimotor.recorder.world.nao import build_mjcf
    from sensorimotor.recorder.world.world import World

    w = World(build_mjcf())
    mujoco.mj_forward(w.model, w.data)
    body = {"left": "LShoulder", "right": "RShoulder"}[arm]
    return {"shoulder": w.data.body(body).xpos.copy(), "neck": w.data.body("HeadYawLink").xpos.copy()}


def sample_targets(cfg: Config, neck: np.ndarray, shoulder: np.ndarray) -> np.ndarray:
    """(n, 3) targets (m): uniform in head-centred distance, azimuth (+ = left) and elevation, kept when out of
    reach (farther than `min_shoulder_distance_m` from the shoulder) and in front (x >= `min_x_m`)."""
    rng = np.random.default_rng(cfg.target_seed)
    out: list[np.ndarray] = []
    while len(out) < cfg.n_targets:
        d = rng.uniform(*cfg.head_distance_m)
        az, el = np.radians(rng.uniform(*cfg.azimuth_deg)), np.radians(rng.uniform(*cfg.elevation_deg))
        t = neck + d * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        if np.linalg.norm(t - shoulder) >= cfg.min_shoulder_distance_m and t[0] >= cfg.min_x_m:
            out.append(t)
    return np.array(out)


def angles_deg(shoulder: np.ndarray, hand: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(n,) angle (deg) between shoulder→hand and shoulder→target."""
    a, b = hand - shoulder, target - shoulder
    cos = np.einsum("ni,ni->n", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def fixated_pixels(targets: np.ndarray, iterations: int = 12) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each target appears once the head has turned to look at it (as the gaze does, within the head's
    limits): pixels (n, 2), in-image flags (n,), head angles (n, 2) rad."""
    import math

    from sensorimotor.recorder.world.nao import HEAD_JOINTS, NAO_JOINTS, REST_POSE, arm_joints, build_mjcf
    from sensorimotor.recorder.world.world import World
    from sensorimotor.recorder.world.nao import HEAD_START
    from sensorimotor.recorder.perception.vision import Camera

    w = World(build_mjcf())
    head_idx = [w.index(j) for j in HEAD_JOINTS]
    q0 = np.zeros(len(NAO_JOINTS))
    for arm in ("left", "right"):
        q0[[w.index(j) for j in arm_joints(arm)]] = REST_POSE[arm]
    cam = Camera(w)
    k = cam.intrinsics
    uv_out, inside, heads = np.zeros((len(targets), 2)), np.zeros(len(targets), bool), np.zeros((len(targets), 2))
    for i, t in enumerate(targets):
        head = np.array(HEAD_START, dtype=np.float64)
        for _ in range(iterations):
            q = q0.copy()
            q[head_idx] = head
            w.set_pose(q)
            uv, depth = cam.project(t[None])
            if not depth[0] > 0:
                break
            head = np.clip(head + [-math.atan((uv[0, 0] - k.cx) / k.fx), math.atan((uv[0, 1] - k.cy) / k.fy)],
                           w.lower[head_idx], w.upper[head_idx])
        q = q0.copy()
        q[head_idx] = head
        w.set_pose(q)
        uv, depth = cam.project(t[None])
        uv_out[i], inside[i], heads[i] = uv[0], bool(cam.inside(uv, depth)[0]), head
    return uv_out, inside, heads


def knowledge_base(ds: Any, cfg: Config, files: list[str]) -> dict[str, np.ndarray]:
    """Every detected sample: hand xyz estimate (n, 3) m, pixel (n, 2), arm joints (n, 4) rad, head (n, 2) rad."""
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.recorder.log.schemas import NAO_JOINTS
    from sensorimotor.experiments.sessions import ordered_transitions, session_ids

    tr = ordered_transitions(ds, "hand_xyz", "arm_joints", 0, where=f"arm = '{cfg.arm}' AND tool = false",
                             files=files)
    ids = session_ids(ds)
    uv = np.full((len(tr), 2), np.nan)
    head = np.full((len(tr), 2), np.nan)
    head_idx = [NAO_JOINTS.index("HeadYaw"), NAO_JOINTS.index("HeadPitch")]
    for f in files:
        sid = ids[f]
        rows = np.flatnonzero(tr.session == sid)
        m = ds.markers(sid, ds.session_row(sid)["effector"])
        frame = m.column("frame").to_numpy()
        u, v = m.column("u").to_numpy(zero_copy_only=False), m.column("v").to_numpy(zero_copy_only=False)
        pos = np.searchsorted(frame, tr.frame[rows])
        uv[rows] = np.column_stack([u[pos], v[pos]])
        fr = ds.frames(sid, ["frame", "joint_position"]).sort_by("frame")
        fidx = np.searchsorted(fr.column("frame").to_numpy(), tr.frame[rows])
        q = fsl_to_numpy(fr.column("joint_position"), len(NAO_JOINTS))
        head[rows] = q[fidx][:, head_idx]
    return {"xyz": tr.state_next, "uv": uv, "joints": tr.motor_prev, "head": head, "tr": tr}


def _spread(joints: np.ndarray) -> dict[str, Any]:
    """Spread of arm configurations (n, 4) rad: per-joint std and RMS distance to their mean, in degrees."""
    if len(joints) < 2:
        return {"n": int(len(joints)), "std_deg": [None] * 4, "rms_deg": None}
    d = np.degrees(joints - joints.mean(axis=0))
    return {"n": int(len(joints)), "std_deg": np.degrees(joints.std(axis=0)).tolist(),
            "rms_deg": float(np.sqrt((d ** 2).sum(axis=1).mean()))}


def nearest_direction(shoulder: np.ndarray, hands: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The baseline: per target (n, 3), the index of the knowledge-base hand position (m, 3) whose direction from
    the shoulder is nearest (largest cosine) the shoulder→target direction. Its recorded joints are the command."""
    a = hands - shoulder
    a = a / np.linalg.norm(a, axis=1, keepdims=True)
    b = targets - shoulder
    b = b / np.linalg.norm(b, axis=1, keepdims=True)
    return np.argmax(b @ a.T, axis=1)


def _execute(item: tuple[str, list[list[float]], float]) -> list[list[float]]:
    from sensorimotor.recorder.world.execute import SimExecutor

    arm, motor, settle = item
    return SimExecutor(arm, settle_s=settle).execute(np.asarray(motor), motor_set="arm_joints").tolist()


def validate(run: Run, cfg: Config, ds_path: Path, files: list[str]) -> dict[str, Any]:
    """The `validate` stage: `n_validate` targets drawn like the test's but with `validate_seed`; the 3D map's
    k is chosen from `k_candidates` by the lowest median executed pointing angle there (ties: the first)."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.training import ModelPair

    def fn(folder: Path) -> dict[str, Any]:
        ds = open_dataset(ds_path)
        kb = knowledge_base(ds, cfg, files)
        pts = robot_points(cfg.arm)
        targets = sample_targets(replace(cfg, target_seed=cfg.validate_seed, n_targets=cfg.n_validate),
                                 pts["neck"], pts["shoulder"])
        motors = []
        for k in cfg.k_candidates:
            pair = ModelPair.fit(kb["tr"], backend="knn", params=replace(cfg.knn, n_neighbors=k))
            motors.append(pair.simulate(np.empty((len(targets), 0, 3)), targets).motor)
        reached = run.map(_execute, [(cfg.arm, m.tolist(), cfg.settle_s) for m in motors],
                          "executing validation commands")
        rows = [{"k": k, "median_angle_deg": float(np.median(angles_deg(pts["shoulder"], np.asarray(r), targets)))}
                for k, r in zip(cfg.k_candidates, reached)]
        best = min(rows, key=lambda r: r["median_angle_deg"])
        return {"seed": cfg.validate_seed, "n_targets": len(targets), "rows": rows, "k": best["k"],
                "rule": "lowest median executed pointing angle on the validation targets"}

    params = {"k_candidates": cfg.k_candidates, "validate_seed": cfg.validate_seed, "n_validate": cfg.n_validate,
              "knn": cfg.knn, "settle_s": cfg.settle_s, "files": files}
    return run.stage("validate", params, fn, deps=["dataset"])


def evaluate(run: Run, cfg: Config, ds_path: Path, files: list[str], folder: Path) -> dict[str, Any]:
    """Targets, 3D and 2D 5-NN commands, their execution, angles, and the 2D ambiguity (the `evaluate` stage)."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.training import InverseModel, ModelPair, save_pair

    ds = open_dataset(ds_path)
    kb = knowledge_base(ds, cfg, files)
    pts = robot_points(cfg.arm)
    shoulder, neck = pts["shoulder"], pts["neck"]
    targets = sample_targets(cfg, neck, shoulder)
    knn = cfg.knn
    pair = ModelPair.fit(kb["tr"], backend="knn", params=knn, name=f"{cfg.arm} body map (3D)")
    pair.info.update(dataset=ds.fingerprint, sessions=sorted(set(kb["tr"].session.tolist())))
    save_pair(pair, folder / "body-map-3d")
    sim = pair.simulate(np.empty((len(targets), 0, 3)), targets)
    # The same 5-NN with the other input metric, for the report: standardised inputs if the main map has plain
    # metres, and the other way round.
    other = ModelPair.fit(kb["tr"], backend="knn", params=replace(knn, scale_inputs=not knn.scale_inputs))
    sim_other = other.simulate(np.empty((len(targets), 0, 3)), targets)
    uv_t, in_image, head_t = fixated_pixels(targets)
    good_uv = np.isfinite(kb["uv"]).all(axis=1)
    inv2d = InverseModel(**asdict(knn)).fit(kb["uv"][good_uv], kb["joints"][good_uv])
    motor2d = np.full((len(targets), 4), np.nan)
    if in_image.any():
        motor2d[in_image] = inv2d.predict(uv_t[in_image])
    base = nearest_direction(shoulder, kb["xyz"], targets)
    reached3d, reached2d, reached_other, reached_base = (np.asarray(r) for r in run.map(_execute, [
        (cfg.arm, sim.motor.tolist(), cfg.settle_s), (cfg.arm, np.nan_to_num(motor2d).tolist(), cfg.settle_s),
        (cfg.arm, sim_other.motor.tolist(), cfg.settle_s), (cfg.arm, kb["joints"][base].tolist(), cfg.settle_s)],
        "executing pointing commands"))
    ang_base = angles_deg(shoulder, reached_base, targets)
    ang3d = angles_deg(shoulder, reached3d, targets)
    ang_other = angles_deg(shoulder, reached_other, targets)
    ang2d = np.where(in_image, angles_deg(shoulder, reached2d, targets), np.nan)
    reach = np.linalg.norm(kb["xyz"] - shoulder, axis=1)
    # One image point: the centre, where a target the head fixates appears. Its samples, and for contrast the
    # samples around one 3D point (the babbled hand position nearest the knowledge base's median).
    centre = np.array([160.0, 120.0])
    near_px = good_uv & (np.linalg.norm(kb["uv"] - centre, axis=1) <= cfg.ambiguity_px)
    med = kb["xyz"][np.argmin(np.linalg.norm(kb["xyz"] - np.median(kb["xyz"], axis=0), axis=1))]
    near_3d = np.linalg.norm(kb["xyz"] - med, axis=1) <= cfg.ambiguity_mm / 1000
    rows = []
    for i, t in enumerate(targets):
        rows.append({"target": t, "head_distance_m": float(np.linalg.norm(t - neck)),
                     "shoulder_distance_m": float(np.linalg.norm(t - shoulder)),
                     "motor_3d": sim.motor[i], "predicted_3d": sim.predicted[i], "reached_3d": reached3d[i],
                     "angle_3d_deg": float(ang3d[i]), "angle_3d_other_metric_deg": float(ang_other[i]),
                     "baseline_sample": int(base[i]), "reached_baseline": reached_base[i],
                     "angle_baseline_deg": float(ang_base[i]),
                     "hand_reach_m": float(np.linalg.norm(reached3d[i] - shoulder)),
                     "pixel": uv_t[i], "in_image": bool(in_image[i]), "head_deg": np.degrees(head_t[i]),
                     "motor_2d": motor2d[i] if in_image[i] else None,
                     "reached_2d": reached2d[i] if in_image[i] else None,
                     "angle_2d_deg": float(ang2d[i]) if in_image[i] else None})
    return {
        "shoulder": shoulder, "neck": neck, "kb_samples": len(kb["xyz"]), "kb_pixels": int(good_uv.sum()),
        "kb_max_reach_m": float(reach.max()), "kb_reach_p99_m": float(np.percentile(reach, 99)),
        "targets": rows,
        "ambiguity": {
            "image_point": centre, "radius_px": cfg.ambiguity_px, "samples": _spread(kb["joints"][near_px]),
            "hand_xyz": kb["xyz"][near_px], "head_deg": np.degrees(kb["head"][near_px]),
            "joints": kb["joints"][near_px],
            "hand_std_mm": (kb["xyz"][near_px].std(axis=0) * 1000).tolist() if near_px.sum() > 1 else None,
            "contrast_point_m": med, "contrast_radius_mm": cfg.ambiguity_mm,
            "contrast": _spread(kb["joints"][near_3d]),
        },
    }


def summarise(ev: dict[str, Any], cfg: Config) -> dict[str, Any]:
    """The report's figures, from the per-target angles (what the tests recompute)."""
    a3 = np.array([r["angle_3d_deg"] for r in ev["targets"]])
    a2 = np.array([r["angle_2d_deg"] for r in ev["targets"] if r["angle_2d_deg"] is not None])
    reach = np.array([r["hand_reach_m"] for r in ev["targets"]])
    return {
        "n_targets": len(a3), "median_angle_3d_deg": float(np.median(a3)), "mean_angle_3d_deg": float(a3.mean()),
        "median_angle_3d_other_metric_deg": float(np.median([r["angle_3d_other_metric_deg"] for r in ev["targets"]])),
        "p90_angle_3d_deg": float(np.percentile(a3, 90)),
        "median_angle_baseline_deg": float(np.median([r["angle_baseline_deg"] for r in ev["targets"]])),
        **_angle_cis(ev["targets"]),
        "model_better_than_baseline": float(np.mean([r["angle_3d_deg"] < r["angle_baseline_deg"]
                                                     for r in ev["targets"]])),
        "within_target_3d": float(np.mean(a3 <= cfg.target_angle_deg)),
        "n_targets_2d": len(a2), "median_angle_2d_deg": float(np.median(a2)) if len(a2) else None,
        "within_target_2d": float(np.mean(a2 <= cfg.target_angle_deg)) if len(a2) else None,
        "median_hand_reach_fraction": float(np.median(reach) / ev["kb_max_reach_m"]),
        "ambiguity_rms_deg_2d": ev["ambiguity"]["samples"]["rms_deg"],
        "ambiguity_n_2d": ev["ambiguity"]["samples"]["n"],
        "ambiguity_rms_deg_3d": ev["ambiguity"]["contrast"]["rms_deg"],
        "ambiguity_n_3d": ev["ambiguity"]["contrast"]["n"],
    }


def _angle_cis(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Per target (the independent unit): the 3D map's median angle and its paired difference to the baseline's,
    each with a seeded bootstrap CI (deg)."""
    from sensorimotor.experiments.stats import bootstrap_ci

    a = np.array([r["angle_3d_deg"] for r in rows])
    d = a - np.array([r["angle_baseline_deg"] for r in rows])
    rng = np.random.default_rng(len(rows))
    m, dm = bootstrap_ci(a, stat=np.median, rng=rng), bootstrap_ci(d, stat=np.median, rng=rng)
    return {"median_angle_3d_ci_deg": [m["low"], m["high"]], "median_diff_baseline_deg": dm["estimate"],
            "median_diff_baseline_ci_deg": [dm["low"], dm["high"]]}


def run(run: Run, cfg: Config) -> Outcome:
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.replays import write_replay
    from sensorimotor.experiments.sessions import SessionSpec, convert_sessions, record_sessions

    n = cfg.sessions()
    specs = [SessionSpec(cfg.arm, cfg.strategy, cfg.session_s, cfg.first_seed + i) for i in range(n)]
    sessions = run.stage("record", {"specs": specs}, lambda folder: record_sessions(run, specs, folder, "babbling"))
    files = [s.file for s in specs]
    run.stage("dataset", {"files": files}, lambda folder: convert_sessions(
        run, [run.folder / "record" / f for f in files], folder / "ds", "converting"), deps=["record"])
    ds_path = run.folder / "dataset" / "ds"
    val = validate(run, cfg, ds_path, files)
    # the test targets only with k frozen: the evaluate stage depends on the validate stage
    cfg = replace(cfg, knn=replace(cfg.knn, n_neighbors=int(val["k"])))
    params = {k: v for k, v in vars(cfg).items() if k not in ("babbling_s", "session_s", "first_seed")}
    params["baseline"] = "nearest knowledge-base direction, executed"
    ev = run.stage("evaluate", params, lambda folder: evaluate(run, cfg, ds_path, files, folder),
                   deps=["dataset", "validate"])
    summary = summarise(ev, cfg)
    kb_xyz = knowledge_base(open_dataset(ds_path), cfg, files)["xyz"]
    figs = PF.figures(run, ev, kb_xyz, cfg)
    rrd = write_replay(run, ds_path, files[:1], [run.folder / "evaluate" / "body-map-3d"], PF.replay_annotations(ev),
                       deps=["dataset", "evaluate"])
    met = summary["median_angle_3d_deg"] <= cfg.target_angle_deg
    verdicts = {"median_angle_3d": met,
                "beats_nearest_direction": summary["median_angle_3d_deg"] < summary["median_angle_baseline_deg"]}
    results = {
        "setup": {"sessions": sessions, "knowledge_base_samples": ev["kb_samples"],
                  "held_out": f"targets drawn with seed {cfg.target_seed} (no training session uses it); ground "
                              "truth: the simulator executing each command"},
        "figures": summary,
        "thesis": {**THESIS_POINTS, "k": 5, "max_target_distance_m": 1.0},
        "robot": {"shoulder": ev["shoulder"], "neck": ev["neck"], "kb_max_reach_m": ev["kb_max_reach_m"]},
        "targets": ev["targets"],
        "ambiguity": ev["ambiguity"],
        "validate": val,
        "files": {"figures": figs, "replay": rrd},
    }
    report = _report(run, cfg, sessions, ev, summary, figs, rrd)
    report += "\n".join(["", "## Validate stage (validation targets only, before the test targets were drawn)", "",
                         f"{val['n_targets']} targets drawn like the test's with seed {val['seed']}. Rule: "
                         f"{val['rule']}.", "",
                         R.table(["k", "median angle on the validation targets (deg)", "chosen"],
                                 [[r["k"], r["median_angle_deg"], R.fmt(r["k"] == val["k"])] for r in val["rows"]]),
                         ""])
    return Outcome(results, report, verdicts)


def _report(run: Run, cfg: Config, sessions: list[dict[str, Any]], ev: dict[str, Any], s: dict[str, Any],
            figs: list[str], rrd: str) -> str:
    size = "quick" if run.quick else "full"
    minutes = sum(r["duration_recorded"] for r in sessions) / 60
    amb = ev["ambiguity"]
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "", f"Thesis {THESIS}. Target: {TARGET}.", "",
             "## Setup", "",
             R.setup(cfg, [
                 f"Babbling: {cfg.strategy.upper()} with the {cfg.arm} arm, {len(sessions)} sessions of "
                 f"{cfg.session_s:g} simulated s (seeds {sessions[0]['seed']}–{sessions[-1]['seed']}); the head "
                 "tracks the hand (thesis 3.1).",
                 f"3D map: detected hand position (torso frame) → the 4 arm joints, {cfg.knn.n_neighbors}-NN mean (k chosen by "
                 "the validate stage; the thesis' 5-NN, Fig. 3.7), "
                 + ("by the plain Euclidean distance in metres, as the thesis' knowledge base searches"
                    if not cfg.knn.scale_inputs else "on standardised inputs")
                 + f". 2D map: the marker's pixel (u, v) only → the 4 arm joints, {cfg.knn.n_neighbors}-NN.",
                 f"Targets: {cfg.n_targets} drawn with seed {cfg.target_seed} (held out: no session uses it), "
                 f"uniform in distance {cfg.head_distance_m[0]:g}–{cfg.head_distance_m[1]:g} m from the neck, "
                 f"azimuth {cfg.azimuth_deg[0]:g}…{cfg.azimuth_deg[1]:g}° (+ = left), elevation "
                 f"{cfg.elevation_deg[0]:g}…{cfg.elevation_deg[1]:g}°, kept when ≥ "
                 f"{cfg.min_shoulder_distance_m:g} m "
                 f"from the shoulder (out of reach: the farthest babbled hand is {ev['kb_max_reach_m'] * 1000:.0f} mm "
                 f"from it) and in front (x ≥ {cfg.min_x_m:g} m).",
                 "Pointing angle: each command executed in the simulator (true hand position), angle between "
                 f"shoulder→hand and shoulder→target, shoulder = the {cfg.arm} ShoulderPitch axis "
                 f"({', '.join(f'{v * 1000:.0f}' for v in ev['shoulder'])} mm).",
                 "2D map queries: each target's pixel once the head has turned to look at it (within the head's "
                 "limits), as the gaze would; a target still outside the image is left out of the 2D figures.",
             ]), "",
             "## Thesis | ours", "",
             R.table(["quantity", "thesis", "ours"], [
                 ["babbling for the knowledge base", "30 min (Webots), 20 min (real Nao)",
                  f"{minutes:.0f} min (MuJoCo)"],
                 ["knowledge-base samples", f"{THESIS_POINTS['webots_30min']:,} (Webots), "
                                            f"{THESIS_POINTS['real_20min']:,} (real)", ev["kb_samples"]],
                 ["inverse", "5-NN", f"{cfg.knn.n_neighbors}-NN"],
                 ["targets", "out of reach, in view, up to 1 m from the head",
                  f"{s['n_targets']} out of reach, {cfg.head_distance_m[0]:g}–{cfg.head_distance_m[1]:g} m"],
                 ["3D map: pointing", "the hand on the hull of the reachable space: pointing (Figs. 3.11, 3.12; "
                                      "no angle reported)",
                  f"median angle {s['median_angle_3d_deg']:.1f}°, hand at {s['median_hand_reach_fraction']:.0%} of "
                  "the largest babbled reach"],
                 ["2D map: pointing", "not possible: many configurations per image point (Fig. 3.10)",
                  f"median angle {R.fmt(s['median_angle_2d_deg'])}° ({s['n_targets_2d']} targets in view); "
                  f"configurations within {cfg.ambiguity_px:g} px of one image point spread "
                  f"{R.fmt(s['ambiguity_rms_deg_2d'])}° RMS"],
             ]), "",
             "## Results", "",
             R.table(["", "3D map", "2D map (image only)"], [
                 ["targets", s["n_targets"], s["n_targets_2d"]],
                 ["median pointing angle (deg)", s["median_angle_3d_deg"], s["median_angle_2d_deg"]],
                 ["mean / 90th percentile (deg)", f"{s['mean_angle_3d_deg']:.1f} / {s['p90_angle_3d_deg']:.1f}",
                  "–"],
                 ["median angle with " + ("standardised inputs (the training default)" if not cfg.knn.scale_inputs
                                          else "plain Euclidean inputs") + " (deg)",
                  s["median_angle_3d_other_metric_deg"], "–"],
                 ["baseline: the knowledge-base sample nearest in direction, executed: median angle (deg)",
                  s["median_angle_baseline_deg"], "–"],
                 [f"targets where the {cfg.knn.n_neighbors}-NN points closer than the baseline",
                  R.pct(s["model_better_than_baseline"]), "–"],
                 ["median angle, 95 % bootstrap CI over targets (deg)",
                  f"[{R.fmt(s['median_angle_3d_ci_deg'][0])}, {R.fmt(s['median_angle_3d_ci_deg'][1])}]", "–"],
                 ["median of (model − baseline) angle per target [95 % CI] (deg)",
                  f"{R.fmt(s['median_diff_baseline_deg'])} [{R.fmt(s['median_diff_baseline_ci_deg'][0])}, "
                  f"{R.fmt(s['median_diff_baseline_ci_deg'][1])}]", "–"],
                 [f"targets within {cfg.target_angle_deg:g}°", R.pct(s["within_target_3d"]),
                  R.pct(s["within_target_2d"])],
                 ["arm-configuration spread for one point (RMS, deg)",
                  f"{R.fmt(s['ambiguity_rms_deg_3d'])} ({s['ambiguity_n_3d']} samples within "
                  f"{cfg.ambiguity_mm:g} mm of one hand position)",
                  f"{R.fmt(s['ambiguity_rms_deg_2d'])} ({s['ambiguity_n_2d']} samples within "
                  f"{cfg.ambiguity_px:g} px of the image centre)"],
             ]), "",
             "Per-joint spread (std, deg) of the configurations at the image centre: "
             + ", ".join(f"{j} {R.fmt(v)}" for j, v in zip(("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll"),
                                                            amb["samples"]["std_deg"])) + ".", "",
             *[f"![{f}]({f})" for f in figs], "",
             f"Replay: `{rrd}` (the first babbling session with the 3D map's overlay; targets, shoulder→target and "
             "shoulder→hand rays coloured by angle, and the hands seen at the image centre).", "",
             "## Verdict", "",
             R.verdict(s["median_angle_3d_deg"] <= cfg.target_angle_deg,
                       f"median pointing angle ≤ {cfg.target_angle_deg:g}°", f"{s['median_angle_3d_deg']:.1f}°",
                       "" if s["median_angle_3d_deg"] <= cfg.target_angle_deg else
                       "The k-NN mean of the hull's configurations does not point along the shoulder→target "
                       "direction closely enough."),
             R.verdict(s["median_angle_3d_deg"] < s["median_angle_baseline_deg"],
                       f"model vs baseline: the {cfg.knn.n_neighbors}-NN's median angle below the nearest-direction baseline's",
                       f"{s['median_angle_3d_deg']:.1f}° vs {s['median_angle_baseline_deg']:.1f}°",
                       "" if s["median_angle_3d_deg"] < s["median_angle_baseline_deg"] else
                       "Looking up the babbled hand position nearest in direction points as well or better: the "
                       "k-NN's reaching (the mean of the nearest hand positions' configurations) adds nothing to "
                       "pointing here."),
             f"- 2D map's ambiguity: shown — the arm configurations seen at one image point spread "
             f"{R.fmt(s['ambiguity_rms_deg_2d'])}° RMS against {R.fmt(s['ambiguity_rms_deg_3d'])}° for one 3D "
             f"hand position; its {cfg.knn.n_neighbors}-NN commands point with a median angle of {R.fmt(s['median_angle_2d_deg'])}°.",
             ]
    return "\n".join(lines) + "\n"
