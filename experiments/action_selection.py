"""`action-selection` (thesis 4.3.1, Figs. 4.8–4.10): choose the arm to reach a target by internal simulation.

Both arms babble (RW); each gets an inverse-forward pair (S = hand_xyz, M = arm_targets) trained on the thesis'
sample counts (73,149 left, 56,844 right), as an MLP and as 5-NN. For every target of a fixed grid in front of
the robot, each pair simulates reaching it; the arm with the smaller simulated error is chosen. Ground truth:
both commands are executed in the simulator (never seen in training); the choice should agree with the arm that
really gets closer on >= 95 % of the targets where the two differ by more than 1 cm.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import arms as A
from sensorimotor.experiments import report as R
from sensorimotor.experiments.replays import write_replay
from sensorimotor.experiments.runner import Outcome, Run
from sensorimotor.training.backends import KnnParams, MlpParams

NAME = "action-selection"
TITLE = "Action selection by internal simulation"
THESIS = "4.3.1, Figs. 4.8–4.10"
TARGET = "the chosen arm agrees with the arm that really reaches better on ≥ 95 % of the targets where the two " \
         "executed errors differ by > 1 cm, and more often than the side rule (left if y > 0) within 6 cm of the " \
         "midline, where that rule is uninformative"

THESIS_SAMPLES = {"left": 73149, "right": 56844}
QUICK_SAMPLES = {"left": 1200, "right": 1000}
#: The quick run's MLPs stop earlier (the quick run checks the machinery, not the models).
QUICK_MLP_EPOCHS = 150
GRID_X = (0.05, 0.10, 0.15, 0.20, 0.25)
GRID_Y = tuple(round(-0.30 + 0.05 * i, 2) for i in range(13))
GRID_Z = (0.0, 0.10, 0.20)


@dataclass(frozen=True)
class SelectionConfig:
    """The parameters `action-selection` and `tool-use` share: both arms' babbling, the validate stage's
    candidates, the pairs, the target grid and the execution (each experiment's `Config` adds its own)."""

    strategy: str = "rw"
    samples_left: int = THESIS_SAMPLES["left"]
    samples_right: int = THESIS_SAMPLES["right"]
    session_s: float = 600.0
    first_seed_left: int = 1000
    first_seed_right: int = 2000
    backends: tuple[str, ...] = ("mlp", "knn")
    #: The validate stage chooses k and the MLPs' hidden width (None: twice the input width) from these.
    k_candidates: tuple[int, ...] = (3, 5, 10)
    width_candidates: tuple[int | None, ...] = (None, 32)
    n_validate: int = 300
    #: The validate stage's babbling: one session per arm of this length (only `n_validate` of it is executed).
    validate_s: float = 300.0
    #: k-NN on the inputs' own units (plain Euclidean), as the thesis' knowledge base; the validate stage replaces
    #: its k (n_neighbors) by each of `k_candidates`, and the MLP's hidden_layer_size by each of `width_candidates`.
    knn: KnnParams = KnnParams(5, scale_inputs=False)
    mlp: MlpParams = MlpParams(hidden_layer_size=None, max_iter=500, tol=1e-4, batch_size=128, learning_rate_init=3e-3,
                               alpha=1e-4)
    grid_x: tuple[float, ...] = GRID_X
    grid_y: tuple[float, ...] = GRID_Y
    grid_z: tuple[float, ...] = GRID_Z
    differ_m: float = 0.01
    settle_s: float = 1.0
    heldout_s: float = 600.0


def quick_overrides() -> dict[str, Any]:
    """What the quick runs of both experiments shorten (beside their sample counts)."""
    return {"session_s": 300.0, "heldout_s": 120.0, "validate_s": 120.0,
            "mlp": replace(SelectionConfig().mlp, max_iter=QUICK_MLP_EPOCHS)}


@dataclass(frozen=True)
class Config(SelectionConfig):
    """Every parameter of the experiment (written to experiment.json and the report)."""

    state: str = "hand_xyz"
    motor: str = "arm_targets"
    history: int = 0
    target_agreement: float = 0.95

    def arms(self) -> list[A.ArmData]:
        return [A.ArmData("left", False, self.samples_left, self.first_seed_left),
                A.ArmData("right", False, self.samples_right, self.first_seed_right)]

    def seed_sets(self) -> dict[str, frozenset[int]]:
        """Every recording's seed by role: training blocks, validation babbling, held-out (test) babbling."""
        return A.arm_seed_sets(self.arms())


def config(quick: bool = False, seed: int = 0) -> Config:
    """The full run (thesis sizes) or the quick one; session seeds are offset by 10,000 × `seed`."""
    base = 10_000 * seed
    if quick:
        return Config(samples_left=QUICK_SAMPLES["left"], samples_right=QUICK_SAMPLES["right"],
                      first_seed_left=base + 1000, first_seed_right=base + 2000, **quick_overrides())
    return Config(first_seed_left=base + 1000, first_seed_right=base + 2000)


def collect(run: Run, cfg: Any, arms: list[A.ArmData]) -> tuple[Path, list[str], dict[str, list[dict[str, Any]]]]:
    """Record every arm's babbling (one stage each) and convert it into one dataset (a stage)."""
    from sensorimotor.experiments.sessions import convert_sessions, record_until

    sessions: dict[str, list[dict[str, Any]]] = {}
    for a in arms:
        params = {"arm": a.arm, "tool": a.tool, "strategy": cfg.strategy, "samples": a.samples,
                  "session_s": cfg.session_s, "first_seed": a.first_seed}

        def record(folder: Path, a: A.ArmData = a) -> list[dict[str, Any]]:
            return record_until(run, folder, arm=a.arm, strategy=cfg.strategy, tool=a.tool, samples=a.samples,
                                session_s=cfg.session_s, first_seed=a.first_seed,
                                description=f"babbling {a.label}", seed_block=A.TRAIN_BLOCK)

        sessions[a.label] = run.stage(f"record-{a.label}", params, record)
    files = [r["file"] for a in arms for r in sessions[a.label]]

    def convert(folder: Path) -> dict[str, Any]:
        paths = [run.folder / f"record-{a.label}" / r["file"] for a in arms for r in sessions[a.label]]
        convert_sessions(run, paths, folder / "ds", "converting")
        return {"files": files}

    run.stage("dataset", {"files": files}, convert, deps=[f"record-{a.label}" for a in arms])
    return run.folder / "dataset" / "ds", files, sessions


def candidates(cfg: Any, backend: str) -> list[tuple[str, KnnParams | MlpParams]]:
    """(tag, params) of every candidate the validate stage tries for `backend`: `cfg.knn` with each k of
    `k_candidates`, `cfg.mlp` with each hidden width of `width_candidates`."""
    if backend == "knn":
        return [(f"k{k}", replace(cfg.knn, n_neighbors=k)) for k in cfg.k_candidates]
    return [(f"h{w or 'auto'}", replace(cfg.mlp, hidden_layer_size=w)) for w in cfg.width_candidates]


def validate(run: Run, cfg: Any, arms: list[A.ArmData], dataset: Path, files: list[str]) -> dict[str, Any]:
    """The `record-validate` and `validate` stages: one more babbling session per arm with a validation seed
    (first_seed + VALIDATE_OFFSET); every candidate pair is fitted on the training samples and scored on it by
    the median executed error of its inverse→forward command (on `n_validate` seeded validation transitions);
    per arm and backend the lowest wins (ties: the first, the smaller model). Nothing of the test seeds is read
    here."""
    from sensorimotor.experiments.sessions import SessionSpec, convert_sessions, record_sessions

    specs = [SessionSpec(a.arm, cfg.strategy, cfg.validate_s, a.first_seed + A.VALIDATE_OFFSET, a.tool) for a in arms]
    run.stage("record-validate", {"specs": specs},
              lambda folder: record_sessions(run, specs, folder, "validation babbling"))

    def fn(folder: Path) -> dict[str, Any]:
        from sensorimotor.datasets import open_dataset

        convert_sessions(run, [run.folder / "record-validate" / sp.file for sp in specs], folder / "ds",
                         "converting validation")
        vds = open_dataset(folder / "ds")
        # the executed error on a seeded subsample of each arm's validation transitions (executing is the cost)
        val = {}
        for a in arms:
            tr = vds.transitions("hand_xyz", "arm_targets", 0, where=a.where(cfg.strategy))
            tr = tr.select(np.lexsort((tr.frame, tr.session)))
            n = min(cfg.n_validate, len(tr))
            pick = np.sort(np.random.default_rng([run.seed, A.VALIDATE_OFFSET]).choice(len(tr), n, replace=False))
            val[a.label] = (tr, pick)
        # one item per candidate: fit, simulate the validation transitions, execute the picked commands (one map:
        # the executions of the quick k-NN candidates fill the time the other job spends on an MLP)
        items, keys = [], []
        for b in cfg.backends:
            for tag, params in candidates(cfg, b):
                for a in arms:
                    out = folder / "candidates" / f"{a.label}-{b}-{tag}"
                    tr, pick = val[a.label]
                    items.append(((str(dataset), "hand_xyz", "arm_targets", a.where(cfg.strategy), files, a.samples,
                                   b, params, run.seed, f"{a.label} arm ({b}, {tag})", str(out)),
                                  a.arm, a.tool, tr.state_hist, tr.state_next, pick, cfg.settle_s))
                    keys.append((a, b, tag))
        # submitted longest first (the MLPs, the widest and largest sample count first), so that a slow fit is not
        # left last with one core alone; the rows keep the candidates' order
        def cost(i: int) -> tuple[int, int, int]:
            a, b, tag = keys[i]
            width = dict(candidates(cfg, b))[tag].hidden_layer_size if b == "mlp" else 0
            return (b == "mlp", width or 0, a.samples)

        order = sorted(range(len(items)), key=cost, reverse=True)
        got = run.map(A._candidate, [items[i] for i in order], "validation candidates",
                      info=lambda r: r["info"]["name"])
        done = [d for _, d in sorted(zip(order, got))]
        rows = []
        for (a, b, tag), d in zip(keys, done):
            tr, pick = val[a.label]
            executed = np.linalg.norm(np.asarray(d["reached"]) - tr.state_next[pick], axis=1)
            rows.append({"arm": a.label, "backend": b, "candidate": tag, "n": int(len(tr)),
                         "n_executed": int(len(pick)),
                         "executed_median_mm": float(np.median(executed) * 1000),
                         "simulation_median_mm": d["simulation_median_mm"], "info": d["info"]})
        chosen = {}
        for a in arms:
            for b in cfg.backends:
                mine = [r for r in rows if r["arm"] == a.label and r["backend"] == b]
                chosen[f"{a.label}-{b}"] = min(mine, key=lambda r: r["executed_median_mm"])["candidate"]
        return {"seeds": [sp.seed for sp in specs], "rows": rows, "chosen": chosen,
                "rule": "lowest median executed error on the validation babbling"}

    params = {"arms": [asdict(a) for a in arms], "strategy": cfg.strategy, "backends": cfg.backends,
              "candidates": {b: candidates(cfg, b) for b in cfg.backends}, "seed": run.seed, "files": files,
              "settle_s": cfg.settle_s, "n_validate": cfg.n_validate}
    return run.stage("validate", params, fn, deps=["dataset", "record-validate"])


def validate_table(val: dict[str, Any]) -> str:
    """The validate stage's table: every candidate's validation errors, the chosen ones marked."""
    rows = [[r["arm"], r["backend"], r["candidate"] + (" ✓" if val["chosen"][f"{r['arm']}-{r['backend']}"] ==
                                                      r["candidate"] else ""),
             r["n"], r["simulation_median_mm"], r["n_executed"], r["executed_median_mm"]] for r in val["rows"]]
    return R.table(["arm", "backend", "candidate (✓ chosen)", "validation transitions",
                    "inverse→forward simulation, median (mm)", "executed (seeded subsample)",
                    "executed, median (mm)"], rows)


def train_and_select(run: Run, cfg: Any, arms: list[A.ArmData], dataset: Path, files: list[str], targets: np.ndarray,
                     val: dict[str, Any], suffix: str = "", executed: dict[bytes, np.ndarray] | None = None
                     ) -> tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]:
    """The `models` and `select` stages: the validate stage's chosen pairs (copied: they were fitted on the
    training samples), then simulate, choose and execute every target. `executed`: `arms.select_backends`'
    reached positions of command lists executed before (in this process), shared between selections."""
    import shutil

    models = f"models{suffix}"
    chosen = {f"{a.label}-{b}": val["chosen"][f"{a.label}-{b}"] for a in arms for b in cfg.backends}

    def copy(folder: Path) -> list[dict[str, Any]]:
        out = []
        for a in arms:
            for b in cfg.backends:
                tag = chosen[f"{a.label}-{b}"]
                shutil.copytree(run.folder / "validate" / "candidates" / f"{a.label}-{b}-{tag}",
                                folder / f"{a.label}-{b}")
                info = next(r["info"] for r in val["rows"] if (r["arm"], r["backend"], r["candidate"]) ==
                            (a.label, b, tag))
                out.append({**info, "name": f"{a.label} arm ({b})", "candidate": tag})
        return out

    trained = run.stage(models, {"chosen": chosen}, copy, deps=["validate"])

    def select(folder: Path) -> dict[str, Any]:
        return A.select_backends(run, run.folder / models, arms, tuple(cfg.backends), targets, settle_s=cfg.settle_s,
                                 differ_m=cfg.differ_m, executed=executed)

    sel = run.stage(f"select{suffix}", {"targets": targets, "settle_s": cfg.settle_s, "differ_m": cfg.differ_m},
                    select, deps=[models])
    return trained, sel


