"""`recognition-self` (thesis 4.3.5, Fig. 4.25, Tables 4.4–4.5): recognising approach, displace and withdraw after
learning them by self-exploration.

The robot explores one object with its left arm (`record explore --action mixed`: approach = the way back to the
starting configuration, withdraw = the way out, displace = the object carried); one pair per action (S =
hand_object_d+arm_joints = d, δd and four arm joints, M = joint_displacement; MLPs 10-14-6 / 12-14-4 as the
thesis) learns the first 15,227 / 12,951 / 15,679 labelled transitions (the thesis' counts), with each hidden width of
`Config.widths` (the thesis' 14 first). New exploration sessions from seeds training never saw, ~150 s of labelled,
alternating actions, are the test: every frame, the three pairs simulate it (Mahalanobis error in units of each
pair's training residuals, and the inverse's command error), and a rule and width chosen on validation
explorations decide the winner: the least smoothed error, the least smoothed negative log-likelihood, or an HMM
forward filter over the actions with the pairs' log-likelihoods (or Mahalanobis errors) as emissions and the
switching rates (geometric or Erlang durations) from the training segments' durations and order (see
`recognition_scoring`). Baselines: the majority class and the per-action prior.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import recognition as G
from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Outcome, Run
from sensorimotor.training.backends import MlpParams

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

    Seeds: training sessions `first_seed_train + i`, validation `validate_seed + i`, test `test_seed + i`
    (pairwise disjoint, `seed_sets`).
    """

    arm: str = "left"
    samples: dict[str, int] = field(default_factory=lambda: dict(THESIS_SAMPLES))
    train_sessions: int = 4
    train_session_s: float = 720.0
    first_seed_train: int = 1000
    validate_sessions: int = 3
    validate_session_s: float = 90.0
    validate_seed: int = 8000
    test_sessions: int = 2
    test_session_s: float = 90.0
    test_seed: int = 5000
    mlp: MlpParams = MlpParams(hidden_layer_size=14, max_iter=1000, tol=1e-6, n_iter_no_change=20, batch_size=128,
                               learning_rate_init=3e-3, alpha=1e-5)
    #: The MLPs' hidden widths tried on validation (`mlp.hidden_layer_size` replaced; the thesis' 14 first).
    widths: tuple[int, ...] = (14, 28)
    #: The rules tried on validation: windows (frames) of the smoothed rules, tempering β of the HMM's emissions,
    #: Erlang shapes of the HMM's segment durations (1: geometric).
    windows: tuple[int, ...] = (1, 3, 5, 10, 25)
    betas: tuple[float, ...] = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0)
    shapes: tuple[int, ...] = (1, 4)
    target_accuracy: float = 0.90
    #: A frame is "at rest" when no joint moved by this much (rad/frame) since the previous one.
    rest_rad: float = 0.002
    bootstrap: int = 2000

    def seed_sets(self) -> dict[str, frozenset[int]]:
        return G.seed_sets(range(self.first_seed_train, self.first_seed_train + self.train_sessions),
                           range(self.validate_seed, self.validate_seed + self.validate_sessions),
                           range(self.test_seed, self.test_seed + self.test_sessions))


def config(quick: bool = False, seed: int = 0) -> Config:
    """The full run (thesis sizes) or the quick one; every seed is offset by 10,000 × `seed`."""
    b = 10_000 * seed
    seeds = {"first_seed_train": b + 1000, "validate_seed": b + 8000, "test_seed": b + 5000}
    if quick:
        return Config(samples={a: 400 for a in ACTIONS}, train_sessions=2, train_session_s=150.0, test_sessions=1,
                      test_session_s=40.0, validate_sessions=1, validate_session_s=40.0,
                      mlp=replace(Config().mlp, max_iter=80, tol=1e-4, n_iter_no_change=10), **seeds)
    return Config(**seeds)


def _explore(cfg: Config, seed: int, duration: float) -> Any:
    from sensorimotor.recorder.behaviours.exploration import ExploreConfig

    return ExploreConfig(action="mixed", duration=duration, arm=cfg.arm, objects=1, seed=seed)


def _plan(cfg: Config, part: str, first: int, n: int, duration: float) -> list[tuple[Any, str]]:
    return [(_explore(cfg, first + i, duration), f"explore-{part}-s{first + i}.mcap") for i in range(n)]


