"""Arm selection by internal simulation (thesis 4.3.1–4.3.2), shared by `action_selection` and `tool_use`.

Each arm has an inverse-forward pair (S = hand_xyz, M = arm_targets, history 0: a final configuration gives one
hand position whatever the start, thesis Fig. 4.8). For a target, each pair's inverse model gives a command M*,
its forward model predicts the hand S*; the arm with the smaller |S* - target| is chosen, and P(arm) is the
normalised inverse error (`training.compete`). Ground truth: both commands are executed in the simulator and the
arm whose hand really gets closer is the better one.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


ARMS = ("left", "right")


@dataclass(frozen=True)
class ArmData:
    """One arm's babbling: where to find it and how many samples to train on."""

    arm: str
    tool: bool
    samples: int
    first_seed: int

    @property
    def label(self) -> str:
        return f"{self.arm}{'-tool' if self.tool else ''}"

    def where(self, strategy: str) -> str:
        return f"arm = '{self.arm}' AND tool = {'true' if self.tool else 'false'} AND strategy = '{strategy}'"


#: Per arm, seeds first_seed + [0, TRAIN_BLOCK) are for training, first_seed + VALIDATE_OFFSET for the validate
#: stage's babbling and first_seed + HELDOUT_OFFSET for the held-out (test) babbling.
TRAIN_BLOCK = 800
VALIDATE_OFFSET = 800
HELDOUT_OFFSET = 900


def arm_seed_sets(arms: list[ArmData]) -> dict[str, frozenset[int]]:
    """The seeds of every recording of an arm experiment, by role (train: the reserved blocks)."""
    return {"train": frozenset(a.first_seed + i for a in arms for i in range(TRAIN_BLOCK)),
            "validate": frozenset(a.first_seed + VALIDATE_OFFSET for a in arms),
            "test": frozenset(a.first_seed + HELDOUT_OFFSET for a in arms)}


def grid(xs: tuple[float, ...], ys: tuple[float, ...], zs: tuple[float, ...]) -> np.ndarray:
    """(n, 3) targets, m, torso frame: every (x, y, z) of the axes, x slowest."""
    return np.array([(x, y, z) for x in xs for y in ys for z in zs], dtype=np.float64)


def _train(item: tuple[str, str, str, str, list[str], int, str, dict[str, Any], int, str, str]) -> dict[str, Any]:
    """Engine entry point: fit one pair on the first `samples` transitions of its arm, save it."""
    from sklearn.exceptions import ConvergenceWarning

    from sensorimotor.datasets import open_dataset
    from sensorimotor.experiments.sessions import ordered_transitions
    from sensorimotor.training import ModelPair, save_pair

    dataset, state, motor, where, files, samples, backend, params, seed, name, out = item
    ds = open_dataset(dataset)
    tr = ordered_transitions(ds, state, motor, 0, where=where, files=files)
    if len(tr) < samples:
        from sensorimotor.errors import ModelError

        raise ModelError(f"{name}: {len(tr)} transitions where {samples} were recorded for")
    tr = tr.select(np.arange(samples))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pair = ModelPair.fit(tr, backend=backend, params=params, name=name, random_state=seed)
    pair.info.update(dataset=ds.fingerprint, sessions=sorted(set(tr.session.tolist())), samples=samples,
                     where=where)
    save_pair(pair, out)
    info = {"name": name, "samples": samples, "backend": backend, "sessions": len(set(tr.session.tolist()))}
    if backend == "mlp":
        info.update(epochs_forward=int(pair.forward.n_iter_), epochs_inverse=int(pair.inverse.n_iter_),
                    hidden_forward=int(pair.forward.hidden_layer_size_),
                    hidden_inverse=int(pair.inverse.hidden_layer_size_))
    return info