#: Held-out babbling: one session per arm with seed first_seed + HELDOUT_OFFSET (no training session reaches it).
HELDOUT_OFFSET = A.HELDOUT_OFFSET


def pair_quality(run: Run, cfg: Any, arms: list[A.ArmData], models: dict[str, str]) -> dict[str, dict[str, Any]]:
    """The `record-heldout`, `heldout` and `quality` stages: one more session per arm with a held-out seed, and
    every pair's errors on it (`training.evaluate_artifact`, the library behind `sensorimotor evaluate
    --execute`): forward, inverse→forward simulation, and the simulated command executed (mm)."""
    from sensorimotor.experiments.sessions import SessionSpec, convert_sessions, record_sessions

    specs = [SessionSpec(a.arm, cfg.strategy, cfg.heldout_s, a.first_seed + HELDOUT_OFFSET, a.tool) for a in arms]
    # the held-out (test) babbling only once the choices are frozen: the stage depends on the validate stage
    run.stage("record-heldout", {"specs": specs},
              lambda folder: record_sessions(run, specs, folder, "held-out babbling"), deps=["validate"])
    run.stage("heldout", {"files": [sp.file for sp in specs]}, lambda folder: convert_sessions(
        run, [run.folder / "record-heldout" / sp.file for sp in specs], folder / "ds", "converting held-out"),
        deps=["record-heldout"])

    def evaluate(folder: Path) -> dict[str, Any]:
        # one item per pair, spread over the jobs: each executes its ~2,000 commands (the cost) on its own
        # fresh simulated Nao, so the numbers do not depend on the number of jobs
        keys = [(a, f"{a.label}-{b}") for a in arms for b in cfg.backends]
        items = [(str(run.folder / models[a.label] / name), str(run.folder / "heldout" / "ds"),
                  a.where(cfg.strategy), a.arm, a.tool, cfg.settle_s) for a, name in keys]
        out = {}
        for (a, name), q in zip(keys, run.map(A._quality, items, "held-out errors")):
            out[name] = {**q, "session": next(sp.file for sp, x in zip(specs, arms) if x == a)}
        return out

    return run.stage("quality", {"backends": cfg.backends}, evaluate, deps=["heldout", *sorted(set(models.values()))])


