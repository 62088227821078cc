"""The `pointing` experiment's figures and replay annotations (see `pointing` for what is measured)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Run

if TYPE_CHECKING:
    from sensorimotor.experiments.pointing import Config


def figures(run: Run, ev: dict[str, Any], kb_xyz: np.ndarray, cfg: Config) -> list[str]:
    plt = R.pyplot()
    rows = ev["targets"]
    sh = np.asarray(ev["shoulder"])
    t = np.array([r["target"] for r in rows])
    h = np.array([r["reached_3d"] for r in rows])
    a3 = np.array([r["angle_3d_deg"] for r in rows])
    a2 = np.array([r["angle_2d_deg"] for r in rows if r["angle_2d_deg"] is not None])
    out = []
    # 1. angles
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), layout="constrained")
    bins = np.linspace(0, 180, 37)
    axes[0].hist(a3, bins=bins, alpha=0.8, label=f"3D map (median {np.median(a3):.1f}°)")
    if len(a2):
        axes[0].hist(a2, bins=bins, alpha=0.6, label=f"2D image-only map (median {np.median(a2):.1f}°)")
    axes[0].axvline(cfg.target_angle_deg, color="k", ls="--", lw=1, label=f"target {cfg.target_angle_deg:g}°")
    axes[0].set_xlabel("angle shoulder→hand vs shoulder→target (deg)")
    axes[0].set_ylabel("targets")
    axes[0].legend(fontsize=8)
    axes[1].scatter([r["head_distance_m"] for r in rows], a3, s=10)
    axes[1].axhline(cfg.target_angle_deg, color="k", ls="--", lw=1)
    axes[1].set_xlabel("target distance from the head (m)")
    axes[1].set_ylabel("3D-map pointing angle (deg)")
    fig.suptitle(f"Pointing at out-of-reach targets with the {cfg.knn.n_neighbors}-NN body map")
    out.append(R.save(fig, run.folder / "pointing_angles.png"))
    # 2. scene: top and side views with rays
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), layout="constrained")
    show = np.arange(0, len(rows), max(1, len(rows) // 25))
    for ax, (i, j, xl, yl) in zip(axes, ((1, 0, "y left (m)", "x forward (m)"), (0, 2, "x forward (m)", "z up (m)"))):
        ax.scatter(kb_xyz[:, i], kb_xyz[:, j], s=1, color=(0.6, 0.8, 0.6), alpha=0.3, rasterized=True,
                   label="babbled hand positions")
        ax.scatter(t[:, i], t[:, j], s=12, color="tab:red", label="targets")
        for k in show:
            ax.plot([sh[i], t[k, i]], [sh[j], t[k, j]], color="0.7", lw=0.6, ls="--")
            ax.plot([sh[i], h[k, i]], [sh[j], h[k, j]], color="tab:blue", lw=1.2)
        ax.scatter(h[:, i], h[:, j], s=8, color="tab:blue", label="hand, executed")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_aspect("equal")
    axes[0].invert_xaxis()
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Pointing gestures: shoulder→target (dashed) and shoulder→hand (blue)")
    out.append(R.save(fig, run.folder / "pointing_scene.png"))
    # 3. the 2D map's ambiguity
    amb = ev["ambiguity"]
    xyz, joints, head = np.asarray(amb["hand_xyz"]), np.degrees(np.asarray(amb["joints"])), np.asarray(amb["head_deg"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    if len(xyz):
        sc = axes[0].scatter(xyz[:, 1], xyz[:, 0], c=head[:, 0], cmap="viridis", s=14)
        fig.colorbar(sc, ax=axes[0], label="HeadYaw (deg)")
        axes[1].scatter(joints[:, 0], joints[:, 1], c=head[:, 0], cmap="viridis", s=14)
    axes[0].scatter(kb_xyz[:, 1], kb_xyz[:, 0], s=1, color="0.85", zorder=0, rasterized=True)
    axes[0].invert_xaxis()
    axes[0].set_xlabel("y left (m)")
    axes[0].set_ylabel("x forward (m)")
    axes[0].set_title(f"hand positions of the {amb['samples']['n']} samples seen within {amb['radius_px']:g} px "
                      "of the image centre", fontsize=8)
    axes[1].set_xlabel("ShoulderPitch (deg)")
    axes[1].set_ylabel("ShoulderRoll (deg)")
    rms = amb["samples"]["rms_deg"]
    axes[1].set_title(f"their arm configurations: RMS spread {R.fmt(rms)}° (one 3D point: "
                      f"{R.fmt(amb['contrast']['rms_deg'])}°)", fontsize=8)
    fig.suptitle("One image point, many arm configurations: the 2D map's ambiguity (cf. thesis Fig. 3.10)")
    out.append(R.save(fig, run.folder / "ambiguity_2d.png"))
    return out


def replay_annotations(ev: dict[str, Any]) -> tuple[Any, ...]:
    from sensorimotor.replay import Annotation

    rows = ev["targets"]
    sh = np.asarray(ev["shoulder"])
    t = np.array([r["target"] for r in rows])
    h = np.array([r["reached_3d"] for r in rows])
    a = np.array([r["angle_3d_deg"] for r in rows])
    good = np.clip(a / 30.0, 0, 1)
    colors = np.column_stack([255 * good, 255 * (1 - good), 60 * np.ones_like(good)]).astype(np.uint8)
    shoulders = np.tile(sh, (len(t), 1))
    ann = [Annotation("targets", points=t, colors=(230, 60, 60), radius=0.01,
                      labels=[f"angle {x:.1f}°" for x in a]),
           Annotation("shoulder_to_target", segments=np.stack([shoulders, t], axis=1), colors=(170, 170, 170),
                      radius=0.001),
           Annotation("shoulder_to_hand", segments=np.stack([shoulders, h], axis=1), colors=colors, radius=0.002),
           Annotation("hand_reached", points=h, colors=colors, radius=0.006)]
    amb = np.asarray(ev["ambiguity"]["hand_xyz"])
    if len(amb):
        ann.append(Annotation("ambiguity_2d/hands_at_image_centre", points=amb, colors=(240, 200, 40), radius=0.004))
    return tuple(ann)
