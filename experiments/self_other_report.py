"""The `self-other` experiment's figures and report (see `self_other` for what is measured)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from sensorimotor.experiments import report as R
from sensorimotor.experiments.runner import Run
from sensorimotor.experiments.self_other_config import (A_SETS, CONFIGS, MOVERS, NAME, THESIS, THESIS_A,
                                                        THESIS_B_SAMPLES, THESIS_TABLES, THESIS_TOPOLOGY, TARGET,
                                                        TITLE, Config)
from sensorimotor.experiments.stats import p_text, window_means

COLORS = {"robot": "tab:blue", "teacher": "tab:orange"}


def _positions(ds: Any, session: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frames, hand (n, 3) m, displacement (n, 3) m/frame) of a session's seen frames."""
    tr = ds.transitions(*A_SETS, 1, where=f"session = '{session}'")
    order = np.argsort(tr.frame)
    return tr.frame[order], tr.state_next[order], tr.motor_prev[order]


def figure_a(path: Path, ds: Any, ids: dict[str, str], traj_files: dict[str, str], a: dict[str, Any]) -> str:
    """Figs. 4.16–4.17 and the errors: hand x and speed per frame for the Nao and the PUMA, then the (a) pair's
    per-frame prediction error on each."""
    plt = R.pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex="col", layout="constrained")
    for j, label in enumerate(("nao", "puma")):
        frames, hand, disp = _positions(ds, ids[traj_files[label]])
        ax = axes[0, j]
        x = 1000 * (hand[:, 0] - np.median(hand[:, 0]))
        ax.plot(frames, x, color="tab:red", lw=1, label="hand x (mm, about the centre)")
        ax.set_ylabel("hand x (mm)", color="tab:red")
        ax2 = ax.twinx()
        ax2.plot(frames, 1000 * np.linalg.norm(disp, axis=1), color="tab:green", lw=1, label="speed")
        ax2.set_ylabel("hand speed (mm/frame)", color="tab:green")
        ax.set_title(f"{'Nao (its own servos)' if label == 'nao' else 'PUMA (constant-velocity strokes)'}: "
                     "back and forth along x (cf. Figs. 4.16–4.17)", fontsize=9)
        ax = axes[1, j]
        err = np.asarray(a["errors_mm"]["a-mlp"][label])
        ax.plot(a["frames"][label], err, color="k", lw=0.8)
        ax.axhline(err.mean(), color="tab:purple", ls="--", lw=1, label=f"mean {err.mean():.2f} mm")
        ax.set_ylabel("prediction error (mm)")
        ax.set_xlabel("frame")
        ax.legend(fontsize=8, loc="upper right")
        ax.set_title("error of the babbling pair (MLP 6-10-3) simulating it", fontsize=9)
    return R.save(fig, path)


def figure_b(path: Path, b: dict[str, Any]) -> str:
    """Tables 4.1–4.3 as bars: per configuration and test trajectory, both pairs' mean errors (log scale), with
    own/other ours vs the thesis'."""
    plt = R.pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True, layout="constrained")
    labels = [t["label"] for t in b["trajectories"]]
    for ax, c in zip(axes, CONFIGS):
        cells = [x for x in b["cells"] if x["config"] == c]
        xs = np.arange(len(cells))
        for k, m in enumerate(MOVERS):
            ax.bar(xs + (k - 0.5) * 0.38, [x[f"mean_{m}"] for x in cells], width=0.38, color=COLORS[m],
                   label=f"{m}-trained pair")
        for i, x in enumerate(cells):
            r, h, _ = THESIS_TABLES[c][i]
            thesis = r / h if x["mover"] == "robot" else h / r
            top = max(x["mean_robot"], x["mean_teacher"])
            ax.text(i, top * 1.15, f"{x['own_other']:.2f}\n({thesis:.2f})", ha="center", fontsize=7)
        ax.set_yscale("log")
        ax.set_xticks(xs, [lab.replace(" trajectory ", " ") for lab in labels], rotation=30, fontsize=8)
        ax.set_title(f"configuration {c} (history {CONFIGS[c]}): own/other (thesis)", fontsize=9)
    top = max(max(x["mean_robot"], x["mean_teacher"]) for x in b["cells"])
    axes[0].set_ylim(top=top * 2.5)  # room for the ratio labels above the bars (the axes share y)
    axes[0].set_ylabel("mean prediction error (m and rad, Euclidean)")
    axes[0].legend(fontsize=8, loc="lower left")
    return R.save(fig, path)


