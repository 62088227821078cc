"""The `strategies` experiment's figures and report.md."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Run
from sensorimotor.experiments.strategies_config import (ENERGY_JOINTS, TARGET, THESIS, THESIS_CURRENT,
                                                        THESIS_DETECTIONS, THESIS_DISTANCE, THESIS_MAX_JUMP,
                                                        THESIS_RANKING, TITLE, Config)


def figures(run: Run, cfg: Config, s: dict[str, Any], cv: dict[str, Any], measures: dict[str, Any],
            files: dict[str, list[str]], traj: dict[str, Any]) -> list[str]:
    plt = R.pyplot()
    colors = {"pr": "tab:red", "rw": "tab:blue", "irw": "tab:green"}
    out = []
    # 1. learning curves, one figure: against samples and against babbling time
    fig, axes = plt.subplots(1, 2, figsize=(10.5, 4), layout="constrained")
    for st in cfg.strategies:
        p = s["per_strategy"][st]
        m, sd = np.array(p["curve_by_samples_mm"]), np.array(p["curve_by_samples_std_mm"])
        axes[0].plot(cv["sizes"], m, "o-", color=colors.get(st), label=st.upper())
        axes[0].fill_between(cv["sizes"], m - sd, m + sd, color=colors.get(st), alpha=0.15)
        for f in files[st]:
            axes[1].plot(cv["times_s"], cv["sessions"][f]["error_by_time_mm"], "-", color=colors.get(st), alpha=0.3,
                         lw=0.8)
        axes[1].plot(cv["times_s"], p["curve_by_time_mm"], "o-", color=colors.get(st), label=st.upper(), lw=2)
    axes[1].set_xticks(cv["times_s"])
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    for ax, xl in zip(axes, ("training samples (detections)", "babbling time (simulated s)")):
        ax.set_xscale("log")
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(xl)
        ax.set_ylabel("forward error on held-out configurations (mm)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    axes[0].set_title("5-NN body map, mean ± std over seeds", fontsize=9)
    axes[1].set_title("the same against time (thin: single seeds)", fontsize=9)
    out.append(R.save(fig, run.folder / "learning_curves.png"))
    # 2. Table A.1 / A.2 beside the thesis
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), layout="constrained")
    x = np.arange(len(cfg.strategies))
    ours = [s["per_strategy"][st]["detections_per_s"] for st in cfg.strategies]
    axes[0].bar(x - 0.2, [THESIS_DETECTIONS[st] for st in cfg.strategies], 0.4, label="thesis", color="0.6")
    axes[0].bar(x + 0.2, [o["mean"] for o in ours], 0.4, yerr=[o["std"] for o in ours], label="ours", color="tab:blue")
    for i, st in enumerate(cfg.strategies):
        axes[0].scatter([i + 0.2] * len(files[st]), [measures[f]["detections_per_s"] for f in files[st]], s=8,
                        color="k", zorder=3)
    axes[0].set_title("detections per second (Table A.1)", fontsize=9)
    for ax, key, thesis, title in ((axes[1], "distance_ratios", THESIS_DISTANCE, "distance covered / PR's"),
                                   (axes[2], "torque_ratios", THESIS_CURRENT,
                                    "torque (ours) · current (thesis) / PR's")):
        ax.bar(x - 0.2, [thesis["pr"][st] for st in cfg.strategies], 0.4, label="thesis", color="0.6")
        ax.bar(x + 0.2, [s[key]["pr"][st] for st in cfg.strategies], 0.4, label="ours", color="tab:orange")
        ax.set_title(f"{title} (Table A.2)", fontsize=9)
    for ax in axes:
        ax.set_xticks(x, [st.upper() for st in cfg.strategies])
        ax.legend(fontsize=8)
    out.append(R.save(fig, run.folder / "tables_a1_a2.png"))
    # 3. typical trajectories (Fig. A.1)
    fig, axes = plt.subplots(len(cfg.strategies), 2, figsize=(11, 2.4 * len(cfg.strategies)), sharex=True,
                             layout="constrained", squeeze=False)
    for i, st in enumerate(cfg.strategies):
        tt = traj[st]
        t = np.asarray(tt["t"])
        for j, name in enumerate(ENERGY_JOINTS[2:]):
            axes[i, 0].plot(t, np.degrees(np.asarray(tt["arm"])[:, j]), lw=1, label=name)
        for j, name in enumerate(ENERGY_JOINTS[:2]):
            axes[i, 1].plot(t, np.degrees(np.asarray(tt["head"])[:, j]), lw=1, label=name)
        det = np.asarray(tt["detected"], bool)
        axes[i, 1].fill_between(t, -120, 120, where=det, color="tab:green", alpha=0.12, step="mid",
                                label="hand detected")
        axes[i, 0].set_ylabel(f"{st.upper()}: arm (deg)")
        axes[i, 1].set_ylabel("neck (deg)")
    axes[0, 0].legend(fontsize=7, ncol=4)
    axes[0, 1].legend(fontsize=7, ncol=3)
    for ax in axes[-1]:
        ax.set_xlabel("simulated time (s)")
    fig.suptitle("Typical arm and neck joint trajectories per strategy (cf. thesis Fig. A.1)")
    out.append(R.save(fig, run.folder / "trajectories.png"))
    return out


def _ms(st: dict[str, float], digits: int = 3) -> str:
    return (f"{R.fmt(st['mean'], digits)} ± {R.fmt(st['std'], 2)} "
            f"({R.fmt(st['min'], digits)}–{R.fmt(st['max'], digits)})")


def _why(kind: str, ours: tuple[str, ...], s: dict[str, Any], cfg: Config) -> str:
    """Plain words for a ranking that differs from the thesis' (measured facts only; docs/experiments.md
    discusses causes)."""
    ps = s["per_strategy"]
    key = {"detections": "detections_per_s", "distance": "distance_deg", "current": "torque_mean_nm"}[kind]
    unit = {"detections": "/s", "distance": "°", "current": " N·m"}[kind]
    order = "most first" if kind == "detections" else "least first"
    ranges = {x: (ps[x][key]["min"], ps[x][key]["max"]) for x in cfg.strategies}
    text = ", ".join(f"{x.upper()} {R.fmt(lo)}–{R.fmt(hi)}{unit}" for x, (lo, hi) in ranges.items())
    swapped = [(a, b) for i, a in enumerate(ours) for b in ours[i + 1:]
               if THESIS_RANKING[kind].index(a) > THESIS_RANKING[kind].index(b)]
    overlap = [f"{a.upper()}/{b.upper()}" for a, b in swapped
               if ranges[a][0] <= ranges[b][1] and ranges[b][0] <= ranges[a][1]]
    line = (f"ours ranks {' > '.join(x.upper() for x in ours)} ({order}), the thesis "
            f"{' > '.join(x.upper() for x in THESIS_RANKING[kind])}; per-seed ranges: {text}.")
    if overlap:
        line += (f" The seeds' ranges of {', '.join(overlap)} overlap: with {cfg.seeds} seeds that order is not "
                 "settled.")
    else:
        line += " The seeds' ranges do not overlap: the order differs in our simulation."
    if kind == "detections":
        d = {x: ps[x]["diagnostics"] for x in cfg.strategies}
        line += (" Measured: the hand marker is in the image in "
                 + ", ".join(f"{x.upper()} {R.pct(d[x]['in_image'], 0)}" for x in cfg.strategies)
                 + " of the frames, and detected in "
                 + ", ".join(f"{x.upper()} {R.pct(d[x]['detected_when_in_image'], 0)}" for x in cfg.strategies)
                 + " of those (the rest face away from the camera or are hidden); an arm joint is within "
                 f"{cfg.limit_margin_deg:g}° of its range limit in "
                 + ", ".join(f"{x.upper()} {R.pct(d[x]['near_limit'], 0)}" for x in cfg.strategies)
                 + " of the frames.")
    return line


def _report(run: Run, cfg: Config, s: dict[str, Any], measures: dict[str, Any], cv: dict[str, Any],
            files: dict[str, list[str]], test_specs: list[Any], figs: list[str], rrd: str,
            verdicts: dict[str, bool]) -> str:
    size = "quick" if run.quick else "full"
    ps = s["per_strategy"]
    sts = cfg.strategies
    seeds = ", ".join(f"{st.upper()} {cfg.seed_of(j, 0)}–{cfg.seed_of(j, cfg.seeds - 1)}" for j, st in enumerate(sts))
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "", f"Thesis {THESIS}. Target: {TARGET}.", "",
             "## Setup", "",
             R.setup(cfg, [
                 f"Babbling: the {cfg.arm} arm, {cfg.seeds} sessions per strategy of {cfg.duration_s:g} simulated s "
                 f"(seeds {seeds}); ranges and steps as in App. A, clipped to the joint limits.",
                 f"Held-out test: {cfg.n_test} configurations, an equal seeded share (seed {cfg.test_seed}) of the "
                 f"detected samples of one more session per strategy (seeds "
                 f"{', '.join(str(t.seed) for t in test_specs)}), executed in the simulator: the true hand position "
                 "is the ground truth (thesis Fig. 3.9).",
                 f"Forward model: {cfg.knn.n_neighbors}-NN, arm joints (measured) → hand position (detected estimate); learning "
                 f"curve sizes {cv['sizes']} (random seeded subsets) and babbling-time prefixes "
                 f"{list(cv['times_s'])} s.",
                 "Energy: distance = sum over the 4 arm and 2 neck joints of |Δq| per frame (deg); torque = mean over "
                 "frames of the sum of their |actuator torque| (N·m), our stand-in for the real robot's current.",
                 "Goal babbling: compared on coverage and forward error in its own section below (not in Tables "
                 "A.1/A.2).",
             ]), "",
             "## Thesis | ours", "",
             "Table A.1 (ours: mean ± std over seeds, (min–max)):", "",
             R.table(["", *[f"{st.upper()} {who}" for st in sts for who in ("thesis", "ours")]], [
                 ["detections per s", *[c for st in sts for c in (THESIS_DETECTIONS[st],
                                                                   _ms(ps[st]["detections_per_s"]))]],
                 ["max jump (deg), possible", *[c for st in sts for c in (THESIS_MAX_JUMP[st],
                                                                          ps[st]["max_jump_possible_deg"]["mean"])]],
                 ["max jump (deg), observed",
                  *[c for st in sts for c in ("–", _ms(ps[st]["max_jump_observed_deg"]))]],
             ]), "",
             "Table A.2, entry (row, column) = column's value / row's value. Distance covered (thesis: simulation) "
             "and electric current (thesis: real robot; ours: actuator torque):", "",
             R.table(["distance", *[f"{c.upper()} thesis / ours" for c in sts]],
                     [[r.upper(), *[f"{THESIS_DISTANCE[r][c]:.3f} / {s['distance_ratios'][r][c]:.3f}" for c in sts]]
                      for r in sts]), "",
             R.table(["current / torque", *[f"{c.upper()} thesis / ours" for c in sts]],
                     [[r.upper(), *[f"{THESIS_CURRENT[r][c]:.3f} / {s['torque_ratios'][r][c]:.3f}" for c in sts]]
                      for r in sts]), "",
             R.table(["ranking (best first)", "thesis", "ours"], [
                 ["detections (most first)", *[" > ".join(x.upper() for x in v) for v in
                                               (THESIS_RANKING["detections"], s["ranking"]["detections"])]],
                 ["distance (least first)", *[" > ".join(x.upper() for x in v) for v in
                                              (THESIS_RANKING["distance"], s["ranking"]["distance"])]],
                 ["current / torque (least first)", *[" > ".join(x.upper() for x in v) for v in
                                                      (THESIS_RANKING["current"], s["ranking"]["current"])]],
                 ["learning speed", "RW best (text)", "by forward error after the full session: "
                  + " > ".join(x.upper() for x in s["ranking"]["forward_error_8min"])],
             ]), "",
             "## Results", "",
             R.table(["", *[st.upper() for st in sts]], [
                 ["samples per session", *[_ms(ps[st]["samples"], 4) for st in sts]],
                 ["joint distance per session (deg)", *[_ms(ps[st]["distance_deg"], 4) for st in sts]],
                 ["mean |torque| (N·m)", *[_ms(ps[st]["torque_mean_nm"]) for st in sts]],
                 ["forward error, full session (mm)", *[_ms(ps[st]["forward_error_mm"]) for st in sts]],
                 ["frames with the hand marker in the image",
                  *[R.pct(ps[st]["diagnostics"]["in_image"]) for st in sts]],
                 ["… of those, detected (facing the camera, not hidden)",
                  *[R.pct(ps[st]["diagnostics"]["detected_when_in_image"]) for st in sts]],
                 [f"frames with an arm joint within {cfg.limit_margin_deg:g}° of its range limit",
                  *[R.pct(ps[st]["diagnostics"]["near_limit"]) for st in sts]],
                 *[[f"forward error after {t:g} s (mm)", *[R.fmt(ps[st]["curve_by_time_mm"][i]) for st in sts]]
                   for i, t in enumerate(cv["times_s"])],
             ]), "",
             *[f"![{f}]({f})" for f in figs], "",
             f"Replay: `{rrd}` (the first session of each strategy, with each strategy's body map overlaid).", "",
             "## Verdict", "",
             R.verdict(True, "every Table A.1 and A.2 figure beside the thesis' for every strategy, with the spread "
                             "over seeds, and the learning curves in one figure",
                       f"{len(sts)} strategies × {cfg.seeds} seeds reported, `learning_curves.png`")]
    for kind in THESIS_RANKING:
        met = verdicts[f"{kind}_ranking_as_thesis"]
        ours = " > ".join(x.upper() for x in s["ranking"][kind])
        lines.append(R.verdict(met, f"{kind} ranking as the thesis' ("
                               + " > ".join(x.upper() for x in THESIS_RANKING[kind]) + "; not a target: reported)",
                               ours, "" if met else _why(kind, tuple(s["ranking"][kind]), s, cfg)))
    return "\n".join(lines) + "\n"
