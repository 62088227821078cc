"""`sensorimotor import-mapping` and `inspect BAG --mapping MAP` (foreign logs, DESIGN §5)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from sensorimotor.console import check_output, guarded, out_console, safe


@guarded
def import_mapping_cmd(
    bags: list[Path] = typer.Argument(..., help="ROS 2 bags (rosbag2 folders with metadata.yaml, or MCAP files)."),
    out: Path = typer.Option(..., "-o", "--out", help="The mapping file to write (TOML)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing mapping file."),
) -> None:
    """Write a starting topic mapping for foreign logs, each choice commented, for you to edit.

    It picks the joint-state topic (sensor_msgs/msg/JointState or foxglove.JointStates), the tf topics,
    the effector (the end of the longest tf chain) and the robot description; it says what it could not
    find. A bag without joint states is refused in one line naming the topics it has.

    Examples:

      sensorimotor import-mapping my_bag/ -o arm.toml

      sensorimotor import-mapping run1.mcap run2.mcap -o arm.toml --force
    """
    from sensorimotor.datasets.ros_template import starting_mapping
    from sensorimotor.errors import UsageError
    from sensorimotor.paths import write_text_atomic

    for b in bags:
        if not b.exists():
            raise UsageError(f"input {str(b)!r} does not exist")
    check_output(out, force)
    text = starting_mapping(list(bags))
    write_text_atomic(out, text)
    out_console.print(f"wrote {safe(out)}: edit it, then `sensorimotor convert BAG -o DS --mapping {safe(out)}`")


def foreign_inspect(bag: Path, mapping_path: Path, as_json: bool) -> None:
    """`inspect BAG --mapping MAP`: per mapped topic the rate, jitter and gaps, and the resampled frames."""
    from sensorimotor.datasets import ros_grid as gr
    from sensorimotor.datasets.ros_ingest import _robot_joints, never_complete, plan
    from sensorimotor.datasets.ros_mapping import load_mapping
    from sensorimotor.datasets.ros_read import read_bag, read_description, topic_stats

    mapping = load_mapping(mapping_path)
    description = None
    if mapping.urdf is None:
        description = read_description(bag, mapping)
    joints = _robot_joints(mapping, description, str(bag))
    samples = read_bag(bag, mapping, joints=joints)
    stats = topic_stats(samples, mapping.gap)
    urdf = Path(mapping.urdf).read_bytes() if mapping.urdf is not None else description
    p = plan(samples, mapping, None, str(bag), urdf)
    gaps, hand_gaps, seen = 0, 0, {name: 0 for name in p.objects}
    for _, w in gr.windows(p, 4096):  # counted window by window: flat memory
        gaps += int(w["qgap"].sum())
        hand_gaps += int(w["hgap"].sum()) if w["hgap"] is not None else 0
        for name, (_, g) in w["objects"].items():
            seen[name] += int((~g).sum())
    never_complete(p, mapping, p.n - hand_gaps, seen, str(bag))
    r = {"fps": p.fps}
    report = {"bag": str(bag), "fps": p.fps, "frames": p.n, "gap_frames": gaps,
              "effector_gap_frames": hand_gaps if p.hand is not None else None,
              "joints": list(joints),
              "topics": {t: {"schema": s.schema, "messages": s.messages, "rate_hz": s.rate, "jitter_s": s.jitter,
                             "gaps": s.gaps} for t, s in stats.items()}}
    if as_json:
        typer.echo(json.dumps(report))
        return
    out_console.print(f"{safe(bag)}: {report['frames']} frames at {r['fps']:.2f} Hz, {report['gap_frames']} gap "
                      f"frames (joints), {report['effector_gap_frames']} (effector); joints "
                      f"{safe(', '.join(joints))}")
    for t, s in stats.items():
        out_console.print(f"  {safe(t)} ({safe(s.schema)}): {s.messages} messages, {s.rate:.2f} Hz, jitter "
                          f"{s.jitter * 1e3:.2f} ms, {s.gaps} gaps > {mapping.gap:g} s")


def register(app: typer.Typer) -> None:
    """Add `import-mapping` to the root CLI."""
    app.command("import-mapping")(import_mapping_cmd)
