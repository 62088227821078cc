"""SQL filters cannot reach files, and a filter stored in an artifact is shown, not run (issue 9, DESIGN §11)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.datasets import open_dataset
from sensorimotor.datasets.sql import LOCKED_CONFIG
from sensorimotor.errors import UsageError

SECRET = "7364"  # what a hostile filter tries to read


def _secret(tmp_path: Path) -> Path:
    path = tmp_path / "victim" / "secret.txt"
    path.write_text(SECRET)
    return path


def _reading(secret: Path) -> list[str]:
    return [f"frame = (SELECT content FROM read_text('{secret}'))::INT",
            f"EXISTS (SELECT 1 FROM read_text('{secret}') WHERE content LIKE '7%')",
            f"frame IN (SELECT column0 FROM read_csv('{secret}', header = false))",
            f"arm = 'left' OR (SELECT count(*) FROM glob('{secret.parent}/*')) > 0"]


def test_where_cannot_read_files(small_dataset: Path, tmp_path: Path, outside) -> None:
    secret = _secret(tmp_path)
    guard = outside(small_dataset)
    ds = open_dataset(small_dataset)
    for where in _reading(secret):
        with pytest.raises(UsageError) as exc:
            ds.select(where)
        text = str(exc.value)
        assert "disabled by configuration" in text and SECRET not in text.replace(str(secret), "")
        assert "\n" not in text
    guard.assert_unchanged()


def test_where_cannot_be_several_statements_or_change_the_settings(small_dataset: Path, tmp_path: Path,
                                                                  outside) -> None:
    guard = outside(small_dataset)
    target = tmp_path / "written.csv"
    ds = open_dataset(small_dataset)
    for where in (f"TRUE) ORDER BY 1; COPY (SELECT 42) TO '{target}'; SELECT 1 WHERE (TRUE",
                  "TRUE); SET enable_external_access = true; SELECT 1 WHERE (TRUE"):
        with pytest.raises(UsageError, match="one boolean expression, not several statements"):
            ds.select(where)
    assert not target.exists()
    assert LOCKED_CONFIG["lock_configuration"] is True
    assert len(ds.select("arm = 'left'")) == 3  # an ordinary filter still works
    guard.assert_unchanged()


def test_train_where_reading_a_file_is_one_line(small_dataset: Path, tmp_path: Path, outside, one_line) -> None:
    secret = _secret(tmp_path)
    guard = outside(small_dataset, tmp_path / "m")
    res = CliRunner().invoke(app, ["train", "--dataset", str(small_dataset), "--state", "hand_xyz", "--motor",
                                   "arm_targets", "--where", _reading(secret)[0], "-o", str(tmp_path / "m"), "-q"])
    line = one_line(res, 2, "invalid where", "file system operations are disabled by configuration")
    assert SECRET not in line.replace(str(secret), "")
    assert not (tmp_path / "m").exists()
    guard.assert_unchanged()


@pytest.fixture()
def model(small_dataset: Path, tmp_path: Path) -> Path:
    out = tmp_path / "model"
    res = CliRunner().invoke(app, ["train", "--dataset", str(small_dataset), "--state", "hand_xyz", "--motor",
                                   "arm_targets", "--k", "3", "--where", "arm = 'left'", "--test-fraction", "0.34",
                                   "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    return out


def _store_where(model: Path, where: str) -> None:
    meta = json.loads((model / "pair.json").read_text())
    meta["info"]["job"]["where"] = where
    (model / "pair.json").write_text(json.dumps(meta))


def test_stored_where_is_shown_not_run(model: Path, small_dataset: Path, tmp_path: Path, outside, one_line,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    secret = _secret(tmp_path)
    hostile = _reading(secret)[1]
    _store_where(model, hostile)
    ran: list[str | None] = []
    from sensorimotor.datasets.dataset import Dataset

    real = Dataset.select
    monkeypatch.setattr(Dataset, "select", lambda self, where: ran.append(where) or real(self, where))
    guard = outside(small_dataset, model)
    res = CliRunner().invoke(app, ["evaluate", str(model), "--dataset", str(small_dataset), "-q"])
    line = one_line(res, 2, "(stored in its pair.json: shown, not run)", "pass it again: --where",
                    "(or --where TRUE for every frame)")
    assert repr(hostile) in line and ran == []  # shown (quoted), never given to DuckDB
    res = CliRunner().invoke(app, ["evaluate", str(model), "--dataset", str(small_dataset), "--where", hostile, "-q"])
    one_line(res, 2, "invalid where", "disabled by configuration")  # passed again: run, and still contained
    assert ran == [hostile]
    guard.assert_unchanged()


def test_stored_where_passed_again_gives_the_held_out_part(model: Path, small_dataset: Path) -> None:
    runner = CliRunner()
    res = runner.invoke(app, ["evaluate", str(model), "--dataset", str(small_dataset), "--where", "arm = 'left'"])
    assert res.exit_code == 0 and "held-out" in res.stdout, res.output
    res = runner.invoke(app, ["evaluate", str(model), "--dataset", str(small_dataset), "--where", "TRUE"])
    assert res.exit_code == 0 and "all selected" in res.stdout, res.output


@pytest.mark.parametrize("job, expected", [
    ({"where": 5}, "the where in its pair.json is not text"),
    ({"split": "sideways"}, "split 'sideways' is unknown"),
    ({"seed": "0; rm -rf /"}, "seed must be int"),
    ({"test_fraction": 7}, "test_fraction must be between 0 and 1"),
], ids=["where-type", "split", "seed", "fraction"])
def test_stored_job_values_are_checked(job: dict, expected: str, model: Path, small_dataset: Path,
                                       one_line) -> None:
    meta = json.loads((model / "pair.json").read_text())
    meta["info"]["job"].update(job)
    meta["info"]["job"]["where"] = job.get("where")
    (model / "pair.json").write_text(json.dumps(meta))
    res = CliRunner().invoke(app, ["evaluate", str(model), "--dataset", str(small_dataset), "-q"])
    one_line(res, 1, expected)