def figure_windows(path: Path, b: dict[str, Any], window: int) -> str:
    """Per-frame errors of both pairs over the first robot and the first teacher test trajectory, their 1 s
    window means, and which pair wins each window."""
    plt = R.pyplot()
    firsts = [next(t for t in b["trajectories"] if t["mover"] == m) for m in MOVERS]
    fig, axes = plt.subplots(len(CONFIGS), 2, figsize=(12, 2.3 * len(CONFIGS) + 0.5), sharex="col",
                             layout="constrained")
    for i, c in enumerate(CONFIGS):
        for j, traj in enumerate(firsts):
            ax = axes[i, j]
            frames = np.asarray(traj["frames"])
            w = next(r for r in b["windows"][c] if r["trajectory"] == traj["label"])
            errs = np.column_stack([traj["errors"][c][m] for m in MOVERS])
            ends, means = window_means(frames, errs, window)
            for k, m in enumerate(MOVERS):
                ax.scatter(frames, errs[:, k], color=COLORS[m], s=2, alpha=0.4, linewidths=0)
                ax.plot(ends, _gaps(ends, means[:, k]), color=COLORS[m], lw=1.2)
            ends = np.asarray(w["window_end"])
            right = np.array([p == traj["mover"] for p in w["predicted"]])
            ax.scatter(ends[~right], np.full((~right).sum(), 1.0), marker="|", color="red", s=30,
                       transform=ax.get_xaxis_transform(), label="window won by the other pair")
            ax.set_yscale("log")
            ax.set_title(f"{traj['label']}, configuration {c}: {100 * right.mean():.1f} % of {window}-frame "
                         "windows right", fontsize=9)
            if j == 0:
                ax.set_ylabel("error")
    for j in range(2):
        axes[-1, j].set_xlabel("frame")
    handles = [plt.Line2D([], [], color=COLORS[m], label=f"{m}-trained pair: per frame (dots), 1 s mean (line)")
               for m in MOVERS]
    axes[0, 0].legend(handles=handles, fontsize=8, loc="upper left")
    return R.save(fig, path)


def _gaps(frames: np.ndarray, y: np.ndarray) -> np.ndarray:
    """`y` with NaN where the next frame is not the following one (so a line breaks at a gap)."""
    y = np.asarray(y, np.float64).copy()
    y[:-1][np.diff(frames) > 1] = np.nan
    return y


def figure_ratios(path: Path, b: dict[str, Any], margin: float) -> str:
    """Own/other error ratio of every cell, ours against the thesis', with the 2× margin."""
    plt = R.pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 4.5), layout="constrained")
    for c, marker in zip(CONFIGS, "osD"):
        cells = [x for x in b["cells"] if x["config"] == c]
        for i, x in enumerate(cells):
            r, h, _ = THESIS_TABLES[c][i]
            thesis = r / h if x["mover"] == "robot" else h / r
            ax.scatter(thesis, x["own_other"], marker=marker, color=COLORS[x["mover"]], s=30,
                       label=f"{c}, {x['mover']} trajectories" if i in (0, 3) else None)
    ax.axhline(1 / margin, color="gray", ls="--", lw=1)
    ax.axvline(1 / margin, color="gray", ls="--", lw=1)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("thesis: own / other mean error")
    ax.set_ylabel("ours: own / other mean error")
    ax.set_title(f"below the dashed lines: the own pair is at least {margin:g}× better", fontsize=9)
    ax.legend(fontsize=7)
    return R.save(fig, path)


