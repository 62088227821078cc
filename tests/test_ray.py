"""`--engine ray` for real, on one local runtime for the module: its listening sockets, its private temp folder and
token, results in order, a killed worker retried, and a campaign giving byte-identical files on local and ray."""

from __future__ import annotations

import os
import signal
import stat
import sys
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the optional extra `ray` is not installed (make test installs it)")

from sensorimotor import ray_runtime  # noqa: E402
from sensorimotor.engine import LocalEngine, RayEngine  # noqa: E402
from sensorimotor.errors import UsageError  # noqa: E402

#: What Ray 2.60/2.61 cannot confine to loopback (measured; stated in docs/scale.md): process names -> why.
UNCONFINABLE = {
    "gcs_server": "GCS gRPC server on [::]",
    "raylet": "raylet gRPC servers (node manager, object manager) on [::]",
    "ray::RuntimeEnvAgent": "runtime-env agent on the host's address",
}
HOME_TOKEN = Path.home() / ".ray" / "auth_token"


def _is_worker(name: str) -> bool:
    # core workers (the driver, this process, included) run a gRPC server on [::]
    return name.startswith("ray::") or name == "driver"


@pytest.fixture(scope="module")
def engine():
    if os.environ.get("RAY_ADDRESS"):
        pytest.skip("RAY_ADDRESS is set: these tests check the local runtime we start")
    home_token_before = HOME_TOKEN.exists()
    import cloudpickle

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this test module
    eng = RayEngine(2)
    yield eng, home_token_before
    ray.shutdown()


def _pid_of_task(x):
    time.sleep(0.05 * (5 - x))  # the first items finish last
    return x, os.getpid()


def _die_once(marker):
    """SIGKILL this worker the first time (no marker yet), return normally when retried."""
    path = Path(marker)
    if not path.exists():
        path.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return int(path.read_text()), os.getpid()


def test_results_come_back_in_order(engine):
    eng, _ = engine
    out = list(eng.map(_pid_of_task, range(6)))
    assert [x for x, _ in out] == list(range(6))
    assert all(pid != os.getpid() for _, pid in out)  # run by workers, not here


def _niceness(_):
    return os.nice(0)


def test_workers_run_at_the_callers_priority(engine):
    """Ray's default puts workers at nice +15, which starves them on a busy machine (seen: workers at nice 19 and
    `test_experiment_run_quick_on_ray_equals_local` at 274 s under load 20); the runtime we start keeps the
    caller's."""
    eng, _ = engine
    assert set(eng.map(_niceness, range(3))) == {os.nice(0)}


def test_a_killed_worker_is_retried(engine, tmp_path):
    eng, _ = engine
    (first_pid, retry_pid), = eng.map(_die_once, [str(tmp_path / "marker")])
    assert first_pid != retry_pid  # another worker ran it again after the first was killed
    import psutil

    assert not psutil.pid_exists(first_pid) or psutil.Process(first_pid).status() == psutil.STATUS_ZOMBIE


def test_listeners_of_the_local_runtime(engine):
    """Every listening socket of the runtime's processes is on loopback, or is one Ray cannot confine (named)."""
    eng, _ = engine
    list(eng.map(_pid_of_task, range(2)))  # workers are up
    found = ray_runtime.listeners()
    assert found, "no listener found: the runtime's processes were not seen"
    names = {item.process for item in found}
    assert "gcs_server" in names and "raylet" in names
    wide = ray_runtime.unconfined(found)
    unexpected = [str(item) for item in wide if item.process not in UNCONFINABLE and not _is_worker(item.process)]
    assert not unexpected, f"listeners beyond 127.0.0.1 not named in docs/scale.md: {unexpected}"
    for item in wide:  # the wildcard, or (the runtime-env agent) the host's address: never another host's
        assert item.ip in ("::", "0.0.0.0") or item.process == "ray::RuntimeEnvAgent", item
    print("unconfined:", ", ".join(map(str, wide)))


def test_temp_files_and_token_stay_in_a_private_folder(engine):
    _, home_token_before = engine
    folder = ray_runtime.private_folder()
    import tempfile

    assert folder is not None and folder.parent == Path(tempfile.gettempdir())
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700  # Ray's own temp dir inside it is 0777: this guards it
    token = folder / "auth_token"
    assert stat.S_IMODE(token.stat().st_mode) == 0o600 and len(token.read_text()) == 64
    assert os.environ["RAY_AUTH_MODE"] == "token" and os.environ["RAY_AUTH_TOKEN_PATH"] == str(token)
    session = Path(ray._private.worker._global_node.get_session_dir_path())
    assert session.is_relative_to(folder)
    assert HOME_TOKEN.exists() == home_token_before  # nothing written to ~/.ray
    assert not Path("/tmp/ray").exists() or Path("/tmp/ray").stat().st_mtime < time.time() - 3600


