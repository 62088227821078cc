"""Dataset format 3 and every earlier format (tests/data/datasets, made by tests/data/make_old_datasets.sh).

- formats 1 and 2, written by the code of the commits that wrote them, open read-only and give the transitions
  that code gave (the stored .npz arrays: an independent computation, by the old code);
- `dataset upgrade` rewrites them as format 3 with the same transitions, and a dataset from the future is refused;
- a robot the code does not know adds columns (schema evolution), read with nulls for the earlier files by
  pyarrow, DuckDB and Polars with one glob per table; `merge` equals one `convert`.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from logfactory import JOINTS, write_log  # noqa: E402

from sensorimotor.datasets import ConvertConfig, convert  # noqa: E402
from sensorimotor.datasets import format as fmt  # noqa: E402
from sensorimotor.datasets.dataset import open_dataset  # noqa: E402
from sensorimotor.datasets.legacy import upgrade_dataset as upgrade  # noqa: E402
from sensorimotor.datasets.surgery import merge_datasets  # noqa: E402
from sensorimotor.datasets.validate import validate_dataset  # noqa: E402
from sensorimotor.errors import FormatVersionError  # noqa: E402

DATA = Path(__file__).parent.parent / "data" / "datasets"
#: (dataset folder, state, motor, where) of each stored expected array
EXPECTED = [("format1/babble", "hand_xyz", "arm_joints", None),
            ("format2/mixed", "hand_xyz", "hand_displacement", None),
            ("format2/mixed", "hand_xyz+arm_joints", "joint_velocity", "kind <> 'trajectory'")]


def _same(a: pa.Table, b: pa.Table) -> bool:
    """Equal schemas and values, NaN equal to NaN (pyarrow's `equals` says NaN != NaN)."""
    return a.schema == b.schema and json.dumps(a.to_pylist()) == json.dumps(b.to_pylist())


def _copy(rel: str, tmp_path: Path) -> Path:
    dst = tmp_path / rel.replace("/", "-")
    shutil.copytree(DATA / rel, dst)
    return dst


def _check_expected(root: Path, state: str, motor: str, where: str | None, npz: Path) -> None:
    want = np.load(npz, allow_pickle=False)
    tr = open_dataset(root).transitions(state, motor, 1, where=where)
    assert len(tr) == len(want["frame"]) > 10
    np.testing.assert_array_equal(tr.session.astype(str), want["session"])
    np.testing.assert_array_equal(tr.frame, want["frame"])
    for key in ("state_hist", "motor_prev", "state_next"):
        np.testing.assert_array_equal(getattr(tr, key), want[key])


@pytest.mark.parametrize("rel,state,motor,where", EXPECTED)
def test_earlier_formats_give_the_transitions_of_their_code(rel: str, state: str, motor: str, where: str | None,
                                                            tmp_path: Path) -> None:
    root = _copy(rel, tmp_path)
    before = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    ds = open_dataset(root)
    assert ds.info.version == int(rel[len("format")])
    _check_expected(root, state, motor, where, DATA / f"{rel}.{state}.{motor}.npz")
    assert validate_dataset(root) == []
    after = {p: p.read_bytes() for p in root.rglob("*") if p.is_file() and p.name != fmt.LOCK_FILE}
    assert after == before  # read-only: nothing rewritten


@pytest.mark.parametrize("rel", ["format1/babble", "format2/mixed"])
def test_earlier_formats_refuse_changes_in_one_line(rel: str, tmp_path: Path) -> None:
    root = _copy(rel, tmp_path)
    log = tmp_path / "x.mcap"
    write_log(log, n=20)
    with pytest.raises(FormatVersionError) as exc:
        convert(ConvertConfig((log,), root))
    msg = str(exc.value)
    assert "\n" not in msg and "read-only" in msg and f"sensorimotor dataset upgrade {root}" in msg
    assert f"sensorimotor-dataset/{rel[6]}" in msg and fmt.FORMAT_VERSION in msg


@pytest.mark.parametrize("rel,state,motor,where", EXPECTED)
def test_upgrade_round_trips(rel: str, state: str, motor: str, where: str | None, tmp_path: Path) -> None:
    src = _copy(rel, tmp_path)
    out = tmp_path / "ds3"
    info = upgrade(src, out)
    assert info.format_version == fmt.FORMAT_VERSION == json.loads((out / fmt.INFO_FILE).read_text())["format_version"]
    assert validate_dataset(out) == []
    _check_expected(out, state, motor, where, DATA / f"{rel}.{state}.{motor}.npz")
    old, new = open_dataset(src), open_dataset(out)
    assert new.info.robots == old.info.robots
    assert new.sessions.to_pylist() == old.sessions.to_pylist()
    assert new.segments.equals(old.segments)
    for sid in old.session_ids:
        # each file now holds its own robots' columns only; read in the dataset's schema, the values are the same
        assert _same(new.frames(sid), old.frames(sid).select(new.info.frames_schema.names))
        assert _same(new.markers(sid), old.markers(sid))
    # the upgraded dataset takes new sessions (it is of the current format)
    log = tmp_path / "x.mcap"
    write_log(log, n=20)
    assert len(convert(ConvertConfig((log,), out)).added) == 1
    # upgrading a current dataset again changes nothing that is read
    again = upgrade(out, tmp_path / "ds3b")
    assert again.robots == open_dataset(out).info.robots
    assert open_dataset(tmp_path / "ds3b").sessions.equals(open_dataset(out).sessions)


@pytest.mark.parametrize("found,words", [
    ("sensorimotor-dataset/4", ["sensorimotor-dataset/4", "newer", fmt.FORMAT_VERSION]),
    ("sensorimotor-dataset/0", ["'sensorimotor-dataset/0'", "not a sensorimotor-dataset version"]),
    (3, ["3", "not a sensorimotor-dataset version"]),
    ("sensorimotor-log/2", ["'sensorimotor-log/2'", "not a sensorimotor-dataset version"]),
])
def test_a_version_this_code_cannot_read_is_refused_in_one_line(found: object, words: list[str],
                                                                 tmp_path: Path) -> None:
    root = _copy("format2/mixed", tmp_path)
    data = json.loads((root / fmt.INFO_FILE).read_text())
    data["format_version"] = found
    (root / fmt.INFO_FILE).write_text(json.dumps(data))
    with pytest.raises(FormatVersionError) as exc:
        open_dataset(root)
    msg = str(exc.value)
    assert "\n" not in msg and str(root) in msg
    for w in words:
        assert w in msg
    if "newer" not in words:
        assert "newer" not in msg  # version 0 was once reported as "newer"


def test_a_robot_added_to_the_code_leaves_old_datasets_readable(tmp_path: Path, monkeypatch) -> None:
    """The measured bug: one more robot in the code made every dataset unreadable ("robots must be ...")."""
    from types import MappingProxyType

    from sensorimotor.recorder.log import schemas

    monkeypatch.setattr(schemas, "ROBOT_JOINTS", MappingProxyType({**schemas.ROBOT_JOINTS, "ur5": ("a", "b")}))
    root = _copy("format2/mixed", tmp_path)
    assert list(open_dataset(root).info.robots) == ["nao", "puma"]
    _check_expected(root, *EXPECTED[1][1:], DATA / "format2/mixed.hand_xyz.hand_displacement.npz")


def test_bad_robots_entry_names_the_robot_and_the_field(tmp_path: Path) -> None:
    root = _copy("format2/mixed", tmp_path)
    data = json.loads((root / fmt.INFO_FILE).read_text())
    data["robots"]["puma"]["columns"][0] = "pumajoint_position"
    (root / fmt.INFO_FILE).write_text(json.dumps(data))
    with pytest.raises(Exception) as exc:
        open_dataset(root)
    msg = str(exc.value)
    assert "\n" not in msg and "robot 'puma' columns must be ['puma_joint_position'" in msg
    assert "'pumajoint_position'" in msg


def _arm6_log(path: Path, seed: int) -> None:
    """A session of a robot the code does not know ("arm6", with the joints of the log factory)."""
    write_log(path, n=30, seed=seed, kind="teach", extra_metadata={
        "robot": "arm6", "robots": json.dumps({"arm6": list(JOINTS)})})


@pytest.fixture()
def logs(tmp_path: Path) -> dict[str, Path]:
    out = {"nao": tmp_path / "nao.mcap", "arm6": tmp_path / "arm6.mcap"}
    write_log(out["nao"], n=40, seed=1)
    _arm6_log(out["arm6"], seed=2)
    return out


def test_a_new_robot_adds_columns_read_with_nulls_by_pyarrow_duckdb_polars(logs: dict[str, Path],
                                                                           tmp_path: Path) -> None:
    root = tmp_path / "ds"
    convert(ConvertConfig((logs["nao"],), root))
    assert list(open_dataset(root).info.robots) == ["nao"]
    convert(ConvertConfig((logs["arm6"],), root))  # a robot the dataset has not seen yet
    ds = open_dataset(root)
    assert ds.info.robots["arm6"] == {"joints": list(JOINTS), "columns": [
        "arm6_joint_position", "arm6_joint_velocity", "arm6_joint_effort", "arm6_joint_command"]}
    assert "arm6_joint_position" in ds.info.features and validate_dataset(root) == []
    nao_sid, arm_sid = sorted(ds.session_ids, key=lambda s: not s.startswith("babble"))
    assert "arm6_joint_position" not in pq.read_schema(ds.part_file("frames", nao_sid)).names  # the earlier file
    glob = str(root / "frames" / "*" / "*.parquet")
    # pyarrow: one glob (a dataset of the folder), in the schema dataset.json gives
    import pyarrow.dataset as pds

    table = pds.dataset(root / "frames", format="parquet", partitioning="hive",
                        schema=ds.info.frames_schema.append(pa.field("session", pa.string()))).to_table()
    # duckdb: union_by_name
    import duckdb

    con = duckdb.connect()
    dd = con.execute(f"SELECT session, count(*) n, count(arm6_joint_position) a, count(joint_position) j "
                     f"FROM read_parquet('{glob}', union_by_name = true, hive_partitioning = true) "
                     "GROUP BY session ORDER BY session").fetchall()
    con.close()
    # polars: in the schema dataset.json gives, missing columns inserted as nulls
    import polars as pl

    schema = pl.from_arrow(ds.info.frames_schema.empty_table()).schema
    pf = pl.scan_parquet(glob, schema=schema, missing_columns="insert", hive_partitioning=True,
                         hive_schema={"session": pl.String}).group_by("session").agg(
        pl.len().alias("n"), pl.col("arm6_joint_position").is_not_null().sum().alias("a")).sort("session").collect()
    counts = {nao_sid: 40, arm_sid: 30}
    for sid, n in counts.items():
        rows = table.filter(pa.compute.equal(table.column("session"), sid))
        assert rows.num_rows == n
        assert rows.column("arm6_joint_position").null_count == (n if sid == nao_sid else 0)
    assert sorted(dd) == sorted([(nao_sid, 40, 0, 40), (arm_sid, 30, 30, 0)])
    assert dict(zip(pf["session"], zip(pf["n"], pf["a"]))) == {nao_sid: (40, 0), arm_sid: (30, 30)}
    # robot_joints: the moving robot's own joints, named by dataset.json
    tr = ds.transitions("hand_xyz", "robot_joints", 1, where=f"session = '{arm_sid}'")
    assert tr.motor_names == JOINTS and tr.motor_prev.shape[1] == 10 and len(tr) > 0
    q = ds.frames(arm_sid, ["frame", "arm6_joint_position"]).to_pydict()
    by_frame = dict(zip(q["frame"], q["arm6_joint_position"]))
    np.testing.assert_array_equal(tr.motor_prev, np.array([by_frame[f] for f in tr.frame]))


def _tables(root: Path) -> dict:
    ds = open_dataset(root)
    info = ds.info.to_json()
    info.pop("commit"), info.pop("created_with")
    return {"info": info, "sessions": ds.sessions.to_pylist(), "segments": ds.segments.to_pylist(),
            "stats": json.loads((root / fmt.STATS_FILE).read_text()),
            "frames": {s: json.dumps(ds.frames(s).to_pylist()) for s in ds.session_ids},
            "markers": {s: json.dumps(ds.markers(s).to_pylist()) for s in ds.session_ids},
            "files": sorted(str(p.relative_to(root)) for p in root.rglob("*.parquet"))}


def test_merge_equals_one_convert(logs: dict[str, Path], tmp_path: Path) -> None:
    convert(ConvertConfig((logs["arm6"],), tmp_path / "a"))
    convert(ConvertConfig((logs["nao"],), tmp_path / "b"))
    merge_datasets(tmp_path / "a", tmp_path / "b", tmp_path / "m")
    convert(ConvertConfig((logs["nao"], logs["arm6"]), tmp_path / "c"))
    merged, converted = _tables(tmp_path / "m"), _tables(tmp_path / "c")
    assert list(merged["info"]["robots"]) == ["nao", "arm6"]
    ms, cs = merged.pop("stats"), converted.pop("stats")
    assert merged == converted
    # stats: DuckDB's parallel aggregation may sum in another order, and its quantiles are approximate
    assert ms.keys() == cs.keys() == {*open_dataset(tmp_path / "c").info.joint_columns, "markers.xyz"}
    for feature, stats in ms.items():
        for key, values in stats.items():
            want = cs[feature][key]
            if key in ("count", "min", "max"):
                assert values == want
            else:
                span = np.nan_to_num(np.array(stats["max"], float) - np.array(stats["min"], float))
                np.testing.assert_allclose(np.array(values, float), np.array(want, float),
                                           atol=1e-9 if key in ("mean", "std") else 0.01 * span.max())


def test_merge_refuses_one_robot_name_with_other_joints(tmp_path: Path) -> None:
    write_log(tmp_path / "a.mcap", n=20, seed=1, extra_metadata={"robot": "arm6", "robots": json.dumps(
        {"arm6": list(JOINTS)})})
    order = (1, 0, *range(2, 10))
    renamed = [JOINTS[i] for i in order]
    write_log(tmp_path / "b.mcap", n=20, seed=2, extra_metadata={"robot": "arm6", "joints": json.dumps(renamed),
                                                                "robots": json.dumps({"arm6": renamed})})
    convert(ConvertConfig((tmp_path / "a.mcap",), tmp_path / "a"))
    convert(ConvertConfig((tmp_path / "b.mcap",), tmp_path / "b"))
    with pytest.raises(Exception) as exc:
        merge_datasets(tmp_path / "a", tmp_path / "b", tmp_path / "m")
    assert "robot 'arm6' has joints HeadPitch, HeadYaw" in str(exc.value) and "\n" not in str(exc.value)
    assert not (tmp_path / "m").exists()


def test_upgrade_and_a_future_dataset_on_the_cli(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    runner = CliRunner()
    src = _copy("format2/mixed", tmp_path)
    res = runner.invoke(app, ["dataset", "upgrade", str(src), "-o", str(tmp_path / "ds3")])
    assert res.exit_code == 0, res.output
    assert f"{fmt.FORMAT_VERSION}, 3 sessions, 231 frames" in res.output
    res = runner.invoke(app, ["dataset", "upgrade", str(src), "-o", str(tmp_path / "ds3")])
    assert res.exit_code == 2 and "--force" in res.output  # never over an existing folder unasked
    data = json.loads((src / fmt.INFO_FILE).read_text())
    data["format_version"] = "sensorimotor-dataset/9"
    (src / fmt.INFO_FILE).write_text(json.dumps(data))
    for args in (["dataset", "info", str(src)], ["dataset", "upgrade", str(src), "-o", str(tmp_path / "x")]):
        res = runner.invoke(app, args)
        lines = [ln for ln in res.output.splitlines() if ln.strip()]
        assert res.exit_code == 1 and len(lines) == 1 and "Traceback" not in res.output, res.output
        assert "sensorimotor-dataset/9, newer than" in lines[0] and fmt.FORMAT_VERSION in lines[0]


def test_export_lerobot_takes_any_robot_from_dataset_json(tmp_path: Path) -> None:
    from sensorimotor.datasets.lerobot import export_lerobot

    _arm6_log(tmp_path / "a.mcap", seed=3)
    convert(ConvertConfig((tmp_path / "a.mcap",), tmp_path / "ds"))
    info = export_lerobot(tmp_path / "ds", tmp_path / "lr")
    assert info["robot_type"] == "arm6"
    assert info["features"]["observation.state"] == {"dtype": "float32", "shape": [10], "names": list(JOINTS)}
    data = pq.read_table(tmp_path / "lr" / "data" / "chunk-000" / "file-000.parquet")
    want = open_dataset(tmp_path / "ds").frames(open_dataset(tmp_path / "ds").session_ids[0])
    np.testing.assert_array_equal(np.array(data.column("observation.state").to_pylist()),
                                  np.array(want.column("arm6_joint_position").to_pylist(), np.float32))


def test_convert_refuses_one_robot_name_with_other_joints_in_one_line(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    renamed = [JOINTS[i] for i in (1, 0, *range(2, 10))]
    _arm6_log(tmp_path / "a.mcap", seed=1)
    write_log(tmp_path / "b.mcap", n=20, seed=2, extra_metadata={"robot": "arm6", "joints": json.dumps(renamed),
                                                                "robots": json.dumps({"arm6": renamed})})
    res = CliRunner().invoke(app, ["convert", str(tmp_path / "a.mcap"), str(tmp_path / "b.mcap"), "-o",
                                   str(tmp_path / "ds"), "-q"])
    assert res.exit_code == 1 and "Traceback" not in res.output
    errors = [ln for ln in res.stderr.splitlines() if ln.startswith("error:")]
    assert errors[0] == (f"error: {tmp_path / 'b.mcap'}: robot 'arm6' has joints {', '.join(renamed)}, but the "
                         f"dataset's 'arm6' has {', '.join(JOINTS)}: one name, one robot")
    assert open_dataset(tmp_path / "ds").info.counts["sessions"] == 1  # the other file landed


def test_nao_puma_and_a_third_party_arm_in_one_dataset(tmp_path: Path) -> None:
    """Real recordings: a Nao babbling, a PUMA trajectory and an arm from a URDF file nobody here wrote
    (tests/data/low_cost_robot); every table read with one glob by DuckDB; merge equals one convert."""
    import duckdb

    from sensorimotor.recorder.loop.session import BabbleConfig, record_session
    from sensorimotor.recorder.behaviours.trajectory import TrajectoryConfig

    urdf = DATA.parent / "low_cost_robot" / "low_cost_robot.urdf"
    logs = [tmp_path / "nao.mcap", tmp_path / "puma.mcap", tmp_path / "arm.mcap"]
    record_session(BabbleConfig(duration=1.0, seed=0), logs[0])
    record_session(TrajectoryConfig(robot="puma", cycles=1, seed=0), logs[1])
    record_session(BabbleConfig(duration=2.0, seed=0, robot_file=str(urdf)), logs[2])
    convert(ConvertConfig(tuple(logs), tmp_path / "all"))
    ds = open_dataset(tmp_path / "all")
    assert list(ds.info.robots) == ["nao", "low_cost_robot", "puma"] and validate_dataset(tmp_path / "all") == []
    arm = ds.info.robots["low_cost_robot"]
    assert arm["columns"][0] == "low_cost_robot_joint_position" and len(arm["joints"]) >= 4
    con = duckdb.connect()
    for table, glob in (("frames", "frames/*/*.parquet"), ("markers", "markers/*/*.parquet"),
                        ("sessions", "sessions.parquet"), ("segments", "segments.parquet")):
        n = con.execute(f"SELECT count(*) FROM read_parquet('{tmp_path / 'all' / glob}', union_by_name = true)"
                        ).fetchone()[0]
        assert n == (ds.info.counts[table] if table != "sessions" else 3), table
    rows = con.execute(f"SELECT count(low_cost_robot_joint_position), count(puma_joint_position) FROM read_parquet("
                       f"'{tmp_path / 'all' / 'frames/*/*.parquet'}', union_by_name = true)").fetchone()
    con.close()
    sessions = {r["robot"]: r["frames"] for r in ds.sessions.to_pylist()}
    assert rows == (sessions["low_cost_robot"], sessions["puma"])
    sid = next(r["session"] for r in ds.sessions.to_pylist() if r["robot"] == "low_cost_robot")
    tr = ds.transitions("hand_xyz", "robot_joints", 1, where=f"session = '{sid}'")
    assert tr.motor_names == tuple(arm["joints"]) and len(tr) > 0
    # the same dataset built by merging one convert per robot
    for i, log in enumerate(logs):
        convert(ConvertConfig((log,), tmp_path / f"d{i}"))
    merge_datasets(tmp_path / "d0", tmp_path / "d1", tmp_path / "m01")
    merge_datasets(tmp_path / "m01", tmp_path / "d2", tmp_path / "m")
    merged, converted = _tables(tmp_path / "m"), _tables(tmp_path / "all")
    merged.pop("stats"), converted.pop("stats")
    assert merged == converted
