"""The `self-other` experiment's `models` stage: (a)'s pairs, the efference copy's body map and (b)'s robot and
teacher pairs of configurations A, B, C.

The stage fits 14 pairs on 9 distinct training sets (a-mlp, its four extra seeds and the k-NN share one). It
builds each training set once (one engine task per set, where each pair used to build its own), then fits the
pairs, one engine task each, the largest first (so that a large pair does not start last and leave a worker
idle). Each pair is fitted by `ModelPair.fit` on the same rows with the same seed and saved by its worker, so the
saved pairs are the same files whatever the number of workers and the order the tasks finish in.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments.runner import Run
from sensorimotor.experiments.self_other_a import EFFERENCE_PAIR, EFFERENCE_SETS
from sensorimotor.experiments.self_other_config import (A_JOINT_SETS, A_SETS, B_SETS, CONFIGS, FULL_WINDOW, MOVERS,
                                                        Config)
from sensorimotor.training.backends import KnnParams, MlpParams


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


def _load(item: tuple[Any, ...]) -> dict[str, Any]:
    """Engine entry point: one training set (`training_set` of `item`) with what the pairs' info says of it."""
    from sensorimotor.datasets import open_dataset

    dataset, state, motor, history, files, samples, align = item
    files = list(files)
    ds = open_dataset(dataset)
    return {"tr": training_set(ds, state, motor, history, files, samples, align), "fingerprint": ds.fingerprint,
            "where": _where(ds, files)}


def _train(item: tuple[Any, ...]) -> dict[str, Any]:
    """Engine entry point: fit one pair on its training set (built by `_load`), save it; returns what the report
    says of it. The pair is fitted and saved here, in the worker, so its files are those `ModelPair.fit` and
    `save_pair` make in one process (a pair sent back to the parent would lose the sharing of its models'
    parameter objects, which numbers skops' schema)."""
    from sklearn.exceptions import ConvergenceWarning

    from sensorimotor.training import ModelPair, save_pair

    got, name, history, samples, backend, params, error, seed, out = item
    tr = got["tr"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)
        pair = ModelPair.fit(tr, backend=backend, params=params, error=error, name=name, random_state=seed)
    pair.info.update(dataset=got["fingerprint"], sessions=sorted(set(tr.session.tolist())), samples=samples,
                     where=got["where"])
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


def _cost(tr: Any, backend: str, params: Any) -> float:
    """A pair's relative fitting cost, to start the large ones first: rows x weights of its two MLPs (an MLP
    without a width counts twice its inputs, a k-NN pair next to nothing)."""
    if backend != "mlp":
        return 0.0
    ins = {"forward": tr.forward_xy()[0].shape[1], "inverse": tr.inverse_xy()[0].shape[1]}
    outs = {"forward": tr.state_next.shape[1], "inverse": tr.motor_prev.shape[1]}
    return float(len(tr) * sum((params.hidden_layer_size or 2 * ins[r]) * (ins[r] + outs[r]) for r in ins))


def fit_pairs(run: Run, pairs: list[tuple[Any, ...]]) -> list[dict[str, Any]]:
    """Fit and save `pairs`, each (dataset, name, state, motor, history, files, samples, align, backend, params,
    error, seed, out); returns what the report says of each, in their order."""
    def of(p: tuple[Any, ...]) -> tuple[Any, ...]:  # what makes a training set: dataset, sets, ..., align
        dataset, _, state, motor, history, files, samples, align, *_ = p
        return dataset, state, motor, history, files, samples, align

    sets = list(dict.fromkeys(of(p) for p in pairs))
    loaded = dict(zip(sets, run.map(_load, sets, "training sets")))
    items, costs = [], []
    for p in pairs:
        _, name, _, _, history, _, samples, _, backend, params, error, seed, out = p
        got = loaded[of(p)]
        items.append((got, name, history, samples, backend, params, error, seed, out))
        costs.append(_cost(got["tr"], backend, params))
    order = sorted(range(len(items)), key=lambda i: (-costs[i], i))
    done = run.map(_train, [items[i] for i in order], "training pairs", info=lambda r: r["name"])
    by_index = dict(zip(order, done))
    return [by_index[i] for i in range(len(items))]


def a_models(cfg: Config, seed: int) -> dict[str, tuple[str, KnnParams | MlpParams, int, tuple[str, str]]]:
    """(a)'s pairs: name -> (backend, params, seed, (state, motor)). The first is the thesis' MLP; the others were
    tried beside it (more seeds, k-NN, and M = joint displacement as in the thesis' 4.3.3)."""
    mlp = replace(cfg.mlp, hidden_layer_size=cfg.a_hidden)
    out = {"a-mlp": ("mlp", mlp, seed, A_SETS)}
    out.update({f"a-mlp-seed{seed + i}": ("mlp", mlp, seed + i, A_SETS) for i in range(1, cfg.a_extra_seeds + 1)})
    out[f"a-knn{cfg.a_knn.n_neighbors}"] = ("knn", cfg.a_knn, seed, A_SETS)
    out["a-mlp-joint"] = ("mlp", mlp, seed, A_JOINT_SETS)
    return out


def _efference_mlp(cfg: Config) -> MlpParams:
    return replace(cfg.mlp, hidden_layer_size=cfg.efference_hidden)


def train(run: Run, cfg: Config, dataset: Path, files: dict[str, list[str]]) -> list[dict[str, Any]]:
    """The `models` stage: (a)'s pairs and (b)'s robot and teacher pairs of configurations A, B, C."""
    robot = tuple(files["robot"])

    def items(folder: Path) -> list[tuple[Any, ...]]:
        out = [(str(dataset), name, *sets, 1, robot, cfg.a_samples, None, backend, params, "euclidean",
                s, str(folder / name)) for name, (backend, params, s, sets) in a_models(cfg, run.seed).items()]
        # the efference copy's body map: the robot's arm joints -> its hand, on the same babbling (history 0)
        out.append((str(dataset), EFFERENCE_PAIR, *EFFERENCE_SETS, 0, robot, cfg.a_samples, None, "mlp",
                    _efference_mlp(cfg), "euclidean", run.seed, str(folder / EFFERENCE_PAIR)))
        samples = {"robot": cfg.robot_samples, "teacher": cfg.teacher_samples}
        for c, k in CONFIGS.items():
            for m in MOVERS:
                out.append((str(dataset), f"{m}-{c}", *B_SETS, k, tuple(files[m]), samples[m],
                            FULL_WINDOW.history, "mlp", cfg.mlp, cfg.error, run.seed, str(folder / f"{m}-{c}")))
        return out

    params = {"a": {k: list(v) for k, v in a_models(cfg, run.seed).items()}, "mlp": cfg.mlp, "error": cfg.error,
              "efference": [EFFERENCE_PAIR, EFFERENCE_SETS, _efference_mlp(cfg)],
              "samples": [cfg.a_samples, cfg.robot_samples, cfg.teacher_samples], "files": files}
    return run.stage("models", params, lambda folder: fit_pairs(run, items(folder)), deps=["dataset"])
