"""`recognition-self` (thesis 4.3.5, Fig. 4.25, Tables 4.4–4.5): recognising approach, displace and withdraw after
learning them by self-exploration.

The robot explores one object with its left arm (`record explore --action mixed`: approach = the way back to the
starting configuration, withdraw = the way out, displace = the object carried); one pair per action (S =
hand_object_d+arm_joints = d, δd and four arm joints, M = joint_displacement; MLPs 10-14-6 / 12-14-4 as the
thesis) learns the first 15,227 / 12,951 / 15,679 labelled transitions (the thesis' counts). New exploration
sessions from seeds training never saw, ~150 s of labelled, alternating actions, are the test: every frame, the
three pairs simulate it (Mahalanobis error in units of each pair's training residuals), and the pair with the
least error, smoothed over the last few frames, wins (see `recognition`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import recognition as G
from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Outcome, Run

NAME = "recognition-self"
TITLE = "Behaviour recognition after self-exploration"
THESIS = "4.3.5, Fig. 4.25, Tables 4.4–4.5"
TARGET = "≥ 90 % of the test frames recognised right (thesis 78.40 %)"

ACTIONS = ("approach", "displace", "withdraw")
THESIS_SAMPLES = {"approach": 15227, "displace": 12951, "withdraw": 15679}
THESIS_ACCURACY = 0.7840
THESIS_TEST_S = 153.96
#: Table 4.5 read by actual class (rows; % predicted approach, displace, withdraw).
THESIS_CONFUSION = {"approach": (81.17, 0.00, 18.83), "displace": (8.02, 81.11, 10.87),
                    "withdraw": (27.26, 0.00, 72.74)}
STATE, MOTOR = "hand_object_d+arm_joints", "joint_displacement"
OBJECT = "object_1"
COLORS = {"approach": "tab:blue", "displace": "tab:green", "withdraw": "tab:red"}


@dataclass(frozen=True)
class Config:
    """Every parameter of the experiment (written to experiment.json and the report).

    Seeds: training sessions `first_seed_train + i`, test sessions `test_seed + i` (kept 1000 apart).
    """

    arm: str = "left"
    samples: dict[str, int] = field(default_factory=lambda: dict(THESIS_SAMPLES))
    train_sessions: int = 4
    train_session_s: float = 720.0
    first_seed_train: int = 1000
    test_sessions: int = 2
    test_session_s: float = 90.0
    test_seed: int = 5000
    hidden: int = 14
    mlp: dict[str, Any] = field(default_factory=lambda: {"max_iter": 1000, "tol": 1e-6, "n_iter_no_change": 20,
                                                         "batch_size": 128, "learning_rate_init": 3e-3,
                                                         "alpha": 1e-5})
    #: Trailing smoothing of the errors (frames), chosen on a validation session (seed 901, not a test seed).
    window: int = 3
    other_windows: tuple[int, ...] = (1, 5, 10, 25)
    target_accuracy: float = 0.90
    #: A frame is "at rest" when no joint moved by this much (rad/frame) since the previous one.
    rest_rad: float = 0.002

    def seeds_apart(self) -> None:
        G.check_seeds_apart(self.first_seed_train, self.test_seed, self.test_sessions)


def config(quick: bool = False, seed: int = 0) -> Config:
    """The full run (thesis sizes) or the quick one; every seed is offset by 10,000 × `seed`."""
    b = 10_000 * seed
    seeds = {"first_seed_train": b + 1000, "test_seed": b + 5000}
    if quick:
        return Config(samples={a: 400 for a in ACTIONS}, train_sessions=2, train_session_s=150.0, test_sessions=1,
                      test_session_s=40.0, mlp={**Config().mlp, "max_iter": 80, "tol": 1e-4, "n_iter_no_change": 10},
                      **seeds)
    return Config(**seeds)


def _explore(cfg: Config, seed: int, duration: float) -> Any:
    from sensorimotor.recorder.behaviours.exploration import ExploreConfig

    return ExploreConfig(action="mixed", duration=duration, arm=cfg.arm, objects=1, seed=seed)


def collect(run: Run, cfg: Config) -> tuple[Path, dict[str, Any]]:
    """Record the training and test explorations and convert them into one dataset (stages)."""
    cfg.seeds_apart()
    plan = {"train": [(_explore(cfg, cfg.first_seed_train + i, cfg.train_session_s),
                       f"explore-train-s{cfg.first_seed_train + i}.mcap") for i in range(cfg.train_sessions)],
            "test": [(_explore(cfg, cfg.test_seed + i, cfg.test_session_s), f"explore-test-s{cfg.test_seed + i}.mcap")
                     for i in range(cfg.test_sessions)]}
    return G.collect_sessions(run, plan, "explorations")


def train(run: Run, cfg: Config, dataset: Path, files: list[str]) -> list[dict[str, Any]]:
    """The `models` stage: one MLP pair per action, saved as ``models/<action>``."""
    mlp = {**cfg.mlp, "hidden_layer_size": cfg.hidden}

    def items(folder: Path) -> list[tuple[Any, ...]]:
        return [(str(dataset), a, STATE, MOTOR, [OBJECT], False, files, cfg.samples[a], "mlp", mlp, run.seed,
                 {OBJECT: str(folder / a)}, {OBJECT: a}) for a in ACTIONS]

    params = {"samples": cfg.samples, "mlp": mlp, "files": files, "state": STATE, "motor": MOTOR}
    return run.stage("models", params, lambda folder: run.map(G.train_pair, items(folder), "training pairs",
                                                                 info=lambda r: r["action"]), deps=["dataset"])


def evaluate(cfg: Config, ds: Any, models: Path, test_files: list[str]) -> list[dict[str, Any]]:
    """Per test session: every frame's raw errors of the three pairs and the winner."""
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    ids = session_ids(ds)
    pairs = {a: load_pair(models / a) for a in ACTIONS}
    candidates = [(a, a, OBJECT) for a in ACTIONS]
    out = []
    for i, f in enumerate(test_files):
        stream = G.session_stream(ds, ids[f], STATE, MOTOR, [OBJECT])
        comp = G.compete_stream(pairs, candidates, stream, cfg.window)
        moving = np.abs(stream["transitions"][OBJECT].motor_prev).max(axis=1) >= cfg.rest_rad
        out.append(G.session_result(f"test session {i + 1}", f, stream, comp, candidates, "action", pairs, moving))
    return out


