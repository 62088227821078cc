"""`sensorimotor record ...` and `sensorimotor inspect`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from sensorimotor.console import (DURATION_HELP, QUIET_HELP, CommandGroup, check_output, check_parent, err_console,
                                  guarded, make_progress, out_console, parse_duration, print_table, safe)
from sensorimotor.errors import RecordingError, UsageError
from sensorimotor.paths import check_replace, has_magic
from sensorimotor.recorder.loop.stopping import StopFlag, stop_on_signals
from sensorimotor.seeds import check_seed

# MuJoCo, NumPy and the MCAP writer are imported inside the commands: `--help` must not wait for them.

RECORD_HELP = """Record sessions of the simulated Nao to MCAP.

Examples:

  sensorimotor record babble --arm left --strategy rw --duration 2m -o a.mcap

  sensorimotor record babble --arm right --strategy pr --duration 10m -o r.mcap

  sensorimotor record demo --action mixed --objects 2 --episodes 20 -o demo.mcap

  sensorimotor record explore --action mixed --duration 5m -o explore.mcap
"""

record_app = typer.Typer(help=RECORD_HELP, no_args_is_help=True, cls=CommandGroup)

# A robot from a file instead of the Nao, and the scene camera that watches it (babble).
ROBOT_FILE = typer.Option(None, "--robot-file", metavar="ARM.urdf|ARM.xml",
                          help="A robot from a URDF or MJCF file instead of the Nao (meshes beside the file, STL/OBJ); "
                          "a fixed scene camera watches it.")
EFFECTOR = typer.Option(None, "--effector", metavar="LINK", help="With --robot-file: the link that carries the "
                        "effector marker (default: the last link of the longest chain).")
CAMERA_POS = typer.Option(None, "--camera-pos", metavar="X,Y,Z", help="With --robot-file: the scene camera's "
                          "position in m (default: in front of, right of and above the workspace).")
CAMERA_TARGET = typer.Option(None, "--camera-target", metavar="X,Y,Z", help="With --robot-file: the point the "
                             "scene camera looks at, in m (default: the workspace's centre).")
# Camera images on /camera/image (every record command).
CAMERA_RATE = typer.Option(None, "--camera-rate", metavar="HZ", help="Also log the camera's images (JPEG on "
                           "/camera/image, its calibration on /camera/calibration) at HZ per simulated second, "
                           "at most the frame rate, e.g. 5. Needs an OpenGL context: MUJOCO_GL=egl (or osmesa).")
# Marker detection (every record command that records).
VISION = typer.Option("geometric", "--vision", help="Marker detection: geometric (projected marker geometry) "
                      "or aruco (rendered ArUco plates, OpenCV's detector and solvePnP; slower).")


def check_vision(vision: str) -> str:
    """`vision` if it is a vision mode (checked before any heavy import), else UsageError listing the modes."""
    if vision not in ("geometric", "aruco"):  # perception.vision.VISION_MODES (which imports MuJoCo)
        raise UsageError(f"unknown vision mode {vision!r}: choose one of geometric, aruco")
    return vision


CAMERA_FOV = typer.Option(None, "--camera-fov", metavar="DEG", help="With --robot-file: the scene camera's "
                          "vertical field of view (default: 47.64, the Nao camera's).")


def _point(flag: str, text: str | None) -> tuple[float, float, float] | None:
    """`X,Y,Z` as three floats (m), or None."""
    if text is None:
        return None
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise UsageError(f"invalid {flag} {text!r}: give three numbers X,Y,Z in m, e.g. 0.8,-0.6,0.5") from None
    return x, y, z


def _human_size(n: int) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return f"{n} B"


@record_app.command("babble")
@guarded
def babble(
    out: Path = typer.Option(..., "-o", "--out", help="Output MCAP file."),
    arm: str = typer.Option("left", "--arm", help="Arm that babbles: left or right."),
    strategy: str = typer.Option("rw", "--strategy", help="pr (pure random), rw (random walk), irw (inertial), "
                                 "goal (goal babbling: goals in hand space, inverse from its own detections)."),
    duration: str = typer.Option("60s", "--duration", metavar="DURATION", help=DURATION_HELP),
    seed: int = typer.Option(0, "--seed", help="Seed of every random choice (stored in the file)."),
    tool: bool = typer.Option(False, "--tool", help="Attach the 20 cm extension tool to the left hand "
                              "(needs --arm left)."),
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
    """Record a motor-babbling session: one arm babbles, the head tracks its hand marker.

    With --robot-file, every joint of that robot babbles over its limits (shrunk by 5% of each range at both
    ends), at the file's speed limits (2 rad/s where it states none), watched by a fixed scene camera.

    Examples:

      sensorimotor record babble --arm left --strategy rw --duration 2m -o a.mcap

      sensorimotor record babble --strategy pr --duration 10m --tool -o tool.mcap

      sensorimotor record babble --strategy goal --duration 8m -o goal.mcap

      sensorimotor record babble --robot-file arm.urdf --effector tip -o a.mcap

      sensorimotor record babble --vision aruco --camera-rate 5 -o aruco.mcap

    Ctrl-C or SIGTERM ends the file properly (interrupted=true in its metadata) and exits 130.
    """
    seconds, _ = parse_duration(duration), check_seed(seed)  # before any output check or heavy import
    pos, target = _point("--camera-pos", camera_pos), _point("--camera-target", camera_target)
    check_vision(vision)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.loop.session import BabbleConfig
        from sensorimotor.recorder.perception.vision import VisionConfig

        cfg = BabbleConfig(arm=arm, strategy=strategy, duration=seconds, seed=seed, tool=tool, fps=fps,
                           vision=VisionConfig(mode=vision),
                           robot_file=str(robot_file) if robot_file else None, effector_link=effector,
                           camera_pos=pos, camera_target=target, camera_fov=camera_fov).validate()
        who = robot_file.name if robot_file else cfg.arm
        return cfg, f"babble {cfg.strategy} {who}", round(cfg.duration * cfg.fps)

    _session(out, force, quiet, build, camera_rate, fps)


@record_app.command("teach")
@guarded
def teach(
    out: Path = typer.Option(..., "-o", "--out", help="Output MCAP file."),
    arm: str = typer.Option("left", "--arm", help="Arm the teacher moves: left or right."),
    duration: str = typer.Option("60s", "--duration", metavar="DURATION", help=DURATION_HELP),
    seed: int = typer.Option(0, "--seed", help="Seed of every random choice (stored in the file)."),
    curved: float = typer.Option(0.4, "--curved", help="Share of movements curved through a via point (0 to 1)."),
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
    """Record kinesthetic teaching: the arm's servos are off and a simulated teacher moves the hand.

    The teacher's hand is welded to the Nao's and moves along minimum-jerk paths between random reachable
    points (bell-shaped speed), some curved through a via point (speed rising with the radius of curvature).
    /robot/joint_command stays empty; the head tracks the hand. Every movement is a labelled segment
    ("straight" or "curved").

    Examples:

      sensorimotor record teach --arm left --duration 60s --seed 1 -o teach.mcap

      sensorimotor record teach --arm right --duration 5m --curved 0.6 -o t.mcap

      sensorimotor record teach --robot-file arm.urdf --duration 60s -o t.mcap

    With --robot-file, the teacher holds that robot's effector link (all its joints compliant), its targets
    drawn from the joints' babbling ranges; a fixed scene camera watches.
    """
    seconds, _ = parse_duration(duration), check_seed(seed)  # before any output check or heavy import
    pos, target = _point("--camera-pos", camera_pos), _point("--camera-target", camera_target)

    check_vision(vision)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.behaviours.teaching import TeachConfig, TeachParams
        from sensorimotor.recorder.perception.vision import VisionConfig

        cfg = TeachConfig(arm=arm, duration=seconds, seed=seed, fps=fps, teach=TeachParams(curved_fraction=curved),
                          vision=VisionConfig(mode=vision),
                          robot_file=str(robot_file) if robot_file else None, effector_link=effector,
                          camera_pos=pos, camera_target=target, camera_fov=camera_fov).validate()
        return cfg, f"teach {robot_file.name if robot_file else cfg.arm}", round(cfg.duration * cfg.fps)

    _session(out, force, quiet, build, camera_rate, fps)


@record_app.command("trajectory")
@guarded
def trajectory(
    out: Path = typer.Option(..., "-o", "--out", help="Output MCAP file."),
    robot: str = typer.Option("nao", "--robot", help="Who moves: nao (its own servos) or puma (a PUMA 560)."),
    pattern: str = typer.Option("back-and-forth", "--pattern", help="The path: back-and-forth (along x)."),
    cycles: int = typer.Option(3, "--cycles", help="Back-and-forth cycles (1 or more)."),
    arm: str = typer.Option("left", "--arm", help="The Nao arm whose path it is: left or right."),
    seed: int = typer.Option(0, "--seed", help="Seed of every random choice (stored in the file)."),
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
    """Record test trajectories for self-other distinction (thesis 4.3.4): back-and-forth hand movements along x.

    Same amplitude (±30 mm) and centre in the Nao's torso frame for both robots: `nao` moves its own arm with
    its servos; `puma` is a PUMA 560-like arm (published DH parameters, full size) standing in front of the
    Nao, its effector marker moving in constant-velocity strokes, seen by the Nao's camera. Both robots are
    in /tf and the URDF: `rerun F.mcap` shows both.

    Examples:

      sensorimotor record trajectory --robot nao --cycles 3 -o nao.mcap

      sensorimotor record trajectory --robot puma --cycles 3 --seed 1 -o puma.mcap

      sensorimotor record trajectory --robot-file arm.urdf --cycles 3 -o t.mcap

    With --robot-file, that robot's own servos move its effector back and forth (the same amplitude and
    stroke) around a centre in its workspace where a fixed scene camera sees the marker.
    """
    check_seed(seed), check_vision(vision)
    pos, target = _point("--camera-pos", camera_pos), _point("--camera-target", camera_target)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.behaviours.trajectory import TrajectoryConfig
        from sensorimotor.recorder.perception.vision import VisionConfig

        cfg = TrajectoryConfig(robot=robot, pattern=pattern, cycles=cycles, arm=arm, seed=seed, fps=fps,
                               vision=VisionConfig(mode=vision),
                               robot_file=str(robot_file) if robot_file else None, effector_link=effector,
                               camera_pos=pos, camera_target=target, camera_fov=camera_fov).validate()
        return cfg, f"trajectory {robot_file.name if robot_file else cfg.robot}", cfg.frames

    _session(out, force, quiet, build, camera_rate, fps)


@record_app.command("demo")
@guarded
def demo(
    out: Path = typer.Option(..., "-o", "--out", help="Output MCAP file."),
    action: str = typer.Option("mixed", "--action",
                               help="approach, displace, withdraw, or mixed (drawn per episode)."),
    objects: int = typer.Option(2, "--objects", help="Objects on the table: 1 or 2."),
    episodes: int = typer.Option(10, "--episodes", help="Demonstrations to record (1 or more)."),
    seed: int = typer.Option(0, "--seed", help="Seed of every random choice (stored in the file)."),
    fps: int = typer.Option(25, "--fps", help="Frames per simulated second."),
    force: bool = typer.Option(False, "--force", help="Overwrite the output file."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
    camera_rate: float | None = CAMERA_RATE,
    vision: str = VISION,
) -> None:
    """Record human demonstrations on objects (thesis 4.3.5): a demonstrator's hand approaches, displaces or
    withdraws from small boxes on a table in front of the robot, which watches (its head tracks the hand).

    The hand (a mocap body with a marker, the session's effector) moves along minimum-jerk paths with seeded
    start points, speeds and curvatures; a displaced object moves with the hand and stays where it is put.
    Objects are object_1 and object_2, in /tf, the URDF and /vision/markers. Every episode is a labelled
    segment (action, target object, episode); mixed gives every action and target in balanced numbers.

    Examples:

      sensorimotor record demo --action mixed --objects 2 --episodes 20 -o d.mcap

      sensorimotor record demo --action approach --episodes 30 -o a.mcap
    """
    from sensorimotor.recorder.behaviours.actions import check_action, check_episodes, check_objects

    check_action(action), check_objects(objects), check_episodes(episodes), check_seed(seed)  # before the output
    check_vision(vision)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.behaviours.demonstration import DemoConfig
        from sensorimotor.recorder.perception.vision import VisionConfig

        cfg = DemoConfig(action=action, objects=objects, episodes=episodes, seed=seed, fps=fps,
                         vision=VisionConfig(mode=vision)).validate()
        return cfg, f"demo {cfg.action}", None

    _session(out, force, quiet, build, camera_rate, fps)


@record_app.command("explore")
@guarded
def explore(
    out: Path = typer.Option(..., "-o", "--out", help="Output MCAP file."),
    action: str = typer.Option("mixed", "--action",
                               help="approach, displace, withdraw, or mixed (balanced per episode)."),
    duration: str = typer.Option("60s", "--duration", metavar="DURATION", help=DURATION_HELP),
    arm: str = typer.Option("left", "--arm", help="The exploring arm: left or right (objects on its side)."),
    objects: int = typer.Option(1, "--objects", help="Objects on the table: 1 or 2."),
    seed: int = typer.Option(0, "--seed", help="Seed of every random choice (stored in the file)."),
    fps: int = typer.Option(25, "--fps", help="Frames per simulated second."),
    force: bool = typer.Option(False, "--force", help="Overwrite the output file."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
    camera_rate: float | None = CAMERA_RATE,
    vision: str = VISION,
) -> None:
    """Record the robot exploring objects itself (thesis 4.3.5): from a starting configuration with the hand
    close to an object, out to a random configuration and back with its own controller, the head gazing at
    the hand.

    approach is labelled on the way back, withdraw on the way out, displace while the object is held in the
    hand (lifted, moved, put down on a free place, where it stays). Every episode is a labelled segment
    (action, target object, episode); mixed balances the three actions by labelled time.

    Examples:

      sensorimotor record explore --action mixed --duration 5m -o explore.mcap

      sensorimotor record explore --action displace --arm right -o d.mcap
    """
    seconds, _ = parse_duration(duration), check_seed(seed)  # before any output check or heavy import
    from sensorimotor.recorder.behaviours.actions import check_action, check_objects

    check_action(action), check_objects(objects), check_vision(vision)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.behaviours.exploration import ExploreConfig
        from sensorimotor.recorder.perception.vision import VisionConfig

        cfg = ExploreConfig(action=action, duration=seconds, arm=arm, objects=objects, seed=seed,
                            fps=fps, vision=VisionConfig(mode=vision)).validate()
        return cfg, f"explore {cfg.action} {cfg.arm}", round(cfg.duration * cfg.fps)

    _session(out, force, quiet, build, camera_rate, fps)


def _session(out: Path, force: bool, quiet: bool, build: Callable[[], tuple[Any, str, int | None]],
             camera_rate: float | None = None, fps: int = 25) -> None:
    """Record one session: `build` gives its config, progress label and frame count (None: the behaviour decides);
    camera images at `camera_rate` Hz (None: none).

    Signals are routed before `build` makes the heavy imports: a Ctrl-C or SIGTERM during the start-up still gives
    a complete file (no frames, interrupted=true) instead of none.
    """
    from sensorimotor.recorder.perception.camera import ImageConfig, check_camera_rate

    images = ImageConfig(rate) if (rate := check_camera_rate(camera_rate, fps)) is not None else None
    _check_out(out, force)
    flag = StopFlag()
    with stop_on_signals(flag):
        cfg, label, total = build()
        summary = _record(cfg, out, flag, quiet, label, total, images)
    _finish(out, summary)


def _check_out(out: Path, force: bool) -> None:
    if out.is_dir():
        raise UsageError(f"cannot write {str(out)!r}: it is a folder; give a file name such as session.mcap")
    check_output(out, force)
    from sensorimotor.recorder.log.schemas import MCAP_MAGIC

    check_replace(out, force=force, kind="session log (MCAP file)", is_kind=lambda p: has_magic(p, MCAP_MAGIC))


def _finish(out: Path, summary: Any) -> None:
    out_console.print(
        f"wrote {out}: {summary.frames} frames, {summary.duration:.1f} s simulated, "
        f"{summary.detections_per_s:.2f} detections/s, {_human_size(summary.size)}, "
        f"{summary.realtime_factor:.0f}x real-time" + (" (interrupted)" if summary.interrupted else ""))
    if summary.interrupted:
        raise typer.Exit(130)


def _record(cfg: Any, out: Path, flag: StopFlag, quiet: bool, label: str, total: int | None,
            images: Any = None) -> Any:
    """Record `cfg` (any session kind's config) to `out` with a progress bar; returns the `RecordSummary`.
    `total`: frames, or None when the behaviour decides at its start (the bar learns it then)."""
    from sensorimotor.recorder.loop.frame_loop import record

    progress = make_progress(quiet)
    with progress:
        task = progress.add_task(label, total=total, info="")

        def on_progress(p: object) -> None:
            rate = p.sim_time / p.wall_time if p.wall_time else 0.0  # wall time since start-up, planning included
            progress.update(task, completed=p.frame, total=p.frames,
                            info=f"{p.sim_time:6.1f} s sim  {rate:5.1f}x real-time  {p.detections} detections")

        try:
            summary = record(cfg, out, progress=on_progress, stop=flag, images=images)
        except OSError as exc:
            raise RecordingError(f"cannot write {str(out)!r}: {exc.strerror or exc}") from exc
        if summary.interrupted:  # the last progress line says so, with the frames recorded
            progress.update(task, completed=summary.frames, outcome="interrupted")
        return summary

@record_app.command("campaign")
@guarded
def campaign(
    file: Path = typer.Argument(..., metavar="CAMPAIGN.toml", help="The campaign: a [grid] of record options "
                                "as lists and/or [[session]] tables."),
    out: Path = typer.Option(..., "-o", "--out", help="Campaign folder (created; an existing one is resumed)."),
    jobs: int = typer.Option(1, "--jobs", "-j", help="Sessions recorded in parallel (0 = one per CPU; with "
                             "--engine ray and no RAY_ADDRESS, the local runtime's CPUs)."),
    engine: str = typer.Option("local", "--engine", help="Execution engine: local or ray (RAY_ADDRESS, else a "
                               "local runtime on 127.0.0.1)."),
    dataset: Path | None = typer.Option(None, "--convert-into", metavar="DATASET", help="Convert each finished "
                                        "session into this dataset as it lands (created if missing)."),
    dataset_old: Path | None = typer.Option(None, "--dataset", hidden=True),
    yes: bool = typer.Option(False, "--yes", help="Record a campaign of more than 100 sessions."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
) -> None:
    """Record a campaign of sessions in parallel: resumable, idempotent, optionally into one dataset.

    Grid keys are the record options (kind, default babble; strategy, arm, robot, robot_file, seed, duration
    in seconds or as "10m", ...), each a list; every combination is one session. Sessions are named
    <kind>-<12 hex> from their options and written to OUT/sessions/; OUT/campaign.json lists every session's
    options, file, sha256 and status. Run the same command again to resume: finished files are checked and
    skipped, interrupted ones redone from scratch. SOURCE_DATE_EPOCH, when set, stamps every file's start
    time, so the same campaign gives byte-identical files.

    Examples:

      sensorimotor record campaign grid.toml -o campaign --jobs 2

      sensorimotor record campaign grid.toml -o camp --jobs 2 --convert-into ds

      sensorimotor record campaign big.toml -o big --engine ray --jobs 8 --yes

    A campaign file:

      [grid]
      strategy = ["pr", "rw", "irw"]
      seed = [1, 2]
      duration = ["10s"]
    """
    from sensorimotor.campaign import CONFIRM_ABOVE, load

    dataset = dataset if dataset is not None else dataset_old
    from sensorimotor.engine import ENGINE_NAMES, get_engine

    if engine not in ENGINE_NAMES:
        raise UsageError(f"unknown engine {engine!r}: valid engines are {', '.join(ENGINE_NAMES)}")
    if jobs < 0:
        raise UsageError(f"invalid --jobs {jobs}: use a positive number (0 = one per CPU)")
    specs = load(file)
    if len(specs) > CONFIRM_ABOVE and not yes:
        raise UsageError(f"the campaign {str(file)!r} has {len(specs):,} sessions, more than {CONFIRM_ABOVE}: "
                         "pass --yes to record them all")
    check_parent(out)  # the campaign folder itself is created or resumed; its parent must exist
    if dataset is not None:
        check_parent(dataset)
    from sensorimotor.campaign_run import check_folder, run, validate

    validate(specs)  # every session's values, before anything is made
    check_folder(out)  # refuses a folder of another kind before any engine starts; creates nothing
    eng = get_engine(engine, jobs)
    progress = make_progress(quiet)
    with progress:
        task = progress.add_task(f"campaign {file.name}", total=len(specs), info="")

        def on_outcome(o: Any) -> None:
            progress.advance(task)
            if o.status == "failed":
                err_console.print(f"[bold red]error:[/] session {o.name}: {safe(o.error, markup=True)}", markup=True)
            elif o.dataset and o.dataset.startswith("failed"):
                err_console.print(f"[bold red]error:[/] session {o.name} -> {safe(dataset)}: "
                                  f"{safe(o.dataset, markup=True)}", markup=True)

        report = run(specs, out, engine=eng, dataset=dataset, on_outcome=on_outcome)
    _campaign_table(report)
    out_console.print(f"{safe(out)}: {report.count('recorded')} recorded, {report.count('skipped')} skipped, "
                      f"{report.count('failed')} failed in {report.wall_time:.1f} s"
                      + (f"; dataset {safe(dataset)}" if dataset is not None else ""))
    bad = [o for o in report.outcomes if o.status == "failed" or (o.dataset or "").startswith("failed")]
    if bad:
        raise RecordingError(f"{len(bad)} session(s) failed: " + ", ".join(o.name for o in bad)
                             + "; run the same command again to retry them")


def _campaign_table(report: Any) -> None:
    """Sessions, simulated time, wall time, detections/s and failures, per status and in total."""
    from rich.table import Table

    table = Table(box=None, pad_edge=False)
    for name in ("sessions", "count", "simulated s", "wall s", "detections/s", "failures"):
        table.add_column(name, justify="left" if name == "sessions" else "right")
    groups = [(s, [o for o in report.outcomes if o.status == s]) for s in ("recorded", "skipped", "failed")]
    for label, group in [*groups, ("total", report.outcomes)]:
        sim = sum(o.sim_time for o in group)
        det = sum(o.detections for o in group)
        table.add_row(label, str(len(group)), f"{sim:.1f}", f"{sum(o.wall_time for o in group):.1f}",
                      f"{det / sim:.2f}" if sim else "-", str(sum(o.status == "failed" for o in group)))
    print_table(table)


@guarded
def inspect(
    file: Path = typer.Argument(..., help="An MCAP session file (or, with --mapping, a ROS 2 bag folder or foreign MCAP file)."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
    mapping: Path | None = typer.Option(None, "--mapping", help="A topic mapping (TOML): read FILE as a foreign log "
                                        "(ROS 2 bag file or folder) and report per topic its rate, jitter and gaps."),
) -> None:
    """Show what a session file holds: duration, topics, rates, session metadata, detection rate.

    On a damaged or unfinished file it says so and how many messages can still be read.

    Examples:

      sensorimotor inspect a.mcap

      sensorimotor inspect a.mcap --json | jq .detection_rate

      sensorimotor inspect my_bag/ --mapping arm.toml
    """
    if mapping is not None:
        if _FOREIGN_INSPECT is None:
            raise RuntimeError("inspect --mapping: no foreign-log reader registered")
        _FOREIGN_INSPECT(file, mapping, as_json)
        return
    from sensorimotor.recorder.log.inspect import inspect_file

    r = inspect_file(file)
    if as_json:
        # json.dumps escapes every non-ASCII and control character (a C1 CSI, a bidi override from a file's
        # params or topic names becomes \u009b, \u202e); Rich's print_json would print them raw.
        typer.echo(r.to_json())
        return
    from rich.table import Table

    # Everything below comes from the file: printed as text, never as markup or terminal escapes.
    state = "complete" if r.complete else f"[bold yellow]{safe(r.problem, markup=True)}[/]"
    out_console.print(f"[bold]{safe(r.path, markup=True)}[/]  {_human_size(r.size)}  {state}", markup=True)
    if not r.complete:
        out_console.print(f"readable: {r.messages} messages, {r.frames} frames, {r.duration_s:.2f} s")
    s = {k: safe(v) for k, v in r.session.items()} if r.session else None
    if s:
        out_console.print(f"session: kind={s.get('kind')} behaviour={s.get('behaviour')} arm={s.get('arm')} "
                          f"effector={s.get('effector')} tool={s.get('tool')} seed={s.get('seed')} "
                          f"fps={s.get('fps')} timestep={s.get('timestep')} started={s.get('wall_clock_start')}")
    if r.session_end:
        e = {k: safe(v) for k, v in r.session_end.items()}
        out_console.print(f"session_end: interrupted={e.get('interrupted')} frames={e.get('frames')} "
                          f"duration={e.get('duration_recorded')} s detections={e.get('detections')}")
    out_console.print(f"duration {r.duration_s:.2f} s, {r.messages} messages, {r.frames} frames, "
                      f"effector detection rate {r.detection_rate or 0:.2f} /s")
    table = Table(box=None, pad_edge=False)
    for name in ("topic", "schema", "encoding"):
        table.add_column(name, overflow="fold")  # full names even in an 80-column log
    table.add_column("messages", justify="right")
    table.add_column("rate (Hz)", justify="right")
    for t in r.topics:
        table.add_row(safe(t.topic), safe(t.schema), safe(t.encoding), str(t.count), f"{t.rate_hz:.2f}")
    print_table(table)
    if not r.complete:
        err_console.print("note: `sensorimotor convert --recover` converts the readable part")


#: `inspect FILE --mapping MAP`: handed in by the root CLI (the foreign-log reader lives in datasets/, which the
#: recorder never imports)
_FOREIGN_INSPECT: Any = None


def register(app: typer.Typer, foreign_inspect: Any = None) -> None:
    """Add the recorder's commands to the root CLI."""
    global _FOREIGN_INSPECT
    _FOREIGN_INSPECT = foreign_inspect
    app.add_typer(record_app, name="record")
    app.command("inspect")(inspect)


from sensorimotor.recorder import attend_cli as _attend_cli  # noqa: E402,F401 - adds `record attend` to record_app
