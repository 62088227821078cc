"""`recognition-demo` (thesis 4.3.5, Figs. 4.26–4.30, Tables 4.6–4.10): recognising the action and its target object
after learning from a human's demonstrations.

A demonstrator's hand approaches and displaces two boxes (`record demo --action mixed --objects 2`); one pair per
action (S = hand_object = d, δ, latitude, longitude of the target in a hand-centred frame; M = hand_velocity) learns
the first 1,004 approach and 3,245 displace transitions (the thesis' counts), each segment with its own target's
relation, as MLPs 7-12-4 / 8-16-3 and as k-NN knowledge bases (k = 5, 11, 55). On new demonstrations from seeds
training never saw, each pair is fed each object's relation: 4 candidates action × target compete per frame. The
primary rule scores each candidate by the Gaussian log-likelihood of its residual, optionally with its inverse
model's command error (M* against the observed hand velocity), smoothed over a window or integrated by an HMM
filter with geometric or Erlang segment durations (`recognition_scoring`), the thesis' Mahalanobis error beside
it; the rule, window, β and the best model are chosen on validation demonstrations (the `validate` stage). Withdraw, a third pair, gives a
6-class extension reported apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import recognition as G
from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Outcome, Run
from sensorimotor.training.backends import KnnParams, MlpParams

NAME = "recognition-demo"
TITLE = "Behaviour and target recognition after demonstrations"
THESIS = "4.3.5, Figs. 4.26–4.30, Tables 4.6–4.10"
TARGET = "the best model (chosen on validation) ≥ 92 % of the test frames recognised right, action and target " \
         "(thesis MLP 89.45 %), above the majority class and the per-action prior; the MLP and every k-NN reported " \
         "(thesis 61.81 / 63.82 / 64.82 %)"

OBJECTS = ("object_1", "object_2")
ACTIONS = ("approach", "displace")
EXTENSION = "withdraw"
STATE, MOTOR = "hand_object", "hand_velocity"
THESIS_SAMPLES = {"approach": 1004, "displace": 3245}
THESIS_DEMOS = {"approach": 83, "displace": 108}
#: The thesis' class order (Tables 4.7–4.10).
CLASSES4 = ("approach-object_1", "displace-object_1", "approach-object_2", "displace-object_2")
CLASSES6 = CLASSES4 + ("withdraw-object_1", "withdraw-object_2")
SHORT = {c: c.replace("object_", "obj") for c in CLASSES6}
BACKENDS = ("mlp", "knn5", "knn11", "knn55")
BACKEND_LABEL = {"mlp": "MLP", "knn5": "5-NN", "knn11": "11-NN", "knn55": "55-NN"}
THESIS_ACCURACY = {"mlp": 0.8945, "knn5": 0.6181, "knn11": 0.6382, "knn55": 0.6482}
THESIS_TABLE = {"mlp": "4.7", "knn5": "4.8", "knn11": "4.9", "knn55": "4.10"}
#: Tables 4.7–4.10 read by actual class (rows; % predicted in the order of CLASSES4).
THESIS_CONFUSION = {
    "mlp": {"approach-object_1": (100.0, 0.0, 0.0, 0.0), "displace-object_1": (0.0, 95.52, 4.48, 0.0),
            "approach-object_2": (24.45, 0.0, 73.33, 2.22), "displace-object_2": (7.25, 0.0, 0.0, 92.75)},
    "knn5": {"approach-object_1": (70.59, 0.0, 29.41, 0.0), "displace-object_1": (0.0, 97.01, 2.99, 0.0),
             "approach-object_2": (57.78, 4.44, 8.89, 28.89), "displace-object_2": (39.13, 0.0, 0.0, 60.87)},
    "knn11": {"approach-object_1": (70.59, 0.0, 29.41, 0.0), "displace-object_1": (0.0, 95.52, 4.48, 0.0),
              "approach-object_2": (55.56, 2.22, 11.11, 31.11), "displace-object_2": (33.33, 0.0, 0.0, 66.67)},
    "knn55": {"approach-object_1": (70.59, 0.0, 29.41, 0.0), "displace-object_1": (0.0, 97.01, 2.99, 0.0),
              "approach-object_2": (51.11, 2.22, 11.11, 35.56), "displace-object_2": (31.88, 0.0, 0.0, 68.12)},
}
COLORS = {"approach-object_1": "tab:blue", "displace-object_1": "tab:green", "approach-object_2": "tab:cyan",
          "displace-object_2": "tab:olive", "withdraw-object_1": "tab:red", "withdraw-object_2": "tab:pink"}


@dataclass(frozen=True)
class Config:
    """Every parameter of the experiment (written to experiment.json and the report).

    Seeds: training demonstrations `first_seed_train + i`, validation `validate_seed + i`, test `test_seed + i`
    (pairwise disjoint, `seed_sets`).
    """

    samples: dict[str, int] = field(default_factory=lambda: {**THESIS_SAMPLES, EXTENSION: THESIS_SAMPLES["approach"]})
    train_sessions: int = 4
    train_episodes: int = 180
    first_seed_train: int = 3000
    validate_sessions: int = 4
    validate_episodes: int = 120
    validate_seed: int = 8500
    test_sessions: int = 3
    test_episodes: int = 120
    test_seed: int = 6000
    #: The thesis topologies (hidden None: 7-12-4 / 8-16-3, `training`'s defaults for these sets).
    mlp: MlpParams = MlpParams(max_iter=2000, tol=1e-6, n_iter_no_change=30, batch_size=64, learning_rate_init=3e-3,
                               alpha=1e-5)
    #: The thesis' k-NN settings (inputs standardised).
    knn: tuple[KnnParams, ...] = (KnnParams(5), KnnParams(11), KnnParams(55))
    #: The rules tried on validation: windows (frames) of the smoothed rules, tempering β of the HMM's emissions,
    #: Erlang shapes of the HMM's segment durations (1: geometric).
    windows: tuple[int, ...] = (1, 3, 5, 10, 25)
    betas: tuple[float, ...] = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0)
    shapes: tuple[int, ...] = (1, 4)
    target_accuracy: float = 0.92
    #: A frame is "at rest" when the demonstrator's hand moves slower than this (m/s; results.json's `moving`).
    rest_m_s: float = 0.02
    bootstrap: int = 2000

    def seed_sets(self) -> dict[str, frozenset[int]]:
        return G.seed_sets(range(self.first_seed_train, self.first_seed_train + self.train_sessions),
                           range(self.validate_seed, self.validate_seed + self.validate_sessions),
                           range(self.test_seed, self.test_seed + self.test_sessions))


def config(quick: bool = False, seed: int = 0) -> Config:
    """The full run (thesis sizes) or the quick one; every seed is offset by 10,000 × `seed`."""
    b = 10_000 * seed
    seeds = {"first_seed_train": b + 3000, "validate_seed": b + 8500, "test_seed": b + 6000}
    if quick:
        return Config(samples={"approach": 150, "displace": 250, EXTENSION: 150}, train_sessions=2,
                      train_episodes=36, validate_sessions=1, validate_episodes=30, test_sessions=1,
                      test_episodes=30, mlp=replace(Config().mlp, max_iter=100, tol=1e-4, n_iter_no_change=10),
                      **seeds)
    return Config(**seeds)


def backends(cfg: Config) -> dict[str, tuple[str, MlpParams | KnnParams]]:
    """name -> (backend, params): the MLP and every k-NN setting."""
    return {"mlp": ("mlp", cfg.mlp), **{f"knn{p.n_neighbors}": ("knn", p) for p in cfg.knn}}


def _demo(seed: int, episodes: int) -> Any:
    from sensorimotor.recorder.behaviours.demonstration import DemoConfig

    return DemoConfig(action="mixed", objects=2, episodes=episodes, seed=seed)


def _plan(part: str, first: int, n: int, episodes: int) -> list[tuple[Any, str]]:
    return [(_demo(first + i, episodes), f"demo-{part}-s{first + i}.mcap") for i in range(n)]


def collect(run: Run, cfg: Config) -> tuple[Path, dict[str, Any]]:
    """Record the training and validation demonstrations and convert them into one dataset (stages)."""
    G.check_seed_sets(cfg.seed_sets())
    plan = {"train": _plan("train", cfg.first_seed_train, cfg.train_sessions, cfg.train_episodes),
            "validate": _plan("validate", cfg.validate_seed, cfg.validate_sessions, cfg.validate_episodes)}
    return G.collect_sessions(run, plan, "demonstrations")


def collect_test(run: Run, cfg: Config) -> tuple[Path, dict[str, Any]]:
    """Record the test demonstrations into their own dataset, after the validate stage (its key is a dependency)."""
    plan = {"test": _plan("test", cfg.test_seed, cfg.test_sessions, cfg.test_episodes)}
    return G.collect_sessions(run, plan, "demonstrations", dataset="dataset-test", deps=["validate"])


def train(run: Run, cfg: Config, dataset: Path, files: list[str]) -> list[dict[str, Any]]:
    """The `models` stage: per backend and action one pair, saved once per object as
    ``models/<backend>/<action>-<object>`` (the same estimators; the object only says which relation to feed)."""
    def items(folder: Path) -> list[tuple[Any, ...]]:
        out = []
        for name, (backend, params) in backends(cfg).items():
            for a in (*ACTIONS, EXTENSION):
                outs = {o: str(folder / name / f"{a}-{o}") for o in OBJECTS}
                out.append((str(dataset), a, STATE, MOTOR, list(OBJECTS), True, files, cfg.samples[a], backend,
                            params, run.seed, outs, {o: f"{a}-{o}" for o in OBJECTS}))
        return out

    def make(folder: Path) -> list[dict[str, Any]]:
        infos = run.map(G.train_pair, items(folder), "training pairs", info=lambda r: f"{r['backend']} {r['action']}")
        names = [n for n in backends(cfg) for _ in (*ACTIONS, EXTENSION)]
        return [{"name": n, **i} for n, i in zip(names, infos)]

    params = {"samples": cfg.samples, "backends": backends(cfg), "files": files, "state": STATE, "motor": MOTOR,
              "motor_covariance": True}
    return run.stage("models", params, make, deps=["dataset"])


CLASS_SETS = {"4-class": CLASSES4, "6-class": CLASSES6}


def rules(cfg: Config) -> list[list[Any]]:
    """The validate stage's (rule, parameter) grid: every window rule and every HMM rule of `cfg.shapes`."""
    from sensorimotor.experiments import recognition_scoring as S

    return S.rule_grid(cfg.windows, cfg.betas, S.WINDOW_RULES + S.hmm_rules(cfg.shapes))


