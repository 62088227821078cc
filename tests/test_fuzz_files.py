"""A seeded mutation pass over the files other people hand us (issue 9, DESIGN §11), beside the damaged-MCAP
tests of the log reader: dataset.json, sessions.parquet and the change journal of a real dataset, and the
pair.json of a real artifact.

Every mutation must give either success or one project error of one line, never another exception (a
traceback on the CLI), and nothing outside the temp root may change. Each mutation is drawn from a numpy
Generator seeded with its number, so a failure names the seed that reproduces it.
"""

from __future__ import annotations

import collections
import copy
import json
import shutil
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

sys.path.insert(0, str(Path(__file__).parent / "datasets"))  # the logfactory helper

from logfactory import write_log  # noqa: E402

from sensorimotor.datasets import (ConvertConfig, convert, export_lerobot, merge_datasets,  # noqa: E402
                                   open_dataset, remove_sessions, validate_dataset)
from sensorimotor.datasets import format as fmt  # noqa: E402
from sensorimotor.errors import SensorimotorError  # noqa: E402

N = 30  # mutations per kind of file

HOSTILE: list[Any] = [None, -1, 0, 10**20, -(10**20), 1e308, float("nan"), True, "", "../victim", "/etc",
                      "../../victim/notes", "x" * 5000, "[red]x[/]\x1b[2J", [], {}, [1, "a", None], {"a": [1]},
                      "sensorimotor-dataset/1", "babble-000000000000", "ab" * 32, 3.5, "25"]


def _pick(rng: np.random.Generator, items: list[Any]) -> Any:
    return copy.deepcopy(items[int(rng.integers(len(items)))])


