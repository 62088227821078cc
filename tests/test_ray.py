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
