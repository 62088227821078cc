"""`sensorimotor.paths`: the checks every path taken from a file goes through (issue 9)."""

from __future__ import annotations

from pathlib import Path

import pytest

from sensorimotor.errors import DatasetError, OutputExistsError, UsageError
from sensorimotor.paths import check_component, check_replace, inside, is_sha256


@pytest.mark.parametrize("rel", ["../x", "a/../../x", "/etc/passwd", "", ".", "a/./b", "a/", "a\\..\\x", "a\x00b",
                                 "link/x", "link"])
def test_inside_refuses_what_leaves_the_root(rel: str, tmp_path: Path) -> None:
    root = tmp_path / "root"
    root.mkdir()
    (root / "link").symlink_to(tmp_path)
    with pytest.raises(DatasetError):
        inside(root, rel, "entry")


def test_inside_accepts_paths_below_the_root(tmp_path: Path) -> None:
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "inner").symlink_to(tmp_path / "a")  # a link that stays inside is fine
    assert inside(tmp_path, "a/inner/b.txt", "entry") == tmp_path / "a" / "inner" / "b.txt"
    assert inside(tmp_path, "frames/session=babble-3f2a9c01b7e4", "entry").name == "session=babble-3f2a9c01b7e4"


def test_hash_and_component_patterns() -> None:
    assert is_sha256("ab" * 32) and not is_sha256("AB" * 32) and not is_sha256("ab" * 32 + "\n")
    assert not is_sha256(None) and not is_sha256("../" + "a" * 61)
    assert check_component("hand_xyz+arm_joints-h1-knn5", "job name") == "hand_xyz+arm_joints-h1-knn5"
    for bad in ("../x", ".hidden", "a/b", "", "x\n", "a" * 201):
        with pytest.raises(UsageError, match="cannot be a file name"):
            check_component(bad, "job name")


def test_check_replace_rules(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "marker").write_text("")
    (tmp_path / "input").mkdir()
    is_mine = lambda p: (p / "marker").exists()  # noqa: E731
    assert check_replace(tmp_path / "new", force=False, kind="thing", is_kind=is_mine) == tmp_path / "new"
    with pytest.raises(OutputExistsError, match="pass --force"):
        check_replace(tmp_path / "mine", force=False, kind="thing", is_kind=is_mine)
    assert check_replace(tmp_path / "mine", force=True, kind="thing", is_kind=is_mine)
    with pytest.raises(UsageError, match="it is not a thing"):
        check_replace(tmp_path / "input", force=True, kind="thing", is_kind=is_mine)
    assert check_replace(tmp_path / "input", force=True, kind="thing", is_kind=is_mine, folder=True)  # empty
    for out, inputs, text in (("mine", ["mine"], "it is the input"), (".", ["input"], "it contains the input"),
                              ("mine/sub", ["mine"], "it is inside the input"), (".", [], "the working folder"),
                              ("..", [], "a parent of the working folder"), ("/", [], "the root folder")):
        with pytest.raises(UsageError, match=text):
            check_replace(out, force=True, kind="thing", is_kind=lambda p: True, inputs=inputs)
