"""The main job end to end through the root CLI: record -> convert -> train -> evaluate --execute -> replay."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from sensorimotor.cli import app


def test_record_convert_train_evaluate_replay(tmp_path):
    runner = CliRunner()

    def ok(*args):
        result = runner.invoke(app, [str(a) for a in args])
        assert result.exit_code == 0, result.output
        return result.output

    train, test = tmp_path / "train.mcap", tmp_path / "test.mcap"
    ok("record", "babble", "--duration", "40s", "--seed", "0", "-o", train, "-q")
    ok("record", "babble", "--duration", "20s", "--seed", "2", "-o", test, "-q")
    ds = tmp_path / "ds"
    ok("convert", train, test, "-o", ds, "--quiet")
    info = json.loads(ok("dataset", "info", ds, "--json"))
    assert info["counts"]["sessions"] == 2 and info["counts"]["frames"] == 1500
    model = tmp_path / "model"
    ok("train", ds, "--state", "hand_xyz", "--motor", "arm_joints", "--history", "0",
       "--where", "source_file = 'train.mcap'", "--split", "time", "-o", model, "-q")
    out = ok("evaluate", model, ds, "--where", "source_file = 'test.mcap'", "--execute")
    assert "executed" in out and "forward" in out
    rrd = tmp_path / "test.rrd"
    ok("replay", test, "--pair", model, "-o", rrd, "--quiet")
    assert rrd.stat().st_size > 10_000