def primary(rule: str) -> bool:
    """Whether `rule` is a primary rule: its evidence is the Gaussian log-likelihood (smoothed or HMM-filtered,
    with or without the inverse's command error); the thesis' Mahalanobis rule is reported beside."""
    from sensorimotor.experiments.recognition_scoring import parse_rule

    return parse_rule(rule).evidence == "loglik"


def simulate(cfg: Config, ds: Any, models: Path, files: list[str], what: str) -> dict[str, dict[str, Any]]:
    """Per backend and class set (4 = the thesis', 6 = with withdraw): per session of `files` every frame's raw
    errors of every candidate (no winner yet)."""
    from sensorimotor.experiments.sessions import session_ids
    from sensorimotor.training import load_pair

    ids = session_ids(ds)
    streams = [G.session_stream(ds, ids[f], STATE, MOTOR, list(OBJECTS)) for f in files]
    out: dict[str, dict[str, Any]] = {}
    for name in backends(cfg):
        pairs = {a: load_pair(models / name / f"{a}-{OBJECTS[0]}") for a in (*ACTIONS, EXTENSION)}
        out[name] = {}
        caches: list[dict[Any, Any]] = [{} for _ in files]  # per session: the class sets share pairs × objects
        for key, classes in CLASS_SETS.items():
            candidates = [(c, *c.split("-", 1)) for c in classes]
            sessions = []
            for i, (f, stream) in enumerate(zip(files, streams)):
                errors = G.compete_stream(pairs, candidates, stream, caches[i])
                moving = np.linalg.norm(stream["transitions"][OBJECTS[0]].motor_prev, axis=1) >= cfg.rest_m_s
                sessions.append(G.session_result(f"{what} session {i + 1}", f, stream, errors, candidates, "target",
                                                 pairs, moving))
            out[name][key] = {"sessions": sessions}
    return out