def _candidate(item: tuple[tuple[Any, ...], str, bool, np.ndarray, np.ndarray, np.ndarray, float]) -> dict[str, Any]:
    """Engine entry point of the validate stage: fit one candidate pair (`_train`'s item), simulate the validation
    transitions with the saved pair, and execute the commands of the `pick` rows on a fresh simulated Nao.

    Returns:
        {"info": `_train`'s summary, "simulation_median_mm": median inverse→forward error over all validation
        transitions, "reached": (len(pick), 3) reached effector positions, m}.
    """
    from sensorimotor.training import load_pair

    train, arm, tool, state_hist, state_next, pick, settle = item
    info = _train(train)
    sim = load_pair(Path(train[-1])).simulate(state_hist, state_next)
    reached = _execute((arm, tool, sim.motor[pick].tolist(), settle))
    return {"info": info, "simulation_median_mm": float(np.median(sim.error) * 1000), "reached": reached}


def _execute(item: tuple[str, bool, list[list[float]], float]) -> list[list[float]]:
    """Engine entry point: run (n, 4) commands on a fresh simulated Nao, return the reached hands (n, 3)."""
    from sensorimotor.recorder.world.execute import SimExecutor

    arm, tool, motor, settle = item
    return SimExecutor(arm, tool=tool, settle_s=settle).execute(np.asarray(motor), motor_set="arm_targets").tolist()


def _quality(item: tuple[str, str, str, str, bool, float]) -> dict[str, Any]:
    """Engine entry point: one pair's held-out errors (`training.evaluate_artifact`), its simulated commands
    executed on a fresh simulated Nao (the same sequence on the same fresh robot as in one process)."""
    from sensorimotor.recorder.world.execute import SimExecutor
    from sensorimotor.training import evaluate_artifact

    model, heldout, where, arm, tool, settle = item
    return evaluate_artifact(Path(model), Path(heldout), where=where,
                             executor=SimExecutor(arm, tool=tool, settle_s=settle))


def select_arms(run: Any, models: Path, arms: list[ArmData], backend: str, targets: np.ndarray, *,
                settle_s: float, differ_m: float) -> dict[str, Any]:
    """`select_backends` for one backend."""
    return select_backends(run, models, arms, (backend,), targets, settle_s=settle_s, differ_m=differ_m)[backend]


def select_backends(run: Any, models: Path, arms: list[ArmData], backends: tuple[str, ...], targets: np.ndarray, *,
                    settle_s: float, differ_m: float, executed: dict[bytes, np.ndarray] | None = None
                    ) -> dict[str, dict[str, Any]]:
    """Per backend: simulate every target with both arms' pairs, choose, execute both commands; per-target records.

    Every backend's and arm's commands are executed in one map (spread over the jobs). `executed`: reached
    positions of earlier identical command lists (by arm, tool, settle time and the commands' bytes), reused
    instead of executed again (a fresh simulated Nao reaches the same positions for the same commands) and
    filled with the new ones.

    Returns:
        per backend {"targets": [per target: sim_error, p, choice, executed_error, best, differ, agree, motor,
        predicted, reached (per arm)], "summary": agreement and counts}. Errors in m, positions in m (torso frame).
    """
    from sensorimotor.training import compete, load_pair

    executed = {} if executed is None else executed
    hist = np.empty((len(targets), 0, 3))
    sims, comps, items = {}, {}, {}
    for backend in backends:
        pairs = [load_pair(models / f"{a.label}-{backend}") for a in arms]
        sims[backend] = [p.simulate(hist, targets) for p in pairs]
        comps[backend] = compete(pairs, [(hist, targets)] * len(pairs), names=[a.label for a in arms])
        for a, s in zip(arms, sims[backend]):
            items.setdefault(_command_key(a, s.motor, settle_s), (a.arm, a.tool, s.motor.tolist(), settle_s))
    todo = [k for k in items if k not in executed]
    for k, r in zip(todo, run.map(_execute, [items[k] for k in todo], f"executing {', '.join(backends)} commands")):
        executed[k] = np.asarray(r)
    out = {}
    for backend in backends:
        reached = [executed[_command_key(a, s.motor, settle_s)] for a, s in zip(arms, sims[backend])]
        out[backend] = _selection(targets, arms, sims[backend], comps[backend], reached, differ_m)
    return out


