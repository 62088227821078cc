"""Model overlays: each pair's internal simulation beside what really happened (thesis Fig. 4.30).

The values are exactly those of `ModelPair.simulate` and `compete` (training), run on the session's
transitions as the dataset builds them (`Dataset.transitions(state, motor, history, where="session = ...",
object=...)`), so a transition exists only where the pair's feature sets are valid (e.g. the effector marker
detected). Several pairs compete on the frames they all have.

Entities (``<pair>`` is the pair's name made path-safe)::

    /overlays/<pair>/error                          Scalars, simulation error per frame (state units)
    /overlays/<pair>/state/<dim>/{predicted,observed}   Scalars, S*(t) and S(t) per state dimension
    /world/overlays/<pair>/predicted                Points3D S*(t), for position states (hand_xyz...)
    /world/overlays/<pair>/link                     LineStrips3D from S(t) to S*(t)
    /competition/probability/<pair>                 Scalars, normalised probabilities (with >= 2 pairs)
    /competition/winner_index                       Scalars, index of the winning pair
    /competition/winner                             TextLog, the winner's name whenever it changes
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from sensorimotor.errors import FeatureError, ReplayError, SensorimotorError

OVERLAYS = "/overlays"
WORLD_OVERLAYS = "/world/overlays"
COMPETITION = "/competition"
#: State sets whose first three dimensions are the effector position (m, torso frame).
POSITION_STATES = ("hand_xyz", "hand_xyz+arm_joints")
PAIR_COLORS = ((40, 200, 220), (220, 60, 200), (120, 220, 60), (250, 120, 40), (140, 140, 250))


@dataclass(frozen=True)
class PairOverlay:
    """One pair's internal simulation over one session's transitions (n of them).

    Attributes:
        name: the pair's (unique) name; path: its entity name.
        frame: (n,) int frame index of S(t); t_ns: (n,) int ns.
        observed: (n, ds) S(t); predicted: (n, ds) S*; motor: (n, dm) M*; error: (n,).
        state_names: (ds,) dimension names; position: whether dims 0..2 are a position (m).
    """

    name: str
    path: str
    frame: np.ndarray
    t_ns: np.ndarray
    observed: np.ndarray
    predicted: np.ndarray
    motor: np.ndarray
    error: np.ndarray
    state_names: tuple[str, ...]
    position: bool


@dataclass(frozen=True)
class CompetitionOverlay:
    """The pairs' competition on their common frames: frame/t_ns (n,), the training `Competition`."""

    frame: np.ndarray
    t_ns: np.ndarray
    competition: Any
    paths: tuple[str, ...]


def path_name(name: str) -> str:
    """An entity-path-safe version of a pair name (``hand_xyz|arm_targets|k1`` -> ``hand_xyz_arm_targets_k1``)."""
    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", name).strip("_") or "pair"


def unique_names(names: Sequence[str]) -> list[str]:
    return [f"{n}#{i}" if list(names).count(n) > 1 else n for i, n in enumerate(names)]


def session_transitions(dataset: Any, session: str, pair: Any, label: str) -> Any:
    """The transitions of `session` in the pair's feature sets, history and object.

    Raises:
        FeatureError: the session cannot provide the pair's feature sets (names the model).
        ReplayError: the session provides no transition for the pair.
    """
    spec = pair.spec
    try:
        tr = dataset.transitions(state=spec.state, motor=spec.motor, history=spec.history,
                                 where=f"session = '{session}'", object=spec.object)
    except FeatureError as exc:
        raise FeatureError(f"model {label!r} ({spec.state} -> {spec.motor}, history {spec.history}) cannot be "
                           f"replayed on session {session}: {exc}") from None
    if len(tr) == 0:
        raise ReplayError(f"model {label!r} has no transition to simulate on session {session} (state "
                          f"{spec.state!r} is never valid there, e.g. the effector is never detected)")
    return tr


