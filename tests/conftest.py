"""Shared fixtures: short real recordings, made once per test session."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

#: The slowest checks, marked `slow`: `make test` runs them, `make test-fast` (`-m "not slow"`) skips them. Each
#: entry is a file (its tests share one expensive fixture) or a test (all its parameters); the times are from
#: `--durations` of a whole `pytest -n 2` run on 2 cores under load ~20 (docs/getting-started.md). A test can also
#: carry `@pytest.mark.slow` itself.
SLOW = (
    "tests/experiments/test_tool_use.py",  # its quick run: 559 s
    "tests/experiments/test_self_other.py",  # 520 s
    "tests/experiments/test_action_selection.py",  # 392 s
    "tests/experiments/test_strategies.py",  # 118 s
    "tests/experiments/test_recognition_self.py",  # 115 s
    "tests/experiments/test_recognition_demo.py",  # 78 s, and 68 s to run it again
    "tests/experiments/test_pointing.py::test_same_seed_same_results",  # a second quick run: 38 s
    "tests/recorder/test_object_sessions.py",  # 107 s of demo/explore sessions
    "tests/recorder/test_objects.py::test_exploration_starts_beside_an_object_clear_of_it_over_100_seeds",  # 51 s
    "tests/test_fuzz_files.py::test_mutated_datasets_give_success_or_one_line",  # 153 + 51 + 17 s
    "tests/test_ray.py::test_experiment_run_quick_on_ray_equals_local",  # 274 s
    "tests/test_ray.py::test_train_job_grid_on_ray_equals_local",  # 232 s
    "tests/test_ray.py::test_the_same_campaign_gives_byte_identical_files_on_local_and_ray",  # 59 s
)


@pytest.hookimpl(tryfirst=True)  # before pytest's own hook deselects by marker
def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid.startswith(SLOW):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def record(tmp_path_factory):
    """Factory: record a babbling session (simulated seconds) once per distinct config and return its path."""
    from sensorimotor.recorder.loop.session import BabbleConfig, record_session

    cache: dict[tuple, Path] = {}

    def make(arm: str = "left", strategy: str = "rw", duration: float = 4.0, seed: int = 0,
             tool: bool = False) -> Path:
        key = (arm, strategy, duration, seed, tool)
        if key not in cache:
            path = tmp_path_factory.mktemp("rec") / f"{arm}-{strategy}-{seed}{'-tool' if tool else ''}.mcap"
            record_session(BabbleConfig(arm=arm, strategy=strategy, duration=duration, seed=seed, tool=tool), path)
            cache[key] = path
        return cache[key]

    return make


@pytest.fixture(scope="session")
def cli():
    """invoke(*args) -> click Result of `sensorimotor experiment ...` (a fresh app with only this group)."""
    import typer
    from typer.testing import CliRunner

    from sensorimotor.experiments.cli import register

    app = typer.Typer()
    register(app)
    runner = CliRunner()

    def invoke(*args):
        return runner.invoke(app, ["experiment", *[str(a) for a in args]])

    return invoke


@pytest.fixture(scope="session")
def quick_run(tmp_path_factory, cli):
    """Factory: the folder of `experiment run NAME --quick --jobs 2` (seed 0), run once per name and test run —
    also across pytest-xdist workers, which share the folder (a file lock makes the others wait)."""
    uid = os.environ.get("PYTEST_XDIST_TESTRUNUID")
    root = tmp_path_factory.getbasetemp().parent / f"experiments-{uid}" if uid else \
        tmp_path_factory.getbasetemp() / "experiments"
    root.mkdir(parents=True, exist_ok=True)

    def make(name: str) -> Path:
        out = root / name
        import fcntl

        with open(root / f"{name}.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not (out / "results.json").is_file():
                res = cli("run", name, "--quick", "-o", out, "--jobs", "2", "--quiet", "--force")
                assert res.exit_code == 0, res.output
        return out

    return make


class Outside:
    """What lies outside the paths a command was given: everything under `base` except `named`, and the names
    beside `base`. `assert_unchanged()` compares it (tree, file contents, link targets) with the first look."""

    def __init__(self, base: Path, named: tuple[Path, ...]):
        self.base = base
        self.named = tuple(Path(p).absolute() for p in named)
        self.before = self.snapshot()

    def _skip(self, p: Path) -> bool:
        return any(p == n or n in p.parents for n in self.named)

    def snapshot(self) -> dict[str, object]:
        out: dict[str, object] = {"..": sorted(p.name for p in self.base.parent.iterdir())}
        stack = [self.base]
        while stack:
            folder = stack.pop()
            for p in sorted(folder.iterdir()):
                if self._skip(p.absolute()):
                    continue
                rel = str(p.relative_to(self.base))
                if p.is_symlink():
                    out[rel] = ("link", os.readlink(p))
                elif p.is_dir():
                    out[rel] = ("dir", oct(p.stat().st_mode))
                    stack.append(p)
                else:
                    out[rel] = ("file", p.read_bytes(), oct(p.stat().st_mode))
        return out

    def assert_unchanged(self) -> None:
        after = self.snapshot()
        changed = sorted(k for k in set(self.before) | set(after) if self.before.get(k) != after.get(k))
        assert not changed, f"changed outside the named paths: {changed}"


@pytest.fixture()
def outside(tmp_path: Path):
    """Factory: plant `tmp_path/victim` (files a user cares about) and watch everything but the `named` paths."""
    victim = tmp_path / "victim"
    (victim / "sub").mkdir(parents=True)
    (victim / "notes.txt").write_text("do not touch\n")
    (victim / "sub" / "data.bin").write_bytes(bytes(range(256)))

    def watch(*named: Path) -> Outside:
        return Outside(tmp_path, named)

    return watch


@pytest.fixture()
def one_line():
    """Check a CliRunner result: exit `code`, no traceback, and exactly one non-empty stderr line, `error: ...`
    containing every `expected` text. Returns that line."""

    def check(res, code: int, *expected: str) -> str:
        assert res.exit_code == code, (res.exit_code, res.output)
        assert "Traceback" not in res.output, res.output
        assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
        lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
        for text in expected:
            assert text in lines[0], (text, lines[0])
        return lines[0]

    return check
