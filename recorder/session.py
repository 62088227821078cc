"""The babbling session's config and entry point (`BabbleConfig`, `record_session`), over the generic frame
loop (`frame_loop.record`) that records every kind; the loop's summary types are re-exported here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from sensorimotor.errors import UsageError
from sensorimotor.recorder.babbling import BabbleParams, check_strategy
from sensorimotor.recorder.frame_loop import (  # noqa: F401 - re-exported: the recorder's entry points
    Progress, RecordSummary, check_clock, record,
)
from sensorimotor.recorder.gaze import GazeConfig
from sensorimotor.recorder.nao import HAND_MARKERS, TOOL_MARKER, check_arm
from sensorimotor.recorder.robot_file import check_robot_options
from sensorimotor.recorder.stopping import StopFlag, stop_on_signals  # noqa: F401 - re-exported
from sensorimotor.recorder.vision import VisionConfig


@dataclass(frozen=True)
class BabbleConfig:
    """A motor-babbling session.

    Attributes:
        arm: "left" or "right", the arm that babbles (the other rests).
        strategy: "pr", "rw" or "irw".
        duration: simulated seconds to record.
        seed: seed of the one generator all random choices come from.
        tool: attach the extension tool to the left hand (its tip is then the left arm's effector).
        tool_length: m.
        fps: frames per simulated second.
        timestep: physics step (s).
        robot_file: a URDF or MJCF file of the robot that babbles instead of the Nao (`robot_file`): all its
            joints babble over their limits (shrunk by `robot_file.BABBLE_MARGIN`), watched by a scene camera.
        effector_link: the file robot's link that carries the effector marker (None: the last link of the
            longest chain).
        camera_pos, camera_target: (3,) m, the scene camera's position and the point it looks at (None: the
            defaults of `scene.default_pose`, which see the workspace); camera_fov: its vertical field of view
            (deg; None: the Nao camera's).
    """

    kind: ClassVar[str] = "babble"
    arm: str = "left"
    strategy: str = "rw"
    duration: float = 60.0
    seed: int = 0
    tool: bool = False
    tool_length: float = 0.20
    fps: int = 25
    timestep: float = 0.002
    babble: BabbleParams = field(default_factory=BabbleParams)
    vision: VisionConfig = field(default_factory=VisionConfig)
    gaze: GazeConfig = field(default_factory=GazeConfig)
    robot_file: str | None = None
    effector_link: str | None = None
    camera_pos: tuple[float, float, float] | None = None
    camera_target: tuple[float, float, float] | None = None
    camera_fov: float | None = None

    def validate(self) -> BabbleConfig:
        check_arm(self.arm)
        check_strategy(self.strategy)
        check_robot_options(self)
        if self.tool and self.arm != "left":
            raise UsageError(f"the extension tool is on the left hand: --tool needs --arm left, got --arm {self.arm}")
        if not (isinstance(self.duration, (int, float)) and math.isfinite(self.duration) and self.duration > 0):
            raise UsageError(f"invalid duration {self.duration!r}: it must be a positive number of seconds")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise UsageError(f"invalid seed {self.seed!r}: use an integer >= 0")
        check_clock(self.fps, self.timestep)
        if self.vision.mode != "geometric":
            raise UsageError(f"unknown vision mode {self.vision.mode!r}: choose geometric")
        return self

    @property
    def effector(self) -> str:
        return TOOL_MARKER if (self.tool and self.arm == "left") else HAND_MARKERS[self.arm]


def record_session(cfg: BabbleConfig, path: Path | str, *, progress: Callable[[Progress], None] | None = None,
                   stop: Callable[[], bool] | None = None, progress_every: int = 25) -> RecordSummary:
    """Record a babbling session to `path` (MCAP): the generic frame loop driven by the babbling behaviour."""
    return record(cfg, path, progress=progress, stop=stop, progress_every=progress_every)
