"""`tool-use` (thesis 4.3.2, Figs. 4.11–4.12): action selection after the body changed — a 20 cm tool on the left.

The robot babbles again with the extension tool on its left hand (its tip marker is the effector now); the new
left pair is trained on 130,151 samples, the right pair on the same 56,844 as before. The target grid of
`action-selection`, extended forward to x = 0.40 m, is simulated with both pairs: the right-side targets the tool
tip reaches better (from the training clouds) should now go to the tool arm (>= 80 %; the nearest-shoulder rule
gives them 0 %), targets near the chest should stay with the right arm. The no-tool map (left pair on 73,149 samples,
the same sessions as `action-selection` with the same seed) is computed beside it, and every choice is checked
against both commands executed in the simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorimotor.experiments import arms as A
from sensorimotor.experiments import report as R
from sensorimotor.experiments.action_selection import (HELDOUT_OFFSET, QUICK_SAMPLES, THESIS_SAMPLES, SelectionConfig,
                                                       baseline_section, collect, map_figure, pair_quality,
                                                       quality_table, quick_overrides, replay_annotations,
                                                       train_and_select, validate, validate_section)
from sensorimotor.experiments.replays import write_replay
from sensorimotor.experiments.runner import Outcome, Run

NAME = "tool-use"
TITLE = "Action selection and tool use"
THESIS = "4.3.2, Figs. 4.11–4.12"
TARGET = "≥ 80 % of the right-side targets the tool tip reaches nearer than the right hand (in the training " \
         "clouds) switch to the tool arm; near-chest targets stay with the right arm (both fractions reported)"

THESIS_TOOL_SAMPLES = 130151
QUICK = {"tool": 1600, "left": QUICK_SAMPLES["left"], "right": QUICK_SAMPLES["right"]}
#: The right shoulder (torso frame, m): far and near are measured from it.
RIGHT_SHOULDER = (0.0, -0.098, 0.100)
#: The thesis' grid extended forward to x = 0.40 m ("the same target positions as Fig. 4.10", and the tool tip's
#: reach beyond the hand's): x = 0.05 … 0.40 m.
TOOL_GRID_X = tuple(round(0.05 * i, 2) for i in range(1, 9))


@dataclass(frozen=True)
class Config(SelectionConfig):
    """Every parameter of the experiment (the action-selection ones, plus the tool's and the target regions)."""

    grid_x: tuple[float, ...] = TOOL_GRID_X
    samples_tool: int = THESIS_TOOL_SAMPLES
    first_seed_tool: int = 5000
    tool_length_m: float = 0.20
    far_from_right_shoulder_m: float = 0.20
    near_chest_x_m: float = 0.10
    near_chest_y_m: float = 0.15
    target_far_switch: float = 0.80
    target_near_right: float = 0.80

    def tool_arms(self) -> list[A.ArmData]:
        return [A.ArmData("left", True, self.samples_tool, self.first_seed_tool),
                A.ArmData("right", False, self.samples_right, self.first_seed_right)]

    def plain_arms(self) -> list[A.ArmData]:
        return [A.ArmData("left", False, self.samples_left, self.first_seed_left),
                A.ArmData("right", False, self.samples_right, self.first_seed_right)]

    def seed_sets(self) -> dict[str, frozenset[int]]:
        """Every recording's seed by role: training blocks, validation babbling, held-out (test) babbling."""
        return A.arm_seed_sets([self.plain_arms()[0], *self.tool_arms()])


def config(quick: bool = False, seed: int = 0) -> Config:
    base = 10_000 * seed
    seeds = {"first_seed_tool": base + 5000, "first_seed_left": base + 1000, "first_seed_right": base + 2000}
    if quick:
        return Config(samples_tool=QUICK["tool"], samples_left=QUICK["left"], samples_right=QUICK["right"],
                      **quick_overrides(), **seeds)
    return Config(**seeds)


def cloud_distance(targets: np.ndarray, cloud: np.ndarray) -> np.ndarray:
    """(n,) distance (m) of each target to the nearest point of a training cloud (m, 3)."""
    from scipy.spatial import cKDTree

    return cKDTree(np.asarray(cloud, np.float64)).query(targets)[0]


def regions(targets: np.ndarray, cfg: Config, tool_cloud: np.ndarray, right_cloud: np.ndarray
            ) -> dict[str, np.ndarray]:
    """Boolean masks of the target regions, fixed before any model was trained:
    tool reach (the scored region) = right half (y < 0) where the tool tip came nearer than the right hand in the
    training clouds (every training effector position of the two arms); far right (the old, geometric posing, kept
    for comparison) = right half and >= `far_from_right_shoulder_m` from the right shoulder; near chest = right
    half, x <= `near_chest_x_m`, |y| <= `near_chest_y_m` and not geometric-far."""
    d = np.linalg.norm(targets - np.array(RIGHT_SHOULDER), axis=1)
    right = targets[:, 1] < -1e-9
    far = right & (d >= cfg.far_from_right_shoulder_m)
    near = right & (targets[:, 0] <= cfg.near_chest_x_m + 1e-9) & (np.abs(targets[:, 1]) <= cfg.near_chest_y_m + 1e-9) \
        & ~far
    reach = right & (cloud_distance(targets, tool_cloud) < cloud_distance(targets, right_cloud))
    return {"tool_reach": reach, "far_right": far, "near_chest": near}


def _share(x: np.ndarray) -> float | None:
    return float(np.mean(x)) if len(x) else None


def fractions(rows: list[dict[str, Any]], masks: dict[str, np.ndarray], left_label: str) -> dict[str, Any]:
    """Share of tool-reach and far-right targets given to the left arm, of near-chest targets given to the right
    arm, and how often the executed better arm agrees; the nearest-shoulder rule gives every one of the right
    half's targets to the right arm."""
    choice = np.array([r["choice"] for r in rows])
    best = np.array([r["best"] for r in rows])
    y = np.array([r["target"][1] for r in rows])
    far, near, reach = masks["far_right"], masks["near_chest"], masks["tool_reach"]
    differ = np.array([r["differ"] for r in rows], bool)
    return {"n_tool_reach": int(reach.sum()), "tool_reach_to_left": _share(choice[reach] == left_label),
            "tool_reach_left_really_better": _share(best[reach] == left_label),
            "tool_reach_agreement": _share(choice[reach & differ] == best[reach & differ]),
            "n_tool_reach_differ": int((reach & differ).sum()),
            "tool_reach_to_left_baseline": _share(np.array([A.side_rule(r["target"], (left_label, "right"))
                                                            for r in rows])[reach] == left_label),
            "n_far_right": int(far.sum()), "far_right_to_left": float(np.mean(choice[far] == left_label)),
            "far_right_left_really_better": float(np.mean(best[far] == left_label)),
            "n_far_right_beside_right_arm": int(np.sum(far & (y <= -0.2 + 1e-9))),
            "n_near_chest": int(near.sum()), "near_chest_to_right": float(np.mean(choice[near] == "right")),
            "near_chest_right_really_better": float(np.mean(best[near] == "right"))}


def reach_figure(path: Any, clouds: dict[str, np.ndarray], title: str) -> str:
    """Fig. 4.11-like: top-down reachable spaces (babbled effector positions) of the arms."""
    plt = R.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.4), layout="constrained")
    colors = {"left": (0.3, 0.7, 0.3), "left-tool": (0.85, 0.5, 0.1), "right": (0.3, 0.55, 0.9)}
    for lab, pts in clouds.items():
        ax.scatter(-pts[:, 1], pts[:, 0], s=1, alpha=0.3, color=colors.get(lab, "0.5"), rasterized=True,
                   label=f"{lab} arm")
    ax.set_aspect("equal")
    ticks = np.array([-0.4, -0.2, 0, 0.2, 0.4])
    ax.set_xticks(ticks, [f"{-v:.1f}" for v in ticks])
    ax.set_xlabel("← left      y (m)      right →")
    ax.set_ylabel("x forward (m)")
    ax.legend(markerscale=8, fontsize=8)
    ax.set_title(title, fontsize=10)
    return R.save(fig, path)


