"""Every experiment's recordings split into train, validate and test seeds that never meet (issue 18, item 2)."""

from __future__ import annotations

import itertools

import pytest

from sensorimotor.experiments.registry import EXPERIMENTS

CASES = [(name, quick, seed) for name in EXPERIMENTS for quick in (True, False) for seed in (0, 1)]


@pytest.mark.parametrize(("name", "quick", "seed"), CASES, ids=[f"{n}-{'quick' if q else 'full'}-seed{s}"
                                                                for n, q, s in CASES])
def test_seed_sets_are_disjoint_and_non_empty(name, quick, seed):
    cfg = EXPERIMENTS[name].config(quick=quick, seed=seed)
    assert hasattr(cfg, "seed_sets"), f"{name}: its Config has no seed_sets()"
    sets = cfg.seed_sets()
    assert set(sets) == {"train", "validate", "test"}
    for role, s in sets.items():
        assert isinstance(s, frozenset) and s, f"{name}: no {role} seeds"
        assert all(isinstance(x, int) for x in s)
    for a, b in itertools.combinations(sets, 2):
        assert not sets[a] & sets[b], f"{name}: {a} and {b} share seeds {sorted(sets[a] & sets[b])[:5]}"


def test_seed_sets_move_with_the_run_seed():
    # another run seed, other recordings: no seed of run 0 is one of run 1's
    for name, e in EXPERIMENTS.items():
        s0, s1 = (frozenset().union(*e.config(quick=False, seed=s).seed_sets().values()) for s in (0, 1))
        assert not s0 & s1, name


def test_the_training_block_is_enforced_by_the_recorder(tmp_path):
    from sensorimotor.errors import RecordingError
    from sensorimotor.experiments.sessions import record_until

    class Progress:
        def add_task(self, *a, **k):
            return 0

    class NoRecording:  # a run whose engine must never be asked to record
        name, progress = "test", Progress()

        def map(self, *a, **k):
            raise AssertionError("recorded a session")

    # asking for more samples than a 2-seed block can hold fails before anything is recorded
    with pytest.raises(RecordingError, match="training block 10–11"):
        record_until(NoRecording(), tmp_path, arm="left", strategy="rw", tool=False, samples=10**9, session_s=1.0,
                     first_seed=10, description="babbling", seed_block=2)
