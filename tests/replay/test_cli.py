"""The `replay` command on a bare Typer app: outputs, overwrite rules, one-line errors."""

from __future__ import annotations

import socket

import pytest
import typer
from typer.testing import CliRunner

from sensorimotor.replay.cli import register


@pytest.fixture(scope="module")
def app():
    app = typer.Typer()
    register(app)

    @app.callback()
    def _root() -> None:
        """test root"""

    return app


def run(app, *args):
    return CliRunner().invoke(app, ["replay", *map(str, args)])


def test_help_has_examples(app):
    r = run(app, "--help")
    assert r.exit_code == 0 and "Examples" in r.output and "--serve" in r.output


def test_default_output_next_to_input_and_force(app, replay_data, tmp_path):
    a, _, _, _ = replay_data
    src = tmp_path / "x.mcap"
    src.write_bytes(a.read_bytes())
    r = run(app, src, "-q")
    assert r.exit_code == 0, r.output
    assert (tmp_path / "x.rrd").is_file()
    r = run(app, src)
    assert r.exit_code == 2 and "--force" in r.output and len(r.output.strip().splitlines()) == 1
    assert run(app, src, "--force").exit_code == 0


def test_unknown_session_lists_ids(app, replay_data, tmp_path):
    from sensorimotor.datasets import open_dataset

    _, _, ds_dir, _ = replay_data
    r = run(app, ds_dir, "--session", "babble-000000000000", "-o", tmp_path / "o.rrd")
    assert r.exit_code == 2
    assert "babble-000000000000" in r.output and all(s in r.output for s in open_dataset(ds_dir).session_ids)
    assert len(r.output.strip().splitlines()) == 1 and not (tmp_path / "o.rrd").exists()


def test_model_with_features_the_session_lacks(app, replay_data, tmp_path):
    """A pair on the hand-object set (object `box_1`), replayed on a session without that object."""
    from sensorimotor.datasets import ConvertConfig, convert
    from sensorimotor.recorder.loop.session import BabbleConfig, record_session

    right = tmp_path / "right.mcap"
    record_session(BabbleConfig(arm="right", duration=1.0, seed=2), right)
    ds = tmp_path / "ds"
    convert(ConvertConfig(inputs=(right,), out=ds))
    import numpy as np

    from sensorimotor.datasets.transitions import Transitions
    from sensorimotor.training import ModelPair, save_pair

    # A consistent artifact (its estimators match its spec: loading re-validates them) whose state set needs
    # an object the session does not have.
    rng = np.random.default_rng(0)
    n = 50
    tr = Transitions("hand_object", "arm_targets", 1, "box_1", rng.normal(size=(n, 1, 4)), rng.normal(size=(n, 4)),
                     rng.normal(size=(n, 4)), np.array(["babble-000000000000"] * n, dtype=object),
                     np.arange(n, dtype=np.int64))
    bad = save_pair(ModelPair.fit(tr, backend="knn", params={"n_neighbors": 3}), tmp_path / "bad_model")
    r = run(app, ds, "-m", bad, "-o", tmp_path / "o.rrd")
    assert r.exit_code == 2 and len(r.output.strip().splitlines()) == 1, r.output
    assert "bad_model" in r.output and "cannot be replayed" in r.output and "box_1" in r.output
    assert not (tmp_path / "o.rrd").exists()


def test_unreadable_inputs(app, tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_text("not mcap")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    for path, words in ((junk, "MCAP"), (empty, "empty"), (tmp_path / "missing.mcap", "no such")):
        r = run(app, path, "-o", tmp_path / "o.rrd")
        assert r.exit_code == 1, r.output
        assert words in r.output and len(r.output.strip().splitlines()) == 1
    r = run(app, junk, "--spawn", "--serve")
    assert r.exit_code == 2


def test_truncated_mcap(app, replay_data, tmp_path):
    a, _, _, _ = replay_data
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(a.read_bytes()[: a.stat().st_size // 2])
    r = run(app, cut, "-o", tmp_path / "o.rrd")
    assert r.exit_code == 1 and str(cut) in r.output and len(r.output.strip().splitlines()) == 1


def test_serve_binds_loopback_only(replay_data):
    """--serve's gRPC server listens on 127.0.0.1 (and nothing else)."""
    from sensorimotor.replay.recording import ReplayConfig, replay

    a, _, _, _ = replay_data
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    res = replay(ReplayConfig(a, mode="serve", port=port))
    try:
        assert res.url == f"rerun+http://127.0.0.1:{port}/proxy"
        with socket.create_connection(("127.0.0.1", port), timeout=5):
            pass
        with open("/proc/net/tcp") as f:
            listening = [line.split() for line in f.readlines()[1:] if line.split()[3] == "0A"]
        mine = [row[1] for row in listening if int(row[1].split(":")[1], 16) == port]
        assert mine and all(addr.startswith("0100007F:") for addr in mine), mine
    finally:
        for rec in res.streams:
            rec.disconnect()