def run(run: Run, cfg: Config) -> Outcome:
    from sensorimotor.datasets import open_dataset

    tool_arms, plain_arms = cfg.tool_arms(), cfg.plain_arms()
    every = [plain_arms[0], tool_arms[0], plain_arms[1]]
    dataset, files, sessions = collect(run, cfg, every)
    targets = A.grid(cfg.grid_x, cfg.grid_y, cfg.grid_z)
    ds = open_dataset(dataset)
    # every training effector position of the tool arm and the right arm (no subsample: the region's edge)
    full = {a.label: A.babbling_cloud(ds, a, cfg.strategy, files, a.samples, run.seed) for a in tool_arms}
    masks = regions(targets, cfg, full["left-tool"], full["right"])
    val = validate(run, cfg, every, dataset, files)
    # the right arm's pairs and targets are the same in both selections: its commands are executed once
    executed: dict[bytes, np.ndarray] = {}
    trained_plain, sel_plain = train_and_select(run, cfg, plain_arms, dataset, files, targets, val, executed=executed)
    trained_tool, sel_tool = train_and_select(run, cfg, tool_arms, dataset, files, targets, val, suffix="-tool",
                                              executed=executed)
    quality = pair_quality(run, cfg, every, {"left": "models", "left-tool": "models-tool", "right": "models"})
    clouds = {a.label: A.babbling_cloud(ds, a, cfg.strategy, files, 6000, run.seed) for a in every}
    figs = [reach_figure(run.folder / "reachable_spaces.png", clouds,
                         "Reachable spaces, with the tool on the left (cf. thesis Fig. 4.11)"),
            map_figure(run.folder / "selection_map_tool.png", sel_tool,
                       {k: clouds[k] for k in ("left-tool", "right")}, ("left-tool", "right"), cfg.grid_z,
                       "With the 20 cm tool on the left hand (cf. thesis Fig. 4.12)"),
            map_figure(run.folder / "selection_map_no_tool.png", sel_plain,
                       {k: clouds[k] for k in ("left", "right")}, ("left", "right"), cfg.grid_z,
                       "Without the tool (cf. thesis Fig. 4.10)")]
    first = [sessions[a.label][0]["file"] for a in tool_arms]
    primary = "mlp" if "mlp" in cfg.backends else cfg.backends[0]
    rrd = write_replay(run, dataset, first, [run.folder / "models-tool" / f"{a.label}-{primary}" for a in tool_arms],
                       replay_annotations(sel_tool[primary]["targets"], ("left-tool", "right")),
                       deps=["dataset", "models-tool", "select-tool"])
    figures: dict[str, Any] = {}
    for b in cfg.backends:
        figures[b] = {"tool": {**sel_tool[b]["summary"], **fractions(sel_tool[b]["targets"], masks, "left-tool")},
                      "no_tool": {**sel_plain[b]["summary"], **fractions(sel_plain[b]["targets"], masks, "left")}}
    verdicts = {}
    for b in cfg.backends:
        t = figures[b]["tool"]
        verdicts[f"tool_reach_switch_{b}"] = t["tool_reach_to_left"] is not None and \
            t["tool_reach_to_left"] >= cfg.target_far_switch
        verdicts[f"near_chest_right_{b}"] = t["near_chest_to_right"] >= cfg.target_near_right
    results = {
        "setup": {"samples": {a.label: a.samples for a in every}, "n_targets": len(targets),
                  "regions": {k: v.tolist() for k, v in masks.items()}, "right_shoulder": RIGHT_SHOULDER,
                  "sessions": sessions, "trained": trained_plain + trained_tool,
                  "held_out": "targets are the fixed grid of action-selection; ground truth is the simulator "
                              "executing each command"},
        "figures": figures,
        "baseline": {c: {b: A.baseline_comparison(sel[b]["targets"], labs) for b in cfg.backends}
                     for c, sel, labs in (("tool", sel_tool, ("left-tool", "right")),
                                          ("no_tool", sel_plain, ("left", "right")))},
        "thesis": {"samples_tool": THESIS_TOOL_SAMPLES, "samples_right": THESIS_SAMPLES["right"]},
        "targets": {"tool": {b: sel_tool[b]["targets"] for b in cfg.backends},
                    "no_tool": {b: sel_plain[b]["targets"] for b in cfg.backends}},
        "pair_quality": quality,
        "validate": val,
        "files": {"figures": figs, "replay": rrd},
    }
    reach = {k: float(np.percentile(v[:, 0], 99)) for k, v in clouds.items()}
    results["setup"]["forward_reach_p99_m"] = reach
    report = _report(run, cfg, every, sessions, figures, masks, figs, rrd, reach, quality)
    report += validate_section(val)
    report += baseline_section(results["baseline"]["tool"], "the nearest-shoulder rule (the arm whose shoulder is "
                               "nearer the target: left if y > 0), with the tool on the left")
    return Outcome(results, report, verdicts)