def run(run: Run, cfg: Config) -> Outcome:
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.replays import write_replay

    dataset, rec = collect(run, cfg)
    trained = train(run, cfg, dataset, rec["files"]["train"])
    ds = open_dataset(dataset)
    fps = float(ds.session_row(ds.sessions.column("session")[0].as_py())["fps"] or 25)
    sessions = evaluate(cfg, ds, run.folder / "models", rec["files"]["test"])
    sc = G.score(sessions, ACTIONS, fps)
    windows = G.window_accuracy(sessions, ACTIONS, cfg.other_windows)
    lik = G.likelihood_score(sessions, ACTIONS, fps, cfg.window)
    acc = sc["confusion"]["accuracy"]
    short = {a: a for a in ACTIONS}
    figures = [
        G.probabilities_figure(run.folder / "probabilities.png", sessions[0], cfg.window, fps, COLORS,
                               "Self-exploration pairs on test session 1 (cf. thesis Fig. 4.30)"),
        G.confusion_figure(run.folder / "confusion.png", [("ours (cf. Table 4.5)", sc["confusion"])], short),
        G.early_figure(run.folder / "early.png", [("MLP pairs", sc)],
                       "How early in a segment the winner is right (self-exploration)"),
    ]
    rrd = write_replay(run, dataset, [rec["files"]["test"][0]], [run.folder / "models" / a for a in ACTIONS], (),
                       deps=["dataset", "models"])
    verdicts = {"accuracy": acc is not None and acc >= cfg.target_accuracy}
    scored_s = sc["confusion"]["n"] / fps
    held_out = (f"test sessions are separate explorations from seeds {[r['seed'] for r in rec['sessions']['test']]}; "
                f"training used seeds {[r['seed'] for r in rec['sessions']['train']]}")
    results = {"setup": {"sessions": rec["sessions"], "trained": trained, "held_out": held_out, "fps": fps,
                         "window": cfg.window},
               "figures": {"accuracy": acc, "confusion": sc["confusion"], "early": sc["early"],
                           "window_accuracy": windows, "scored_s": scored_s,
                           "likelihood_accuracy": lik["confusion"]["accuracy"]},
               "thesis": {"accuracy": THESIS_ACCURACY, "confusion": THESIS_CONFUSION, "samples": THESIS_SAMPLES,
                          "test_s": THESIS_TEST_S},
               "score": sc, "likelihood": lik, "sessions": sessions, "files": {"figures": figures, "replay": rrd}}
    return Outcome(results, _report(run, cfg, rec, trained, sc, windows, lik, figures, rrd, held_out, fps), verdicts)


