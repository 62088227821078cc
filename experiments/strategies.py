"""`strategies` (thesis App. A and 3.2, Tables A.1–A.2, Fig. A.1): PR, RW and IRW babbling compared.

Each strategy babbles the right arm (the thesis gives its ranges) for 8 simulated minutes, with 4 seeds, the head
tracking the hand. Per session: detections per second, the largest possible and the largest observed jump of the
arm command, the joint distance covered by the four arm and two neck joints (Table A.2, "distance covered") and
their mean absolute actuator torque (our stand-in for the real robot's "electric current": a servo's current
follows its torque). Then a 5-NN forward model (the body map arm joints → hand, thesis 3.2) is trained on each
session's samples and tested, as in thesis Fig. 3.9, on held-out configurations: babbled in separate sessions
(held-out seeds, all three strategies), executed in the simulator, the true hand position compared with the
prediction — against the number of samples and against babbling time. Goal babbling does not exist yet.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Outcome, Run
from sensorimotor.training.backends import KnnParams

NAME = "strategies"
TITLE = "Random babbling strategies: PR, RW, IRW"
THESIS = "App. A (Tables A.1, A.2, Fig. A.1), 3.2"
TARGET = "every Table A.1/A.2 figure for every strategy beside the thesis' (mean and spread over seeds), the " \
         "learning curves in one figure, and plain words where the ranking differs"

STRATEGIES = ("pr", "rw", "irw")
THESIS_DETECTIONS = {"pr": 1.04, "rw": 4.63, "irw": 2.63}
THESIS_MAX_JUMP = {"pr": 665.0, "rw": 40.0, "irw": 40.0}
#: Table A.2, entry (row r, column c) = value(c) / value(r): distance covered (simulation), current (real robot).
THESIS_DISTANCE = {"pr": {"pr": 1.000, "rw": 0.696, "irw": 0.616}, "rw": {"pr": 1.436, "rw": 1.000, "irw": 0.885},
                   "irw": {"pr": 1.622, "rw": 1.130, "irw": 1.000}}
THESIS_CURRENT = {"pr": {"pr": 1.000, "rw": 0.752, "irw": 0.766}, "rw": {"pr": 1.330, "rw": 1.000, "irw": 1.018},
                  "irw": {"pr": 1.306, "rw": 0.982, "irw": 1.000}}
#: The thesis' rankings (best first): detections (Table A.1), distance (Table A.2 simulation), current (real).
THESIS_RANKING = {"detections": ("rw", "irw", "pr"), "distance": ("irw", "rw", "pr"), "current": ("rw", "irw", "pr")}
ENERGY_JOINTS = ("HeadYaw", "HeadPitch", "ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll")


@dataclass(frozen=True)
class Config:
    """Every parameter of the experiment."""

    arm: str = "right"
    strategies: tuple[str, ...] = STRATEGIES
    seeds: int = 4
    duration_s: float = 480.0
    first_seed: int = 4000
    #: The forward model's k-NN, on the inputs' own units (plain Euclidean), as the thesis' knowledge base.
    knn: KnnParams = KnnParams(5, scale_inputs=False)
    n_test: int = 1500
    test_seed: int = 4999
    curve_points: int = 8
    curve_min: int = 10
    time_checkpoints_s: tuple[float, ...] = (30.0, 60.0, 120.0, 240.0, 480.0)
    settle_s: float = 1.0
    trajectory_s: float = 20.0
    limit_margin_deg: float = 5.0
    #: The validate stage: one session per strategy of this length (validation seeds), k chosen from these (at most
    #: 5: the learning curves start at `curve_min` samples and a quick PR session may hold only a few).
    validate_s: float = 120.0
    k_candidates: tuple[int, ...] = (1, 3, 5)

    def seed_of(self, strategy: int, i: int) -> int:
        """Training session seed: first_seed + 100 * strategy index + i."""
        return self.first_seed + 100 * strategy + i

    def test_seed_of(self, strategy: int) -> int:
        """Held-out test session seed: first_seed + 100 * strategy index + 50 (no training session uses it)."""
        return self.first_seed + 100 * strategy + 50

    def validate_seed_of(self, strategy: int) -> int:
        """Validation session seed (the validate stage's): first_seed + 100 * strategy index + 60."""
        return self.first_seed + 100 * strategy + 60

    def seed_sets(self) -> dict[str, frozenset[int]]:
        """Seeds by role: training sessions; validation sessions; test sessions and the test sample's draw."""
        n = range(len(self.strategies))
        return {"train": frozenset(self.seed_of(j, i) for j in n for i in range(self.seeds)),
                "validate": frozenset(self.validate_seed_of(j) for j in n),
                "test": frozenset([*(self.test_seed_of(j) for j in n), self.test_seed])}


def config(quick: bool = False, seed: int = 0) -> Config:
    base = 10_000 * seed
    if quick:
        return Config(seeds=2, duration_s=60.0, n_test=300, curve_points=5, time_checkpoints_s=(15.0, 30.0, 60.0),
                      first_seed=base + 4000, test_seed=base + 4999, validate_s=30.0)
    return Config(first_seed=base + 4000, test_seed=base + 4999)


def session_measures(ds: Any, sid: str, arm: str) -> dict[str, Any]:
    """Detections, jumps, joint distance and torque of one session (degrees, N·m)."""
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.recorder.log.schemas import NAO_JOINTS

    row = ds.session_row(sid)
    params = json.loads(row["params"])["babble"]
    f = ds.frames(sid, ["frame", "joint_position", "joint_effort", "joint_command"]).sort_by("frame")
    side = "L" if arm == "left" else "R"
    names = [j if j.startswith("Head") else side + j for j in ENERGY_JOINTS]
    idx = [NAO_JOINTS.index(n) for n in names]
    arm_idx = idx[2:]
    q = fsl_to_numpy(f.column("joint_position"), len(NAO_JOINTS))
    effort = fsl_to_numpy(f.column("joint_effort"), len(NAO_JOINTS))
    cmd = fsl_to_numpy(f.column("joint_command"), len(NAO_JOINTS))
    jump = np.degrees(np.abs(np.diff(cmd[:, arm_idx], axis=0)).sum(axis=1))
    width = np.degrees(np.asarray(params["upper"]) - np.asarray(params["lower"]))
    possible = float(width.sum()) if params["strategy"] == "pr" else float(np.minimum(
        len(arm_idx) * [params["step_deg"]], width).sum())
    duration = float(row["duration"])
    distance = np.degrees(np.abs(np.diff(q[:, idx], axis=0))).sum(axis=0)
    return {"detections": int(row["detections"]), "duration_s": duration,
            "detections_per_s": int(row["detections"]) / duration,
            "max_jump_possible_deg": possible, "max_jump_observed_deg": float(jump.max()) if len(jump) else 0.0,
            "distance_deg": float(distance.sum()), "distance_per_joint_deg": dict(zip(ENERGY_JOINTS, distance)),
            "torque_mean_nm": float(np.abs(effort[:, idx]).sum(axis=1).mean()),
            "torque_per_joint_nm": dict(zip(ENERGY_JOINTS, np.abs(effort[:, idx]).mean(axis=0)))}


def diagnostics(ds: Any, sid: str, arm: str, margin_deg: float) -> dict[str, float]:
    """Why detections differ: shares of frames with an arm joint within `margin_deg` of its babbling range limit,
    with the effector marker in the image, and detected (of all frames and of those in the image)."""
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.recorder.log.schemas import NAO_JOINTS

    row = ds.session_row(sid)
    p = json.loads(row["params"])["babble"]
    side = "L" if arm == "left" else "R"
    f = ds.frames(sid, ["frame", "joint_position"]).sort_by("frame")
    q = fsl_to_numpy(f.column("joint_position"), len(NAO_JOINTS))[:, [NAO_JOINTS.index(side + j)
                                                                       for j in ENERGY_JOINTS[2:]]]
    m = np.radians(margin_deg)
    near = ((q - np.asarray(p["lower"])) < m) | ((np.asarray(p["upper"]) - q) < m)
    mk = ds.markers(sid, row["effector"]).sort_by("frame")
    det = mk.column("detected").to_numpy(zero_copy_only=False)
    seen = mk.column("in_image").to_numpy(zero_copy_only=False)
    return {"near_limit": float(near.any(axis=1).mean()), "in_image": float(seen.mean()),
            "detected": float(det.mean()), "detected_when_in_image": float(det[seen].mean()) if seen.any() else 0.0}


def _execute(item: tuple[str, list[list[float]], float]) -> list[list[float]]:
    from sensorimotor.recorder.world.execute import SimExecutor

    arm, q, settle = item
    return SimExecutor(arm, settle_s=settle).execute(np.asarray(q), motor_set="arm_joints").tolist()


def held_out_set(run: Run, cfg: Config, ds: Any, ids: dict[str, str], test_files: list[str]) -> dict[str, np.ndarray]:
    """Held-out configurations: an equal seeded share of every test session's babbled (detected) configurations,
    executed in the simulator; the true hand position is the ground truth."""
    rng = np.random.default_rng(cfg.test_seed)
    per = cfg.n_test // len(test_files)
    qs, src = [], []
    for f in test_files:
        tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
        pick = np.sort(rng.choice(len(tr), min(per, len(tr)), replace=False))
        qs.append(tr.motor_prev[pick])
        src += [f] * len(pick)
    q = np.vstack(qs)
    chunks = np.array_split(np.arange(len(q)), max(1, run.engine.jobs))
    parts = run.map(_execute, [(cfg.arm, q[c].tolist(), cfg.settle_s) for c in chunks], "executing test configurations")
    return {"q": q, "hand": np.vstack([np.asarray(p).reshape(-1, 3) for p in parts]), "source": np.array(src)}


def curves(run: Run, cfg: Config, ds: Any, ids: dict[str, str], files: dict[str, list[str]],
           test: dict[str, np.ndarray], folder: Path) -> dict[str, Any]:
    """Forward-model errors against samples and against babbling time, per session; per-sample errors of the
    full-session models."""
    from sensorimotor.training import ForwardModel, ModelPair, save_pair

    data = {}
    for s in cfg.strategies:
        for f in files[s]:
            data[f] = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
    smallest = min(len(tr) for tr in data.values())
    sizes = sorted({int(round(x)) for x in np.geomspace(min(cfg.curve_min, smallest), smallest, cfg.curve_points)})
    advance = run.task("learning curves", len(data))
    out: dict[str, Any] = {"sizes": sizes, "times_s": list(cfg.time_checkpoints_s), "sessions": {}}
    for f, tr in data.items():
        rng = np.random.default_rng([cfg.test_seed, len(out["sessions"])])
        order = rng.permutation(len(tr))

        def error(sel: np.ndarray) -> np.ndarray:
            model = ForwardModel(n_neighbors=cfg.knn.n_neighbors, scale_inputs=cfg.knn.scale_inputs)
            model.fit(tr.motor_prev[sel], tr.state_next[sel])
            return np.linalg.norm(model.predict(test["q"]) - test["hand"], axis=1)

        by_n = [float(error(np.sort(order[:n])).mean() * 1000) for n in sizes]
        by_t = []
        for t in cfg.time_checkpoints_s:
            sel = np.flatnonzero(tr.frame < t * 25)
            by_t.append(float(error(sel).mean() * 1000) if len(sel) >= cfg.knn.n_neighbors else None)
        full = error(np.arange(len(tr)))
        out["sessions"][f] = {"samples": len(tr), "error_by_samples_mm": by_n, "error_by_time_mm": by_t,
                              "test_errors_mm": full * 1000, "error_mean_mm": float(full.mean() * 1000)}
        advance(1, f)
    # One pair per strategy (its first seed) for the replay's overlays.
    for s in cfg.strategies:
        f = files[s][0]
        knn = cfg.knn
        pair = ModelPair.fit(data[f], backend="knn", params=knn, name=f"{s.upper()} body map")
        pair.info.update(dataset=ds.fingerprint, sessions=[ids[f]])
        save_pair(pair, folder / f"body-map-{s}")
    return out


def ranking(values: dict[str, float], lowest_first: bool) -> tuple[str, ...]:
    return tuple(sorted(values, key=lambda s: values[s] if lowest_first else -values[s]))


def ratio_matrix(means: dict[str, float]) -> dict[str, dict[str, float]]:
    """Table A.2's layout: entry (row r, column c) = mean(c) / mean(r)."""
    return {r: {c: means[c] / means[r] for c in means} for r in means}


def summarise(cfg: Config, measures: dict[str, dict[str, Any]], cv: dict[str, Any],
              files: dict[str, list[str]]) -> dict[str, Any]:
    """The report's figures from the per-session values (what the tests recompute)."""
    out: dict[str, Any] = {"per_strategy": {}}
    for s in cfg.strategies:
        m = [measures[f] for f in files[s]]
        c = [cv["sessions"][f] for f in files[s]]

        def stats(values: list[float]) -> dict[str, float]:
            a = np.array(values, dtype=np.float64)
            return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
                    "min": float(a.min()), "max": float(a.max())}

        out["per_strategy"][s] = {
            "detections_per_s": stats([x["detections_per_s"] for x in m]),
            "max_jump_possible_deg": stats([x["max_jump_possible_deg"] for x in m]),
            "max_jump_observed_deg": stats([x["max_jump_observed_deg"] for x in m]),
            "distance_deg": stats([x["distance_deg"] for x in m]),
            "torque_mean_nm": stats([x["torque_mean_nm"] for x in m]),
            "samples": stats([x["samples"] for x in c]),
            "forward_error_mm": stats([x["error_mean_mm"] for x in c]),
            "curve_by_samples_mm": np.mean([x["error_by_samples_mm"] for x in c], axis=0).tolist(),
            "curve_by_samples_std_mm": np.std([x["error_by_samples_mm"] for x in c], axis=0).tolist(),
            "curve_by_time_mm": [None if any(x["error_by_time_mm"][i] is None for x in c) else
                                 float(np.mean([x["error_by_time_mm"][i] for x in c]))
                                 for i in range(len(cv["times_s"]))],
        }
    ps = out["per_strategy"]
    det = {s: ps[s]["detections_per_s"]["mean"] for s in cfg.strategies}
    dist = {s: ps[s]["distance_deg"]["mean"] for s in cfg.strategies}
    torque = {s: ps[s]["torque_mean_nm"]["mean"] for s in cfg.strategies}
    fwd = {s: ps[s]["forward_error_mm"]["mean"] for s in cfg.strategies}
    out["distance_ratios"] = ratio_matrix(dist)
    out["torque_ratios"] = ratio_matrix(torque)
    out["ranking"] = {"detections": ranking(det, False), "distance": ranking(dist, True),
                      "current": ranking(torque, True), "forward_error_8min": ranking(fwd, True)}
    return out