def _report(run: Run, cfg: Config, every: list[A.ArmData], sessions: dict[str, list[dict[str, Any]]],
            figures: dict[str, Any], masks: dict[str, np.ndarray], figs: list[str], rrd: str,
            reach: dict[str, float], quality: dict[str, dict[str, Any]]) -> str:
    size = "quick" if run.quick else "full"
    seeds = {k: f"{v[0]['seed']}–{v[-1]['seed']}" for k, v in sessions.items()}
    hours = {k: sum(r["duration_recorded"] for r in v) / 3600 for k, v in sessions.items()}
    bs = list(cfg.backends)
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "", f"Thesis {THESIS}. Target: {TARGET}.", "",
             "## Setup", "",
             R.setup(cfg, [
                 f"Babbling: {cfg.strategy.upper()}, sessions of {cfg.session_s:g} simulated s; seeds "
                 + ", ".join(f"{k}: {seeds[k]} ({len(sessions[k])} sessions, {hours[k]:.2f} h)" for k in seeds)
                 + ". The left and right sessions are those of `action-selection` with the same seed.",
                 f"The tool: a {cfg.tool_length_m * 100:g} cm stick on the left hand, its tip marker the effector "
                 "of the tool sessions (DESIGN §3).",
                 "Pairs, targets, selection and ground truth as in `action-selection` (S = hand_xyz, M = "
                 "arm_targets, history 0; the same grid; both commands executed in the simulator).",
                 f"Targets: the grid x ∈ {list(cfg.grid_x)} (the thesis' grid extended forward to "
                 f"{max(cfg.grid_x):g} m), y ∈ {list(cfg.grid_y)}, z ∈ {list(cfg.grid_z)} m.",
                 f"Scored region (tool reach): y < 0 where the tool tip came nearer than the right hand in the "
                 f"training clouds (every training effector position): {int(masks['tool_reach'].sum())} targets. "
                 "The nearest-shoulder rule gives all of them to the right arm.",
                 f"Old regions, fixed by geometry (kept for comparison): far right = y < 0 and ≥ "
                 f"{cfg.far_from_right_shoulder_m:g} m from the right shoulder {RIGHT_SHOULDER} m (the right hand "
                 f"reaches ≈ 0.22 m): {int(masks['far_right'].sum())} targets; near chest = y < 0, x ≤ "
                 f"{cfg.near_chest_x_m:g} m, |y| ≤ {cfg.near_chest_y_m:g} m, not far: "
                 f"{int(masks['near_chest'].sum())} targets.",
             ]), "",
             "## Thesis | ours", "",
             R.table(["quantity", "thesis", "ours"], [
                 ["tool-arm training samples", THESIS_TOOL_SAMPLES, every[1].samples],
                 ["right-arm training samples", THESIS_SAMPLES["right"], every[2].samples],
                 ["left-arm samples without the tool (Fig. 4.10)", THESIS_SAMPLES["left"], every[0].samples],
                 ["far targets on the right", "go to the tool arm (text, Fig. 4.12; no count given)",
                  ", ".join(f"{b}: {R.pct(figures[b]['tool']['tool_reach_to_left'])}" for b in bs)
                  + " of the tool-reach targets"],
                 ["targets near the chest", "only the right arm reaches them (text)",
                  ", ".join(f"{b}: {R.pct(figures[b]['tool']['near_chest_to_right'])} right" for b in bs)],
             ]), "",
             "## Results", "",
             R.table(["", *[f"{b} with tool" for b in bs], *[f"{b} without" for b in bs]], [
                 ["tool-reach targets given to the left arm",
                  *[R.pct(figures[b][c]["tool_reach_to_left"]) for c in ("tool", "no_tool") for b in bs]],
                 ["tool-reach targets the left arm really reaches better (executed)",
                  *[R.pct(figures[b][c]["tool_reach_left_really_better"]) for c in ("tool", "no_tool") for b in bs]],
                 ["agreement with execution on tool-reach targets (differ > 1 cm)",
                  *[R.pct(figures[b][c]["tool_reach_agreement"]) for c in ("tool", "no_tool") for b in bs]],
                 ["tool-reach targets given to the left arm by the nearest-shoulder rule",
                  *[R.pct(figures[b][c]["tool_reach_to_left_baseline"]) for c in ("tool", "no_tool") for b in bs]],
                 ["far-right targets given to the left arm",
                  *[R.pct(figures[b][c]["far_right_to_left"]) for c in ("tool", "no_tool") for b in bs]],
                 ["far-right targets the left arm really reaches better (executed)",
                  *[R.pct(figures[b][c]["far_right_left_really_better"]) for c in ("tool", "no_tool") for b in bs]],
                 ["near-chest targets given to the right arm",
                  *[R.pct(figures[b][c]["near_chest_to_right"]) for c in ("tool", "no_tool") for b in bs]],
                 ["near-chest targets the right arm really reaches better (executed)",
                  *[R.pct(figures[b][c]["near_chest_right_really_better"]) for c in ("tool", "no_tool")
                    for b in bs]],
                 ["left arm chosen, all targets",
                  *[R.pct(next(iter(figures[b][c]["choice_share"].values()))) for c in ("tool", "no_tool")
                    for b in bs]],
                 ["agreement with execution (differ > 1 cm)",
                  *[R.pct(figures[b][c]["agreement"]) for c in ("tool", "no_tool") for b in bs]],
                 ["targets where the executed errors differ",
                  *[figures[b][c]["n_differ"] for c in ("tool", "no_tool") for b in bs]],
                 ["median executed error of the chosen arm (mm)",
                  *[figures[b][c]["executed_error_chosen_median_mm"] for c in ("tool", "no_tool") for b in bs]],
             ]), "",
             f"Each pair on held-out babbling (one more session per arm, seeds "
             f"{', '.join(str(a.first_seed + HELDOUT_OFFSET) for a in every)}, {cfg.heldout_s:g} s; median "
             "errors, executed = the simulated command run in the simulator):", "",
             quality_table(quality), "",
             *[f"![{f}]({f})" for f in figs], "",
             f"Replay: `{rrd}` (the first tool session and the first right-arm session with the tool and right MLP "
             "pairs' overlays; the targets coloured by P(tool arm) and the chosen arm's reached effector).", "",
             "## Verdict", ""]
    for b in bs:
        t = figures[b]["tool"]
        met = t["tool_reach_to_left"] is not None and t["tool_reach_to_left"] >= cfg.target_far_switch
        lines.append(R.verdict(met, f"{b}: tool-reach targets to the tool arm ≥ {cfg.target_far_switch:.0%} "
                                    "(nearest-shoulder rule: 0 %)",
                               f"{R.pct(t['tool_reach_to_left'])} of {t['n_tool_reach']} (the tool arm really "
                               f"reaches better on {R.pct(t['tool_reach_left_really_better'])}; agreement with the "
                               f"executed better arm {R.pct(t['tool_reach_agreement'])} of "
                               f"{t['n_tool_reach_differ']})",
                               "" if met else "The pairs' simulated errors rank the right arm first on too many "
                                              "targets the tool tip reaches better."))
        lines.append(f"- {b}, the old geometric posing (far right = ≥ {cfg.far_from_right_shoulder_m:g} m from the "
                     f"right shoulder, now on the extended grid; not a target any more): "
                     f"{R.pct(t['far_right_to_left'])} of {t['n_far_right']} to the tool arm; the tool arm really "
                     f"reaches better on {R.pct(t['far_right_left_really_better'])} of them.")
        met = t["near_chest_to_right"] >= cfg.target_near_right
        lines.append(R.verdict(met, f"{b}: near-chest targets stay with the right arm (≥ "
                                    f"{cfg.target_near_right:.0%}, our bar: the issue asks that they stay)",
                               f"{R.pct(t['near_chest_to_right'])} of {t['n_near_chest']}", "" if met else
                               "Some near-chest targets go to the tool arm."))
    return "\n".join(lines) + "\n"
