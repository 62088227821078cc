"""Evaluation of a pair on held-out transitions: error summaries, execution, learning curves."""

from __future__ import annotations

import csv
import io
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from sklearn.exceptions import ConvergenceWarning

from sensorimotor.errors import ModelError
from sensorimotor.paths import write_text_atomic, write_via_temp
from sensorimotor.training._pair import ModelPair

if TYPE_CHECKING:
    from sensorimotor.datasets.transitions import Transitions


class Executor(Protocol):
    """Executes motor commands on the (simulated) robot; the recorder implements it (training never imports
    MuJoCo)."""

    def execute(self, motor: np.ndarray, *, motor_set: str) -> np.ndarray:
        """Run each (n, dm) command of feature set `motor_set` from the robot's rest pose; return the reached
        (n, ds) states."""
        ...


def state_units(state: str) -> tuple[float, str]:
    """(scale, unit) to report Euclidean state errors in: mm for positions, else the feature set's SI units."""
    try:
        from sensorimotor.datasets.features import FEATURE_SETS
        units = set(FEATURE_SETS[state].units)
    except (ImportError, KeyError):
        units = set()
    if units == {"m"}:
        return 1000.0, "mm"
    return 1.0, units.pop() if len(units) == 1 else "SI (mixed units)"


def summary(errors: np.ndarray, scale: float = 1.0) -> dict[str, float]:
    """mean, median, p95 of (n,) errors, times `scale`."""
    e = np.asarray(errors, dtype=np.float64) * scale
    if e.size == 0:
        return {"mean": float("nan"), "median": float("nan"), "p95": float("nan")}
    return {"mean": float(e.mean()), "median": float(np.median(e)), "p95": float(np.percentile(e, 95))}


def evaluate_pair(pair: ModelPair, tr: Transitions, executor: Executor | None = None) -> dict[str, Any]:
    """Metrics of `pair` on transitions `tr`.

    Returns:
        ``{"n", "unit", "forward", "simulation", "inverse", ["simulation_mahalanobis"], ["executed"]}``: each
        a mean/median/p95 summary. `forward` = |F(S_hist, M) - S(t)| with the recorded M; `simulation` =
        |F(S_hist, I(S_hist, S(t))) - S(t)|; `inverse` = |I(S_hist, S(t)) - M| in the motor set's units;
        `executed` = |execute(M*) - S(t)|, the outcome of really running the simulated command.
    """
    if len(tr) == 0:
        raise ModelError("no transitions to evaluate on: the selection is empty")
    scale, unit = state_units(pair.spec.state)
    fwd = pair.predict_forward(tr.state_hist, tr.motor_prev)
    sim = pair.simulate_transitions(tr)
    out: dict[str, Any] = {
        "n": len(tr), "unit": unit,
        "forward": summary(np.linalg.norm(fwd - tr.state_next, axis=1), scale),
        "simulation": summary(np.linalg.norm(sim.predicted - tr.state_next, axis=1), scale),
        "inverse": summary(np.linalg.norm(sim.motor - tr.motor_prev, axis=1)),
    }
    if pair.error == "mahalanobis":
        out["simulation_mahalanobis"] = summary(sim.error)
    if executor is not None:
        reached = np.asarray(executor.execute(sim.motor, motor_set=pair.spec.motor), dtype=np.float64)
        if reached.shape != tr.state_next.shape:
            raise ModelError(f"the executor returned states of shape {reached.shape}, expected "
                             f"{tr.state_next.shape}")
        out["executed"] = summary(np.linalg.norm(reached - tr.state_next, axis=1), scale)
    return out


def sample_sizes(n_train: int, minimum: int, points: int = 8) -> list[int]:
    """Log-spaced training-set sizes from `minimum` to `n_train` (distinct, increasing)."""
    lo = max(1, min(minimum, n_train))
    return sorted({int(round(x)) for x in np.geomspace(lo, n_train, points)})


def learning_curve(pair: ModelPair, train: Transitions, test: Transitions, *, seed: int = 0, points: int = 8,
                   max_test: int = 5000, progress: Any = None) -> list[dict[str, Any]]:
    """Refit copies of `pair`'s estimators on log-spaced random subsets of `train`; score them on `test`.

    Returns:
        one row per size: n_train, forward_mean, forward_median, simulation_mean, simulation_median, unit.
    """
    rng = np.random.default_rng(seed)
    if len(test) > max_test:  # bounded cost per point; the subset is seeded
        test = test.select(np.sort(rng.choice(len(test), max_test, replace=False)))
    knn = getattr(pair.forward, "backend", "") == "knn"
    minimum = max(int(pair.forward.n_neighbors), 10) if knn else 10
    order = rng.permutation(len(train))
    rows = []
    sizes = sample_sizes(len(train), minimum, points)
    task = progress.add_task("learning curve", total=len(sizes), info="") if progress is not None else None
    for n in sizes:
        sub = train.select(np.sort(order[:n]))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)  # small subsets: a curve point, not a model
            fitted = ModelPair.fit(sub, forward=pair.forward, inverse=pair.inverse, error=pair.error,
                                   name=pair.name)
        m = evaluate_pair(fitted, test)
        rows.append({"n_train": n, "forward_mean": m["forward"]["mean"], "forward_median": m["forward"]["median"],
                     "simulation_mean": m["simulation"]["mean"],
                     "simulation_median": m["simulation"]["median"], "unit": m["unit"]})
        if task is not None:
            progress.update(task, advance=1, info=f"n={n}")
    return rows


def write_learning_curve(rows: list[dict[str, Any]], directory: Path, title: str = "") -> tuple[Path, Path]:
    """Write `learning_curve.csv` and `learning_curve.png` (log-x plot) into `directory`."""
    from sensorimotor.paths import use_private_matplotlib_config

    # matplotlib reads its config from, and caches fonts in, MPLCONFIGDIR (else ~/.config, ~/.cache): a private
    # temp folder, never a fixed path in the shared temp dir where anyone could plant a matplotlibrc.
    use_private_matplotlib_config()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory.mkdir(parents=True, exist_ok=True)
    csv_path, png_path = directory / "learning_curve.csv", directory / "learning_curve.png"
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
    # Both files go to exclusively created temp names and are renamed into place: a link planted at either
    # name is replaced, never written through (DESIGN §11).
    write_text_atomic(csv_path, buf.getvalue())
    fig, ax = plt.subplots(figsize=(6, 4))
    n = [r["n_train"] for r in rows]
    ax.plot(n, [r["forward_mean"] for r in rows], "o-", label="forward error (mean)")
    ax.plot(n, [r["simulation_mean"] for r in rows], "s--", label="inverse→forward simulation (mean)")
    ax.set_xscale("log")
    ax.set_xlabel("training samples")
    ax.set_ylabel(f"error ({rows[0]['unit']})")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    try:
        write_via_temp(png_path, lambda tmp: fig.savefig(tmp, dpi=100, format="png"))
    finally:
        plt.close(fig)
    return csv_path, png_path