def validate(run: Run, cfg: Config, dataset: Path, rec: dict[str, Any]) -> dict[str, Any]:
    """The `validate` stage: every rule of the grid, for every backend and class set, scored on the validation
    demonstrations; frozen: per backend and class set the best primary rule and the best Mahalanobis rule, per class
    set the best model (the backend whose best primary rule scores highest)."""
    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments import recognition_scoring as S

    params = {"files": rec["files"], "windows": cfg.windows, "betas": cfg.betas, "shapes": cfg.shapes,
              "backends": backends(cfg), "rules": rules(cfg)}

    def make(folder: Path) -> dict[str, Any]:
        ds = open_dataset(dataset)
        sw = {k: G.transitions(ds, rec["files"]["train"], c, by_target=True) for k, c in CLASS_SETS.items()}
        ev = simulate(cfg, ds, run.folder / "models", rec["files"]["validate"], "validation")
        rows: list[dict[str, Any]] = []
        chosen: dict[str, dict[str, Any]] = {}
        for key, labels in CLASS_SETS.items():
            grid = rules(cfg)
            for name in backends(cfg):
                rows += G.validation_rows(ev[name][key]["sessions"], labels, grid, np.array(sw[key]["matrix"]),
                                          backend=name,
                                          classes=key)
            chosen[key] = {name: {"primary": S.choose(rows, lambda r, n=name, k=key: (r["backend"], r["classes"]) ==
                                                      (n, k) and primary(r["rule"])),
                                  "mahalanobis": S.choose(rows, lambda r, n=name, k=key: (r["backend"],
                                                          r["classes"], r["rule"]) == (n, k, "mahalanobis"))}
                           for name in backends(cfg)}
            best = max(backends(cfg), key=lambda n, k=key: (chosen[k][n]["primary"]["accuracy"],
                                                           -list(backends(cfg)).index(n)))
            chosen[key]["best"] = {"backend": best}
        frames = sum(sum(a in CLASSES4 for a in s["actual"]) for s in ev["mlp"]["4-class"]["sessions"])
        return {"transitions": sw, "table": rows, "chosen": chosen, "frames": frames}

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
    ev = simulate(cfg, ds_test, run.folder / "models", rec["files"]["test"], "test")
    segments = ds.segments.to_pandas()
    train_ids = [G.session_id(ds, f) for f in rec["files"]["train"]]
    base: dict[str, Any] = {}
    for key, labels in CLASS_SETS.items():
        q = np.array(val["transitions"][key]["matrix"])
        base[key] = S.baselines(S.class_frames(segments, train_ids, labels, by_target=True),
                                ev["mlp"][key]["sessions"], labels)
        for name in ev:
            ch = val["chosen"][key][name]
            sets = ev[name][key]
            rule = (ch["primary"]["rule"], ch["primary"]["param"])
            maha = ("mahalanobis", ch["mahalanobis"]["param"])
            for s in sets["sessions"]:
                s["predicted"] = S.winners(s, rule, q)
            sets["rule"] = list(rule)
            sets["score"] = G.score(sets["sessions"], labels, fps)
            sets["mahalanobis"] = {"rule": list(maha), "accuracy": S.accuracy(
                sets["sessions"], labels, [S.winners(s, maha, q) for s in sets["sessions"]])}
            units = S.segment_units(sets["sessions"], labels, [s["predicted"] for s in sets["sessions"]], base[key])
            sets["effects"] = S.effects(units, run.seed, cfg.bootstrap)
    best = val["chosen"]["4-class"]["best"]["backend"]
    acc = {n: ev[n]["4-class"]["score"]["confusion"]["accuracy"] for n in ev}
    acc6 = {n: ev[n]["6-class"]["score"]["confusion"]["accuracy"] for n in ev}
    maha = {n: {k: ev[n][k]["mahalanobis"]["accuracy"] for k in CLASS_SETS} for n in ev}
    s0, s6 = ev[best]["4-class"]["sessions"][0], ev[best]["6-class"]["sessions"][0]
    r4, r6 = ev[best]["4-class"]["rule"], ev[best]["6-class"]["rule"]
    figures = [
        G.probabilities_figure(run.folder / "probabilities.png", s0, S.probabilities(
            s0, r4, np.array(val["transitions"]["4-class"]["matrix"])), _rule_text(r4), fps, COLORS,
            f"{BACKEND_LABEL[best]} pairs × both objects on test session 1 (cf. thesis Fig. 4.30)", compress=True),
        G.confusion_figure(run.folder / "confusion.png",
                           [(f"{BACKEND_LABEL[n]} (cf. Table {THESIS_TABLE[n]})", ev[n]["4-class"]["score"]
                             ["confusion"]) for n in ev], SHORT),
        G.confusion_figure(run.folder / "confusion_6class.png",
                           [(f"{BACKEND_LABEL[n]}, with withdraw", ev[n]["6-class"]["score"]["confusion"])
                            for n in dict.fromkeys(("mlp", best))], SHORT),
        G.early_figure(run.folder / "early.png", [(f"{BACKEND_LABEL[n]}", ev[n]["4-class"]["score"]) for n in ev],
                       "How early in a demonstrated segment action and target are right (4 classes)"),
        G.probabilities_figure(run.folder / "probabilities_6class.png", s6, S.probabilities(
            s6, r6, np.array(val["transitions"]["6-class"]["matrix"])), _rule_text(r6), fps, COLORS,
            f"With the withdraw pair (6 classes), {BACKEND_LABEL[best]}, test session 1", compress=True),
    ]
    rrd = write_replay(run, test_dataset, [rec["files"]["test"][0]],
                       [run.folder / "models" / "mlp" / c for c in CLASSES4], (), deps=["dataset-test", "models"])
    b4 = base["4-class"]
    best_base = max(b4["majority"]["accuracy"] or 0.0, b4["prior"]["accuracy"] or 0.0)
    verdicts = {"best_accuracy": acc[best] is not None and acc[best] >= cfg.target_accuracy,
                "beats_baselines": acc[best] is not None and acc[best] > best_base,
                "all_reported": all(acc[n] is not None for n in ev)}
    held_out = (f"test sessions are separate demonstrations from seeds "
                f"{[r['seed'] for r in rec['sessions']['test']]}, recorded after the validate stage; validation "
                f"used seeds {[r['seed'] for r in rec['sessions']['validate']]}, training seeds "
                f"{[r['seed'] for r in rec['sessions']['train']]}")
    results = {"setup": {"sessions": rec["sessions"], "trained": trained, "held_out": held_out, "fps": fps,
                         "seed_sets": {k: sorted(v) for k, v in cfg.seed_sets().items()}},
               "validate": val,
               "figures": {"best": best, "accuracy": acc, "accuracy_6class": acc6, "mahalanobis_accuracy": maha,
                           "baselines": base,
                           "effects": {n: {k: ev[n][k]["effects"] for k in CLASS_SETS} for n in ev},
                           "confusion": {n: ev[n]["4-class"]["score"]["confusion"] for n in ev},
                           "early": {n: ev[n]["4-class"]["score"]["early"] for n in ev}},
               "thesis": {"accuracy": THESIS_ACCURACY, "confusion": THESIS_CONFUSION, "samples": THESIS_SAMPLES,
                          "demonstrations": THESIS_DEMOS},
               "runs": ev, "files": {"figures": figures, "replay": rrd}}
    return Outcome(results, _report(run, cfg, rec, trained, ev, val, base, figures, rrd, held_out, best),
                   verdicts)


