"""Progress that tells the truth (issue 16 item 9): "done" only for finished work, each task's time its own,
counters that advance."""

from __future__ import annotations

import time

import pytest

from sensorimotor.console import OUTCOME, PlainProgress
from sensorimotor.errors import InputFileError, UsageError


def _lines(capsys) -> list[str]:
    return [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]


def test_finished_work_is_done_and_unfinished_work_is_not(capsys):
    with PlainProgress() as p:
        a = p.add_task("a", total=3)
        b = p.add_task("b", total=10)
        p.update(a, advance=3)
        p.update(b, completed=4)
    assert _lines(capsys) == ["a: done, 3/3 in 0.0 s", "b: stopped, 4/10 in 0.0 s"]


@pytest.mark.parametrize(("exc", "word"), [(KeyboardInterrupt, "interrupted"), (UsageError, "refused"),
                                           (InputFileError, "failed"), (RuntimeError, "failed")])
def test_an_exception_names_how_the_work_ended_with_its_counts(capsys, exc, word):
    with pytest.raises(exc):
        with PlainProgress() as p:
            t = p.add_task("convert", total=15000)
            p.update(t, completed=5800)
            raise exc("x")
    assert _lines(capsys) == [f"convert: {word}, 5800/15000 in 0.0 s"]


def test_an_outcome_given_by_the_command_wins_and_is_not_printed_as_info(capsys):
    with PlainProgress() as p:
        t = p.add_task("babble rw left", total=15000, info="")
        p.update(t, completed=5800, info="232 s sim", **{OUTCOME: "interrupted"})
    assert _lines(capsys) == ["babble rw left: interrupted, 5800/15000 in 0.0 s  232 s sim"]


def test_a_task_that_finishes_early_keeps_its_own_time(capsys):
    # Before: every task's last line was written when the command ended, with the time until then, so the
    # stages of an experiment added up to 4.5 times its total.
    with PlainProgress() as p:
        first = p.add_task("first", total=1)
        p.update(first, advance=1)
        second = p.add_task("second", total=1)
        time.sleep(0.3)
        p.update(second, advance=1)
        time.sleep(0.3)
    first_line, second_line = _lines(capsys)
    assert first_line == "first: done, 1/1 in 0.0 s"
    seconds = float(second_line.split(" in ")[1].split(" s")[0])
    assert second_line.startswith("second: done, 1/1") and 0.25 <= seconds < 0.55


def test_babbling_rounds_count_samples_in_one_task(tmp_path):
    """`record_until` advances one task by each session's samples (detections - 1), across its rounds."""
    from sensorimotor.experiments import sessions

    class FakeRun:
        name = "x"

        def __init__(self):
            self.progress = Recorder()

        def map(self, fn, items, description, info=None, *, task=None, weight=None):
            out = [{"file": f"s{i}", "detections": 101, "duration_recorded": 10.0} for i, _ in enumerate(items)]
            for r in out:
                self.progress.update(task, advance=weight(r))
            return out

    class Recorder:
        def __init__(self):
            self.tasks, self.advances = [], []

        def add_task(self, description, total=None, **fields):
            self.tasks.append((description, total))
            return len(self.tasks) - 1

        def update(self, task, advance=0, **fields):
            self.advances.append((task, advance))

    run = FakeRun()
    done = sessions.record_until(run, tmp_path, arm="left", strategy="rw", tool=False, samples=250, session_s=10.0,
                                 first_seed=0, description="babbling left")
    assert run.progress.tasks == [("x: babbling left (samples)", 250)]
    assert sum(a for _, a in run.progress.advances) == 100 * len(done) >= 250


def test_real_time_factor_counts_the_planning(tmp_path):
    """x real-time is simulated time over the whole wall time of `record`, the world's building and the
    teacher's planning included (before, `explore 5m` printed 58x for 13.8x)."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from sensorimotor.recorder.frame_loop import record
    from sensorimotor.recorder.teaching import TeachConfig

    t0 = time.perf_counter()
    summary = record(TeachConfig(duration=2.0, seed=1), tmp_path / "t.mcap")
    whole = time.perf_counter() - t0
    assert summary.frames == 50
    assert 0.9 * whole <= summary.wall_time <= whole
    assert summary.realtime_factor == pytest.approx(2.0 / summary.wall_time)