def quality_table(quality: dict[str, dict[str, Any]]) -> str:
    """Held-out errors of every pair (median, mm)."""
    rows = [[name, q["n"], q["forward"]["median"], q["simulation"]["median"], q["executed"]["median"]]
            for name, q in quality.items()]
    return R.table(["pair", "held-out transitions", "forward (mm)", "inverse→forward simulation (mm)",
                    "executed (mm)"], rows)


def map_figure(path: Path, sel: dict[str, Any], clouds: dict[str, np.ndarray], labels: tuple[str, str],
               zs: tuple[float, ...], title: str) -> str:
    """One row per backend, one column per target height: the Fig. 4.10-like maps."""
    plt = R.pyplot()
    backends = list(sel)
    fig, axes = plt.subplots(len(backends), len(zs), figsize=(4.0 * len(zs), 2.6 * len(backends) + 0.9),
                             squeeze=False, layout="constrained")
    sc = None
    for i, b in enumerate(backends):
        for j, z in enumerate(zs):
            sc = A.selection_map(axes[i, j], sel[b]["targets"], clouds, labels, z,
                                 f"{b.upper() if b == 'mlp' else 'k-NN'}: targets at z = {z:.2f} m")
    from matplotlib.lines import Line2D

    shades = {labels[0]: (0.55, 0.85, 0.55), labels[1]: (0.55, 0.75, 0.95)}
    handles = [Line2D([], [], ls="", marker="o", ms=5, color=shades[lab],
                      label=f"{lab} arm: babbled effector positions") for lab in labels if lab in clouds]
    handles += [Line2D([], [], ls="", marker="*", ms=10, mfc="white", mec="k",
                       label=f"target (colour: P({labels[0]}))"),
                Line2D([], [], ls="", marker="o", ms=9, mfc="none", mec="k",
                       label="choice disagrees with execution (> 1 cm)")]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=11)
    fig.colorbar(sc, ax=axes, shrink=0.6, label=f"P({labels[0]}) from the simulated errors "
                                                f"(red: {labels[0]}, blue: {labels[1]})")
    return R.save(fig, path)