def _paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys/indices) into a JSON document."""
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc[:12]):
            out += _paths(v, (*prefix, i))
    return out


def mutate_json(text: str, rng: np.random.Generator) -> str:
    """One to three structural mutations (delete, replace with a hostile value, duplicate), or a raw one."""
    if rng.random() < 0.2:
        raw = bytearray(text.encode())
        if rng.random() < 0.5:
            return raw[: int(rng.integers(len(raw)))].decode(errors="replace")
        for _ in range(int(rng.integers(1, 8))):
            raw[int(rng.integers(len(raw)))] = int(rng.integers(256))
        return raw.decode(errors="replace")
    doc = json.loads(text)
    for _ in range(int(rng.integers(1, 4))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            return json.dumps(_pick(rng, HOSTILE))
        path = paths[int(rng.integers(len(paths)))]
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        key = path[-1]
        op = rng.random()
        if op < 0.3 and isinstance(parent, dict):
            del parent[key]
        elif op < 0.4 and isinstance(parent, list):
            parent.append(copy.deepcopy(parent[key]))
        else:
            parent[key] = _pick(rng, HOSTILE)
    return json.dumps(doc, allow_nan=True)


def _outcome(fn: Callable[[], Any], seed: int, what: str) -> str:
    try:
        fn()
    except SensorimotorError as exc:
        assert "\n" not in str(exc), (seed, what, str(exc))
        return "refused"
    except Exception as exc:  # noqa: BLE001 - the point of the test
        pytest.fail(f"seed {seed}: {what} raised {type(exc).__name__}: {exc}")
    return "ok"


def _read_everything(root: Path) -> None:
    ds = open_dataset(root)
    ds.segments
    for sid in ds.session_ids:
        ds.session_row(sid)
        ds.frames(sid)
        ds.markers(sid)
    ds.select("arm = 'left'")
    if ds.session_ids:
        ds.transitions("hand_xyz", "arm_joints", 1)


def _exercise_dataset(root: Path, work: Path, seed: int, *, write: bool) -> list[str]:
    problems = validate_dataset(root)
    assert all(isinstance(p, str) and "\n" not in p for p in problems), (seed, problems)
    outcomes = [_outcome(lambda: _read_everything(root), seed, "reading")]
    if write:
        outcomes.append(_outcome(lambda: export_lerobot(root, work / "lr"), seed, "export"))
        outcomes.append(_outcome(lambda: merge_datasets(root, root, work / "merged"), seed, "merge"))
        ids: list[str] = []
        outcomes.append(_outcome(lambda: ids.extend(open_dataset(root).session_ids), seed, "ids"))
        if ids:
            outcomes.append(_outcome(lambda: remove_sessions(root, ids[:1]), seed, "remove"))
        outcomes.append(_outcome(lambda: convert(ConvertConfig((NEW_LOG,), root)), seed, "convert"))
    return outcomes


NEW_LOG = Path()  # a log to convert into each mutated dataset (set by the `base` fixture)


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Path:
    global NEW_LOG
    folder = tmp_path_factory.mktemp("fuzz")
    write_log(folder / "a.mcap", n=20, seed=1)
    write_log(folder / "b.mcap", n=20, seed=2, arm="right")
    NEW_LOG = folder / "new.mcap"
    write_log(NEW_LOG, n=20, seed=3)
    convert(ConvertConfig((folder / "a.mcap", folder / "b.mcap"), folder / "ds"))
    return folder / "ds"


def _run(base: Path, top: Path, seed: int, mutate: Callable[[Path, np.random.Generator], None], outside,
         *, write: bool) -> list[str]:
    """Copy the base dataset into `top/s<seed>`, mutate it, exercise it, check what lies outside, clean up."""
    rng = np.random.default_rng(seed)
    folder = top / f"s{seed}"
    root, work = folder / "ds", folder / "work"
    shutil.copytree(base, root)
    work.mkdir()
    mutate(root, rng)
    guard = outside(root, work)
    outcomes = _exercise_dataset(root, work, seed, write=write)
    guard.assert_unchanged()
    shutil.rmtree(folder)
    return outcomes


def _mutate_info(root: Path, rng: np.random.Generator) -> None:
    path = root / fmt.INFO_FILE
    path.write_text(mutate_json(path.read_text(), rng))


def _mutate_sessions(root: Path, rng: np.random.Generator) -> None:
    path = root / fmt.SESSIONS_FILE
    if rng.random() < 0.15:
        data = bytearray(path.read_bytes())
        cut = int(rng.integers(len(data)))
        path.write_bytes(bytes(data[:cut]) if rng.random() < 0.5 else bytes(data[:cut]) + b"\x00" * 64)
        return
    t = pq.read_table(path)
    for _ in range(int(rng.integers(1, 4))):
        i = int(rng.integers(t.num_columns))
        field = t.schema.field(i)
        values = t.column(i).to_pylist()
        row = int(rng.integers(len(values)))
        if pa.types.is_string(field.type):
            values[row] = _pick(rng, [v for v in HOSTILE if v is None or isinstance(v, str)])
        elif pa.types.is_integer(field.type):
            values[row] = _pick(rng, [None, -1, 0, 2**62, -(2**62), 10**9])
        elif pa.types.is_floating(field.type):
            values[row] = _pick(rng, [None, -1.0, 0.0, float("nan"), float("inf"), 1e308])
        elif pa.types.is_boolean(field.type):
            values[row] = _pick(rng, [None, True, False])
        else:  # list columns
            values[row] = _pick(rng, [None, [], ["../x", "[red]"]])
        nullable = pa.field(field.name, field.type, nullable=True)  # what a careless writer may leave
        t = t.set_column(i, nullable, pa.array(values, field.type))
    pq.write_table(t, path)


_ENTRIES = ["frames/session={sid}", "markers/session={sid}", "models/{sha}.xml", "../victim", "frames/../../victim",
            "/etc", "frames/session=../../victim", "", None, 7, ["x"]]


def _mutate_journal(root: Path, rng: np.random.Generator) -> None:
    ds = open_dataset(root)
    sid = ds.session_ids[int(rng.integers(len(ds.session_ids)))]
    sha = ds.session_row(sid)["mjcf_sha256"]
    txn = root / fmt.TXN_DIR
    (txn / "trash").mkdir(parents=True)
    (txn / "backup").mkdir()

    def entry() -> Any:
        e = _pick(rng, _ENTRIES)
        return e.format(sid=sid, sha=sha) if isinstance(e, str) else e

    plan: Any = {"added": [entry() for _ in range(int(rng.integers(0, 3)))],
                 "removed": [[entry(), _pick(rng, ["trash/0", "trash/1", "../x", "trash/../../victim", 5])]
                             for _ in range(int(rng.integers(0, 3)))],
                 "created_tables": [_pick(rng, ["sessions.parquet", "stats.json", "../victim/notes.txt", 3])
                                    for _ in range(int(rng.integers(0, 2)))]}
    for rel, trash in plan["removed"]:  # do what an interrupted remove would have done, where it can
        if isinstance(rel, str) and rel.startswith(("frames/session=", "markers/session=")) and trash == "trash/0" \
                and (root / rel).is_dir() and not (txn / "trash" / "0").exists():
            (root / rel).rename(txn / "trash" / "0")
    text = json.dumps(plan)
    if rng.random() < 0.3:
        text = mutate_json(text, rng)
    (txn / "txn.json").write_text(text)


@pytest.mark.parametrize("kind, mutate, write", [("dataset.json", _mutate_info, True),
                                                  ("sessions.parquet", _mutate_sessions, True),
                                                  ("journal", _mutate_journal, True)])
def test_mutated_datasets_give_success_or_one_line(kind: str, mutate, write: bool, base: Path, tmp_path: Path,
                                                   outside) -> None:
    outcomes = [o for seed in range(N) for o in _run(base, tmp_path, seed, mutate, outside, write=write)]
    # The pass exercises both sides: some mutations are harmless, most are refused.
    assert "ok" in outcomes and "refused" in outcomes, (kind, collections.Counter(outcomes))


def test_mutated_pair_json_gives_success_or_one_line(tmp_path: Path, outside) -> None:
    from sensorimotor.training import ModelPair, load_pair, save_pair

    rng0 = np.random.default_rng(0)
    n = 120
    from sensorimotor.datasets.transitions import Transitions

    tr = Transitions("hand_xyz", "arm_joints", 1, None, rng0.normal(size=(n, 1, 3)), rng0.normal(size=(n, 4)),
                     rng0.normal(size=(n, 3)), np.array(["babble-000000000000"] * n, dtype=object),
                     np.arange(n, dtype=np.int64))
    outcomes = []
    for backend in ("knn", "mlp"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pair = ModelPair.fit(tr, backend=backend, params={"n_neighbors": 3, "max_iter": 5},
                                 error="mahalanobis", random_state=0)
        good = save_pair(pair, tmp_path / f"good-{backend}")
        for seed in range(N):
            rng = np.random.default_rng(seed)
            work = tmp_path / f"m-{backend}-{seed}"
            shutil.copytree(good, work)
            (work / "pair.json").write_text(mutate_json((good / "pair.json").read_text(), rng))
            guard = outside(work)

            def use() -> None:
                loaded = load_pair(work)
                loaded.simulate_transitions(tr)
                loaded.predict_forward(tr.state_hist, tr.motor_prev)

            outcomes.append(_outcome(use, seed, f"{backend} pair.json"))
            guard.assert_unchanged()
            shutil.rmtree(work)
    assert "ok" in outcomes and "refused" in outcomes, outcomes


# -- amplification: small files that would decode to gigabytes (issue 16 item 3) ------------------------------
def _empty_markers(n: int) -> bytes:
    """A `/vision/markers` payload of `n` empty MarkerObservation entries (field 4, length 0: 2 bytes each)."""
    return b"\x22\x00" * n


@pytest.mark.parametrize("entries", [25_000_000, 3])
def test_a_markers_message_with_more_entries_than_the_session_has_markers_is_refused(entries: int, tmp_path: Path,
                                                                                     outside) -> None:
    from typer.testing import CliRunner

    from sensorimotor.cli import app
    from sensorimotor.recorder.inspect import inspect_file

    path = tmp_path / "bomb.mcap"
    write_log(path, n=4, raw_markers={2: _empty_markers(entries)})  # the session has 2 markers
    if entries > 1000:
        assert path.stat().st_size < 400_000  # 50 MB of entries on the wire, a few hundred KB on disk
    guard = outside(tmp_path / "ds")
    res = CliRunner().invoke(app, ["convert", str(path), "-o", str(tmp_path / "ds"), "-q"])
    if entries > 1000:  # refused on its size, before it is decoded
        reason = (f"message on /vision/markers at 80000000 ns is {2 * entries:,} bytes, over the limit of "
                  f"{4096 + 256 * 2:,} bytes (a frame holds at most 2 markers)")
    else:  # small enough to decode: refused on its count
        reason = "message on /vision/markers at 80000000 ns holds 3 marker observations, more than the session's 2 markers"
    # convert names the file and the reason in one line, then (as for any failed file) the count of failures
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert res.stderr.splitlines()[0] == f"error: {path}: {reason}"
    report = inspect_file(path)
    assert not report.complete and report.problem == f"damaged: {reason}; the data before it is readable"
    assert report.frames == 3  # the joint states of frames 0-2 precede the damaged markers message of frame 2
    guard.assert_unchanged()
    assert not (tmp_path / "ds").exists()


# -- rows: a small table that would load as millions of rows (issue 16 item 4) -------------------------------
def _repeat_first_row(path: Path, rows: int, per_group: int = 10_000) -> None:
    """Rewrite the Parquet table at `path` as `rows` copies of its first row, written a row group at a time."""
    t = pq.read_table(path)
    block = t.take(pa.array(np.zeros(per_group, np.int64)))
    with pq.ParquetWriter(path, t.schema, compression="zstd") as w:
        for _ in range(rows // per_group):
            w.write_table(block)


@pytest.mark.parametrize("counts_too", [False, True])
def test_a_sessions_table_of_a_million_identical_rows_is_refused_before_it_is_loaded(counts_too: bool, base: Path,
                                                                                      tmp_path: Path, outside,
                                                                                      one_line) -> None:
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    root = tmp_path / "ds"
    shutil.copytree(base, root)
    path = root / fmt.SESSIONS_FILE
    first = pq.read_table(path).column("session")[0].as_py()
    _repeat_first_row(path, 1_000_000)
    if counts_too:  # dataset.json edited to agree: the duplicated ids give it away
        info = json.loads((root / fmt.INFO_FILE).read_text())
        info["counts"]["sessions"] = 1_000_000
        (root / fmt.INFO_FILE).write_text(json.dumps(info))
    guard = outside()
    res = CliRunner().invoke(app, ["dataset", "info", str(root)])
    if counts_too:
        want = f"error: {str(path)!r}: session id {first!r} appears 1,000,000 times: the dataset is damaged (each " \
               "session is one row)"
    else:
        want = f"error: {str(path)!r} holds 1,000,000 rows but dataset.json counts 2 sessions: the dataset is damaged " \
               "(run `sensorimotor dataset validate`)"
    assert one_line(res, 1) == want
    guard.assert_unchanged()


def test_duplicated_session_ids_and_a_segments_count_that_differs_are_a_damaged_dataset(base: Path, tmp_path: Path,
                                                                                       outside) -> None:
    root = tmp_path / "ds"
    shutil.copytree(base, root)
    guard = outside(root)
    t = pq.read_table(root / fmt.SESSIONS_FILE)
    pq.write_table(t.take([0, 0]), root / fmt.SESSIONS_FILE)  # two rows, as dataset.json counts, one id twice
    with pytest.raises(SensorimotorError, match=r"session id '[a-z]+-[0-9a-f]{12}' appears 2 times"):
        open_dataset(root).sessions
    pq.write_table(t, root / fmt.SESSIONS_FILE)
    seg = pq.read_table(root / fmt.SEGMENTS_FILE)
    extra = pa.Table.from_pylist([{"session": t.column("session")[0].as_py(), "segment": 0, "start_frame": 0,
                                   "end_frame": 1, "action": "reach", "target": None, "episode": 0}] * 3,
                                 fmt.SEGMENTS_SCHEMA)
    pq.write_table(pa.concat_tables([seg.cast(fmt.SEGMENTS_SCHEMA), extra]), root / fmt.SEGMENTS_FILE)
    n = json.loads((root / fmt.INFO_FILE).read_text())["counts"]["segments"]
    with pytest.raises(SensorimotorError, match=rf"holds {n + 3:,} rows but dataset.json counts {n:,} segments"):
        open_dataset(root).segments
    guard.assert_unchanged()


# -- depth: documents nested thousands deep (issue 16 item 5), one line from `sensorimotor.loads` ------------
DEEP_JSON = '{"a": ' * 5000 + "1" + "}" * 5000
DEEP = "nested deeper than 64 levels"


def _cli(*args: object):
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.mark.parametrize("where", ["dataset.json", "txn.json"])
def test_a_deep_dataset_document_is_one_line(where: str, base: Path, tmp_path: Path, outside, one_line) -> None:
    root = tmp_path / "ds"
    shutil.copytree(base, root)
    if where == "dataset.json":
        path = root / fmt.INFO_FILE
        path.write_text(path.read_text().rstrip()[:-1] + ', "deep": ' + DEEP_JSON + "}")
        want = f"{str(path)!r} cannot be read: {DEEP}"
    else:
        (root / fmt.TXN_DIR).mkdir()
        (root / fmt.TXN_DIR / "txn.json").write_text(DEEP_JSON)
        want = f"not JSON of ours: {DEEP}"
    guard = outside()
    for args in (["dataset", "info", root], ["dataset", "validate", root]):
        res = _cli(*args)
        assert res.exit_code != 0 and "Traceback" not in res.output, res.output
        assert want in res.stderr and "RecursionError" not in res.output, res.stderr
    assert want in one_line(_cli("dataset", "info", root), 1)
    guard.assert_unchanged()


@pytest.mark.parametrize("field, value, why", [
    ("params", DEEP_JSON, DEEP), ("vision", DEEP_JSON, DEEP),
    ("seed", "9999999999999999999", "it must be an integer from 0 to 9223372036854775807")])
def test_deep_or_huge_mcap_metadata_is_one_line_on_convert_and_inspect(field: str, value: str, why: str,
                                                                       tmp_path: Path, outside, one_line) -> None:
    path = tmp_path / "a.mcap"
    write_log(path, n=4, extra_metadata={field: value})
    guard = outside(tmp_path / "ds")
    shown = value if len(value) <= 80 else value[:77] + "..."
    want = f"error: {path}: session metadata field {field!r} = {shown!r} is invalid: {why}"
    res = _cli("convert", path, "-o", tmp_path / "ds", "-q")
    assert res.exit_code == 1 and "Traceback" not in res.output and res.stderr.splitlines()[0] == want, res.output
    assert one_line(_cli("inspect", path), 1) == want
    assert one_line(_cli("inspect", path, "--json"), 1) == want
    guard.assert_unchanged()


def test_a_deep_pair_json_is_one_line(tmp_path: Path, outside) -> None:
    from sensorimotor.datasets.transitions import Transitions
    from sensorimotor.training import ModelPair, load_pair, save_pair

    rng = np.random.default_rng(0)
    n = 60
    tr = Transitions("hand_xyz", "arm_joints", 1, None, rng.normal(size=(n, 1, 3)), rng.normal(size=(n, 4)),
                     rng.normal(size=(n, 3)), np.array(["babble-000000000000"] * n, dtype=object),
                     np.arange(n, dtype=np.int64))
    work = save_pair(ModelPair.fit(tr, backend="knn", params={"n_neighbors": 3}, random_state=0), tmp_path / "m")
    meta = work / "pair.json"
    meta.write_text(meta.read_text().rstrip()[:-1] + ', "deep": ' + DEEP_JSON + "}")
    guard = outside()
    with pytest.raises(SensorimotorError) as exc:
        load_pair(work)
    assert str(exc.value) == f"{str(meta)!r} is not valid JSON: {DEEP}"
    guard.assert_unchanged()


def test_a_deep_job_file_is_one_line(tmp_path: Path, outside, one_line) -> None:
    job = tmp_path / "jobs.toml"
    job.write_text('dataset = "ds"\nstate = "hand_xyz"\nmotor = "arm_joints"\nx = ' + "[" * 5000 + "]" * 5000 + "\n")
    guard = outside()
    assert one_line(_cli("train", job, "-o", tmp_path / "mo"), 2) == f"error: job file {str(job)!r} is {DEEP}"
    guard.assert_unchanged()


@pytest.mark.parametrize("file, text, why", [
    ("stages.json", DEEP_JSON, f"is not a stages file of ours ({DEEP}): pass --force to start over"),
    ("stages.json", "{garbage", "is not a stages file of ours (Expecting property name enclosed in double quotes: "
                                "line 1 column 2 (char 1)): pass --force to start over"),
    ("stages.json", '{"record": [1, 2]}', "is not a stages file of ours (stage 'record' is [1, 2]): pass --force to "
                                          "start over"),
    ("experiment.json", DEEP_JSON, "is not a valid experiment file: choose another -o")])
def test_a_hostile_experiment_folder_is_one_line(file: str, text: str, why: str, tmp_path: Path, outside) -> None:
    sys.path.insert(0, str(Path(__file__).parent / "experiments"))
    from test_runner import fake_experiment

    from sensorimotor.experiments.runner import RunOptions, run_experiment

    out = tmp_path / "ex"
    run_experiment(fake_experiment([]), RunOptions(out=out, seed=1, quiet=True))
    (out / file).write_text(text)
    guard = outside()
    with pytest.raises(SensorimotorError) as exc:
        run_experiment(fake_experiment([]), RunOptions(out=out, seed=1, resume=True, quiet=True))
    assert str(exc.value) == f"{str(out / file)!r} {why}"
    guard.assert_unchanged()
