"""A Ctrl-C during an MLP fit inside an experiment stops `experiment run` with exit 130 and one line; the stage it
interrupted is not recorded as finished (scikit-learn's MLP alone would swallow it and the run would go on)."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
import types

import numpy as np

from sensorimotor.experiments import registry
from sensorimotor.experiments.runner import Outcome


def endless_fit_experiment(fitting: threading.Event):
    def run(r, cfg):
        def fit(folder):
            from sensorimotor.training import ForwardModel

            rng = np.random.default_rng(0)
            X, y = rng.normal(size=(400, 6)), rng.normal(size=(400, 3))
            model = ForwardModel(backend="mlp", max_iter=10**7, n_iter_no_change=10**7, tol=0.0, random_state=0)
            fitting.set()
            model.fit(X, y)  # only a Ctrl-C ends it
            (folder / "done").write_text("trained")
            return {"n_iter": int(model.n_iter_)}

        r.stage("models", {}, fit)
        return Outcome({}, "# fake\n", {"ok": True})

    return types.SimpleNamespace(name="fake-mlp", title="", thesis="", target="",
                                 config=lambda quick=False, seed=0: {}, run=run)


def test_ctrl_c_during_an_mlp_fit_stops_the_experiment(cli, tmp_path, monkeypatch):
    fitting = threading.Event()
    monkeypatch.setitem(registry.EXPERIMENTS, "fake-mlp", endless_fit_experiment(fitting))

    def ctrl_c():
        if fitting.wait(60):
            time.sleep(0.3)  # inside the Adam loop
            os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=ctrl_c, daemon=True).start()
    t0 = time.monotonic()
    res = cli("run", "fake-mlp", "-q", "-o", tmp_path / "x")
    assert fitting.is_set() and time.monotonic() - t0 < 30
    assert res.exit_code == 130, res.output
    assert res.output.strip().splitlines() == ["interrupted"] and "Traceback" not in res.output
    stages = tmp_path / "x" / "stages.json"
    assert not stages.exists() or "models" not in json.loads(stages.read_text())
    assert not (tmp_path / "x" / "models" / "done").exists()