def _rule_text(rule: Any) -> str:
    return G.rule_text(rule)


def _ci(e: dict[str, Any] | None) -> str:
    if not e:
        return "–"
    lo, hi = e["ci95"]
    return f"{100 * e['mean']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _validate_table(val: dict[str, Any], key: str, names: list[str]) -> str:
    """Rows: rule and parameter; a column per backend with its validation accuracy (* = chosen for it)."""
    rows: dict[tuple[str, Any], list[str]] = {}
    for r in val["table"]:
        if r["classes"] != key:
            continue
        ch = val["chosen"][key][r["backend"]]
        mark = " *" if r in (ch["primary"], ch["mahalanobis"]) else ""
        rows.setdefault((r["rule"], r["param"]), []).append(R.pct(r["accuracy"], 2) + mark)
    return R.table(["rule", "parameter", *[BACKEND_LABEL[n] for n in names]],
                   [[r, p, *cells] for (r, p), cells in rows.items()])


def _model_rows(ev: dict[str, Any], val: dict[str, Any], base: dict[str, Any], key: str, best: str
                ) -> list[list[str]]:
    rows = []
    for n in ev:
        sets, ch = ev[n][key], val["chosen"][key][n]
        rows.append([f"**{BACKEND_LABEL[n]}** (best on validation)" if n == best else BACKEND_LABEL[n],
                     _rule_text(sets["rule"]), R.pct(ch["primary"]["accuracy"], 2),
                     R.pct(sets["score"]["confusion"]["accuracy"], 2), _ci(sets["effects"].get("model")),
                     f"{R.pct(sets['mahalanobis']['accuracy'], 2)} ({_rule_text(sets['mahalanobis']['rule'])})"])
    e = ev[best][key]["effects"]
    b = base[key]
    rows.append([f"majority class ({SHORT[b['majority']['class']]}, most training frames)", "", "",
                 R.pct(b["majority"]["accuracy"], 2), _ci(e.get("majority")), ""])
    rows.append(["per-action prior (guess from the training frequencies, expected)", "", "",
                 R.pct(b["prior"]["accuracy"], 2), _ci(e.get("prior")), ""])
    return rows