def test_jobs_0_without_a_cluster_is_one_line(monkeypatch):
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    with pytest.raises(UsageError, match=r"--jobs 0 with --engine ray needs a cluster: set RAY_ADDRESS"):
        RayEngine(0)


def test_the_same_campaign_gives_byte_identical_files_on_local_and_ray(engine, tmp_path, monkeypatch):
    from sensorimotor.campaign import plan
    from sensorimotor.campaign_run import run

    eng, _ = engine
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    specs = plan({"grid": {"strategy": ["pr", "rw", "irw"], "seed": [1, 2], "duration": [1.0]}}, tmp_path)
    local = run(specs, tmp_path / "local", engine=LocalEngine(2))
    remote = run(specs, tmp_path / "ray", engine=eng)
    assert [o.status for o in local.outcomes] == [o.status for o in remote.outcomes] == ["recorded"] * 6
    assert [o.name for o in remote.outcomes] == [s.name for s in specs]  # in plan order
    for s in specs:
        a, b = (tmp_path / "local" / s.file).read_bytes(), (tmp_path / "ray" / s.file).read_bytes()
        assert a == b and len(a) > 1000, s.name
    assert len({o.sha256 for o in remote.outcomes}) == 6
    # `convert --engine ray` on the same runtime gives the dataset `--engine local` gives
    import pyarrow.parquet as pq

    from sensorimotor.datasets import ConvertConfig, convert

    files = tuple(tmp_path / "ray" / s.file for s in specs)
    convert(ConvertConfig(files, tmp_path / "ds-ray", jobs=2, engine="ray"))
    convert(ConvertConfig(files, tmp_path / "ds-local", jobs=2, engine="local"))
    a, b = (pq.read_table(tmp_path / d / "sessions.parquet") for d in ("ds-ray", "ds-local"))
    assert a.num_rows == 6 and a.equals(b)


def _cli(*args):
    """`sensorimotor ARGS` in process (the module's Ray runtime stays the one the engines connect to)."""
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


def test_train_job_grid_on_ray_equals_local(engine, tmp_path, record):
    """`train JOB.toml --engine ray`: the same models and metrics as `--engine local` (a 2-job k-NN grid)."""
    import json

    from sensorimotor.datasets import ConvertConfig, convert

    # the shared recordings (tests/conftest.py `record`; the replay tests' two sessions)
    paths = (record(arm="left", strategy="rw", duration=4.0, seed=0), record(arm="left", strategy="irw",
                                                                             duration=4.0, seed=1))
    convert(ConvertConfig(paths, tmp_path / "ds"))
    job = tmp_path / "jobs.toml"
    job.write_text(f'dataset = "{tmp_path / "ds"}"\nstate = "hand_xyz"\nmotor = "arm_targets"\n'
                   'test_fraction = 0.5\n[grid]\nk = [1, 3]\n')
    out = {}
    for name in ("local", "ray"):
        res = _cli("train", job, "-o", tmp_path / name, "--jobs", 2, "--engine", name, "--quiet")
        assert res.exit_code == 0, res.output
        out[name] = json.loads((tmp_path / name / "metrics.json").read_text())
    assert [s["name"] for s in out["ray"]] == ["hand_xyz-arm_targets-h1-knn1", "hand_xyz-arm_targets-h1-knn3"]
    assert [s["metrics"] for s in out["ray"]] == [s["metrics"] for s in out["local"]]
    assert out["ray"][0]["metrics"] != out["ray"][1]["metrics"]  # the grid's two jobs differ: not one model twice
    import numpy as np

    from sensorimotor.training import load_pair

    for s in out["ray"]:
        a, b = (json.loads((tmp_path / d / s["name"] / "pair.json").read_text()) for d in ("local", "ray"))
        # the same fitted models give the same bytes on both engines (training/_skops_bytes.py: skops names its
        # members after object addresses; we renumber them), so pair.json's sha256 agree too
        assert a == b
        for f in ("forward.skops", "inverse.skops"):
            assert (tmp_path / "local" / s["name"] / f).read_bytes() == (tmp_path / "ray" / s["name"] / f).read_bytes()
        pa, pb = (load_pair(tmp_path / d / s["name"]) for d in ("local", "ray"))
        rng = np.random.default_rng(0)
        spec = pa.spec
        hist = rng.normal(size=(20, spec.history, spec.state_dim))
        motor = rng.normal(size=(20, spec.motor_dim))
        np.testing.assert_array_equal(pa.predict_forward(hist, motor), pb.predict_forward(hist, motor))