def figures(run: Run, cfg: Config, ds: Any, rec: dict[str, Any], a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    from sensorimotor.experiments.sessions import session_ids

    ids = session_ids(ds)
    window = b["window_frames"]
    return [figure_a(run.folder / "nao_puma.png", ds, ids, rec["trajectory_files"], a),
            figure_b(run.folder / "robot_teacher_errors.png", b),
            figure_windows(run.folder / "windows.png", b, window),
            figure_ratios(run.folder / "own_other.png", b, cfg.target_margin)]


# -- the report ----------------------------------------------------------------------------------------------
def _seeds(rows: list[dict[str, Any]]) -> str:
    seeds = [r["seed"] for r in rows]
    return f"{seeds[0]}–{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])


def _hours(rows: list[dict[str, Any]]) -> str:
    return f"{sum(r['duration_recorded'] for r in rows) / 3600:.2f} h"


def _a_section(cfg: Config, a: dict[str, Any], trained: list[dict[str, Any]], s: dict[str, Any]) -> list[str]:
    t = a["tests"]["a-mlp"]["nao"]
    info = next(x for x in trained if x["name"] == "a-mlp")
    n_nao, n_puma = len(a["frames"]["nao"]), len(a["frames"]["puma"])
    lines = ["## (a) Nao vs PUMA, the thesis' posing: a negative control (thesis 4.3.4, Figs. 4.15–4.18)", "",
             "Kept as documented: with M = hand displacement the pair's inputs hold the answer (S(t) = S(t-1) + "
             "M(t-1)), so this measures how well an MLP approximates an identity, not who moved. The hypotheses are "
             "tested below (one-step-ahead and efference copy).", "",
             R.table(["quantity", "thesis", "ours"], [
                 ["babbling training samples", THESIS_A["samples"], info["samples"]],
                 ["MLP inverse / forward", "6-10-3 / 6-10-3", f"{info['topology_inverse']} / "
                                                              f"{info['topology_forward']}"],
                 ["training iterations forward / inverse", f"{THESIS_A['epochs_forward']} / "
                                                           f"{THESIS_A['epochs_inverse']}",
                  f"{info['epochs_forward']} / {info['epochs_inverse']} epochs"],
                 ["frames compared (Nao + PUMA)", THESIS_A["df"] + 2, n_nao + n_puma],
                 ["mean prediction error, Nao (mm)", f"{THESIS_A['mean_nao_mm']:.2f}", f"{t['mean_a']:.2f}"],
                 ["mean prediction error, PUMA (mm)", f"{THESIS_A['mean_puma_mm']:.2f}", f"{t['mean_b']:.2f}"],
                 ["Nao / PUMA mean error", f"{THESIS_A['mean_nao_mm'] / THESIS_A['mean_puma_mm']:.3f}",
                  f"{t['mean_a'] / t['mean_b']:.3f}"],
                 ["t (df)", f"{THESIS_A['t']} ({THESIS_A['df']})", f"{t['t']:.2f} ({t['df']})"],
                 ["p (two-tailed)", THESIS_A["p"], p_text(t["p"])],
                 ["self-advantage (Nao error lower, p < 0.001)", "yes", R.fmt(s["a"]["self_advantage"])],
             ]), "",
             "Our t is Nao minus PUMA (negative: the Nao's errors are lower); the thesis prints t = 4.55 with the "
             "Nao's errors lower, so its sign convention is the other way round (or |t|).", "",
             "What was tried beside the thesis' pair (decided before looking at the test errors; every row is "
             f"reported): {cfg.a_extra_seeds} more MLP seed(s), the thesis' other learner "
             f"({cfg.a_knn.n_neighbors}-NN on the "
             "raw positions), the motor command of the thesis' preliminary experiment (4.3.3: M = joint "
             "displacement, `a-mlp-joint`, MLPs 6-10-4 / 7-10-3, which unlike the hand displacement does not hold "
             "S(t)), and the Nao's back and forth at its babbling's servo speed "
             f"({cfg.nao_speed_tried:g} rad/s instead of the recorder's 1 rad/s). The errors are Euclidean, in mm; t-tests as above.", ""]
    naos = [k for k in a["frames"] if k.startswith("nao")]
    rows = []
    for name, tests in a["tests"].items():
        for nao in naos:
            x = tests[nao]
            rows.append([f"`{name}`", nao, x["mean_a"], x["mean_b"], f"{x['t']:.2f} ({x['df']})", p_text(x["p"]),
                         R.fmt(x["mean_a"] < x["mean_b"] and x["p"] < cfg.target_p)])
    won = sum(r[-1] == "yes" for r in rows)
    lines += [R.table(["pair", "Nao trajectory", "Nao error (mm)", "PUMA error (mm)", "t (df)", "p",
                       "self-advantage"], rows), "",
              f"The self-advantage (Nao error lower, p < {cfg.target_p:g}) holds in {won} of these {len(rows)} "
              "comparisons.", ""]
    return lines


def _b_tables(cfg: Config, b: dict[str, Any]) -> list[str]:
    lines = ["Errors are the Euclidean distance between S*(t) and S(t) over the 7 state dimensions in SI units "
             "(hand m, joints rad) — the same metric for both pairs (each pair's own Mahalanobis metric would "
             "measure the two with different rulers); the thesis gives no unit. Own/other: the mean error of the "
             "pair trained on the trajectory's mover divided by the other pair's (< 0.5: a 2× margin). Our t is the "
             "robot pair's errors minus the teacher pair's (negative: the robot pair predicts better). The thesis' "
             "numbers are printed as it prints them.", ""]
    for table, c in zip(("4.1", "4.2", "4.3"), CONFIGS):
        rows = []
        for i, x in enumerate([x for x in b["cells"] if x["config"] == c]):
            r, h, p = THESIS_TABLES[c][i]
            thesis = r / h if x["mover"] == "robot" else h / r
            rows.append([x["trajectory"], str(r), str(h), p, f"{thesis:.3f}",
                         f"{x['mean_robot']:.3g}", f"{x['mean_teacher']:.3g}", f"{x['t']:.1f} ({x['df']})",
                         p_text(x["p"]), f"{x['own_other']:.3f}"])
        lines += [f"### Configuration {c} (history {CONFIGS[c]}; Table {table})", "",
                  R.table(["trajectory", "thesis: robot pair", "thesis: human pair", "thesis: p",
                           "thesis: own/other", "ours: robot pair", "ours: teacher pair", "ours: t (df)",
                           "ours: p", "ours: own/other"], rows), ""]
    return lines


def report(run: Run, cfg: Config, rec: dict[str, Any], trained: list[dict[str, Any]], a: dict[str, Any],
           b: dict[str, Any], s: dict[str, Any], figures: list[str], rrds: tuple[str, str],
           verdicts: dict[str, bool], val: dict[str, Any]) -> str:
    size = "quick" if run.quick else "full"
    ses = rec["sessions"]
    tests = ses["tests"]
    by_name = {x["name"]: x for x in trained}
    lengths = {m: ", ".join(f"{r['duration_recorded']:g} s" for r in tests[m]) for m in MOVERS}
    notes = [
        "The robot's trajectories, read from the thesis (4.3.3: the robot babbles with its own motion engine, Figs. "
        "4.13–4.14; 4.3.4: trajectories \"performed by the robot itself\" vs \"by the human manually guiding the "
        "robot\"): the robot moving its arm with its own controller — PR babbling, the servos driving the arm to a "
        "new random joint target every second. Its training data and its 3 test trajectories are both such "
        "babbling; the teacher's are both kinesthetic teaching (servos off, the teacher pulling the hand along "
        "minimum-jerk and power-law paths between random reachable points).",
        f"Training sessions: robot {len(ses['robot'])} × {cfg.robot_session_s:g} s PR babbling, seeds "
        f"{_seeds(ses['robot'])} ({_hours(ses['robot'])}); teacher {len(ses['teacher'])} × "
        f"{cfg.teacher_session_s:g} s teaching, seeds {_seeds(ses['teacher'])} ({_hours(ses['teacher'])}); recorded "
        "in rounds until they held the sample counts in transitions with four seen frames before them (the first "
        "ones in seed and frame order are used, the same frames for A, B and C).",
        f"Test trajectories, recorded apart from seeds training never saw: robot seeds {_seeds(tests['robot'])} "
        f"({lengths['robot']}), teacher seeds {_seeds(tests['teacher'])} ({lengths['teacher']}); "
        f"each is its first {cfg.test_frames} frames with the hand seen in the four frames before (the thesis' "
        "trajectories last ca. 30 s at 25 fps; the robot's babbling shows its hand far less often than the "
        "teacher's, so its sessions are longer). Nao and PUMA trajectories: seed "
        f"{cfg.trajectory_seed}, {cfg.cycles} cycles, every frame with the effector seen.",
        "t-tests: two-tailed, independent samples, pooled variance (Student's, as the thesis' t(563) with 565 "
        "frames implies), scipy.stats.ttest_ind; p below 1e-300 underflows to 0 (the thesis prints those as 0).",
        f"Sliding windows: each test trajectory is classified at every frame from its {b['window_frames']}th "
        f"on by the pair with the lower mean error over the last {cfg.window_s:g} s of frames.",
        f"MLPs: tanh, Adam mini-batches of {cfg.mlp.batch_size}, stopping when the loss improves by less than "
        f"{cfg.mlp.tol:g} for {cfg.mlp.n_iter_no_change} epochs (at most {cfg.mlp.max_iter}); inputs and "
        "outputs standardised.",
    ]
    train_rows = []
    for c in CONFIGS:
        for m in MOVERS:
            x = by_name[f"{m}-{c}"]
            inv, fwd = THESIS_TOPOLOGY[c]
            train_rows.append([f"{m}, {c}", THESIS_B_SAMPLES[m], x["samples"], f"{inv} / {fwd}",
                               f"{x['topology_inverse']} / {x['topology_forward']}",
                               f"{x['epochs_inverse']} / {x['epochs_forward']}"])
    worst_ratio = max(b["cells"], key=lambda x: x["own_other"])
    worst_p = max(b["cells"], key=lambda x: x["p"])
    acc = b["window_accuracy"]
    win_rows = [[c, R.pct(acc[c]["overall"]), acc[c]["windows"],
                 f"{sum(v > 0.5 for v in acc[c]['per_trajectory'].values())} of {len(acc[c]['per_trajectory'])}",
                 *[R.pct(v) for v in acc[c]["per_trajectory"].values()]] for c in CONFIGS]
    traj_labels = list(acc["A"]["per_trajectory"])
    lines = [f"# {TITLE} ({size} run, seed {run.seed})", "",
             f"Thesis {THESIS}. Target: {TARGET}.", "",
             "## Setup", "", R.setup(cfg, notes), "",
             *validate_section(val),
             *_a_section(cfg, a, trained, s),
             f"![Nao and PUMA]({figures[0]})", "",
             "## (b) Robot-trained vs teacher-trained pairs (thesis 4.3.4, Tables 4.1–4.3)", "",
             R.table(["pair", "thesis samples", "our samples", "thesis MLPs inverse / forward",
                      "our MLPs inverse / forward", "our epochs inverse / forward"], train_rows), "",
             *_b_tables(cfg, b),
             R.table(["", "thesis", "ours"], [
                 ["cells with the self-advantage at p < 0.001", "18 of 18",
                  f"{s['b']['cells_with_advantage']} of {s['b']['cells']}"],
                 ["cells missing a 2× own/other margin", f"{s['b']['thesis_margin_misses']} of 18",
                  f"{s['b']['margin_misses']} of {s['b']['cells']}"],
                 ["largest own/other", "0.737 (C, robot trajectory 2)",
                  f"{worst_ratio['own_other']:.3f} ({worst_ratio['config']}, {worst_ratio['trajectory']})"],
                 ["largest p", "9.27e-53 (C, robot trajectory 2)",
                  f"{p_text(worst_p['p'])} ({worst_p['config']}, {worst_p['trajectory']})"],
             ]), "",
             f"![mean errors]({figures[1]})", "", f"![own/other]({figures[3]})", "",
             "### Classifying the test trajectories over a sliding 1 s window (beyond the thesis)", "",
             f"Each row: the share of all {cfg.window_s:g} s windows won by the pair of the trajectory's mover, "
             "their number, how many trajectories have most of their windows won by it (a trajectory classified "
             "right by majority), and the share per trajectory. The thesis reports no such classification.", "",
             R.table(["configuration", "windows right", "windows", "trajectories right (majority)", *traj_labels],
                     win_rows), "",
             f"![windows]({figures[2]})", "",
             f"Replays: `{rrds[0]}` (the first robot and teacher test trajectories with configuration A's two pairs "
             f"overlaid: predictions, per-frame errors, competition probabilities and winner) and `{rrds[1]}` (the "
             "Nao and PUMA trajectories with the babbling pair's predictions and errors).", "",
             "## Verdict", ""]
    a_t = a["tests"]["a-mlp"]["nao"]
    old_met = bool(s["a"]["self_advantage"])
    why_a = "" if old_met else (
        f"The Nao's mean error ({a_t['mean_a']:.2f} mm) is "
        f"{'not lower than' if a_t['mean_a'] >= a_t['mean_b'] else 'lower than, but not significantly below,'} "
        f"the PUMA's ({a_t['mean_b']:.2f} mm), p = {p_text(a_t['p'])}. With M = hand displacement the pair "
        "can represent the identity S* = S(t-1) + (S(t) − S(t-1)) = S(t) exactly, so its error measures only how "
        "well it approximates that map at each speed, not who moved; the other pairs tried (table above) show the "
        "sign of the difference changing with the learner and the seed. The thesis' 31 mm errors suggest a pair "
        "far from that identity. (b) gives the pair proprioception and a motor command that does not reveal S(t), "
        "and there the self-advantage is large.")
    lines.append(R.verdict(old_met, "(a), the old posing (a negative control, not a target: the pair's inputs hold "
                                    "S(t)): Nao error below PUMA error with p < 0.001",
                           f"{a_t['mean_a']:.2f} vs {a_t['mean_b']:.2f} mm, t({a_t['df']}) = {a_t['t']:.2f}, "
                           f"p = {p_text(a_t['p'])}", why_a))
    bad = [x for x in b["cells"] if not (x["self_advantage"] and x["p"] < cfg.target_p)]
    why_b = "" if not bad else "Cells without it: " + ", ".join(
        f"{x['config']} {x['trajectory']} (own/other {x['own_other']:.2f}, p = {p_text(x['p'])})" for x in bad) + "."
    lines.append(R.verdict(verdicts["b_self_advantage_all_cells"], "(b) self-advantage with p < 0.001 in all 18 cells",
                           f"{s['b']['cells_with_advantage']} of {s['b']['cells']}", why_b))
    miss = [x for x in b["cells"] if x["own_other"] > 1 / cfg.target_margin]
    why_m = "" if not miss else "Cells under the margin: " + ", ".join(
        f"{x['config']} {x['trajectory']} ({x['own_other']:.2f})" for x in miss) + "."
    lines.append(R.verdict(verdicts["b_margin_beats_thesis"],
                           f"(b) fewer cells than the thesis' {s['b']['thesis_margin_misses']} miss a "
                           f"{cfg.target_margin:g}× margin", f"{s['b']['margin_misses']} of {s['b']['cells']}", why_m))
    return "\n".join(lines) + "\n"


def _ci(d: dict[str, Any], digits: int = 3) -> str:
    if d["low"] is None:
        return f"{R.fmt(d['estimate'], digits)} (no CI: too few units)"
    return f"{R.fmt(d['estimate'], digits)} [{R.fmt(d['low'], digits)}, {R.fmt(d['high'], digits)}]"


def validate_section(val: dict[str, Any]) -> list[str]:
    """The validate stage's table (speeds, the PUMA profile matching) and the hypotheses and criteria it fixed."""
    sp = val["speeds"]
    rows = [[k, seed, "", "", v["mean_mm"], v["peak_mm"], v["frames"], "", ""]
            for (k, v), seed in zip(sp.items(), val["seeds"])]
    for r in val["matching"]:
        chosen = r["puma_move"] == val["matched"]["puma_move"] and r["puma_ramp"] == val["matched"]["puma_ramp"]
        rows.append([f"puma-matched, round {r['round']}", val["seeds"][-1], r["puma_move"], r["puma_ramp"],
                     r["speeds"]["mean_mm"], r["speeds"]["peak_mm"], r["speeds"]["frames"],
                     R.pct(r["mismatch"]), R.fmt(chosen)])
    return ["## Validate stage (validation seeds only, before any test trajectory was recorded)", "",
            R.table(["validation trajectory", "seed", "share of stroke moving", "ramp", "mean step (mm/frame)",
                     "peak step, p99 (mm/frame)", "moving frames", "largest mismatch to the Nao", "chosen"], rows), "",
            f"Rule: {val['rule']}. Chosen: move {val['matched']['puma_move']:g}, ramp "
            f"{val['matched']['puma_ramp']:g}; the test trajectory `puma-matched` uses it, so the Nao and that PUMA "
            "differ in their speed profile only (the Nao's servos accelerate and brake; the PUMA runs a trapezoid). "
            "`puma` (constant velocity over the whole stroke) is kept beside, unmatched.", "",
            "Fixed here, before the test trajectories exist:", "",
            *[f"- Hypothesis ({k}): {v}" for k, v in val["hypotheses"].items()], "",
            *[f"- Criterion ({k}): {v}." for k, v in val["criterion"].items()], ""]


def units_section(cfg: Config, au: dict[str, Any], bu: dict[str, Any], s: dict[str, Any], eu: dict[str, Any],
                  ec: dict[str, Any], b: dict[str, Any]) -> str:
    """(a) re-posed and the efference copy with their baselines per stroke, (b) beside its baselines and per block
    with Holm."""
    lines = ["", "## (a) re-posed: one-step-ahead prediction, per stroke", "",
             "Nao − PUMA difference of the stroke-mean errors (mm; negative: the Nao predicted better), 95 % "
             "bootstrap CI over strokes, Cohen's d. The baselines predict S(t) without any model: \"no motion\" "
             "S(t-1), \"constant velocity\" 2 S(t-1) − S(t-2).", "",
             R.table(["predictor", "against", "Nao strokes", "other strokes", "Nao − other (mm) [95 % CI]",
                      "Cohen's d"],
                     [[f"`{k}`", v["other"], len(v["nao_strokes_mm"]), len(v["other_strokes_mm"]), _ci(v["diff"]),
                       R.fmt(v["diff"]["d"])] for k, v in au.items()]), ""]
    crit = s["a_one_step"]["criterion"]
    met = s["a_one_step"]["self_advantage"]
    lines.append(R.verdict(met, "(a) re-posed: the pair's gain over constant velocity is larger on the Nao's "
                                "strokes (CI below 0)", _ci(crit) + " mm",
                           "" if met else "A null: the interval does not lie below 0, so the one-step-ahead "
                                          "prediction of the self-trained pair gives no self-advantage over the "
                                          "speed-matched PUMA here."))
    means = {k: float(np.mean(v)) for k, v in ec["errors_mm"].items()}
    nm = {k: float(np.mean(v)) for k, v in ec["no_motion_mm"].items()}
    ho = {k: float(np.mean(v)) for k, v in ec["hand_only_mm"].items()}
    lines += ["", "## (a) the efference-copy comparator, per stroke", "",
              f"The robot's own command over each frame (the joint displacement M(t-1) of its {cfg.arm} arm, read "
              "from its proprioception, whoever moved) through its body map B (`" + ec["pair"] + "`: arm joints → "
              "hand, an MLP trained on the same babbling): S*(t) = S(t-1) + B(q(t-1) + M(t-1)) − B(q(t-1)), "
              "against the seen S(t). In the PUMA's sessions the Nao's arm is held still: its command is about "
              "zero, so the comparator predicts about no motion there. Beside: the hand-only forward model "
              "`a-mlp-joint` (S(t-1), M(t-1) → S(t)) fed the same command — without the arm configuration it "
              "cannot turn joint displacements into hand displacements.", "",
              R.table(["trajectory", "frames", "mean own command (rad/frame, summed over joints)",
                       "comparator error (mm)", "\"no motion\" error (mm)", "hand-only forward model (mm)"],
                      [[k, len(ec["frames"][k]), R.fmt(ec["command_rad"][k], 4), means[k], nm[k], ho[k]]
                       for k in means]), "",
              R.table(["per stroke", "against", "Nao strokes", "other strokes", "Nao − other (mm) [95 % CI]",
                       "Cohen's d"],
                      [[k, v["other"], len(v["nao_strokes_mm"]), len(v["other_strokes_mm"]), _ci(v["diff"]),
                        R.fmt(v["diff"]["d"])] for k, v in eu.items()]), ""]
    crit = s["a_efference"]["criterion"]
    met = s["a_efference"]["self_advantage"]
    lines.append(R.verdict(met, "(a) efference copy: the comparator's error is lower on the Nao's strokes than on "
                                "the speed-matched PUMA's (CI below 0)", _ci(crit) + " mm",
                           ("" if met else "A null: the interval does not lie below 0. ")
                           + "The criterion (fixed by the validate stage) is the comparator's own error; its gain "
                             "over \"no motion\" (the row `comparator − no motion`) is beside it, not a test: it "
                             "was looked at after the quick run."))
    cells = b["cells"]
    rows = [[x["config"], x["trajectory"], f"{x['mean_' + x['mover']]:.3g}",
             f"{x['mean_' + ('teacher' if x['mover'] == 'robot' else 'robot')]:.3g}", f"{x['mean_no_motion']:.3g}",
             f"{x['mean_constant_velocity']:.3g}", R.fmt(x["own_beats_baselines"])] for x in cells]
    won = sum(x["own_beats_baselines"] for x in cells)
    lines += ["", "## (b) beside the trivial predictors", "",
              "Mean errors (m and rad, Euclidean over the 7 state dimensions) on the same test frames: the mover's "
              "own pair, the other pair, \"no motion\" S(t-1) and \"constant velocity\" 2 S(t-1) − S(t-2). The "
              "pairs simulate S(t) from S(t-k..t) (the thesis' posing), so they see what they predict; a pair that "
              "does not beat both baselines has learnt nothing a trivial rule lacks.", "",
              R.table(["config", "trajectory", "own pair", "other pair", "no motion", "constant velocity",
                       "own below both"], rows), "",
              R.verdict(won == len(cells), "(b) the own pair's error below both baselines in every cell",
                        f"{won} of {len(cells)}")]
    rows = [[x["config"], x["trajectory"], x["blocks"], _ci({"estimate": x["mean_diff"], "low": x["ci"][0],
                                                              "high": x["ci"][1]}, 3),
             R.fmt(x["d_z"]), p_text(x["p_blocks"]), p_text(x["p_blocks_holm"]), p_text(x["p_frames_holm"]),
             R.fmt(x["self_advantage"])] for x in bu["cells"]]
    lines += ["", f"## (b) per {bu['block_frames']}-frame block, Holm-corrected over the {bu['n_cells']} cells", "",
              "Other − own block-mean error (positive: the mover's own pair predicts better), 95 % bootstrap CI "
              "over blocks, d_z, paired t-test over blocks; Holm over the 18 cells (the frame-wise p-values of "
              "the tables above, Holm-corrected, beside).", "",
              R.table(["config", "trajectory", "blocks", "other − own [95 % CI]", "d_z", "p (blocks)",
                       "p (blocks, Holm)", "p (frames, Holm)", "self-advantage"], rows), "",
              R.verdict(bu["cells_with_advantage"] == bu["n_cells"],
                        f"(b) per block, Holm-corrected p < {cfg.target_p:g} and CI above 0 in all cells",
                        f"{bu['cells_with_advantage']} of {bu['n_cells']}")]
    return "\n".join(lines) + "\n"


__all__ = ["NAME", "figures", "report", "units_section", "validate_section"]
