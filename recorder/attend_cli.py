"""`sensorimotor record attend`: the attention session (thesis 3.4; `behaviours.attention`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from sensorimotor.console import DURATION_HELP, QUIET_HELP, guarded, parse_duration
from sensorimotor.recorder.cli import (CAMERA_FOV, CAMERA_POS, CAMERA_RATE, CAMERA_TARGET, EFFECTOR, ROBOT_FILE, VISION,
                                       _point, _session, check_vision, record_app)
from sensorimotor.seeds import check_seed


@record_app.command("attend")
@guarded
def attend(
    out: Path = typer.Option(..., "-o", "--out", help="Output MCAP file."),
    duration: str = typer.Option("30s", "--duration", metavar="DURATION", help=DURATION_HELP),
    seed: int = typer.Option(0, "--seed", help="Seed of every random choice (stored in the file)."),
    objects: int = typer.Option(2, "--objects", help="Moving boxes besides the demonstrator's hand: 0 to 4."),
    depth: int = typer.Option(4, "--depth", help="Ego-sphere recursion depth: 0 to 7 (4: 2562 nodes, the "
                              "thesis')."),
    rate: float = typer.Option(5.0, "--attention-rate", metavar="HZ", help="Attention iterations (image, "
                               "flow, ego-sphere update) per simulated second, at most the frame rate."),
    fps: int = typer.Option(25, "--fps", help="Frames per simulated second."),
    force: bool = typer.Option(False, "--force", help="Overwrite the output file."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
    camera_rate: float | None = CAMERA_RATE,
    vision: str = VISION,
    robot_file: Path | None = ROBOT_FILE,
    effector: str | None = EFFECTOR,
    camera_pos: str | None = CAMERA_POS,
    camera_target: str | None = CAMERA_TARGET,
    camera_fov: float | None = CAMERA_FOV,
) -> None:
    """Record attention: objects and a demonstrator's hand move around the robot, whose head attends the most
    salient direction of its ego-sphere (thesis 3.4).

    Motion saliency from the camera's optical flow (Farnebäck, 80x60) is projected onto a tessellated
    ego-sphere centred at the neck, with habituation, inhibition of return and forgetting (the thesis' weights;
    all in the metadata). /attention/saliency holds every iteration's node saliencies; `replay` draws them as
    coloured points. Needs an OpenGL context: MUJOCO_GL=egl (or osmesa).

    With --robot-file (an arm without a head), the ego-sphere is centred at the fixed scene camera that watches
    it, the stimuli move in that camera's view, and attention moves with no head to turn.

    Examples:

      sensorimotor record attend --duration 30s --seed 1 -o attend.mcap

      sensorimotor record attend --duration 2m --objects 3 --depth 3 -o a.mcap

      sensorimotor record attend --duration 20s --camera-rate 5 -o a.mcap

      sensorimotor record attend --robot-file arm.urdf -o arm.mcap
    """
    seconds, _ = parse_duration(duration), check_seed(seed)  # before any output check or heavy import
    pos, target = _point("--camera-pos", camera_pos), _point("--camera-target", camera_target)
    check_vision(vision)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.behaviours.attention import AttendConfig, AttendParams
        from sensorimotor.recorder.perception.egosphere import AttentionConfig
        from sensorimotor.recorder.perception.saliency import SaliencyConfig
        from sensorimotor.recorder.perception.vision import VisionConfig

        cfg = AttendConfig(duration=seconds, seed=seed, fps=fps, attend=AttendParams(objects=objects),
                           attention=AttentionConfig(depth=depth), saliency=SaliencyConfig(rate=rate),
                           vision=VisionConfig(mode=vision), robot_file=str(robot_file) if robot_file else None,
                           effector_link=effector, camera_pos=pos, camera_target=target,
                           camera_fov=camera_fov).validate()
        who = f" around {robot_file.name}" if robot_file else ""
        return cfg, f"attend {cfg.attend.objects} object(s){who}", round(cfg.duration * cfg.fps)

    _session(out, force, quiet, build, camera_rate, fps)