def collect(run: Run, cfg: Config) -> tuple[Path, dict[str, Any]]:
    """Record the training and validation explorations and convert them into one dataset (stages)."""
    G.check_seed_sets(cfg.seed_sets())
    plan = {"train": _plan(cfg, "train", cfg.first_seed_train, cfg.train_sessions, cfg.train_session_s),
            "validate": _plan(cfg, "validate", cfg.validate_seed, cfg.validate_sessions, cfg.validate_session_s)}
    return G.collect_sessions(run, plan, "explorations")


def collect_test(run: Run, cfg: Config) -> tuple[Path, dict[str, Any]]:
    """Record the test explorations into their own dataset, after the validate stage (its key is a dependency)."""
    plan = {"test": _plan(cfg, "test", cfg.test_seed, cfg.test_sessions, cfg.test_session_s)}
    return G.collect_sessions(run, plan, "explorations", dataset="dataset-test", deps=["validate"])


def rules(cfg: Config) -> list[list[Any]]:
    """The validate stage's (rule, parameter) grid: every window rule and every HMM rule of `cfg.shapes`."""
    from sensorimotor.experiments import recognition_scoring as S

    return S.rule_grid(cfg.windows, cfg.betas, S.WINDOW_RULES + S.hmm_rules(cfg.shapes))


def width_name(width: int) -> str:
    """The models folder of one hidden width: ``h<width>``."""
    return f"h{int(width)}"


def train(run: Run, cfg: Config, dataset: Path, files: list[str]) -> list[dict[str, Any]]:
    """The `models` stage: one MLP pair per hidden width and action, saved as ``models/h<width>/<action>``."""
    def items(folder: Path) -> list[tuple[Any, ...]]:
        return [(str(dataset), a, STATE, MOTOR, [OBJECT], False, files, cfg.samples[a], "mlp",
                 replace(cfg.mlp, hidden_layer_size=w), run.seed, {OBJECT: str(folder / width_name(w) / a)},
                 {OBJECT: a}) for w in cfg.widths for a in ACTIONS]

    def make(folder: Path) -> list[dict[str, Any]]:
        # The widest pairs first (an epoch costs more the wider the layer): a slow fit left for last keeps one
        # core busy alone. Each fit is seeded on its own, so the order changes no result; infos in config order.
        widths = [w for w in cfg.widths for _ in ACTIONS]
        order = sorted(range(len(widths)), key=lambda i: -widths[i])
        todo = items(folder)
        done = run.map(G.train_pair, [todo[i] for i in order], "training pairs",
                       info=lambda r: f"{r['topology_forward']} {r['action']}")
        infos = dict(zip(order, done))
        return [{"width": widths[i], **infos[i]} for i in range(len(widths))]

    params = {"samples": cfg.samples, "mlp": cfg.mlp, "widths": cfg.widths, "files": files, "state": STATE,
              "motor": MOTOR, "motor_covariance": True}
    return run.stage("models", params, make, deps=["dataset"])


def simulate(cfg: Config, ds: Any, models: Path, files: list[str], what: str) -> list[dict[str, Any]]:
    """Per session of `files`: every frame's raw errors of the three pairs in `models` (one width's folder; no
    winner yet)."""
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    ids = session_ids(ds)
    pairs = {a: load_pair(models / a) for a in ACTIONS}
    candidates = [(a, a, OBJECT) for a in ACTIONS]
    out = []
    for i, f in enumerate(files):
        stream = G.session_stream(ds, ids[f], STATE, MOTOR, [OBJECT])
        errors = G.compete_stream(pairs, candidates, stream)
        moving = np.abs(stream["transitions"][OBJECT].motor_prev).max(axis=1) >= cfg.rest_rad
        out.append(G.session_result(f"{what} session {i + 1}", f, stream, errors, candidates, "action", pairs,
                                    moving))
    return out