def _command_key(a: ArmData, motor: np.ndarray, settle_s: float) -> bytes:
    """What decides an execution's outcome: the arm, the tool, the settle time and the exact commands."""
    return b"|".join([a.arm.encode(), str(a.tool).encode(), repr(float(settle_s)).encode(),
                      np.ascontiguousarray(motor, dtype=np.float64).tobytes()])


def _selection(targets: np.ndarray, arms: list[ArmData], sims: list[Any], comp: Any, reached: list[np.ndarray],
               differ_m: float) -> dict[str, Any]:
    """The per-target records and summary of one backend's selection, from its simulations and executions."""
    executed = np.stack([np.linalg.norm(r - targets, axis=1) for r in reached], axis=1)
    labels = [a.label for a in arms]
    rows = []
    for i, t in enumerate(targets):
        best = int(np.argmin(executed[i]))
        differ = bool(abs(executed[i, 0] - executed[i, 1]) > differ_m)
        choice = int(comp.winner[i])
        rows.append({
            "target": t, "choice": labels[choice], "best": labels[best], "differ": differ,
            "agree": choice == best,
            "sim_error": dict(zip(labels, comp.errors[i])), "p": dict(zip(labels, comp.probabilities[i])),
            "executed_error": dict(zip(labels, executed[i])),
            "motor": {lab: s.motor[i] for lab, s in zip(labels, sims)},
            "predicted": {lab: s.predicted[i] for lab, s in zip(labels, sims)},
            "reached": {lab: r[i] for lab, r in zip(labels, reached)},
        })
    return {"targets": rows, "summary": summarise(rows, labels)}


def summarise(rows: list[dict[str, Any]], labels: list[str]) -> dict[str, Any]:
    """Agreement on the targets where the executed errors differ (what the tests recompute), and counts."""
    considered = [r for r in rows if r["differ"]]
    agree = sum(r["agree"] for r in considered)
    chosen = np.array([r["executed_error"][r["choice"]] for r in rows])
    best = np.array([min(r["executed_error"].values()) for r in rows])
    return {
        "n_targets": len(rows), "n_differ": len(considered), "n_agree": agree,
        "agreement": agree / len(considered) if considered else None,
        "agreement_all": sum(r["agree"] for r in rows) / len(rows) if rows else None,
        "choice_share": {lab: sum(r["choice"] == lab for r in rows) / len(rows) for lab in labels},
        "executed_error_chosen_median_mm": float(np.median(chosen) * 1000),
        "executed_error_best_median_mm": float(np.median(best) * 1000),
        "sim_error_median_mm": {lab: float(np.median([r["sim_error"][lab] for r in rows]) * 1000) for lab in labels},
        "executed_error_median_mm": {lab: float(np.median([r["executed_error"][lab] for r in rows]) * 1000)
                                     for lab in labels},
    }


#: Half-width of the band around the midline where the side rule is uninformative (m).
SIDE_BAND_M = 0.06


def side_rule(target: Any, labels: tuple[str, ...] | list[str]) -> str:
    """The trivial baseline: the first (left) arm if the target is on the left (y > 0), else the second. With the
    shoulders symmetric about y = 0 this is also the nearest-shoulder rule."""
    return labels[0] if float(target[1]) > 0 else labels[1]