def test_experiment_run_quick_on_ray_equals_local(engine, tmp_path, quick_run):
    """`experiment run pointing --quick --engine ray`: the results and verdicts `--engine local` gives (the local
    run is the test run's shared one, `quick_run`: seed 0, --jobs 2, the local engine)."""
    import json

    res = _cli("experiment", "run", "pointing", "--quick", "-o", tmp_path / "ray", "--jobs", 2, "--engine", "ray",
               "--quiet")
    assert res.exit_code == 0, res.output
    out = {name: json.loads((folder / "results.json").read_text())
           for name, folder in (("local", quick_run("pointing")), ("ray", tmp_path / "ray"))}
    engines = [json.loads((f / "run.json").read_text())["runs"][-1]["engine"]
               for f in (quick_run("pointing"), tmp_path / "ray")]
    assert engines == ["local", "ray"]
    a, b = out["local"], out["ray"]
    assert a["verdicts"] == b["verdicts"] and a["verdicts"]
    drop = {"wall_s", "timing", "engine", "created", "run"}
    assert {k: v for k, v in a.items() if k not in drop} == {k: v for k, v in b.items() if k not in drop}


# -- RAY_ADDRESS: a cluster of the user's own ----------------------------------------------------------------------


def _free_ports(n: int) -> list[int]:
    """`n` distinct free TCP ports (all held open until all are picked, so none is handed out twice)."""
    import socket

    socks = [socket.socket() for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


@pytest.fixture
def ray_head():
    """A Ray head started here as a user would (`ray start --head`): loopback node address, its temp dir and token
    in a short private folder (Ray's socket paths must stay under 108 bytes), every port free-picked (other
    runtimes may share the machine), HOME pointed inside it so nothing reaches `~/.ray`. Stopped by its process
    group: never `ray stop`, which stops every Ray runtime of the user."""
    import secrets
    import shutil
    import subprocess
    import tempfile
    import types

    import psutil

    exe = Path(sys.executable).parent / "ray"
    if not exe.is_file():
        pytest.skip(f"no ray command beside {sys.executable}")
    root = Path(tempfile.mkdtemp(prefix="smhead-"))
    (root / "home").mkdir()
    (root / "tmp").mkdir()
    token = root / "token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token), "HOME": str(root / "home"),
           "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    flags = ("dashboard-agent-listen-port", "dashboard-agent-grpc-port", "runtime-env-agent-port",
             "metrics-export-port", "node-manager-port", "object-manager-port")
    port, *others = _free_ports(1 + len(flags))
    ports = dict(zip(flags, others))
    cmd = [str(exe), "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}",
           f"--temp-dir={root / 'ray'}", "--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats",
           *(f"--{flag}={p}" for flag, p in ports.items())]
    log = open(root / "head.log", "wb")
    head = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    session = root / "ray" / "session_latest"
    kids: list = []
    try:
        deadline = time.monotonic() + 180
        while not (session / "sockets" / "raylet").exists():
            assert head.poll() is None, (root / "head.log").read_text()[-2000:]
            assert time.monotonic() < deadline, "the Ray head did not come up in 180 s"
            time.sleep(0.3)
        kids = psutil.Process(head.pid).children(recursive=True)
        env["TMPDIR"] = str(root / "tmp")  # the drivers' temp dir: a runtime of their own would land here
        yield types.SimpleNamespace(address=f"127.0.0.1:{port}", env=env, logs=session / "logs", root=root)
    finally:
        kids += [k for k in psutil.Process(head.pid).children(recursive=True) if k not in kids] \
            if psutil.pid_exists(head.pid) else []
        try:
            os.killpg(head.pid, signal.SIGTERM)  # `ray start --block` stops what it started, given time
            head.wait(10)
        except ProcessLookupError:  # it ended already (the assertion above says why)
            pass
        except subprocess.TimeoutExpired:  # under load it takes 30 s and more (measured): the folder goes anyway
            os.killpg(head.pid, signal.SIGKILL)
            head.wait(10)
        for k in kids:  # anything that left the group
            try:
                k.kill()
            except psutil.Error:
                pass
        log.close()
        shutil.rmtree(root, ignore_errors=True)


