"""The replay's layout: a Rerun blueprint built apart from the logging (it only needs entity paths).

Left: the 3D scene (robot, markers, trail, camera frustum, overlays). Right: the camera's 2D view, tabs of
time series (joints command vs measured; prediction errors; competition probabilities; detection), and
the text log (segments, log lines, competition winners).
"""

from __future__ import annotations

from collections.abc import Sequence

import rerun.blueprint as rrb

from sensorimotor.replay import scene


def build_blueprint(camera_path: str | None, *, overlay_paths: Sequence[str] = (), competition: bool = False,
                    joints: Sequence[str] = ()) -> rrb.Blueprint:
    """The default blueprint of a replay.

    Args:
        camera_path: entity path of the camera (Pinhole), or None when the model has none.
        overlay_paths: root entity path of each pair's overlay (``/overlays/<pair>``).
        competition: whether competition series exist (``/competition``).
        joints: joint names (one series pair each under ``/joints``).
    """
    from sensorimotor.replay import overlays

    series: list[rrb.View] = [rrb.TimeSeriesView(origin=scene.JOINTS, name="joints: command vs measured (rad)")]
    if overlay_paths:
        series.append(rrb.TimeSeriesView(origin=overlays.OVERLAYS, name="prediction error",
                                         contents=[f"{p}/error" for p in overlay_paths]))
        series.append(rrb.TimeSeriesView(origin=overlays.OVERLAYS, name="predicted vs observed",
                                         contents=[f"{p}/state/**" for p in overlay_paths]))
    if competition:
        series.append(rrb.TimeSeriesView(origin=overlays.COMPETITION, name="competition"))
    series.append(rrb.TimeSeriesView(origin=scene.DETECTED, name="detection"))
    right: list[rrb.View | rrb.Container] = []
    if camera_path is not None:
        right.append(rrb.Spatial2DView(origin=camera_path, name="camera", contents=["$origin/**"]))
    right.append(rrb.Tabs(*series))
    right.append(rrb.TextLogView(origin="/", name="log",
                                 contents=[scene.SEGMENTS, scene.LOG, f"{overlays.COMPETITION}/winner"]))
    shares = [2, 2, 1] if camera_path is not None else [3, 1]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin=scene.WORLD, name="scene"),
            rrb.Vertical(*right, row_shares=shares),
            column_shares=[3, 2]),
        collapse_panels=True)