def baseline_comparison(rows: list[dict[str, Any]], labels: tuple[str, ...] | list[str],
                        band_m: float = SIDE_BAND_M) -> dict[str, Any]:
    """The model's choice against the side rule, on the targets where the executed errors differ: both agreements,
    and the model's agreement where the rule is wrong and in the band |y| < `band_m` where it is uninformative.

    Returns counts and shares (None where a subset is empty); per-target rule choices are in `rule`.
    """
    considered = [r for r in rows if r["differ"]]
    rule = [side_rule(r["target"], labels) for r in rows]
    rule_c = [side_rule(r["target"], labels) for r in considered]

    def share(sub: list[bool]) -> float | None:
        return float(np.mean(sub)) if sub else None

    from sensorimotor.experiments.stats import bootstrap_ci

    wrong = [r for r, c in zip(considered, rule_c) if c != r["best"]]
    band = [(r, c) for r, c in zip(considered, rule_c) if abs(float(r["target"][1])) < band_m]
    # per target (the independent unit): model right minus rule right, with a seeded bootstrap CI
    diff = [float(r["agree"]) - float(c == r["best"]) for r, c in zip(considered, rule_c)]
    ci = bootstrap_ci(diff, rng=np.random.default_rng(len(rows)))
    return {
        "agreement_diff": ci["estimate"], "agreement_diff_ci": [ci["low"], ci["high"]],
        "rule": rule, "n_differ": len(considered),
        "baseline_agreement": share([c == r["best"] for r, c in zip(considered, rule_c)]),
        "model_agreement": share([r["agree"] for r in considered]),
        "n_baseline_wrong": len(wrong), "model_agreement_where_baseline_wrong": share([r["agree"] for r in wrong]),
        "band_m": band_m, "n_band": len(band),
        "model_agreement_band": share([r["agree"] for r, _ in band]),
        "baseline_agreement_band": share([c == r["best"] for r, c in band]),
    }


def babbling_cloud(ds: Any, a: ArmData, strategy: str, files: list[str], n: int, seed: int) -> np.ndarray:
    """Up to `n` of the arm's training hand positions (m), a seeded subsample (for the figures)."""
    from sensorimotor.experiments.sessions import ordered_transitions

    tr = ordered_transitions(ds, "hand_xyz", "arm_targets", 0, where=a.where(strategy), files=files)
    x = tr.state_next[: a.samples]
    if len(x) > n:
        x = x[np.sort(np.random.default_rng(seed).choice(len(x), n, replace=False))]
    return x


def selection_map(ax: Any, rows: list[dict[str, Any]], clouds: dict[str, np.ndarray], labels: tuple[str, str],
                  z: float, title: str) -> Any:
    """Fig. 4.10-like panel: top-down view (x forward is up, y left is left), babbling clouds, targets at height
    `z` coloured by P(first label) (red = first, blue = second, white = even)."""
    cloud_colors = {labels[0]: (0.55, 0.85, 0.55), labels[1]: (0.55, 0.75, 0.95)}
    for lab, pts in clouds.items():
        ax.scatter(-pts[:, 1], pts[:, 0], s=1, color=cloud_colors.get(lab, (0.7, 0.7, 0.7)), alpha=0.25,
                   rasterized=True)
    sel = [r for r in rows if abs(float(r["target"][2]) - z) < 1e-9]
    t = np.array([r["target"] for r in sel])
    p = np.array([r["p"][labels[0]] for r in sel])
    sc = ax.scatter(-t[:, 1], t[:, 0], c=p, cmap="coolwarm", vmin=0, vmax=1, marker="*", s=90,
                    edgecolors="k", linewidths=0.3, zorder=3)
    wrong = np.array([r["differ"] and not r["agree"] for r in sel])
    if wrong.any():
        ax.scatter(-t[wrong, 1], t[wrong, 0], marker="o", s=120, facecolors="none", edgecolors="k", linewidths=1.2,
                   zorder=4)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("← left      y (m)      right →", fontsize=8)
    ax.set_ylabel("x forward (m)", fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlim(-0.36, 0.36)
    ax.set_ylim(-0.05, max(0.32, float(t[:, 0].max()) + 0.04))
    ticks = np.array([-0.3, -0.15, 0, 0.15, 0.3])
    ax.set_xticks(ticks, [f"{-v:.2f}" for v in ticks])
    return sc
