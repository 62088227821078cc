"""pair.json as a typed record (`PairInfo`), and `save_pair` replacing a pair atomically (killed at every file
operation, the folder holds the old pair or the new one)."""

from __future__ import annotations

import json
import os
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from sensorimotor.errors import ArtifactError
from sensorimotor.training import ModelPair, load_pair, save_pair
from sensorimotor.training._artifacts import FORMAT_VERSION, PAIR_FORMAT, PairInfo, read_pair_info


def _pair(make_transitions, name: str, seed: int) -> ModelPair:
    tr = make_transitions(200, history=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pair = ModelPair.fit(tr, backend="knn", params={"n_neighbors": 3}, error="euclidean", random_state=seed,
                             name=name)
    pair.info.update(dataset="fp-1", sessions=["babble-000000000000"], metrics={"forward_mean": 0.5})
    return pair


@pytest.fixture()
def saved(tmp_path: Path, make_transitions) -> Path:
    return save_pair(_pair(make_transitions, "old", 0), tmp_path / "m")


def test_pair_json_round_trips_through_the_record(saved: Path) -> None:
    raw = json.loads((saved / "pair.json").read_text())
    assert raw["format_version"] == f"{PAIR_FORMAT}/{FORMAT_VERSION}" == "sensorimotor-pair/1"
    info = read_pair_info(saved)
    assert isinstance(info, PairInfo) and info.name == "old" and info.backend == "knn"
    assert info.encode() == raw
    assert PairInfo.decode(info.encode(), saved / "pair.json") == info


def test_the_older_integer_version_reads_as_version_1(saved: Path) -> None:
    raw = json.loads((saved / "pair.json").read_text())
    raw["format_version"] = 1
    (saved / "pair.json").write_text(json.dumps(raw))
    assert load_pair(saved).name == "old"


@pytest.mark.parametrize("edit,words", [
    (lambda d: d.update(extra=1), ["unknown key 'extra'", "a pair.json holds spec, backend, error, files, name"]),
    (lambda d: d.update(format_version="sensorimotor-pair/2"), ["sensorimotor-pair/2, newer", "sensorimotor-pair/1"]),
    (lambda d: d.update(format_version=0), ["format version 0, which is not a sensorimotor-pair version"]),
    (lambda d: d.update(format_version="sensorimotor-dataset/1"), ["not a sensorimotor-pair version"]),
    (lambda d: d.pop("backend"), ["the required key 'backend' is missing"]),
    (lambda d: d.pop("format_version"), ["has no format version", "sensorimotor-pair/1"]),
])
def test_a_bad_pair_json_is_one_line(saved: Path, edit, words: list[str]) -> None:
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    raw = json.loads((saved / "pair.json").read_text())
    edit(raw)
    (saved / "pair.json").write_text(json.dumps(raw))
    with pytest.raises(ArtifactError) as exc:
        load_pair(saved)
    msg = str(exc.value)
    assert "\n" not in msg and str(saved / "pair.json") in msg
    for w in words:
        assert w in msg
    res = CliRunner().invoke(app, ["evaluate", str(saved), str(saved)])
    assert res.exit_code != 0 and "Traceback" not in res.output


#: audit events of file operations (reads too: a kill while hashing counts)
_FILE_EVENTS = {"open", "os.rename", "os.replace", "os.remove", "os.unlink", "os.rmdir", "os.mkdir",
                "shutil.rmtree", "os.link", "os.symlink", "ctypes.call_function", "tempfile.mkdtemp",
                "os.truncate", "os.chmod"}


def _killed_at(n: int, pair: ModelPair, target: Path) -> int:
    """Run save_pair(pair, target, overwrite) in a forked child that dies (os._exit) at its n-th file
    operation; returns the child's exit status (0: it finished before the n-th)."""
    pid = os.fork()
    if pid == 0:  # the child: no cleanup runs at the kill, like SIGKILL
        count = [0]

        def hook(event: str, args: tuple) -> None:
            if event in _FILE_EVENTS:
                count[0] += 1
                if count[0] == n:
                    os._exit(9)

        try:
            sys.addaudithook(hook)
            save_pair(pair, target, overwrite=True)
        except BaseException:
            os._exit(3)
        os._exit(0)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def test_killing_save_at_every_file_operation_leaves_the_old_or_the_new_pair(tmp_path: Path,
                                                                             make_transitions) -> None:
    old, new = _pair(make_transitions, "old", 0), _pair(make_transitions, "new", 1)
    target = tmp_path / "m"
    save_pair(old, target)
    save_pair(new, tmp_path / "warm-up")  # every lazy import done before the counting starts
    seen = {"old": 0, "new": 0}
    for n in range(1, 500):
        code = _killed_at(n, new, target)
        assert code in (0, 9)
        name = load_pair(target).name  # loads, hashes verified: one whole pair, never a mix or nothing
        seen[name] += 1
        if code == 0:
            assert name == "new"
            break
        if name == "new":  # the swap happened: put the old one back for the next kill point
            save_pair(old, target, overwrite=True)
    else:
        pytest.fail("save_pair did not finish within 500 file operations")
    assert seen["old"] > 5 and seen["new"] >= 1  # kills before and after the swap were both tried
    # what a kill leaves besides the pair is a hidden temp folder beside it (".m.<random>"), nothing else
    assert {p.name for p in tmp_path.iterdir() if not p.name.startswith(".m.")} == {"m", "warm-up"}
    np.testing.assert_array_equal(load_pair(target).covariance, new.covariance)