def _report(run: Run, cfg: Config, rec: dict[str, Any], trained: list[dict[str, Any]], sc: dict[str, Any],
            windows: dict[int, float | None], lik: dict[str, Any], figures: list[str], rrd: str, held_out: str,
            fps: float) -> str:
    size = "quick" if run.quick else "full"
    conf = sc["confusion"]
    acc = conf["accuracy"]
    by = {t["action"]: t for t in trained}
    test_s = sum(r["duration_recorded"] for r in rec["sessions"]["test"])
    train_s = sum(r["duration_recorded"] for r in rec["sessions"]["train"])
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "", f"Thesis {THESIS}. Target: {TARGET}.", "",
             "## Setup", "",
             R.setup(cfg, [
                 f"Training: {len(rec['sessions']['train'])} explorations (`record explore --action mixed`, "
                 f"{cfg.arm} arm, one object) of {cfg.train_session_s:g} simulated s ({train_s / 60:.1f} min), "
                 "the first transitions of each action's labelled segments in seed and frame order.",
                 f"Test: {held_out}; {test_s:g} simulated s recorded, {conf['n']:,} scored frames "
                 f"({conf['n'] / fps:.1f} s: labelled frames with a transition; thesis {THESIS_TEST_S} s).",
                 "S = (d, δd, shoulder pitch, shoulder roll, elbow yaw, elbow roll) of the hand and object_1's "
                 "markers (estimates) and the measured joints; M = the joints' displacement per frame (Table 4.4).",
                 "Error: Mahalanobis distance of S*(t) from S(t) with the covariance of the pair's own simulation "
                 "residuals on its training set; the winner has the least error averaged over the last "
                 f"{cfg.window} transitions of the session (causal; it does not know where a segment begins). "
                 "The window was chosen on a validation exploration (seed 901), never on the test sessions.",
             ]), "",
             "## Thesis | ours", "",
             R.table(["quantity", "thesis", "ours"], [
                 *[[f"{a} training samples", THESIS_SAMPLES[a], by[a]["samples"]] for a in ACTIONS],
                 *[[f"{a} pair: forward / inverse MLP", "10-14-6 / 12-14-4",
                    f"{by[a]['topology_forward']} / {by[a]['topology_inverse']}"] for a in ACTIONS],
                 *[[f"{a} pair: epochs forward / inverse", {"approach": "68 / 69", "displace": "626 / 2517",
                                                             "withdraw": "27 / 1106"}[a],
                    f"{by[a]['epochs_forward']} / {by[a]['epochs_inverse']}"] for a in ACTIONS],
                 ["test length (s)", f"{THESIS_TEST_S}", f"{conf['n'] / fps:.2f}"],
                 ["accuracy", R.pct(THESIS_ACCURACY, 2), R.pct(acc, 2)],
             ]), "",
             "Confusion matrix (% of each actual action; thesis Table 4.5 read by actual class):", "",
             G.confusion_table(conf, THESIS_CONFUSION, {a: a for a in ACTIONS}), "",
             "Tried beside it (same per-frame errors; not used for the verdict): other smoothing windows, and the "
             "Gaussian log-likelihood of the residual, ½ e² + ½ log det Σ, instead of the Mahalanobis error e:", "",
             R.table(["variant", "accuracy"], [[f"Mahalanobis, window {w}", R.pct(v, 2)] for w, v in
                                               {cfg.window: acc, **windows}.items()]
                     + [[f"log-likelihood, window {cfg.window}", R.pct(lik["confusion"]["accuracy"], 2)]]), "",
             f"Where the misses are (at rest: no joint moved by {cfg.rest_rad} rad since the previous frame):", "",
             R.table(["", "scored", "accuracy"], G.motion_rows(sc, "the arm")), "",
             "## Beyond the thesis: how early in a segment the winner is right", "",
             G.early_table(sc["early"]), "",
             f"![probabilities]({figures[0]})", "", f"![confusion]({figures[1]})", "", f"![early]({figures[2]})",
             "", f"Replay: `{rrd}` (test session 1 with the three pairs' errors, probabilities and winner, "
             "unsmoothed).", "", "## Verdict", "",
             R.verdict(acc is not None and acc >= cfg.target_accuracy, f"accuracy ≥ {cfg.target_accuracy:.0%}",
                       R.pct(acc, 2), "" if acc is not None and acc >= cfg.target_accuracy else
                       _why(sc, cfg)),
             ]
    return "\n".join(lines) + "\n"


def _why(sc: dict[str, Any], cfg: Config) -> str:
    m = sc["motion"]
    early = sc["early"][0]
    return (f"Where the arm moves {R.pct(m['moving']['accuracy'], 1)} of the frames are right, at rest "
            f"{R.pct(m['at_rest']['accuracy'], 1)} ({m['at_rest']['frames']:,} of {sc['confusion']['n']:,} frames): "
            "every segment starts and ends with the arm settled, and an approach's last configuration is the next "
            "withdrawal's first, so at rest the state says nothing of the action; in the first "
            f"{early['to_s']:g} s of a segment {R.pct(early['accuracy'], 1)} are right, before the smoothed error "
            "has seen the new motion. Tried on the validation exploration (seed 901), none reaching 90 %: "
            "smoothing windows of 1–25 frames, the Gaussian log-likelihood instead of the Mahalanobis error, "
            "longer MLP training (100 epochs without improvement before stopping) and a hidden layer of 28.")