def _report(run: Run, cfg: Config, rec: dict[str, Any], trained: list[dict[str, Any]], ev: dict[str, Any],
            val: dict[str, Any], base: dict[str, Any], figures: list[str], rrd: str, held_out: str, best: str
            ) -> str:
    size = "quick" if run.quick else "full"
    names = list(ev)
    mlp = {t["action"]: t for t in trained if t["name"] == "mlp"}
    n4 = ev["mlp"]["4-class"]["score"]["confusion"]["n"]
    n6 = ev["mlp"]["6-class"]["score"]["confusion"]["n"]
    segs = {p: sum(r["frames"] for r in rec["sessions"][p]) for p in ("train", "validate", "test")}
    acc = {n: ev[n]["4-class"]["score"]["confusion"]["accuracy"] for n in ev}
    acc6 = {n: ev[n]["6-class"]["score"]["confusion"]["accuracy"] for n in ev}
    b4 = base["4-class"]
    best_base = max(b4["majority"]["accuracy"] or 0.0, b4["prior"]["accuracy"] or 0.0)
    eff = ev[best]["4-class"]["effects"]
    met = acc[best] is not None and acc[best] >= cfg.target_accuracy
    sw = val["transitions"]["4-class"]
    header = ["model", "rule (chosen on validation)", "validation", "test accuracy", "per segment: mean [95 % CI]",
              "Mahalanobis beside (test)"]
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "", f"Thesis {THESIS}. Target: {TARGET}.", "",
             "## Setup", "",
             R.setup(cfg, [
                 f"Training: {cfg.train_sessions} demonstrations (`record demo --action mixed --objects 2`) of "
                 f"{cfg.train_episodes} episodes ({segs['train']:,} frames); each action's pair learns the first "
                 "transitions of its segments in seed and frame order, each segment with the relation of the hand "
                 "to its own target.",
                 f"Validation: {cfg.validate_sessions} demonstration(s) of {cfg.validate_episodes} episodes "
                 f"({segs['validate']:,} frames, {val['frames']:,} scored; seeds "
                 f"{[r['seed'] for r in rec['sessions']['validate']]}): the `validate` stage scores every rule "
                 "for every model there and freezes the choices.",
                 f"Test: {held_out}; {cfg.test_sessions} × {cfg.test_episodes} episodes ({segs['test']:,} frames); "
                 f"scored: {n4:,} frames of approach/displace segments (4 classes), {n6:,} with withdraw (6), "
                 "where both objects' relations have a transition (hand and both objects seen).",
                 "S = (d, δ, θ, φ): hand–object distance, its change per frame, latitude and longitude of the "
                 "object in a hand-centred frame (marker estimates); M = the hand's velocity (m/s) (Table 4.6).",
                 "Evidence per frame and candidate: the Mahalanobis error e of S*(t) from S(t) with the covariance "
                 "Σ of the pair's own simulation residuals on its training set; primary rule: the Gaussian "
                 "negative log-likelihood ½ e² + ½ log det Σ (the right comparison of pairs with different Σ), "
                 "averaged over the last w transitions or integrated by an HMM forward filter over the candidates "
                 "(emissions exp(−β × the negative log-likelihood), optionally no evidence where the hand is at "
                 "rest; per class the chance to stay 1 − 1 / its mean training segment duration, a switch going to "
                 f"the others as often as they followed it in the {sw['segments']} training segments); the thesis' "
                 "Mahalanobis error (smoothed or HMM-filtered) beside it. "
                 "All causal. k-NN: inputs standardised by the training set's mean and SD (`scale_inputs`).",
             ]), "",
             "## Model vs baseline (4 classes, test sessions)", "",
             R.table(header, _model_rows(ev, val, base, "4-class", best)), "",
             f"Per segment (the independent unit: {eff['segments']} scored test segments), the best model's "
             f"advantage over the majority class {_ci(eff.get('model_minus_majority'))} "
             f"(d_z {R.fmt(eff.get('model_minus_majority', {}).get('d_z'))}), over the prior "
             f"{_ci(eff.get('model_minus_prior'))} (d_z {R.fmt(eff.get('model_minus_prior', {}).get('d_z'))}); "
             f"percentile bootstrap, {cfg.bootstrap} resamples of the segments, seeded by the run seed.", "",
             "## Validate table (4 classes; validation demonstrations, * = chosen per model)", "",
             _validate_table(val, "4-class", names), "",
             "## Thesis | ours", "",
             R.table(["quantity", "thesis", "ours"], [
                 *[[f"{a} training samples", f"{THESIS_SAMPLES[a]:,} ({THESIS_DEMOS[a]} demonstrations)",
                    mlp[a]["samples"]] for a in ACTIONS],
                 ["forward / inverse MLP", "7-12-4 / 8-16-3",
                  f"{mlp['approach']['topology_forward']} / {mlp['approach']['topology_inverse']}"],
                 *[[f"{a} MLP epochs forward / inverse", {"approach": "437 / 2136", "displace": "333 / 1891"}[a],
                    f"{mlp[a]['epochs_forward']} / {mlp[a]['epochs_inverse']}"] for a in ACTIONS],
                 *[[f"accuracy {BACKEND_LABEL[n]}", R.pct(THESIS_ACCURACY[n], 2), R.pct(acc[n], 2)] for n in ev],
             ]), "",
             *[x for n in ev for x in (
                 f"Confusion matrix, {BACKEND_LABEL[n]}, {_rule_text(ev[n]['4-class']['rule'])} (% of each actual "
                 f"class; thesis Table {THESIS_TABLE[n]} read by actual class):", "",
                 G.confusion_table(ev[n]["4-class"]["score"]["confusion"], THESIS_CONFUSION[n], SHORT), "")],
             f"![probabilities]({figures[0]})", "", f"![confusion]({figures[1]})", "",
             "## Extension: withdraw as well (6 classes; not in the thesis)", "",
             R.table(header, _model_rows(ev, val, base, "6-class", val["chosen"]["6-class"]["best"]["backend"])), "",
             "Validate table, 6 classes:", "", _validate_table(val, "6-class", names), "",
             "Confusion matrix, MLP, 6 classes (% of each actual class):", "",
             G.confusion_table(ev["mlp"]["6-class"]["score"]["confusion"], None, SHORT), "",
             f"![confusion, 6 classes]({figures[2]})", "", f"![probabilities, 6 classes]({figures[4]})", "",
             "## Early recognition: how early in a segment action and target are right (4 classes)", "",
             *[x for n in dict.fromkeys(("mlp", best)) for x in (f"{BACKEND_LABEL[n]}:", "",
                                                                   G.early_table(ev[n]["4-class"]["score"]["early"]),
                                                                   "")],
             f"![early]({figures[3]})", "",
             f"Replay: `{rrd}` (test session 1, the MLP pairs fed each object's relation: the 4 candidates' errors, "
             "probabilities and winner, unsmoothed).", "", "## Verdict", "",
             R.verdict(met, f"best model on validation ({BACKEND_LABEL[best]}) ≥ {cfg.target_accuracy:.0%} on the "
                       "test sessions", R.pct(acc[best], 2), "" if met else _why(ev, best)),
             R.verdict(acc[best] is not None and acc[best] > best_base, "above both baselines",
                       f"{R.pct(acc[best], 2)} vs majority {R.pct(b4['majority']['accuracy'], 2)}, prior "
                       f"{R.pct(b4['prior']['accuracy'], 2)}"),
             R.verdict(all(acc[n] is not None for n in ev), "the MLP and every k-NN setting reported",
                       ", ".join(f"{BACKEND_LABEL[n]} {R.pct(acc[n], 2)}" for n in ev) +
                       f" (6 classes: {', '.join(f'{BACKEND_LABEL[n]} {R.pct(acc6[n], 2)}' for n in ev)})"),
             ]
    return "\n".join(lines) + "\n"


def _why(ev: dict[str, Any], best: str) -> str:
    conf = ev[best]["4-class"]["score"]["confusion"]
    worst = min(range(len(conf["labels"])), key=lambda i: conf["percent"][i][i]
                if conf["percent"][i][i] is not None else 101)
    row = conf["percent"][worst]
    other = max((j for j in range(len(row)) if j != worst), key=lambda j: row[j] or 0)
    return (f"The weakest class is {SHORT[conf['labels'][worst]]} ({row[worst]:.1f} % right, "
            f"{row[other]:.1f} % taken for {SHORT[conf['labels'][other]]}). Early in an approach the hand's relation "
            "to both objects is approach-like (the hand comes from in front of both), and the relation to a carried "
            "object stays constant whatever the hand does (its velocity is not in the state), as near an "
            "approach's end: the states alone leave these open.")
