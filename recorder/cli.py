"""`sensorimotor record ...` and `sensorimotor inspect`."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from sensorimotor.console import (DURATION_HELP, QUIET_HELP, CommandGroup, check_output, err_console, guarded,
                                  make_progress, out_console, parse_duration, print_table, safe)
from sensorimotor.errors import RecordingError, UsageError
from sensorimotor.paths import check_replace, has_magic
from sensorimotor.recorder.stopping import StopFlag, stop_on_signals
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
    strategy: str = typer.Option("rw", "--strategy", help="pr (pure random), rw (random walk), irw (inertial)."),
    duration: str = typer.Option("60s", "--duration", metavar="DURATION", help=DURATION_HELP),
    seed: int = typer.Option(0, "--seed", help="Seed of every random choice (stored in the file)."),
    tool: bool = typer.Option(False, "--tool", help="Attach the 20 cm extension tool to the left hand "
                              "(needs --arm left)."),
    fps: int = typer.Option(25, "--fps", help="Frames per simulated second."),
    force: bool = typer.Option(False, "--force", help="Overwrite the output file."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=QUIET_HELP),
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

      sensorimotor record babble --robot-file arm.urdf --effector tip -o a.mcap

    Ctrl-C or SIGTERM ends the file properly (interrupted=true in its metadata) and exits 130.
    """
    seconds, _ = parse_duration(duration), check_seed(seed)  # before any output check or heavy import
    pos, target = _point("--camera-pos", camera_pos), _point("--camera-target", camera_target)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.session import BabbleConfig

        cfg = BabbleConfig(arm=arm, strategy=strategy, duration=seconds, seed=seed, tool=tool, fps=fps,
                           robot_file=str(robot_file) if robot_file else None, effector_link=effector,
                           camera_pos=pos, camera_target=target, camera_fov=camera_fov).validate()
        who = robot_file.name if robot_file else cfg.arm
        return cfg, f"babble {cfg.strategy} {who}", round(cfg.duration * cfg.fps)

    _session(out, force, quiet, build)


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

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.teaching import TeachConfig, TeachParams

        cfg = TeachConfig(arm=arm, duration=seconds, seed=seed, fps=fps, teach=TeachParams(curved_fraction=curved),
                          robot_file=str(robot_file) if robot_file else None, effector_link=effector,
                          camera_pos=pos, camera_target=target, camera_fov=camera_fov).validate()
        return cfg, f"teach {robot_file.name if robot_file else cfg.arm}", round(cfg.duration * cfg.fps)

    _session(out, force, quiet, build)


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
    check_seed(seed)
    pos, target = _point("--camera-pos", camera_pos), _point("--camera-target", camera_target)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.trajectory import TrajectoryConfig

        cfg = TrajectoryConfig(robot=robot, pattern=pattern, cycles=cycles, arm=arm, seed=seed, fps=fps,
                               robot_file=str(robot_file) if robot_file else None, effector_link=effector,
                               camera_pos=pos, camera_target=target, camera_fov=camera_fov).validate()
        return cfg, f"trajectory {robot_file.name if robot_file else cfg.robot}", cfg.frames

    _session(out, force, quiet, build)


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
    from sensorimotor.recorder.actions import check_action, check_episodes, check_objects

    check_action(action), check_objects(objects), check_episodes(episodes), check_seed(seed)  # before the output

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.demonstration import DemoConfig

        cfg = DemoConfig(action=action, objects=objects, episodes=episodes, seed=seed, fps=fps).validate()
        return cfg, f"demo {cfg.action}", None

    _session(out, force, quiet, build)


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
    from sensorimotor.recorder.actions import check_action, check_objects

    check_action(action), check_objects(objects)

    def build() -> tuple[Any, str, int | None]:
        from sensorimotor.recorder.exploration import ExploreConfig

        cfg = ExploreConfig(action=action, duration=seconds, arm=arm, objects=objects, seed=seed,
                            fps=fps).validate()
        return cfg, f"explore {cfg.action} {cfg.arm}", round(cfg.duration * cfg.fps)

    _session(out, force, quiet, build)


def _session(out: Path, force: bool, quiet: bool, build: Callable[[], tuple[Any, str, int | None]]) -> None:
    """Record one session: `build` gives its config, progress label and frame count (None: the behaviour decides).

    Signals are routed before `build` makes the heavy imports: a Ctrl-C or SIGTERM during the start-up still gives
    a complete file (no frames, interrupted=true) instead of none.
    """
    _check_out(out, force)
    flag = StopFlag()
    with stop_on_signals(flag):
        cfg, label, total = build()
        summary = _record(cfg, out, flag, quiet, label, total)
    _finish(out, summary)


def _check_out(out: Path, force: bool) -> None:
    if out.is_dir():
        raise UsageError(f"cannot write {str(out)!r}: it is a folder; give a file name such as session.mcap")
    check_output(out, force)
    from sensorimotor.recorder.schemas import MCAP_MAGIC

    check_replace(out, force=force, kind="session log (MCAP file)", is_kind=lambda p: has_magic(p, MCAP_MAGIC))


def _finish(out: Path, summary: Any) -> None:
    out_console.print(
        f"wrote {out}: {summary.frames} frames, {summary.duration:.1f} s simulated, "
        f"{summary.detections_per_s:.2f} detections/s, {_human_size(summary.size)}, "
        f"{summary.realtime_factor:.0f}x real-time" + (" (interrupted)" if summary.interrupted else ""))
    if summary.interrupted:
        raise typer.Exit(130)


def _record(cfg: Any, out: Path, flag: StopFlag, quiet: bool, label: str, total: int | None) -> Any:
    """Record `cfg` (any session kind's config) to `out` with a progress bar; returns the `RecordSummary`.
    `total`: frames, or None when the behaviour decides at its start (the bar learns it then)."""
    from sensorimotor.recorder.frame_loop import record

    progress = make_progress(quiet)
    with progress:
        task = progress.add_task(label, total=total, info="")

        def on_progress(p: object) -> None:
            rate = p.sim_time / p.wall_time if p.wall_time else 0.0  # wall time since start-up, planning included
            progress.update(task, completed=p.frame, total=p.frames,
                            info=f"{p.sim_time:6.1f} s sim  {rate:5.1f}x real-time  {p.detections} detections")

        try:
            summary = record(cfg, out, progress=on_progress, stop=flag)
        except OSError as exc:
            raise RecordingError(f"cannot write {str(out)!r}: {exc.strerror or exc}") from exc
        if summary.interrupted:  # the last progress line says so, with the frames recorded
            progress.update(task, completed=summary.frames, outcome="interrupted")
        return summary


@guarded
def inspect(
    file: Path = typer.Argument(..., help="An MCAP session file."),
    as_json: bool = typer.Option(False, "--json", help="Print the report as JSON."),
) -> None:
    """Show what a session file holds: duration, topics, rates, session metadata, detection rate.

    On a damaged or unfinished file it says so and how many messages can still be read.

    Examples:

      sensorimotor inspect a.mcap

      sensorimotor inspect a.mcap --json | jq .detection_rate
    """
    from sensorimotor.recorder.inspect import inspect_file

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


def register(app: typer.Typer) -> None:
    """Add the recorder's commands to the root CLI."""
    app.add_typer(record_app, name="record")
    app.command("inspect")(inspect)