def figures(run: Run, cfg: Config, s: dict[str, Any], cv: dict[str, Any], measures: dict[str, Any],
            files: dict[str, list[str]], traj: dict[str, Any]) -> list[str]:
    plt = R.pyplot()
    colors = {"pr": "tab:red", "rw": "tab:blue", "irw": "tab:green"}
    out = []
    # 1. learning curves, one figure: against samples and against babbling time
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4), layout="constrained")
    for st in cfg.strategies:
        p = s["per_strategy"][st]
        m, sd = np.array(p["curve_by_samples_mm"]), np.array(p["curve_by_samples_std_mm"])
        axes[0].plot(cv["sizes"], m, "o-", color=colors.get(st), label=st.upper())
        axes[0].fill_between(cv["sizes"], m - sd, m + sd, color=colors.get(st), alpha=0.15)
        for f in files[st]:
            axes[1].plot(cv["times_s"], cv["sessions"][f]["error_by_time_mm"], "-", color=colors.get(st), alpha=0.3,
                         lw=0.8)
        axes[1].plot(cv["times_s"], p["curve_by_time_mm"], "o-", color=colors.get(st), label=st.upper(), lw=2)
    axes[1].set_xticks(cv["times_s"])
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    for ax, xl in zip(axes, ("training samples (detections)", "babbling time (simulated s)")):
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xl)
        ax.set_ylabel("forward error on held-out configurations (mm)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    axes[0].set_title("5-NN body map, mean ± std over seeds", fontsize=9)
    axes[1].set_title("the same against time (thin: single seeds)", fontsize=9)
    out.append(R.save(fig, run.folder / "learning_curves.png"))
    # 2. Table A.1 / A.2 beside the thesis
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), layout="constrained")
    x = np.arange(len(cfg.strategies))
    ours = [s["per_strategy"][st]["detections_per_s"] for st in cfg.strategies]
    axes[0].bar(x - 0.2, [THESIS_DETECTIONS[st] for st in cfg.strategies], 0.4, label="thesis", color="0.6")
    axes[0].bar(x + 0.2, [o["mean"] for o in ours], 0.4, yerr=[o["std"] for o in ours], label="ours", color="tab:blue")
    for i, st in enumerate(cfg.strategies):
        axes[0].scatter([i + 0.2] * len(files[st]), [measures[f]["detections_per_s"] for f in files[st]], s=8,
                        color="k", zorder=3)
    axes[0].set_title("detections per second (Table A.1)", fontsize=9)
    for ax, key, thesis, title in ((axes[1], "distance_ratios", THESIS_DISTANCE, "distance covered / PR's"),
                                   (axes[2], "torque_ratios", THESIS_CURRENT,
                                    "torque (ours) · current (thesis) / PR's")):
        ax.bar(x - 0.2, [thesis["pr"][st] for st in cfg.strategies], 0.4, label="thesis", color="0.6")
        ax.bar(x + 0.2, [s[key]["pr"][st] for st in cfg.strategies], 0.4, label="ours", color="tab:orange")
        ax.set_title(f"{title} (Table A.2)", fontsize=9)
    for ax in axes:
        ax.set_xticks(x, [st.upper() for st in cfg.strategies])
        ax.legend(fontsize=8)
    out.append(R.save(fig, run.folder / "tables_a1_a2.png"))
    # 3. typical trajectories (Fig. A.1)
    fig, axes = plt.subplots(len(cfg.strategies), 2, figsize=(11, 2.4 * len(cfg.strategies)), sharex=True,
                             layout="constrained", squeeze=False)
    for i, st in enumerate(cfg.strategies):
        tt = traj[st]
        t = np.asarray(tt["t"])
        for j, name in enumerate(ENERGY_JOINTS[2:]):
            axes[i, 0].plot(t, np.degrees(np.asarray(tt["arm"])[:, j]), lw=1, label=name)
        for j, name in enumerate(ENERGY_JOINTS[:2]):
            axes[i, 1].plot(t, np.degrees(np.asarray(tt["head"])[:, j]), lw=1, label=name)
        det = np.asarray(tt["detected"], bool)
        axes[i, 1].fill_between(t, -120, 120, where=det, color="tab:green", alpha=0.12, step="mid",
                                label="hand detected")
        axes[i, 0].set_ylabel(f"{st.upper()}: arm (deg)")
        axes[i, 1].set_ylabel("neck (deg)")
    axes[0, 0].legend(fontsize=7, ncol=4)
    axes[0, 1].legend(fontsize=7, ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("simulated time (s)")
    fig.suptitle("Typical arm and neck joint trajectories per strategy (cf. thesis Fig. A.1)")
    out.append(R.save(fig, run.folder / "trajectories.png"))
    return out


def trajectories(ds: Any, sid: str, arm: str, seconds: float) -> dict[str, Any]:
    from sensorimotor.datasets.dataset import fsl_to_numpy
    from sensorimotor.recorder.log.schemas import NAO_JOINTS

    side = "L" if arm == "left" else "R"
    f = ds.frames(sid, ["frame", "t", "joint_position"]).sort_by("frame")
    n = min(len(f), int(seconds * 25))
    q = fsl_to_numpy(f.column("joint_position"), len(NAO_JOINTS))[:n]
    m = ds.markers(sid, ds.session_row(sid)["effector"]).sort_by("frame")
    det = m.column("detected").to_numpy(zero_copy_only=False)[:n]
    return {"t": f.column("t").to_numpy()[:n] / 1e9,
            "arm": q[:, [NAO_JOINTS.index(side + j) for j in ENERGY_JOINTS[2:]]],
            "head": q[:, [NAO_JOINTS.index(j) for j in ENERGY_JOINTS[:2]]], "detected": det}


def validate(run: Run, cfg: Config, files: dict[str, list[str]]) -> dict[str, Any]:
    """The `validate` stage: one more session per strategy with a validation seed (`validate_seed_of`); the
    5-NN body map's k is chosen from `k_candidates` by the lowest mean forward error, on every validation
    session's detected samples (their recorded hand positions), of the models fitted on each training session
    (ties: the first). Nothing of the test seeds is read here."""
    from sensorimotor.experiments.sessions import SessionSpec, convert_sessions, record_sessions

    vspecs = [SessionSpec(cfg.arm, st, cfg.validate_s, cfg.validate_seed_of(j)) for j, st in enumerate(cfg.strategies)]

    def fn(folder: Path) -> dict[str, Any]:
        from sensorimotor.datasets import open_dataset
        from sensorimotor.experiments.sessions import session_ids
        from sensorimotor.training import ForwardModel

        record_sessions(run, vspecs, folder / "record", "validation babbling")
        train = [f for st in cfg.strategies for f in files[st]]
        convert_sessions(run, [*(folder / "record" / sp.file for sp in vspecs),
                               *(run.folder / "record" / f for f in train)], folder / "ds", "converting validation")
        ds = open_dataset(folder / "ds")
        ids = session_ids(ds)
        val = [ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[sp.file]}'") for sp in vspecs]
        q = np.vstack([t.motor_prev for t in val])
        hand = np.vstack([t.state_next for t in val])
        rows = []
        for k in cfg.k_candidates:
            errs = []
            for f in train:
                tr = ds.transitions("hand_xyz", "arm_joints", 0, where=f"session = '{ids[f]}'")
                model = ForwardModel(n_neighbors=k, scale_inputs=cfg.knn.scale_inputs).fit(tr.motor_prev,
                                                                                          tr.state_next)
                errs.append(float(np.linalg.norm(model.predict(q) - hand, axis=1).mean() * 1000))
            rows.append({"k": k, "forward_mean_mm": float(np.mean(errs))})
        best = min(rows, key=lambda r: r["forward_mean_mm"])
        return {"seeds": [sp.seed for sp in vspecs], "n_samples": int(len(q)), "rows": rows, "k": best["k"],
                "rule": "lowest mean forward error on the validation sessions' detected samples"}

    params = {"specs": vspecs, "k_candidates": cfg.k_candidates, "knn": cfg.knn, "files": files}
    return run.stage("validate", params, fn, deps=["record"])


def run(run: Run, cfg: Config) -> Outcome:
    from dataclasses import replace

    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.replays import write_replay
    from sensorimotor.experiments.sessions import SessionSpec, convert_sessions, record_sessions, session_ids

    specs = [SessionSpec(cfg.arm, st, cfg.duration_s, cfg.seed_of(j, i))
             for j, st in enumerate(cfg.strategies) for i in range(cfg.seeds)]
    test_specs = [SessionSpec(cfg.arm, st, cfg.duration_s, cfg.test_seed_of(j)) for j, st in enumerate(cfg.strategies)]
    train_sessions = run.stage("record", {"specs": specs},
                               lambda folder: record_sessions(run, specs, folder, "babbling"))
    files = {st: [sp.file for sp in specs if sp.strategy == st] for st in cfg.strategies}
    val = validate(run, cfg, files)
    # the test sessions only once k is frozen: the stage depends on the validate stage
    test_sessions = run.stage("record-test", {"specs": test_specs},
                              lambda folder: record_sessions(run, test_specs, folder, "held-out babbling"),
                              deps=["validate"])
    sessions = train_sessions + test_sessions
    cfg = replace(cfg, knn=replace(cfg.knn, n_neighbors=int(val["k"])))
    all_files = [sp.file for sp in specs + test_specs]
    paths = [run.folder / "record" / sp.file for sp in specs] + [run.folder / "record-test" / sp.file
                                                                  for sp in test_specs]
    run.stage("dataset", {"files": all_files}, lambda folder: convert_sessions(
        run, paths, folder / "ds", "converting"), deps=["record", "record-test"])
    ds_path = run.folder / "dataset" / "ds"
    test_files = [sp.file for sp in test_specs]

    def evaluate(folder: Path) -> dict[str, Any]:
        ds = open_dataset(ds_path)
        ids = session_ids(ds)
        measures = {f: session_measures(ds, ids[f], cfg.arm) for f in all_files}
        test = held_out_set(run, cfg, ds, ids, test_files)
        cv = curves(run, cfg, ds, ids, files, test, folder)
        traj = {st: trajectories(ds, ids[files[st][0]], cfg.arm, cfg.trajectory_s) for st in cfg.strategies}
        return {"measures": measures, "test": test, "curves": cv, "trajectories": traj}

    params = {k: v for k, v in vars(cfg).items() if k not in ("seeds", "duration_s", "first_seed",
                                                              "limit_margin_deg")}
    ev = run.stage("evaluate", params, evaluate, deps=["dataset"])

    def diagnose(folder: Path) -> dict[str, Any]:
        ds = open_dataset(ds_path)
        ids = session_ids(ds)
        return {f: diagnostics(ds, ids[f], cfg.arm, cfg.limit_margin_deg) for f in all_files}

    diag = run.stage("diagnostics", {"margin_deg": cfg.limit_margin_deg}, diagnose, deps=["dataset"])
    measures, cv = ev["measures"], ev["curves"]
    s = summarise(cfg, measures, cv, files)
    for st in cfg.strategies:
        s["per_strategy"][st]["diagnostics"] = {k: float(np.mean([diag[f][k] for f in files[st]]))
                                                for k in diag[files[st][0]]}
    figs = figures(run, cfg, s, cv, measures, files, ev["trajectories"])
    rrd = write_replay(run, ds_path, [files[st][0] for st in cfg.strategies],
                       [run.folder / "evaluate" / f"body-map-{st}" for st in cfg.strategies], (),
                       deps=["dataset", "evaluate"])
    verdicts = {f"{k}_ranking_as_thesis": tuple(s["ranking"][k]) == THESIS_RANKING[k] for k in THESIS_RANKING}
    results = {
        "setup": {"sessions": sessions, "test_sessions": test_files,
                  "held_out": "test configurations come from separate sessions with held-out seeds "
                              f"({', '.join(str(sp.seed) for sp in test_specs)}), executed in the simulator"},
        "figures": s,
        "thesis": {"detections_per_s": THESIS_DETECTIONS, "max_jump_deg": THESIS_MAX_JUMP,
                   "distance_ratios": THESIS_DISTANCE, "current_ratios": THESIS_CURRENT, "ranking": THESIS_RANKING},
        "sessions": {f: {**measures[f], "diagnostics": diag[f], **{k: v for k, v in cv["sessions"].get(f, {}).items()
                                           if k != "test_errors_mm"}} for f in all_files},
        "test_set": {"q": ev["test"]["q"], "hand": ev["test"]["hand"], "source": ev["test"]["source"]},
        "test_errors_mm": {f: cv["sessions"][f]["test_errors_mm"] for f in cv["sessions"]},
        "curves": {"sizes": cv["sizes"], "times_s": cv["times_s"]},
        "validate": val,
        "files": {"figures": figs, "replay": rrd},
    }
    report = _report(run, cfg, s, measures, cv, files, test_specs, figs, rrd, verdicts)
    report += "\n".join(["", "## Validate stage (validation seeds only, before the test sessions were recorded)", "",
                         f"One session per strategy ({cfg.validate_s:g} s, seeds {', '.join(map(str, val['seeds']))}"
                         f"), {val['n_samples']} detected samples. Rule: {val['rule']}.", "",
                         R.table(["k", "forward error, mean over training sessions (mm)", "chosen"],
                                 [[r["k"], r["forward_mean_mm"], R.fmt(r["k"] == val["k"])] for r in val["rows"]]),
                         ""])
    return Outcome(results, report, verdicts)


def _ms(st: dict[str, float], digits: int = 3) -> str:
    return (f"{R.fmt(st['mean'], digits)} ± {R.fmt(st['std'], 2)} "
            f"({R.fmt(st['min'], digits)}–{R.fmt(st['max'], digits)})")


def _why(kind: str, ours: tuple[str, ...], s: dict[str, Any], cfg: Config) -> str:
    """Plain words for a ranking that differs from the thesis' (measured facts only; docs/experiments.md
    discusses causes)."""
    ps = s["per_strategy"]
    key = {"detections": "detections_per_s", "distance": "distance_deg", "current": "torque_mean_nm"}[kind]
    unit = {"detections": "/s", "distance": "°", "current": " N·m"}[kind]
    order = "most first" if kind == "detections" else "least first"
    ranges = {x: (ps[x][key]["min"], ps[x][key]["max"]) for x in cfg.strategies}
    text = ", ".join(f"{x.upper()} {R.fmt(lo)}–{R.fmt(hi)}{unit}" for x, (lo, hi) in ranges.items())
    swapped = [(a, b) for i, a in enumerate(ours) for b in ours[i + 1:]
               if THESIS_RANKING[kind].index(a) > THESIS_RANKING[kind].index(b)]
    overlap = [f"{a.upper()}/{b.upper()}" for a, b in swapped
               if ranges[a][0] <= ranges[b][1] and ranges[b][0] <= ranges[a][1]]
    line = (f"ours ranks {' > '.join(x.upper() for x in ours)} ({order}), the thesis "
            f"{' > '.join(x.upper() for x in THESIS_RANKING[kind])}; per-seed ranges: {text}.")
    if overlap:
        line += (f" The seeds' ranges of {', '.join(overlap)} overlap: with {cfg.seeds} seeds that order is not "
                 "settled.")
    else:
        line += " The seeds' ranges do not overlap: the order differs in our simulation."
    if kind == "detections":
        d = {x: ps[x]["diagnostics"] for x in cfg.strategies}
        line += (" Measured: the hand marker is in the image in "
                 + ", ".join(f"{x.upper()} {R.pct(d[x]['in_image'], 0)}" for x in cfg.strategies)
                 + " of the frames, and detected in "
                 + ", ".join(f"{x.upper()} {R.pct(d[x]['detected_when_in_image'], 0)}" for x in cfg.strategies)
                 + " of those (the rest face away from the camera or are hidden); an arm joint is within "
                 f"{cfg.limit_margin_deg:g}° of its range limit in "
                 + ", ".join(f"{x.upper()} {R.pct(d[x]['near_limit'], 0)}" for x in cfg.strategies)
                 + " of the frames.")
    return line


def _report(run: Run, cfg: Config, s: dict[str, Any], measures: dict[str, Any], cv: dict[str, Any],
            files: dict[str, list[str]], test_specs: list[Any], figs: list[str], rrd: str,
            verdicts: dict[str, bool]) -> str:
    size = "quick" if run.quick else "full"
    ps = s["per_strategy"]
    sts = cfg.strategies
    seeds = ", ".join(f"{st.upper()} {cfg.seed_of(j, 0)}–{cfg.seed_of(j, cfg.seeds - 1)}" for j, st in enumerate(sts))
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "", f"Thesis {THESIS}. Target: {TARGET}.", "",
             "## Setup", "",
             R.setup(cfg, [
                 f"Babbling: the {cfg.arm} arm, {cfg.seeds} sessions per strategy of {cfg.duration_s:g} simulated s "
                 f"(seeds {seeds}); ranges and steps as in App. A, clipped to the joint limits.",
                 f"Held-out test: {cfg.n_test} configurations, an equal seeded share (seed {cfg.test_seed}) of the "
                 f"detected samples of one more session per strategy (seeds "
                 f"{', '.join(str(t.seed) for t in test_specs)}), executed in the simulator: the true hand position "
                 "is the ground truth (thesis Fig. 3.9).",
                 f"Forward model: {cfg.knn.n_neighbors}-NN, arm joints (measured) → hand position (detected "
                 "estimate); learning "
                 f"curve sizes {cv['sizes']} (random seeded subsets) and babbling-time prefixes "
                 f"{list(cv['times_s'])} s.",
                 "Energy: distance = sum over the 4 arm and 2 neck joints of |Δq| per frame (deg); torque = mean over "
                 "frames of the sum of their |actuator torque| (N·m), our stand-in for the real robot's current.",
                 "Goal babbling is not part of this run: it does not exist in the recorder yet.",
             ]), "",
             "## Thesis | ours", "",
             "Table A.1 (ours: mean ± std over seeds, (min–max)):", "",
             R.table(["", *[f"{st.upper()} {who}" for st in sts for who in ("thesis", "ours")]], [
                 ["detections per s", *[c for st in sts for c in (THESIS_DETECTIONS[st],
                                                                   _ms(ps[st]["detections_per_s"]))]],
                 ["max jump (deg), possible", *[c for st in sts for c in (THESIS_MAX_JUMP[st],
                                                                          ps[st]["max_jump_possible_deg"]["mean"])]],
                 ["max jump (deg), observed",
                  *[c for st in sts for c in ("–", _ms(ps[st]["max_jump_observed_deg"]))]],
             ]), "",
             "Table A.2, entry (row, column) = column's value / row's value. Distance covered (thesis: simulation) "
             "and electric current (thesis: real robot; ours: actuator torque):", "",
             R.table(["distance", *[f"{c.upper()} thesis / ours" for c in sts]],
                     [[r.upper(), *[f"{THESIS_DISTANCE[r][c]:.3f} / {s['distance_ratios'][r][c]:.3f}" for c in sts]]
                      for r in sts]), "",
             R.table(["current / torque", *[f"{c.upper()} thesis / ours" for c in sts]],
                     [[r.upper(), *[f"{THESIS_CURRENT[r][c]:.3f} / {s['torque_ratios'][r][c]:.3f}" for c in sts]]
                      for r in sts]), "",
             R.table(["ranking (best first)", "thesis", "ours"], [
                 ["detections (most first)", *[" > ".join(x.upper() for x in v) for v in
                                               (THESIS_RANKING["detections"], s["ranking"]["detections"])]],
                 ["distance (least first)", *[" > ".join(x.upper() for x in v) for v in
                                              (THESIS_RANKING["distance"], s["ranking"]["distance"])]],
                 ["current / torque (least first)", *[" > ".join(x.upper() for x in v) for v in
                                                      (THESIS_RANKING["current"], s["ranking"]["current"])]],
                 ["learning speed", "RW best (text)", "by forward error after the full session: "
                  + " > ".join(x.upper() for x in s["ranking"]["forward_error_8min"])],
             ]), "",
             "## Results", "",
             R.table(["", *[st.upper() for st in sts]], [
                 ["samples per session", *[_ms(ps[st]["samples"], 4) for st in sts]],
                 ["joint distance per session (deg)", *[_ms(ps[st]["distance_deg"], 4) for st in sts]],
                 ["mean |torque| (N·m)", *[_ms(ps[st]["torque_mean_nm"]) for st in sts]],
                 ["forward error, full session (mm)", *[_ms(ps[st]["forward_error_mm"]) for st in sts]],
                 ["frames with the hand marker in the image",
                  *[R.pct(ps[st]["diagnostics"]["in_image"]) for st in sts]],
                 ["… of those, detected (facing the camera, not hidden)",
                  *[R.pct(ps[st]["diagnostics"]["detected_when_in_image"]) for st in sts]],
                 [f"frames with an arm joint within {cfg.limit_margin_deg:g}° of its range limit",
                  *[R.pct(ps[st]["diagnostics"]["near_limit"]) for st in sts]],
                 *[[f"forward error after {t:g} s (mm)", *[R.fmt(ps[st]["curve_by_time_mm"][i]) for st in sts]]
                   for i, t in enumerate(cv["times_s"])],
             ]), "",
             *[f"![{f}]({f})" for f in figs], "",
             f"Replay: `{rrd}` (the first session of each strategy, with each strategy's body map overlaid).", "",
             "## Verdict", "",
             "- Every Table A.1 and A.2 figure is reported beside the thesis' for every strategy, with the spread "
             "over seeds; the learning curves are in one figure (`learning_curves.png`)."]
    for kind in THESIS_RANKING:
        met = verdicts[f"{kind}_ranking_as_thesis"]
        lines.append(f"- {kind} ranking: " + ("**as in the thesis** ("
                                              + " > ".join(x.upper() for x in THESIS_RANKING[kind]) + ")."
                                              if met else "**differs** — " + _why(kind, tuple(s["ranking"][kind]),
                                                                                  s, cfg)))
    return "\n".join(lines) + "\n"
