"""The `strategies` experiment's parameters, seeds and the thesis' figures (App. A)."""

from __future__ import annotations

from dataclasses import dataclass

from sensorimotor.training.backends import KnnParams

NAME = "strategies"
TITLE = "Random babbling strategies: PR, RW, IRW"
THESIS = "App. A (Tables A.1, A.2, Fig. A.1), 3.2"
TARGET = "every Table A.1/A.2 figure for every strategy beside the thesis' (mean and spread over seeds), the " \
         "learning curves in one figure, and plain words where the ranking differs"

STRATEGIES = ("pr", "rw", "irw")
THESIS_DETECTIONS = {"pr": 1.04, "rw": 4.63, "irw": 2.63}
THESIS_MAX_JUMP = {"pr": 665.0, "rw": 40.0, "irw": 40.0}
#: Table A.2, entry (row r, column c) = value(c) / value(r): distance covered (simulation), current (real robot).
THESIS_DISTANCE = {"pr": {"pr": 1.000, "rw": 0.696, "irw": 0.616}, "rw": {"pr": 1.436, "rw": 1.000, "irw": 0.885},
                   "irw": {"pr": 1.622, "rw": 1.130, "irw": 1.000}}
THESIS_CURRENT = {"pr": {"pr": 1.000, "rw": 0.752, "irw": 0.766}, "rw": {"pr": 1.330, "rw": 1.000, "irw": 1.018},
                  "irw": {"pr": 1.306, "rw": 0.982, "irw": 1.000}}
#: The thesis' rankings (best first): detections (Table A.1), distance (Table A.2 simulation), current (real).
THESIS_RANKING = {"detections": ("rw", "irw", "pr"), "distance": ("irw", "rw", "pr"), "current": ("rw", "irw", "pr")}
#: Goal babbling: recorded beside the three random strategies (its own seeds), compared on coverage and forward error.
GOAL = "goal"
ENERGY_JOINTS = ("HeadYaw", "HeadPitch", "ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll")


@dataclass(frozen=True)
class Config:
    """Every parameter of the experiment."""

    arm: str = "right"
    strategies: tuple[str, ...] = STRATEGIES
    seeds: int = 4
    duration_s: float = 480.0
    first_seed: int = 4000
    #: The forward model's k-NN, on the inputs' own units (plain Euclidean), as the thesis' knowledge base.
    knn: KnnParams = KnnParams(5, scale_inputs=False)
    n_test: int = 1500
    test_seed: int = 4999
    curve_points: int = 8
    curve_min: int = 10
    time_checkpoints_s: tuple[float, ...] = (30.0, 60.0, 120.0, 240.0, 480.0)
    settle_s: float = 1.0
    trajectory_s: float = 20.0
    limit_margin_deg: float = 5.0
    #: The validate stage: one session per strategy of this length (validation seeds), k chosen from these (at most
    #: 5: the learning curves start at `curve_min` samples and a quick PR session may hold only a few).
    validate_s: float = 120.0
    k_candidates: tuple[int, ...] = (1, 3, 5)
    #: Reachable-space coverage: edge (m) of the voxels the detected hand positions occupy.
    voxel_m: float = 0.01
    #: The uniform coverage baseline's draw (`strategies_coverage`): first_seed + 990 unless given; the simulated
    #: seconds each drawn configuration settles (0: the pose set and one physics step, no sag; measured on 1,000
    #: draws: 3.6 mm mean from 1 s settled, 1 cm voxel counts within 0.5 %, about 2,000 times faster).
    coverage_seed: int = 4990
    coverage_settle_s: float = 0.0

    def seed_of(self, strategy: int, i: int) -> int:
        """Training session seed: first_seed + 100 * strategy index + i."""
        return self.first_seed + 100 * strategy + i

    def test_seed_of(self, strategy: int) -> int:
        """Held-out test session seed: first_seed + 100 * strategy index + 50 (no training session uses it)."""
        return self.first_seed + 100 * strategy + 50

    def validate_seed_of(self, strategy: int) -> int:
        """Validation session seed (the validate stage's): first_seed + 100 * strategy index + 60."""
        return self.first_seed + 100 * strategy + 60

    def goal_seed_of(self, i: int) -> int:
        """Goal babbling session seed: first_seed + 100 * len(strategies) + i (after the random strategies')."""
        return self.seed_of(len(self.strategies), i)

    def seed_sets(self) -> dict[str, frozenset[int]]:
        """Seeds by role: training sessions; validation sessions; test sessions and the test sample's draw."""
        n = range(len(self.strategies))
        return {"train": frozenset(self.seed_of(j, i) for j in n for i in range(self.seeds))
                           | frozenset(self.goal_seed_of(i) for i in range(self.seeds)),
                "validate": frozenset(self.validate_seed_of(j) for j in n),
                "test": frozenset([*(self.test_seed_of(j) for j in n), self.test_seed, self.coverage_seed])}


def config(quick: bool = False, seed: int = 0) -> Config:
    base = 10_000 * seed
    if quick:
        return Config(seeds=2, duration_s=60.0, n_test=300, curve_points=5, time_checkpoints_s=(15.0, 30.0, 60.0),
                      first_seed=base + 4000, test_seed=base + 4999, validate_s=30.0, coverage_seed=base + 4990)
    return Config(first_seed=base + 4000, test_seed=base + 4999, coverage_seed=base + 4990)