def replay_annotations(rows: list[dict[str, Any]], labels: tuple[str, str]) -> tuple[Any, ...]:
    """Targets coloured by P(first arm) and the chosen arm's reached hand, linked to its target."""
    from sensorimotor.replay import Annotation

    t = np.array([r["target"] for r in rows])
    p = np.array([r["p"][labels[0]] for r in rows])
    colors = np.column_stack([255 * p, 80 * np.ones_like(p), 255 * (1 - p)]).astype(np.uint8)
    reached = np.array([r["reached"][r["choice"]] for r in rows])
    text = [f"P({labels[0]})={pp:.2f}, chose {r['choice']}, best {r['best']}" for pp, r in zip(p, rows)]
    return (Annotation("targets", points=t, colors=colors, radius=0.008, labels=text),
            Annotation("reached", points=reached, colors=(255, 220, 40), radius=0.005),
            Annotation("target_to_reached", segments=np.stack([t, reached], axis=1), colors=(200, 200, 200),
                       radius=0.001))


def run(run: Run, cfg: Config) -> Outcome:
    from sensorimotor.datasets import open_dataset

    arms = cfg.arms()
    labels = (arms[0].label, arms[1].label)
    dataset, files, sessions = collect(run, cfg, arms)
    targets = A.grid(cfg.grid_x, cfg.grid_y, cfg.grid_z)
    val = validate(run, cfg, arms, dataset, files)
    trained, sel = train_and_select(run, cfg, arms, dataset, files, targets, val)
    quality = pair_quality(run, cfg, arms, {a.label: "models" for a in arms})
    ds = open_dataset(dataset)
    clouds = {a.label: A.babbling_cloud(ds, a, cfg.strategy, files, 6000, run.seed) for a in arms}
    figures = [map_figure(run.folder / "selection_map.png", sel, clouds, labels, cfg.grid_z,
                          "Arm selection by internal simulation (cf. thesis Fig. 4.10)")]
    first = [sessions[a.label][0]["file"] for a in arms]
    primary = "mlp" if "mlp" in cfg.backends else cfg.backends[0]
    rrd = write_replay(run, dataset, first, [run.folder / "models" / f"{a.label}-{primary}" for a in arms],
                       replay_annotations(sel[primary]["targets"], labels), deps=["dataset", "models", "select"])
    summaries = {b: sel[b]["summary"] for b in cfg.backends}
    baselines = {b: A.baseline_comparison(sel[b]["targets"], labels) for b in cfg.backends}
    verdicts = {f"agreement_{b}": (summaries[b]["agreement"] is not None
                                   and summaries[b]["agreement"] >= cfg.target_agreement) for b in cfg.backends}
    verdicts.update({f"beats_side_rule_band_{b}": beats_band(baselines[b]) for b in cfg.backends})
    results = {
        "setup": {"samples": {a.label: a.samples for a in arms}, "n_targets": len(targets),
                  "sessions": sessions, "trained": trained,
                  "held_out": "targets are a fixed grid; ground truth is the simulator executing each command"},
        "figures": {b: summaries[b] for b in cfg.backends},
        "baseline": baselines,
        "validate": val,
        "thesis": {"samples_left": THESIS_SAMPLES["left"], "samples_right": THESIS_SAMPLES["right"]},
        "targets": {b: sel[b]["targets"] for b in cfg.backends},
        "pair_quality": quality,
        "files": {"figures": figures, "replay": rrd},
    }
    report = _report(run, cfg, arms, sessions, trained, summaries, figures, rrd, quality)
    return Outcome(results, report + validate_section(val) + baseline_section(baselines), verdicts)