@pytest.mark.slow
def test_ray_address_runs_a_campaign_on_that_cluster(ray_head, tmp_path, monkeypatch):
    """`record campaign --engine ray --convert-into DS` with RAY_ADDRESS set: the driver joins that cluster (its log
    is in the head's session; no runtime of its own in its temp dir), the tasks run on the head's workers, and the
    files and dataset equal `--engine local`'s."""
    import json
    import subprocess

    import pyarrow.parquet as pq

    from sensorimotor.campaign import plan
    from sensorimotor.campaign_run import run
    from sensorimotor.datasets import ConvertConfig, convert

    monkeypatch.setenv("SOURCE_DATE_EPOCH", "1700000000")
    toml = tmp_path / "c.toml"
    toml.write_text('[grid]\nstrategy = ["pr", "rw"]\nseed = [3]\nduration = [1.0]\n')
    env = {**ray_head.env, "RAY_ADDRESS": ray_head.address, "SOURCE_DATE_EPOCH": "1700000000"}
    before = {p.name for p in ray_head.logs.iterdir()}
    cli = [str(Path(sys.executable).parent / "sensorimotor"), "record", "campaign", str(toml), "-o",
           str(tmp_path / "ray"), "--engine", "ray", "--jobs", "2", "--convert-into", str(tmp_path / "ds-ray"),
           "--quiet"]
    proc = subprocess.Popen(cli, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, (out, err)
    new = {p.name for p in ray_head.logs.iterdir()} - before
    assert any(n.startswith("python-core-driver-") and n.endswith(f"_{proc.pid}.log") for n in new), sorted(new)
    assert any(n.startswith("worker-") for n in new), sorted(new)  # the head's workers ran the tasks
    assert not list((ray_head.root / "tmp").glob("sensorimotor-ray-*"))  # no runtime of its own
    assert "listens beyond 127.0.0.1" not in err  # the note of a local runtime we start
    assert not any((ray_head.root / "home").iterdir())  # nothing in ~/.ray (HOME is the head's folder)

    specs = plan({"grid": {"strategy": ["pr", "rw"], "seed": [3], "duration": [1.0]}}, tmp_path)
    local = run(specs, tmp_path / "local", engine=LocalEngine(1))
    assert [o.status for o in local.outcomes] == ["recorded"] * 2
    for s in specs:
        a, b = (tmp_path / "local" / s.file).read_bytes(), (tmp_path / "ray" / s.file).read_bytes()
        assert a == b and len(a) > 1000, s.name
    convert(ConvertConfig(tuple(tmp_path / "local" / s.file for s in specs), tmp_path / "ds-local"))
    a, b = (pq.read_table(tmp_path / d / "sessions.parquet").sort_by("session") for d in ("ds-ray", "ds-local"))
    assert a.num_rows == 2 and a.equals(b)
    files = sorted(p.relative_to(tmp_path / "ds-ray") for p in (tmp_path / "ds-ray" / "frames").rglob("*.parquet"))
    assert files and files == sorted(p.relative_to(tmp_path / "ds-local")
                                     for p in (tmp_path / "ds-local" / "frames").rglob("*.parquet"))
    for rel in files:  # as JSON text: NaN equals NaN there
        assert json.dumps(pq.read_table(tmp_path / "ds-ray" / rel).to_pylist()) == \
            json.dumps(pq.read_table(tmp_path / "ds-local" / rel).to_pylist())


def test_ros_bags_convert_on_ray_as_on_local(engine, tmp_path):
    """`convert BAG... --mapping MAP --engine ray` fans the bags out over Ray workers: the same sessions and frames
    as `--engine local`."""
    pytest.importorskip("rosbags")
    import pyarrow.parquet as pq

    sys.path.insert(0, str(Path(__file__).parent / "datasets"))
    import rosbag_factory as rf

    from sensorimotor.datasets import ConvertConfig, convert

    bags = tuple(rf.write_bag(tmp_path / f"b{i}.mcap", duration=1.0, seed=i, gap=None) for i in range(3))
    (tmp_path / "map.toml").write_text(rf.MAPPING)
    reps = {e: convert(ConvertConfig(bags, tmp_path / f"ds-{e}", mapping=tmp_path / "map.toml", jobs=2, engine=e))
            for e in ("ray", "local")}
    assert [o.status for o in reps["ray"].files] == ["added"] * 3, [o.reason for o in reps["ray"].files]
    assert [(o.session, o.frames) for o in reps["ray"].files] == [(o.session, o.frames) for o in reps["local"].files]
    for o in reps["ray"].files:
        a, b = (pq.read_table(tmp_path / f"ds-{e}" / "frames" / f"session={o.session}").to_pydict()
                for e in ("ray", "local"))
        assert a == b and len(a["t"]) > 20
