"""The `self-other` experiment's names, thesis figures and config (shared by `self_other` and `self_other_report`,
which import it and never each other at function level)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from sensorimotor.experiments.recording import Count
from sensorimotor.training.backends import KnnParams, MlpParams

NAME = "self-other"
TITLE = "Self–other distinction by internal simulation"
THESIS = "4.3.3–4.3.4, Figs. 4.15–4.22, Tables 4.1–4.3"
TARGET = "(a) re-posed: the pair's one-step-ahead gain over constant velocity, and the efference-copy " \
         "comparator's error, each lower on the Nao's strokes than on a PUMA's matched to its mean and peak speed " \
         "(95 % CI below 0); (b) the self-advantage in all 18 cells per 1 s block (Holm-corrected p < 0.001, CI " \
         "above 0; the frame-wise t-tests beside), the own pair below \"no motion\" and constant velocity in every " \
         "cell, and fewer than the thesis' 5 of 18 cells missing a 2× own/other margin"

THESIS_A = {"samples": 41502, "hidden": 10, "epochs_forward": 18, "epochs_inverse": 154, "mean_nao_mm": 31.19,
            "mean_puma_mm": 35.74, "t": 4.55, "df": 563, "p": "< .001"}
THESIS_B_SAMPLES = {"robot": 43997, "teacher": 43376}
CONFIGS = {"A": 1, "B": 2, "C": 4}
#: Thesis topologies (inputs-hidden-outputs) of configurations A/B/C: inverse, forward.
THESIS_TOPOLOGY = {"A": ("14-19-4", "11-19-7"), "B": ("21-26-4", "18-26-7"), "C": ("35-40-4", "32-40-7")}
#: Tables 4.1–4.3: per configuration, per trajectory, the mean prediction errors of the robot and the human pair
#: and the t-test's significance (the thesis gives no unit).
THESIS_TABLES = {
    "A": [(0.000612323, 0.001230746, "4.4365E-225"), (0.000871504, 0.001413089, "1.1279E-228"),
          (0.000374848, 0.000964372, "0"), (0.006669483, 0.000671424, "0"), (0.006376223, 0.000662538, "0"),
          (0.005777802, 0.000589336, "0")],
    "B": [(0.000525744, 0.001444192, "8.6764E-227"), (0.000784814, 0.002035539, "0"),
          (0.000514584, 0.000723721, "2.7669E-111"), (0.005698069, 0.000453421, "0"),
          (0.00533802, 0.000453857, "1E-323"), (0.005798841, 0.000629191, "0")],
    "C": [(0.000542368, 0.000962089, "3.5845E-092"), (0.000850665, 0.001154319, "9.2739E-053"),
          (0.000305658, 0.000577288, "0"), (0.005015112, 0.000550195, "2.0422E-312"),
          (0.004704619, 0.000576965, "0"), (0.004141911, 0.000473002, "0")],
}
MOVERS = ("robot", "teacher")
#: Training pools count up from their first seed within a block this long.
TRAIN_BLOCK = 1000
FULL_WINDOW = Count("hand_xyz+arm_joints", "joint_velocity", 4)
A_SETS = ("hand_xyz", "hand_displacement")
#: Tried beside (a)'s pair: the motor command of the thesis' preliminary experiment (4.3.3), joint displacements,
#: which, unlike the hand displacement, does not hold S(t) itself.
A_JOINT_SETS = ("hand_xyz", "joint_displacement")
B_SETS = ("hand_xyz+arm_joints", "joint_velocity")


@dataclass(frozen=True)
class Config:
    """Every parameter of the experiment (written to experiment.json and the report).

    Seeds: training sessions start at `first_seed_robot` / `first_seed_teacher` and count up; test sessions use
    `test_seed_robot + i`, `test_seed_teacher + i` (i < 3) and `trajectory_seed`, none of which training sees.
    """

    arm: str = "left"
    strategy: str = "pr"
    robot_samples: int = THESIS_B_SAMPLES["robot"]
    teacher_samples: int = THESIS_B_SAMPLES["teacher"]
    a_samples: int = THESIS_A["samples"]
    robot_session_s: float = 1800.0
    teacher_session_s: float = 300.0
    first_seed_robot: int = 1000
    first_seed_teacher: int = 2000
    test_trajectories: int = 3
    test_frames: int = 750
    test_robot_s: float = 600.0
    test_teacher_s: float = 60.0
    test_seed_robot: int = 5000
    test_seed_teacher: int = 6000
    trajectory_seed: int = 7000
    #: The validate stage's Nao and PUMA trajectories (a seed no other session uses).
    validation_seed: int = 7500
    cycles: int = 3
    #: Tried beside the recorder's default (1 rad/s): the Nao's back and forth at its babbling's servo speed.
    nao_speed_tried: float = 4.0
    a_hidden: int = THESIS_A["hidden"]
    a_extra_seeds: int = 4
    a_knn: KnnParams = KnnParams(5, scale_inputs=False)
    #: The efference copy's body map (arm joints -> hand, MLP 4-h-3): its hidden width.
    efference_hidden: int = 16
    window_s: float = 1.0
    error: str = "euclidean"
    mlp: MlpParams = MlpParams(max_iter=1000, tol=1e-6, n_iter_no_change=20, batch_size=128, learning_rate_init=3e-3,
                               alpha=1e-5)
    target_p: float = 0.001
    target_margin: float = 2.0

    def seed_sets(self) -> dict[str, frozenset[int]]:
        """Seeds by role: the training pools' blocks (1000 each, the recorder stops before leaving them), the
        validate stage's trajectories, the test sessions and trajectories."""
        return {"train": frozenset(f + i for f in (self.first_seed_robot, self.first_seed_teacher)
                                   for i in range(TRAIN_BLOCK)),
                "validate": frozenset({self.validation_seed}),
                "test": frozenset([*(self.test_seed_robot + i for i in range(self.test_trajectories)),
                                   *(self.test_seed_teacher + i for i in range(self.test_trajectories)),
                                   self.trajectory_seed])}

    def seeds_apart(self) -> None:
        """Raise if a test seed could be a training seed (training seeds count up from the first ones)."""
        from sensorimotor.errors import UsageError

        test = {self.test_seed_robot + i for i in range(self.test_trajectories)} | \
               {self.test_seed_teacher + i for i in range(self.test_trajectories)}
        for first in (self.first_seed_robot, self.first_seed_teacher):
            if any(first <= s < first + 1000 for s in test):
                raise UsageError(f"test seeds {sorted(test)} overlap the training seeds from {first}: keep them "
                                 "1000 apart")


def config(quick: bool = False, seed: int = 0) -> Config:
    """The full run (thesis sizes) or the quick one; every seed is offset by 10,000 × `seed`."""
    b = 10_000 * seed
    seeds = {"first_seed_robot": b + 1000, "first_seed_teacher": b + 2000, "test_seed_robot": b + 5000,
             "test_seed_teacher": b + 6000, "trajectory_seed": b + 7000, "validation_seed": b + 7500}
    if quick:
        return Config(robot_samples=800, teacher_samples=800, a_samples=800, robot_session_s=200.0,
                      teacher_session_s=20.0, test_frames=80, test_robot_s=90.0, test_teacher_s=10.0,
                      a_extra_seeds=1, mlp=replace(Config().mlp, max_iter=60, tol=1e-4, n_iter_no_change=10),
                      **seeds)
    return Config(**seeds)