def compute_overlays(dataset: Any, session: str, pairs: Sequence[Any], labels: Sequence[str],
                     times: tuple[np.ndarray, np.ndarray]) -> tuple[list[PairOverlay], CompetitionOverlay | None]:
    """Simulate every pair on the session, and let them compete when there are several.

    Args:
        dataset: an open `Dataset` holding `session`.
        pairs: loaded `ModelPair`s; labels: what to call them in errors (e.g. their artifact dirs).
        times: (frame (n,), t_ns (n,)) of the session's recorded frames, to put overlays on `sim_time`.
    """
    from sensorimotor.training import compete

    names = unique_names([p.name for p in pairs])
    paths = unique_names([path_name(n) for n in names])
    out: list[PairOverlay] = []
    trs = []
    for pair, label, name, path in zip(pairs, labels, names, paths):
        tr = session_transitions(dataset, session, pair, label)
        try:
            res = pair.simulate(tr.state_hist, tr.state_next)
        except SensorimotorError:
            raise
        except Exception as exc:  # a foreign estimator failing on this input
            raise ReplayError(f"model {label!r} failed to simulate session {session}: {exc}") from None
        frame = tr.frame.astype(np.int64)
        names_s = tuple(tr.state_names) or tuple(f"s{i}" for i in range(tr.state_next.shape[1]))
        out.append(PairOverlay(name, path, frame, _ns(frame, times), tr.state_next, res.predicted, res.motor,
                               res.error, names_s, pair.spec.state in POSITION_STATES))
        trs.append(tr)
    if len(pairs) < 2:
        return out, None
    common = trs[0].frame
    for tr in trs[1:]:
        common = np.intersect1d(common, tr.frame)
    if len(common) == 0:
        raise ReplayError(f"the models share no frame of session {session} to compete on")
    obs = []
    for tr in trs:
        sel = np.isin(tr.frame, common)
        obs.append((tr.state_hist[sel], tr.state_next[sel]))
    comp = compete(list(pairs), obs, names=names)
    common = common.astype(np.int64)
    return out, CompetitionOverlay(common, _ns(common, times), comp, tuple(paths))


def _ns(frame: np.ndarray, times: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    frames, t_ns = times
    pos = np.clip(np.searchsorted(frames, frame), 0, len(frames) - 1)
    return np.asarray(t_ns, np.int64)[pos]


def log_overlays(rec: Any, overlays: Sequence[PairOverlay], competition: CompetitionOverlay | None) -> list[str]:
    """Log the overlays into `rec`; returns the root path of each pair's series (for the blueprint)."""
    import rerun as rr

    from sensorimotor.replay.scene import time_indexes

    roots = []
    for i, ov in enumerate(overlays):
        color = PAIR_COLORS[i % len(PAIR_COLORS)]
        root = f"{OVERLAYS}/{ov.path}"
        roots.append(root)
        idx = time_indexes(ov.frame, ov.t_ns)
        rec.log(f"{root}/error", rr.SeriesLines(names=f"{ov.name} error", colors=[color]), static=True)
        rec.send_columns(f"{root}/error", indexes=idx, columns=rr.Scalars.columns(scalars=ov.error))
        for d, dim in enumerate(ov.state_names):
            for kind, values, c in (("predicted", ov.predicted[:, d], color), ("observed", ov.observed[:, d],
                                                                                (200, 200, 200))):
                p = f"{root}/state/{path_name(dim)}/{kind}"
                rec.log(p, rr.SeriesLines(names=f"{dim} {kind}", colors=[c]), static=True)
                rec.send_columns(p, indexes=idx, columns=rr.Scalars.columns(scalars=values))
        if ov.position:
            w = f"{WORLD_OVERLAYS}/{ov.path}"
            n = len(ov.frame)
            rec.send_columns(f"{w}/predicted", indexes=idx, columns=rr.Points3D.columns(
                positions=ov.predicted[:, :3], colors=np.tile(np.array(color, np.uint8), (n, 1)),
                radii=np.full(n, 0.01, np.float32), labels=[ov.name] * n))
            strips = np.stack([ov.observed[:, :3], ov.predicted[:, :3]], axis=1)
            rec.send_columns(f"{w}/link", indexes=idx, columns=rr.LineStrips3D.columns(
                strips=list(strips), colors=np.tile(np.array(color, np.uint8), (n, 1)),
                radii=np.full(n, 0.002, np.float32)))
    if competition is not None:
        comp = competition.competition
        idx = time_indexes(competition.frame, competition.t_ns)
        for i, (name, path) in enumerate(zip(comp.names, competition.paths)):
            p = f"{COMPETITION}/probability/{path}"
            rec.log(p, rr.SeriesLines(names=f"P({name})", colors=[PAIR_COLORS[i % len(PAIR_COLORS)]]), static=True)
            rec.send_columns(p, indexes=idx, columns=rr.Scalars.columns(scalars=comp.probabilities[:, i]))
        rec.log(f"{COMPETITION}/winner_index", rr.SeriesLines(names="winner index"), static=True)
        rec.send_columns(f"{COMPETITION}/winner_index", indexes=idx,
                         columns=rr.Scalars.columns(scalars=comp.winner.astype(float)))
        change = np.flatnonzero(np.r_[True, comp.winner[1:] != comp.winner[:-1]])
        rec.send_columns(f"{COMPETITION}/winner", indexes=time_indexes(competition.frame[change],
                                                                         competition.t_ns[change]),
                         columns=rr.TextLog.columns(text=[f"winner: {comp.names[w]}" for w in comp.winner[change]],
                                                    level=["INFO"] * len(change)))
    return roots