def validate_section(val: dict[str, Any]) -> str:
    return "\n".join(["", "## Validate stage (validation seeds only, before any test seed was recorded)", "",
                      f"Validation babbling: one session per arm, seeds {', '.join(map(str, val['seeds']))}. "
                      f"Rule: {val['rule']}; every candidate fitted on the training samples.", "",
                      validate_table(val), ""])


def beats_band(c: dict[str, Any]) -> bool | None:
    """The model beats the side rule in the band where the rule is uninformative (None: no target there)."""
    if c["model_agreement_band"] is None:
        return None
    return c["model_agreement_band"] > c["baseline_agreement_band"]


def baseline_section(baselines: dict[str, dict[str, Any]], rule: str = "the side rule (left arm if y > 0, "
                     "else right)") -> str:
    """Model vs baseline, per backend, on the targets where the executed errors differ."""
    bs = list(baselines)
    lines = ["", "## Model vs baseline", "",
             f"Baseline: {rule}, on the same targets and the same executed ground truth.", "",
             R.table(["", *bs], [
                 ["targets where executed errors differ", *[baselines[b]["n_differ"] for b in bs]],
                 ["agreement: model", *[R.pct(baselines[b]["model_agreement"]) for b in bs]],
                 ["agreement: baseline", *[R.pct(baselines[b]["baseline_agreement"]) for b in bs]],
                 ["model − baseline, per target [95 % bootstrap CI]",
                  *[f"{R.pct(baselines[b]['agreement_diff'])} [{R.pct(baselines[b]['agreement_diff_ci'][0])}, "
                    f"{R.pct(baselines[b]['agreement_diff_ci'][1])}]" for b in bs]],
                 ["targets where the baseline is wrong", *[baselines[b]["n_baseline_wrong"] for b in bs]],
                 ["model agreement there", *[R.pct(baselines[b]["model_agreement_where_baseline_wrong"])
                                             for b in bs]],
                 [f"targets within {baselines[bs[0]]['band_m'] * 100:g} cm of the midline (y)",
                  *[baselines[b]["n_band"] for b in bs]],
                 ["model / baseline agreement there",
                  *[f"{R.pct(baselines[b]['model_agreement_band'])} / {R.pct(baselines[b]['baseline_agreement_band'])}"
                    for b in bs]],
             ]), ""]
    for b in bs:
        c = baselines[b]
        met = beats_band(c)
        lines.append(R.verdict(met, f"{b}: beats the baseline where it is uninformative (|y| < "
                                    f"{c['band_m'] * 100:g} cm)",
                               f"{R.pct(c['model_agreement_band'])} vs {R.pct(c['baseline_agreement_band'])} "
                               f"({c['n_band']} targets)",
                               "" if met else "On this grid the side of the target decides the better arm; the "
                                              "model's agreement says no more than the rule's."))
    return "\n".join(lines) + "\n"