def validate(run: Run, cfg: Config, dataset: Path, rec: dict[str, Any]) -> dict[str, Any]:
    """The `validate` stage: every rule of the grid, with every width's pairs, scored on the validation
    explorations; the best (width, rule, parameter) is frozen (and, beside it, the best of each rule with that
    width), with the HMM's transitions from the training segments."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments import recognition_scoring as S

    params = {"files": rec["files"], "windows": cfg.windows, "betas": cfg.betas, "shapes": cfg.shapes,
              "widths": cfg.widths, "rules": rules(cfg)}

    def make(folder: Path) -> dict[str, Any]:
        ds = open_dataset(dataset)
        sw = G.transitions(ds, rec["files"]["train"], ACTIONS, by_target=False)
        rows: list[dict[str, Any]] = []
        frames = 0
        for w in cfg.widths:
            sessions = simulate(cfg, ds, run.folder / "models" / width_name(w), rec["files"]["validate"],
                                "validation")
            rows += G.validation_rows(sessions, ACTIONS, rules(cfg), np.array(sw["matrix"]), width=w)
            frames = sum(sum(a in ACTIONS for a in s["actual"]) for s in sessions)
        chosen = S.choose(rows, lambda r: True)
        names = list(dict.fromkeys(r["rule"] for r in rows))
        best = {n: S.choose(rows, lambda x, n=n: (x["width"], x["rule"]) == (chosen["width"], n)) for n in names}
        return {"transitions": sw, "table": rows, "chosen": chosen, "best_of_rule": best, "frames": frames}

    return run.stage("validate", params, make, deps=["dataset", "models"])


def run(run: Run, cfg: Config) -> Outcome:
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments import recognition_scoring as S
    from sensorimotor.experiments.replays import write_replay

    dataset, rec = collect(run, cfg)
    trained = train(run, cfg, dataset, rec["files"]["train"])
    val = validate(run, cfg, dataset, rec)
    test_dataset, test_rec = collect_test(run, cfg)
    rec["sessions"]["test"], rec["files"]["test"] = test_rec["sessions"]["test"], test_rec["files"]["test"]
    ds, ds_test = open_dataset(dataset), open_dataset(test_dataset)
    fps = float(ds.session_row(ds.sessions.column("session")[0].as_py())["fps"] or 25)
    models = run.folder / "models" / width_name(val["chosen"]["width"])
    sessions = simulate(cfg, ds_test, models, rec["files"]["test"], "test")
    q = np.array(val["transitions"]["matrix"])
    rule = (val["chosen"]["rule"], val["chosen"]["param"])
    for s in sessions:
        s["predicted"] = S.winners(s, rule, q)
    sc = G.score(sessions, ACTIONS, fps)
    acc = sc["confusion"]["accuracy"]
    grid = [(r, b["param"]) for r, b in val["best_of_rule"].items()]
    won = [S.winners_grid(s, grid, q) for s in sessions]
    beside = {r: {"param": b["param"], "validation": b["accuracy"],
                  "test": S.accuracy(sessions, ACTIONS, [w[i] for w in won])}
              for i, (r, b) in enumerate(val["best_of_rule"].items())}
    train_frames = S.class_frames(ds.segments.to_pandas(), [G.session_id(ds, f) for f in rec["files"]["train"]],
                                  ACTIONS, by_target=False)
    base = S.baselines(train_frames, sessions, ACTIONS)
    units = S.segment_units(sessions, ACTIONS, [s["predicted"] for s in sessions], base)
    eff = S.effects(units, run.seed, cfg.bootstrap)
    short = {a: a for a in ACTIONS}
    figures = [
        G.probabilities_figure(run.folder / "probabilities.png", sessions[0], S.probabilities(sessions[0], rule, q),
                               _rule_text(rule), fps, COLORS,
                               "Self-exploration pairs on test session 1 (cf. thesis Fig. 4.30)"),
        G.confusion_figure(run.folder / "confusion.png", [("ours (cf. Table 4.5)", sc["confusion"])], short),
        G.early_figure(run.folder / "early.png", [("MLP pairs", sc)],
                       "How early in a segment the winner is right (self-exploration)"),
    ]
    rrd = write_replay(run, test_dataset, [rec["files"]["test"][0]], [models / a for a in ACTIONS], (),
                       deps=["dataset-test", "models", "validate"])
    best_base = max(base["majority"]["accuracy"] or 0.0, base["prior"]["accuracy"] or 0.0)
    verdicts = {"accuracy": acc is not None and acc >= cfg.target_accuracy,
                "beats_baselines": acc is not None and acc > best_base}
    scored_s = sc["confusion"]["n"] / fps
    held_out = (f"test sessions are separate explorations from seeds {[r['seed'] for r in rec['sessions']['test']]}, "
                "recorded after the validate stage; validation used seeds "
                f"{[r['seed'] for r in rec['sessions']['validate']]}, training seeds "
                f"{[r['seed'] for r in rec['sessions']['train']]}")
    results = {"setup": {"sessions": rec["sessions"], "trained": trained, "held_out": held_out, "fps": fps,
                         "rule": list(rule), "transitions": val["transitions"],
                         "seed_sets": {k: sorted(v) for k, v in cfg.seed_sets().items()}},
               "validate": val,
               "figures": {"accuracy": acc, "confusion": sc["confusion"], "early": sc["early"],
                           "beside": beside, "scored_s": scored_s, "baselines": base, "effects": eff},
               "thesis": {"accuracy": THESIS_ACCURACY, "confusion": THESIS_CONFUSION, "samples": THESIS_SAMPLES,
                          "test_s": THESIS_TEST_S},
               "score": sc, "sessions": sessions, "files": {"figures": figures, "replay": rrd}}
    return Outcome(results, _report(run, cfg, rec, trained, sc, val, beside, base, eff, figures, rrd, held_out,
                                    fps), verdicts)


def _rule_text(rule: tuple[str, Any] | list[Any]) -> str:
    return G.rule_text(rule)


def _report(run: Run, cfg: Config, rec: dict[str, Any], trained: list[dict[str, Any]], sc: dict[str, Any],
            val: dict[str, Any], beside: dict[str, Any], base: dict[str, Any], eff: dict[str, Any],
            figures: list[str], rrd: str, held_out: str, fps: float) -> str:
    size = "quick" if run.quick else "full"
    conf = sc["confusion"]
    acc = conf["accuracy"]
    width = val["chosen"]["width"]
    by = {t["action"]: t for t in trained if t["width"] == width}
    rule = (val["chosen"]["rule"], val["chosen"]["param"])
    test_s = sum(r["duration_recorded"] for r in rec["sessions"]["test"])
    train_s = sum(r["duration_recorded"] for r in rec["sessions"]["train"])
    best_base = max(base["majority"]["accuracy"] or 0.0, base["prior"]["accuracy"] or 0.0)
    met = acc is not None and acc >= cfg.target_accuracy
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "", f"Thesis {THESIS}. Target: {TARGET}, and above "
             "both baselines (majority class, per-action prior).", "",
             "## Setup", "",
             R.setup(cfg, [
                 f"Training: {len(rec['sessions']['train'])} explorations (`record explore --action mixed`, "
                 f"{cfg.arm} arm, one object) of {cfg.train_session_s:g} simulated s ({train_s / 60:.1f} min), "
                 "the first transitions of each action's labelled segments in seed and frame order.",
                 f"Validation: {cfg.validate_sessions} exploration(s) of {cfg.validate_session_s:g} s (seeds "
                 f"{[r['seed'] for r in rec['sessions']['validate']]}, {val['frames']:,} scored frames): every "
                 f"rule below, with the pairs of every hidden width ({', '.join(map(str, cfg.widths))}), is scored "
                 f"there and the best is frozen by the `validate` stage: width {width}.",
                 f"Test: {held_out}; {test_s:g} simulated s recorded, {conf['n']:,} scored frames "
                 f"({conf['n'] / fps:.1f} s: labelled frames with a transition; thesis {THESIS_TEST_S} s).",
                 "S = (d, δd, shoulder pitch, shoulder roll, elbow yaw, elbow roll) of the hand and object_1's "
                 "markers (estimates) and the measured joints; M = the joints' displacement per frame (Table 4.4).",
                 "Per-frame evidence: the Mahalanobis error e of S*(t) from S(t) with the covariance Σ of the pair's "
                 "own simulation residuals on its training set, or its negative Gaussian log-likelihood "
                 "½ e² + ½ log det Σ. Rules: the least error (or negative log-likelihood) averaged over the last w "
                 "transitions, or an HMM forward filter over the three actions (emissions: exp(−β × the negative "
                 "log-likelihood or ½ e²), optionally no evidence where the arm is at rest; per action the chance "
                 "to stay 1 − 1 / its mean training segment duration, or Erlang durations of the same mean ("
                 + ", ".join(f"{a} {val['transitions']['mean_frames'][a]:.1f}" for a in ACTIONS) + " frames, "
                 f"{val['transitions']['segments']} segments), a switch going to the others as often as they "
                 "followed it in training). `+motor`: the evidence adds the inverse model's command error (its M* "
                 "against the observed joint displacement, Mahalanobis in units of its training residuals, "
                 "½ e_M² (+ ½ log det Σ_M)). All causal: none knows where a segment begins.",
             ]), "",
             "## Model vs baseline (test sessions)", "",
             R.table(["rule", "validation", "test accuracy", "per segment: mean [95 % CI]"], [
                 [f"**chosen: {_rule_text(rule)}**", R.pct(val["chosen"]["accuracy"], 2), R.pct(acc, 2),
                  _ci(eff.get("model"))],
                 *[[f"best {r} rule: {_rule_text((r, b['param']))}", R.pct(b["validation"], 2),
                    R.pct(b["test"], 2), ""] for r, b in beside.items()],
                 [f"majority class ({base['majority']['class']}, most training frames)", "",
                  R.pct(base["majority"]["accuracy"], 2), _ci(eff.get("majority"))],
                 ["per-action prior (a guess drawn from the training frequencies, expected)", "",
                  R.pct(base["prior"]["accuracy"], 2), _ci(eff.get("prior"))],
             ]), "",
             f"Per segment (the independent unit: {eff['segments']} scored test segments; a frame is not "
             "independent of the next): the chosen rule's advantage over the majority class "
             f"{_ci(eff.get('model_minus_majority'))} (d_z {R.fmt(eff.get('model_minus_majority', {}).get('d_z'))}), "
             f"over the prior {_ci(eff.get('model_minus_prior'))} "
             f"(d_z {R.fmt(eff.get('model_minus_prior', {}).get('d_z'))}); percentile bootstrap, "
             f"{cfg.bootstrap} resamples of the segments, seeded by the run seed.", "",
             "## Validate table (validation explorations; the test sessions were recorded after it)", "",
             _validate_table(val, cfg.widths), "",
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
             "Confusion matrix of the chosen rule (% of each actual action; thesis Table 4.5 read by actual "
             "class):", "",
             G.confusion_table(conf, THESIS_CONFUSION, {a: a for a in ACTIONS}), "",
             f"Where the misses are (at rest: no joint moved by {cfg.rest_rad} rad since the previous frame):", "",
             R.table(["", "scored", "accuracy"], G.motion_rows(sc, "the arm")), "",
             "## Early recognition: how early in a segment the winner is right", "",
             G.early_table(sc["early"]), "",
             f"![probabilities]({figures[0]})", "", f"![confusion]({figures[1]})", "", f"![early]({figures[2]})",
             "", f"Replay: `{rrd}` (test session 1 with the three pairs' errors, probabilities and winner, "
             "unsmoothed).", "", "## Verdict", "",
             R.verdict(met, f"accuracy ≥ {cfg.target_accuracy:.0%}", R.pct(acc, 2), "" if met else _why(sc, cfg)),
             R.verdict(acc is not None and acc > best_base, "above both baselines",
                       f"{R.pct(acc, 2)} vs majority {R.pct(base['majority']['accuracy'], 2)}, prior "
                       f"{R.pct(base['prior']['accuracy'], 2)}"),
             ]
    return "\n".join(lines) + "\n"


def _validate_table(val: dict[str, Any], widths: tuple[int, ...]) -> str:
    """Rows: rule and parameter; a column per hidden width with its validation accuracy (* = chosen)."""
    cells: dict[tuple[str, Any], dict[int, str]] = {}
    for r in val["table"]:
        cells.setdefault((r["rule"], r["param"]), {})[r["width"]] = (R.pct(r["accuracy"], 2) +
                                                                    (" *" if r == val["chosen"] else ""))
    return R.table(["rule", "parameter", *[f"width {w}" for w in widths]],
                   [[r, p, *[c.get(w, "–") for w in widths]] for (r, p), c in cells.items()])


def _ci(e: dict[str, Any] | None) -> str:
    if not e:
        return "–"
    lo, hi = e["ci95"]
    return f"{100 * e['mean']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _why(sc: dict[str, Any], cfg: Config) -> str:
    m = sc["motion"]
    early = sc["early"][0]
    return (f"Where the arm moves {R.pct(m['moving']['accuracy'], 1)} of the frames are right, at rest "
            f"{R.pct(m['at_rest']['accuracy'], 1)} ({m['at_rest']['frames']:,} of {sc['confusion']['n']:,} frames); "
            f"in the first {early['to_s']:g} s of a segment {R.pct(early['accuracy'], 1)} are right. Every segment "
            "starts and ends with the arm settled, and an approach's last configuration is the next withdrawal's "
            "first, so at rest the state says nothing of the action.")
