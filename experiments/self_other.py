"""`self-other` (thesis 4.3.3–4.3.4, Figs. 4.15–4.22, Tables 4.1–4.3): self–other distinction by internal simulation.

(a) Nao vs PUMA: a pair learnt from the Nao's own babbling (S = hand_xyz, M = hand_displacement, MLPs 6-10-3,
    41,502 samples) simulates the Nao's and the PUMA's back-and-forth trajectories (3 cycles each, same path,
    different motion profile); the per-frame errors of the two are compared with a two-tailed independent-samples
    t-test (thesis: 31.19 vs 35.74 mm, t(563) = 4.55, p < .001).
(b) Robot vs teacher: a pair learnt from the robot's babbling and one learnt from kinesthetic teaching
    (S = hand_xyz+arm_joints, M = joint_velocity; configurations A/B/C = history 1/2/4 with the thesis' MLPs)
    simulate 3 robot and 3 teacher test trajectories; per trajectory and configuration the two pairs' per-frame
    errors are t-tested, their ratio own/other reported, and each trajectory is classified by the pair with the
    lower mean error over a sliding 1 s window.

The "robot" trajectories (thesis 4.3.3–4.3.4): the robot moving its arm with its own controller, as in its
babbling — new PR babbling sessions (servos driving the arm to random joint targets), recorded apart from the
training sessions from seeds training never saw. The "teacher" trajectories: new kinesthetic-teaching sessions
(the teacher moving the compliant arm), likewise. Both pairs are trained on the frames where the hand is seen,
the same frames for A, B and C (those with four seen frames before them), and tested on the first
`test_frames` such frames of each test trajectory.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments.recording import Count
from sensorimotor.experiments.runner import Outcome, Run
from sensorimotor.training.backends import KnnParams, MlpParams

NAME = "self-other"
TITLE = "Self–other distinction by internal simulation"
THESIS = "4.3.3–4.3.4, Figs. 4.15–4.22, Tables 4.1–4.3"
TARGET = "the self-advantage holds in every comparison — (a) Nao vs PUMA and all 18 cells of (b) — with p < 0.001; " \
         "fewer than the thesis' 5 of 18 cells miss a 2× own/other margin"

THESIS_A = {"samples": 41502, "hidden": 10, "epochs_forward": 18, "epochs_inverse": 154, "mean_nao_mm": 31.19,
            "mean_puma_mm": 35.74, "t": 4.55, "df": 563, "p": "< .001"}
THESIS_B_SAMPLES = {"robot": 43997, "teacher": 43376}
CONFIGS = {"A": 1, "B": 2, "C": 4}
#: Thesis topologies (inputs-hidden-outputs) of configurations A/B/C: inverse, forward.
THESIS_TOPOLOGY = {"A": ("14-19-4", "11-19-7"), "B": ("21-26-4", "18-26-7"), "C": ("35-40-4", "32-40-7")}
#: Tables 4.1–4.3: per configuration, per trajectory, the mean prediction errors of the robot and the human pair
#: and the t-test's significance (the thesis gives no unit).
THESIS_TABLES = {
    "A": [(0.000612323, 0.001230746, "4.4365E-225"), (0.000871504, 0.001413089, "1.1279E-228"),
          (0.000374848, 0.000964372, "0"), (0.006669483, 0.000671424, "0"), (0.006376223, 0.000662538, "0"),
          (0.005777802, 0.000589336, "0")],
    "B": [(0.000525744, 0.001444192, "8.6764E-227"), (0.000784814, 0.002035539, "0"),
          (0.000514584, 0.000723721, "2.7669E-111"), (0.005698069, 0.000453421, "0"),
          (0.00533802, 0.000453857, "1E-323"), (0.005798841, 0.000629191, "0")],
    "C": [(0.000542368, 0.000962089, "3.5845E-092"), (0.000850665, 0.001154319, "9.2739E-053"),
          (0.000305658, 0.000577288, "0"), (0.005015112, 0.000550195, "2.0422E-312"),
          (0.004704619, 0.000576965, "0"), (0.004141911, 0.000473002, "0")],
}
MOVERS = ("robot", "teacher")
FULL_WINDOW = Count("hand_xyz+arm_joints", "joint_velocity", 4)
A_SETS = ("hand_xyz", "hand_displacement")
#: Tried beside (a)'s pair: the motor command of the thesis' preliminary experiment (4.3.3), joint displacements,
#: which, unlike the hand displacement, does not hold S(t) itself.
A_JOINT_SETS = ("hand_xyz", "joint_displacement")
B_SETS = ("hand_xyz+arm_joints", "joint_velocity")


@dataclass(frozen=True)
class Config:
    """Every parameter of the experiment (written to experiment.json and the report).

    Seeds: training sessions start at `first_seed_robot` / `first_seed_teacher` and count up; test sessions use
    `test_seed_robot + i`, `test_seed_teacher + i` (i < 3) and `trajectory_seed`, none of which training sees.
    """

    arm: str = "left"
    strategy: str = "pr"
    robot_samples: int = THESIS_B_SAMPLES["robot"]
    teacher_samples: int = THESIS_B_SAMPLES["teacher"]
    a_samples: int = THESIS_A["samples"]
    robot_session_s: float = 1800.0
    teacher_session_s: float = 300.0
    first_seed_robot: int = 1000
    first_seed_teacher: int = 2000
    test_trajectories: int = 3
    test_frames: int = 750
    test_robot_s: float = 600.0
    test_teacher_s: float = 60.0
    test_seed_robot: int = 5000
    test_seed_teacher: int = 6000
    trajectory_seed: int = 7000
    cycles: int = 3
    #: Tried beside the recorder's default (1 rad/s): the Nao's back and forth at its babbling's servo speed.
    nao_speed_tried: float = 4.0
    a_hidden: int = THESIS_A["hidden"]
    a_extra_seeds: int = 4
    a_knn: KnnParams = KnnParams(5, scale_inputs=False)
    window_s: float = 1.0
    error: str = "euclidean"
    mlp: MlpParams = MlpParams(max_iter=1000, tol=1e-6, n_iter_no_change=20, batch_size=128, learning_rate_init=3e-3,
                               alpha=1e-5)
    target_p: float = 0.001
    target_margin: float = 2.0

    def seeds_apart(self) -> None:
        """Raise if a test seed could be a training seed (training seeds count up from the first ones)."""
        from sensorimotor.errors import UsageError

        test = {self.test_seed_robot + i for i in range(self.test_trajectories)} | \
               {self.test_seed_teacher + i for i in range(self.test_trajectories)}
        for first in (self.first_seed_robot, self.first_seed_teacher):
            if any(first <= s < first + 1000 for s in test):
                raise UsageError(f"test seeds {sorted(test)} overlap the training seeds from {first}: keep them "
                                 "1000 apart")


def config(quick: bool = False, seed: int = 0) -> Config:
    """The full run (thesis sizes) or the quick one; every seed is offset by 10,000 × `seed`."""
    b = 10_000 * seed
    seeds = {"first_seed_robot": b + 1000, "first_seed_teacher": b + 2000, "test_seed_robot": b + 5000,
             "test_seed_teacher": b + 6000, "trajectory_seed": b + 7000}
    if quick:
        return Config(robot_samples=800, teacher_samples=800, a_samples=800, robot_session_s=200.0,
                      teacher_session_s=20.0, test_frames=80, test_robot_s=90.0, test_teacher_s=10.0,
                      a_extra_seeds=1, mlp=replace(Config().mlp, max_iter=60, tol=1e-4, n_iter_no_change=10),
                      **seeds)
    return Config(**seeds)


# -- sessions ------------------------------------------------------------------------------------------------
def _babble(cfg: Config) -> Any:
    from sensorimotor.recorder.session import BabbleConfig

    return lambda seed, duration: BabbleConfig(arm=cfg.arm, strategy=cfg.strategy, duration=duration, seed=seed)


def _teach(cfg: Config) -> Any:
    from sensorimotor.recorder.teaching import TeachConfig

    return lambda seed, duration: TeachConfig(arm=cfg.arm, duration=duration, seed=seed)


def trajectory_configs(cfg: Config) -> dict[str, Any]:
    """The (a) test trajectories: label -> TrajectoryConfig (Nao at the recorder's default speed, the PUMA, and
    the Nao at its babbling's servo speed, tried beside)."""
    from sensorimotor.recorder.trajectory import TrajectoryConfig, TrajectoryParams

    def make(robot: str, **p: Any) -> Any:
        return TrajectoryConfig(robot=robot, cycles=cfg.cycles, arm=cfg.arm, seed=cfg.trajectory_seed,
                                trajectory=TrajectoryParams(**p))

    return {"nao": make("nao"), "puma": make("puma"),
            f"nao-{cfg.nao_speed_tried:g}rad_s": make("nao", nao_max_speed=cfg.nao_speed_tried)}


def collect(run: Run, cfg: Config) -> tuple[Path, dict[str, Any]]:
    """Record the training pools, the test trajectories, and convert them all into one dataset (stages)."""
    from sensorimotor.experiments.recording import config_dict, record_configs, record_each, record_pool
    from sensorimotor.experiments.sessions import convert_sessions

    cfg.seeds_apart()
    pools = {"robot": (_babble(cfg), cfg.robot_samples, cfg.robot_session_s, cfg.first_seed_robot),
             "teacher": (_teach(cfg), cfg.teacher_samples, cfg.teacher_session_s, cfg.first_seed_teacher)}
    sessions: dict[str, Any] = {}
    for mover, (make, need, session_s, first) in pools.items():
        params = {"example": config_dict(make(first, session_s)), "need": need, "count": asdict(FULL_WINDOW)}

        def record(folder: Path, make: Any = make, need: int = need, session_s: float = session_s,
                   first: int = first, mover: str = mover) -> list[dict[str, Any]]:
            return record_pool(run, folder, make, label=mover, count=FULL_WINDOW, need=need, session_s=session_s,
                               first_seed=first, description=f"{mover} training sessions")

        sessions[mover] = run.stage(f"record-{mover}", params, record)

    tests = {"robot": (_babble(cfg), cfg.test_robot_s, cfg.test_seed_robot),
             "teacher": (_teach(cfg), cfg.test_teacher_s, cfg.test_seed_teacher)}
    trajectories = trajectory_configs(cfg)

    def record_tests(folder: Path) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for mover, (make, duration, first) in tests.items():
            out[mover] = record_each(run, folder, make, label=f"{mover}-test", count=FULL_WINDOW,
                                     need=cfg.test_frames, seeds=[first + i for i in range(cfg.test_trajectories)],
                                     duration=duration, description=f"{mover} test trajectories")
        items = [(c, folder / f"trajectory-{label}-s{c.seed}.mcap") for label, c in trajectories.items()]
        out["trajectories"] = dict(zip(trajectories, record_configs(run, items, "Nao and PUMA trajectories")))
        return out

    params = {"tests": {m: config_dict(make(first, d)) for m, (make, d, first) in tests.items()},
              "n": cfg.test_trajectories, "need": cfg.test_frames,
              "trajectories": {k: config_dict(c) for k, c in trajectories.items()}}
    sessions["tests"] = run.stage("record-tests", params, record_tests)
    files = {m: [r["file"] for r in sessions[m]] for m in MOVERS}
    test_files = {m: [r["file"] for r in sessions["tests"][m]] for m in MOVERS}
    traj_files = {k: r["file"] for k, r in sessions["tests"]["trajectories"].items()}
    paths = [run.folder / f"record-{m}" / f for m in MOVERS for f in files[m]] + \
            [run.folder / "record-tests" / f for m in MOVERS for f in test_files[m]] + \
            [run.folder / "record-tests" / f for f in traj_files.values()]

    def convert(folder: Path) -> dict[str, Any]:
        convert_sessions(run, paths, folder / "ds", "converting")
        return {"files": [p.name for p in paths]}

    run.stage("dataset", {"files": [p.name for p in paths]}, convert,
              deps=["record-robot", "record-teacher", "record-tests"])
    return run.folder / "dataset" / "ds", {"sessions": sessions, "files": files, "test_files": test_files,
                                           "trajectory_files": traj_files}


# -- training ------------------------------------------------------------------------------------------------
def _where(ds: Any, files: list[str]) -> str:
    from sensorimotor.experiments.sessions import session_ids

    ids = session_ids(ds)
    return "session IN (" + ", ".join(f"'{ids[f]}'" for f in files) + ")"


def _keys(tr: Any, order: dict[str, int]) -> np.ndarray:
    """(n,) int64 keys of transitions: session rank * 2^32 + frame."""
    return np.array([order[s] for s in tr.session], np.int64) * (1 << 32) + tr.frame.astype(np.int64)


def training_set(ds: Any, state: str, motor: str, history: int, files: list[str], samples: int,
                 align: int | None) -> Any:
    """The first `samples` transitions of `files` (in file order, then frame); with `align`, the same frames
    whatever `history`: those that are also valid with `align` past states."""
    from sensorimotor.errors import ModelError
    from sensorimotor.experiments.sessions import ordered_transitions

    where = _where(ds, files)
    tr = ordered_transitions(ds, state, motor, history, where=where, files=files)
    if align is not None:
        ref = ordered_transitions(ds, state, motor, align, where=where, files=files)
        order = {s: i for i, s in enumerate(dict.fromkeys(ref.session.tolist() + tr.session.tolist()))}
        keep = set(_keys(ref, order)[:samples].tolist())
        tr = tr.select(np.isin(_keys(tr, order), list(keep)))
    if len(tr) < samples:
        raise ModelError(f"{len(tr)} transitions of {state} -> {motor} (history {history}) where {samples} were "
                         "recorded for")
    return tr.select(np.arange(samples))


def _train(item: tuple[Any, ...]) -> dict[str, Any]:
    """Engine entry point: fit one pair on its training set, save it; returns what the report says of it."""
    from sklearn.exceptions import ConvergenceWarning

    from sensorimotor.datasets import open_dataset
    from sensorimotor.training import ModelPair, save_pair

    dataset, name, state, motor, history, files, samples, align, backend, params, error, seed, out = item
    ds = open_dataset(dataset)
    tr = training_set(ds, state, motor, history, files, samples, align)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pair = ModelPair.fit(tr, backend=backend, params=params, error=error, name=name, random_state=seed)
    pair.info.update(dataset=ds.fingerprint, sessions=sorted(set(tr.session.tolist())), samples=samples,
                     where=_where(ds, files))
    save_pair(pair, out)
    info = {"name": name, "backend": backend, "history": history, "samples": samples, "seed": seed,
            "sessions": len(set(tr.session.tolist()))}
    if backend == "mlp":
        nf, ni = pair.forward.n_features_in_, pair.inverse.n_features_in_
        hf, hi = int(pair.forward.hidden_layer_size_), int(pair.inverse.hidden_layer_size_)
        info.update(epochs_forward=int(pair.forward.n_iter_), epochs_inverse=int(pair.inverse.n_iter_),
                    topology_forward=f"{nf}-{hf}-{pair.forward.n_outputs_}",
                    topology_inverse=f"{ni}-{hi}-{pair.inverse.n_outputs_}")
    else:
        info["k"] = int(params.n_neighbors)
    return info


def a_models(cfg: Config, seed: int) -> dict[str, tuple[str, KnnParams | MlpParams, int, tuple[str, str]]]:
    """(a)'s pairs: name -> (backend, params, seed, (state, motor)). The first is the thesis' MLP; the others were
    tried beside it (more seeds, k-NN, and M = joint displacement as in the thesis' 4.3.3)."""
    mlp = replace(cfg.mlp, hidden_layer_size=cfg.a_hidden)
    out = {"a-mlp": ("mlp", mlp, seed, A_SETS)}
    out.update({f"a-mlp-seed{seed + i}": ("mlp", mlp, seed + i, A_SETS) for i in range(1, cfg.a_extra_seeds + 1)})
    out[f"a-knn{cfg.a_knn.n_neighbors}"] = ("knn", cfg.a_knn, seed, A_SETS)
    out["a-mlp-joint"] = ("mlp", mlp, seed, A_JOINT_SETS)
    return out


def train(run: Run, cfg: Config, dataset: Path, files: dict[str, list[str]]) -> list[dict[str, Any]]:
    """The `models` stage: (a)'s pairs and (b)'s robot and teacher pairs of configurations A, B, C."""
    def items(folder: Path) -> list[tuple[Any, ...]]:
        out = [(str(dataset), name, *sets, 1, files["robot"], cfg.a_samples, None, backend, params, "euclidean",
                s, str(folder / name)) for name, (backend, params, s, sets) in a_models(cfg, run.seed).items()]
        samples = {"robot": cfg.robot_samples, "teacher": cfg.teacher_samples}
        for c, k in CONFIGS.items():
            for m in MOVERS:
                out.append((str(dataset), f"{m}-{c}", *B_SETS, k, files[m], samples[m], FULL_WINDOW.history, "mlp",
                            cfg.mlp, cfg.error, run.seed, str(folder / f"{m}-{c}")))
        return out

    params = {"a": {k: list(v) for k, v in a_models(cfg, run.seed).items()}, "mlp": cfg.mlp, "error": cfg.error,
              "samples": [cfg.a_samples, cfg.robot_samples, cfg.teacher_samples], "files": files}
    return run.stage("models", params, lambda folder: run.map(_train, items(folder), "training pairs",
                                                                 info=lambda r: r["name"]), deps=["dataset"])


# -- evaluation ----------------------------------------------------------------------------------------------
def test_frames(ds: Any, session: str, n: int) -> np.ndarray:
    """The first `n` frames of `session` with four seen frames before them (the frames every config tests on)."""
    tr = ds.transitions(*B_SETS, FULL_WINDOW.history, where=f"session = '{session}'")
    return np.sort(tr.frame)[:n]


def _simulate(pair: Any, ds: Any, session: str, frames: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(frames, errors) of `pair` on `session`, restricted to `frames` when given."""
    tr = ds.transitions(pair.spec.state, pair.spec.motor, pair.spec.history, where=f"session = '{session}'")
    if frames is not None:
        tr = tr.select(np.isin(tr.frame, frames))
    order = np.argsort(tr.frame)
    tr = tr.select(order)
    return tr.frame.astype(np.int64), pair.simulate_transitions(tr).error


def evaluate_a(cfg: Config, ds: Any, models: Path, traj_files: dict[str, str]) -> dict[str, Any]:
    """(a): per trajectory and pair the per-frame errors (mm), and per pair the t-tests Nao vs PUMA."""
    from sensorimotor.errors import ModelError
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.experiments.stats import t_test
    from sensorimotor.training import load_pair

    ids = session_ids(ds)
    naos = [k for k in traj_files if k != "puma"]
    out: dict[str, Any] = {"frames": {}, "errors_mm": {}, "tests": {}}
    for name in sorted(p.name for p in models.iterdir() if p.name.startswith("a-")):
        pair = load_pair(models / name)
        out["errors_mm"][name] = {}
        for label, f in traj_files.items():
            # the states of (a)'s own sets for every pair: the Nao/PUMA trajectories have no babbling arm, so no
            # joint feature sets, and simulating needs only S(t-1), S(t)
            tr = ds.transitions(*A_SETS, 1, where=f"session = '{ids[f]}'")
            tr = tr.select(np.argsort(tr.frame))
            frames, err = tr.frame.astype(np.int64), pair.simulate(tr.state_hist, tr.state_next).error
            if out["frames"].setdefault(label, frames.tolist()) != frames.tolist():
                raise ModelError(f"pair {name} simulates other frames of the {label} trajectory than the others")
            out["errors_mm"][name][label] = (1000 * err).tolist()
        out["tests"][name] = {nao: t_test(out["errors_mm"][name][nao], out["errors_mm"][name]["puma"])
                              for nao in naos}
    return out


def evaluate_b(cfg: Config, ds: Any, models: Path, test_files: dict[str, list[str]]) -> dict[str, Any]:
    """(b): per test trajectory its frames and, per configuration, both pairs' per-frame errors; per cell the
    t-test and own/other ratio; per configuration the sliding-window decisions."""
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.experiments.stats import t_test, window_means
    from sensorimotor.training import load_pair

    ids = session_ids(ds)
    trajectories, cells, windows = [], [], {}
    pairs = {(m, c): load_pair(models / f"{m}-{c}") for m in MOVERS for c in CONFIGS}
    for mover in MOVERS:
        for i, f in enumerate(test_files[mover]):
            frames = test_frames(ds, ids[f], cfg.test_frames)
            window = round(cfg.window_s * float(ds.session_row(ids[f])["fps"] or 25))
            traj: dict[str, Any] = {"label": f"{mover} trajectory {i + 1}", "mover": mover, "file": f,
                                    "frames": frames.tolist(), "errors": {}}
            for c in CONFIGS:
                errs = {}
                for m in MOVERS:
                    got, e = _simulate(pairs[(m, c)], ds, ids[f], frames)
                    assert np.array_equal(got, frames)
                    errs[m] = e
                traj["errors"][c] = {m: errs[m].tolist() for m in MOVERS}
                other = MOVERS[1 - MOVERS.index(mover)]
                tt = t_test(errs["robot"], errs["teacher"])
                cells.append({"config": c, "trajectory": traj["label"], "mover": mover,
                              "mean_robot": tt["mean_a"], "mean_teacher": tt["mean_b"], "t": tt["t"], "df": tt["df"],
                              "p": tt["p"], "own_other": float(errs[mover].mean() / errs[other].mean()),
                              "self_advantage": bool(errs[mover].mean() < errs[other].mean())})
                ends, means = window_means(frames, np.column_stack([errs[m] for m in MOVERS]), window)
                pred = [MOVERS[j] for j in np.argmin(means, axis=1)]
                windows.setdefault(c, []).append({"trajectory": traj["label"], "mover": mover,
                                                  "window_end": ends.tolist(), "predicted": pred})
            trajectories.append(traj)
    accuracy = {c: _window_accuracy(w) for c, w in windows.items()}
    return {"trajectories": trajectories, "cells": cells, "windows": windows, "window_accuracy": accuracy,
            "window_frames": window}


def _window_accuracy(rows: list[dict[str, Any]]) -> dict[str, Any]:
    per = {r["trajectory"]: float(np.mean([p == r["mover"] for p in r["predicted"]])) for r in rows}
    allp = [p == r["mover"] for r in rows for p in r["predicted"]]
    return {"overall": float(np.mean(allp)), "per_trajectory": per, "windows": len(allp)}


def summarise(cfg: Config, a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """The figures of the report and the verdicts' inputs."""
    main = a["tests"]["a-mlp"]["nao"]
    cells = b["cells"]
    misses = [c for c in cells if c["own_other"] > 1 / cfg.target_margin]
    thesis_misses = sum(1 for c in THESIS_TABLES for i, (r, h, _) in enumerate(THESIS_TABLES[c])
                        if (r / h if i < 3 else h / r) > 1 / cfg.target_margin)
    return {
        "a": {"mean_nao_mm": main["mean_a"], "mean_puma_mm": main["mean_b"], "t": main["t"], "df": main["df"],
              "p": main["p"], "self_advantage": main["mean_a"] < main["mean_b"] and main["p"] < cfg.target_p},
        "b": {"cells_with_advantage": sum(c["self_advantage"] and c["p"] < cfg.target_p for c in cells),
              "cells": len(cells), "margin_misses": len(misses), "thesis_margin_misses": thesis_misses,
              "max_own_other": max(c["own_other"] for c in cells), "max_p": max(c["p"] for c in cells),
              "window_accuracy": {c: v["overall"] for c, v in b["window_accuracy"].items()}},
    }


def run(run: Run, cfg: Config) -> Outcome:
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments import self_other_report as SR
    from sensorimotor.experiments.replays import write_replay

    dataset, rec = collect(run, cfg)
    trained = train(run, cfg, dataset, rec["files"])
    ds = open_dataset(dataset)
    models = run.folder / "models"
    a = evaluate_a(cfg, ds, models, rec["trajectory_files"])
    b = evaluate_b(cfg, ds, models, rec["test_files"])
    s = summarise(cfg, a, b)
    figures = SR.figures(run, cfg, ds, rec, a, b)
    rrd_b = write_replay(run, dataset, [rec["test_files"]["robot"][0], rec["test_files"]["teacher"][0]],
                         [models / "robot-A", models / "teacher-A"], (), deps=["dataset", "models"])
    rrd_a = write_replay(run, dataset, [rec["trajectory_files"]["nao"], rec["trajectory_files"]["puma"]],
                         [models / "a-mlp"], (), deps=["dataset", "models"], stage="replay-a")
    verdicts = {"a_self_advantage": s["a"]["self_advantage"],
                "b_self_advantage_all_cells": s["b"]["cells_with_advantage"] == s["b"]["cells"],
                "b_margin_beats_thesis": s["b"]["margin_misses"] < s["b"]["thesis_margin_misses"]}
    results = {
        "setup": {"sessions": rec["sessions"], "trained": trained,
                  "held_out": "test trajectories are separate sessions from seeds training never saw: robot "
                              f"{[r['seed'] for r in rec['sessions']['tests']['robot']]}, teacher "
                              f"{[r['seed'] for r in rec['sessions']['tests']['teacher']]}, Nao/PUMA trajectories "
                              f"{cfg.trajectory_seed}; training seeds from {cfg.first_seed_robot} (robot) and "
                              f"{cfg.first_seed_teacher} (teacher)"},
        "figures": s,
        "thesis": {"a": THESIS_A, "b_samples": THESIS_B_SAMPLES, "tables": THESIS_TABLES,
                   "topology": THESIS_TOPOLOGY},
        "a": a, "b": b,
        "files": {"figures": figures, "replay": rrd_b, "replay_a": rrd_a},
    }
    return Outcome(results, SR.report(run, cfg, rec, trained, a, b, s, figures, (rrd_b, rrd_a), verdicts), verdicts)