def _report(run: Run, cfg: Config, arms: list[A.ArmData], sessions: dict[str, list[dict[str, Any]]],
            trained: list[dict[str, Any]], summaries: dict[str, dict[str, Any]], figures: list[str], rrd: str,
            quality: dict[str, dict[str, Any]]) -> str:
    size = "quick" if run.quick else "full"
    n_sessions = {k: len(v) for k, v in sessions.items()}
    seeds = {k: f"{v[0]['seed']}–{v[-1]['seed']}" for k, v in sessions.items()}
    rec_s = {k: sum(r["duration_recorded"] for r in v) for k, v in sessions.items()}
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "",
             f"Thesis {THESIS}. Target: {TARGET}.", "",
             "## Setup", "",
             R.setup(cfg, [
                 f"Babbling: {cfg.strategy.upper()}, sessions of {cfg.session_s:g} simulated s with seeds "
                 + ", ".join(f"{k}: {seeds[k]} ({n_sessions[k]} sessions, {rec_s[k] / 3600:.2f} h)" for k in seeds)
                 + "; recorded in rounds until the sample count was reached, the first samples in seed and frame "
                 "order are used.",
                 "Pairs: S = hand_xyz (detected marker estimate), M = arm_targets (commanded absolute angles), "
                 "history 0 — a final configuration gives one hand position whatever the start (thesis Fig. 4.8).",
                 "k-NN (k chosen by the validate stage): "
                 + ("plain Euclidean distance of the inputs (one unit each: m for the inverse, rad for "
                             "the forward model), as the thesis' knowledge base" if not cfg.knn.scale_inputs else
                             "standardised inputs")
                 + ". MLP hidden layer: chosen by the validate stage (the thesis gives no topology for this "
                 "experiment): "
                 + ", ".join(f"{t['name']}: forward {t.get('hidden_forward')}, inverse {t.get('hidden_inverse')} "
                             f"units, {t.get('epochs_forward')}/{t.get('epochs_inverse')} epochs"
                             for t in trained if t["backend"] == "mlp") + ".",
                 f"Targets: the grid x ∈ {list(cfg.grid_x)}, y ∈ {list(cfg.grid_y)}, z ∈ {list(cfg.grid_z)} m "
                 f"(torso frame), {len(cfg.grid_x) * len(cfg.grid_y) * len(cfg.grid_z)} targets, fixed before any "
                 "model was trained; never a training sample.",
                 "Ground truth: each arm's command executed in the simulator from rest (servos settle "
                 f"{cfg.settle_s:g} s), the true marker position measured; the better arm is the one that gets "
                 f"closer; targets count for the agreement when the two executed errors differ by > "
                 f"{cfg.differ_m * 100:g} cm.",
             ]), "",
             "## Thesis | ours", "",
             R.table(["quantity", "thesis", "ours"], [
                 ["left-arm training samples", THESIS_SAMPLES["left"], arms[0].samples],
                 ["right-arm training samples", THESIS_SAMPLES["right"], arms[1].samples],
                 ["learner", "MLP, 1 hidden layer, symmetric sigmoid, back-propagation",
                  "MLP (tanh, Adam mini-batches) and k-NN, k and width chosen on validation babbling"],
                 ["selection", "least Euclidean error of the simulated hand", "the same (P = normalised 1/error)"],
                 ["test targets", "a number of points (Fig. 4.10, not counted)",
                  summaries[cfg.backends[0]]["n_targets"]],
             ]), "",
             "## Results", "",
             R.table(["", *[b for b in cfg.backends]], [
                 ["targets where executed errors differ > 1 cm", *[s["n_differ"] for s in summaries.values()]],
                 ["agreement of the choice with execution (there)", *[R.pct(s["agreement"]) for s in
                                                                       summaries.values()]],
                 ["agreement on all targets", *[R.pct(s["agreement_all"]) for s in summaries.values()]],
                 ["left arm chosen", *[R.pct(s["choice_share"][arms[0].label]) for s in summaries.values()]],
                 ["median simulated error, left / right (mm)",
                  *[f"{R.fmt(s['sim_error_median_mm'][arms[0].label])} / "
                    f"{R.fmt(s['sim_error_median_mm'][arms[1].label])}" for s in summaries.values()]],
                 ["median executed error, left / right (mm)",
                  *[f"{R.fmt(s['executed_error_median_mm'][arms[0].label])} / "
                    f"{R.fmt(s['executed_error_median_mm'][arms[1].label])}" for s in summaries.values()]],
                 ["median executed error of the chosen arm (mm)",
                  *[s["executed_error_chosen_median_mm"] for s in summaries.values()]],
                 ["median executed error of the better arm (mm)",
                  *[s["executed_error_best_median_mm"] for s in summaries.values()]],
             ]), "",
             f"Each pair on held-out babbling (one more session per arm, seeds "
             f"{', '.join(str(a.first_seed + HELDOUT_OFFSET) for a in arms)}, {cfg.heldout_s:g} s; median errors, "
             "executed = the simulated command run in the simulator):", "",
             quality_table(quality), "",
             f"![selection map]({figures[0]})", "",
             f"Replay: `{rrd}` (the first session of each arm, both MLP pairs' overlays and their competition, "
             "the targets coloured by P(left) and the chosen arm's reached hand).", "",
             "## Verdict", ""]
    for b, s in summaries.items():
        met = s["agreement"] is not None and s["agreement"] >= cfg.target_agreement
        why = "" if met else (f"{s['n_differ'] - s['n_agree']} of {s['n_differ']} targets disagree: the simulated "
                              "error ranks the arms differently from their executed error there.")
        lines.append(R.verdict(met, f"{b}: agreement ≥ {cfg.target_agreement:.0%}", R.pct(s["agreement"]), why))
    return "\n".join(lines) + "\n"
