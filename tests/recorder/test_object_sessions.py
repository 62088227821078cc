"""Demonstrations and the robot's own exploration of objects, tried as a user would: record with the CLI, convert,
and check every claim on the converted dataset (distances, speeds and positions computed here from the stored
marker positions, not from the generators' variables)."""

from __future__ import annotations

import numpy as np
import pytest
from mcap.reader import make_reader
from typer.testing import CliRunner

from sensorimotor.cli import app
from sensorimotor.recorder.log import schemas as S

runner = CliRunner()
ACTIONS = ("approach", "displace", "withdraw")
FPS = 25


def run(*args: object):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A 20-episode mixed demonstration on two objects, 5 simulated minutes of mixed exploration, their dataset."""
    root = tmp_path_factory.mktemp("object-sessions")
    demo, explore = root / "demo.mcap", root / "explore.mcap"
    for args in (["demo", "--objects", "2", "--action", "mixed", "--episodes", "20", "--seed", "1", "-o", demo],
                 ["explore", "--action", "mixed", "--duration", "5m", "--seed", "1", "-o", explore]):
        res = run("record", *args, "-q")
        assert res.exit_code == 0, res.output
    res = run("convert", demo, explore, "-o", root / "ds", "-q")
    assert res.exit_code == 0, res.output
    return {"demo": demo, "explore": explore, "ds": root / "ds"}


class Session:
    """One converted session: per-marker (frames, 3) true and estimated positions, detection, its segments."""

    def __init__(self, ds, sid: str):
        from sensorimotor.datasets.dataset import fsl_to_numpy

        self.sid, self.row = sid, ds.session_row(sid)
        self.n = self.row["frames"]
        t = ds.markers(sid)
        frame = np.asarray(t.column("frame"))
        marker = np.asarray(t.column("marker").to_pylist())
        det = np.asarray(t.column("detected"))
        true, est = fsl_to_numpy(t.column("xyz_true"), 3), fsl_to_numpy(t.column("xyz"), 3)
        self.true, self.est, self.det = {}, {}, {}
        for name in set(marker):
            rows = marker == name
            order = np.argsort(frame[rows])
            assert np.array_equal(frame[rows][order], np.arange(self.n))  # one row per frame and marker
            self.true[name], self.est[name] = true[rows][order], est[rows][order]
            self.det[name] = det[rows][order]
        self.segments = sorted((s for s in ds.segments.to_pylist() if s["session"] == sid),
                               key=lambda s: s["start_frame"])
        self.hand = self.row["effector"]

    def distance(self, target: str, a: int, b: int) -> np.ndarray:
        """True hand–object marker distance over frames [a, b)."""
        return np.linalg.norm(self.true[target][a:b] - self.true[self.hand][a:b], axis=1)

    def speed(self, name: str) -> np.ndarray:
        """(n - 1,) m/s of a marker between consecutive frames."""
        return np.linalg.norm(np.diff(self.true[name], axis=0), axis=1) * FPS


@pytest.fixture(scope="module")
def sessions(files):
    from sensorimotor.datasets import open_dataset

    ds = open_dataset(files["ds"])
    by = {row["kind"]: Session(ds, row["session"]) for row in ds.sessions.to_pylist()}
    return ds, by


def test_demo_segments_are_the_episodes_on_both_objects_with_every_action(sessions):
    ds, by = sessions
    demo = by["demo"]
    segs = demo.segments
    assert [s["episode"] for s in segs] == list(range(20))  # every episode, once, in order
    assert {s["target"] for s in segs} == {"object_1", "object_2"}
    assert {s["action"] for s in segs} == set(ACTIONS)
    # frames carry their segment's labels, and none outside segments
    f = ds.frames(demo.sid, ["frame", "action", "target", "episode"]).to_pydict()
    inside = np.zeros(demo.n, bool)
    for s in segs:
        for i in range(s["start_frame"], s["end_frame"]):
            assert (f["action"][i], f["target"][i], f["episode"][i]) == (s["action"], s["target"], s["episode"])
        inside[s["start_frame"]:s["end_frame"]] = True
    assert all(a is None for a, inn in zip(f["action"], inside) if not inn)
    assert demo.row["robot"] == "human" and demo.row["effector"] == "demonstrator_hand"


@pytest.mark.parametrize("kind", ["demo", "explore"])
def test_approach_closes_in_withdraw_moves_away_displace_carries(sessions, kind):
    s = sessions[1][kind]
    seen = {a: 0 for a in ACTIONS}
    detected = []
    for seg in s.segments:
        a, b, target = seg["start_frame"], seg["end_frame"], seg["target"]
        d = s.distance(target, a, b)
        step = np.diff(d)
        moving = np.abs(step) > 0.1 * np.abs(step).max()  # not the settling at either end
        if seg["action"] == "approach":
            assert d[-1] < d[0] - 0.02, (seg, d[0], d[-1])
            assert (step[moving] < 0).mean() > 0.75, seg
        elif seg["action"] == "withdraw":
            assert d[-1] > d[0] + 0.02, (seg, d[0], d[-1])
            assert (step[moving] > 0).mean() > 0.75, seg
        else:
            # the object moves with the hand: their offset is fixed while the object travels
            rel = s.true[target][a:b] - s.true[s.hand][a:b]
            assert np.abs(rel - rel[0]).max() < 1e-6, seg
            assert np.linalg.norm(s.true[target][b - 1] - s.true[target][a]) > 0.03
            both = s.det[target][a:b] & s.det[s.hand][a:b]
            est = np.linalg.norm(s.est[target][a:b] - s.est[s.hand][a:b], axis=1)[both]
            if both.sum() >= 10:
                assert est.std() < 0.004, (seg, est.std())  # nearly constant, as estimated
            detected.append(both.mean())
        seen[seg["action"]] += 1
    assert min(seen.values()) >= 3, seen
    assert np.mean(detected) > 0.8  # and both are seen on most frames


@pytest.mark.parametrize("kind", ["demo", "explore"])
def test_a_displaced_object_stays_where_it_was_put(sessions, kind):
    s = sessions[1][kind]
    rest_z = {o: s.true[o][0, 2] for o in s.true if o.startswith("object")}
    moves = [seg for seg in s.segments if seg["action"] == "displace"]
    assert moves
    for seg in moves:
        o, end = seg["target"], seg["end_frame"]
        later = [x["start_frame"] for x in moves if x["target"] == o and x["start_frame"] >= end]
        until = min(later) if later else s.n
        # The demonstrator sets it down exactly; the robot lets go of it 1–2 mm above the board, where it lands.
        put = end if kind == "demo" else end + 1
        if kind == "explore":
            assert np.linalg.norm(s.true[o][end] - s.true[o][put]) < 0.006
        p = s.true[o][put:until]
        assert np.abs(p - p[0]).max() < 1e-9, seg  # it stays
        assert p[0, 2] == pytest.approx(rest_z[o], abs=1e-9)  # on the table, as at the start
        before = s.true[o][seg["start_frame"]]
        assert np.linalg.norm(p[0, :2] - before[:2]) > 0.03  # somewhere else


@pytest.mark.parametrize("kind", ["demo", "explore"])
def test_segments_start_and_end_with_the_hand_at_rest(sessions, kind):
    """The hand is at rest when a segment starts (its speed into the first frame) and when it ends (into the end
    frame, where the next part begins): v[i] is the speed from frame i to i + 1."""
    s = sessions[1][kind]
    v = s.speed(s.hand)
    for seg in s.segments:
        a, b = seg["start_frame"], seg["end_frame"]
        peak = v[a:b].max()
        assert peak > 0.05, seg  # it moves in between
        assert v[a - 1] < 0.1 * peak and v[b - 1] < 0.1 * peak, (seg, v[a - 1], v[b - 1], peak)


def test_five_minutes_of_mixed_exploration_give_1000_transitions_per_action(sessions):
    ds, by = sessions
    ex = by["explore"]
    assert {seg["target"] for seg in ex.segments} == {"object_1"}
    for state, motor in (("hand_object_d+arm_joints", "joint_displacement"), ("hand_object", "hand_velocity")):
        for action in ACTIONS:
            tr = ds.transitions(state, motor, history=1, object="object_1",
                                where=f"kind = 'explore' AND action = '{action}'")
            assert len(tr) >= 1000, (state, action, len(tr))
            x, y = tr.forward_xy()
            assert np.isfinite(x).all() and np.isfinite(y).all()


def test_transitions_select_the_relation_to_the_object_asked_for(sessions):
    """`object=` picks whose relation the state holds: at the end of an approach of object_2 the hand is at it,
    and d is the estimated distance to that object's marker."""
    ds, by = sessions
    demo = by["demo"]
    ends = {seg["end_frame"] - 1 for seg in demo.segments if seg["action"] == "approach" and seg["target"] == "object_2"}
    assert ends
    rel = {}
    for obj in ("object_1", "object_2"):
        tr = ds.transitions("hand_object", "hand_velocity", history=1, object=obj, where="kind = 'demo'")
        x, y = tr.forward_xy()
        assert np.isfinite(x).all() and np.isfinite(y).all()
        at = {int(f): i for i, f in enumerate(tr.frame)}
        rel[obj] = [tr.state_next[at[f], 0] for f in sorted(ends) if f in at]
        for f, i in list(at.items())[::50]:  # d against the markers' estimates, computed here
            want = np.linalg.norm(demo.est[obj][f] - demo.est[demo.hand][f])
            assert tr.state_next[i, 0] == pytest.approx(want, abs=1e-12)
    assert rel["object_2"] and max(rel["object_2"]) < 0.05
    assert min(rel["object_1"]) > 0.05  # the other object is elsewhere
    with pytest.raises(Exception, match="needs object"):
        ds.transitions("hand_object", "hand_velocity", history=1)


def test_the_robot_watches_a_demonstration_and_its_arms_rest(sessions):
    ds, by = sessions
    from sensorimotor.datasets.dataset import fsl_to_numpy

    demo = by["demo"]
    q = fsl_to_numpy(ds.frames(demo.sid, ["joint_position"]).column("joint_position"), len(S.NAO_JOINTS))
    arms = [S.NAO_JOINTS.index(j) for j in S.NAO_JOINTS if j not in S.HEAD_JOINTS]
    assert np.ptp(q[:, arms], axis=0).max() < 0.02  # the arms do not move
    assert np.ptp(q[:, 0]) > 0.3  # the head turns to follow the hand
    assert demo.det[demo.hand].mean() > 0.95  # and keeps it in view


def _payloads(path):
    out: dict[str, list[bytes]] = {}
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f, validate_crcs=True).iter_messages():
            out.setdefault(channel.topic, []).append(message.data)
    return out


@pytest.mark.parametrize("args", [["demo", "--objects", "2", "--episodes", "4"], ["explore", "--duration", "12"]])
def test_the_seed_fixes_the_whole_session(tmp_path, args):
    paths = []
    for i, seed in enumerate((7, 7, 8)):
        paths.append(tmp_path / f"{i}.mcap")
        res = run("record", *args, "--action", "mixed", "--seed", seed, "-o", paths[-1], "-q")
        assert res.exit_code == 0, res.output
    a, b, c = (_payloads(p) for p in paths)
    for topic in (*S.PER_FRAME_TOPICS, S.TOPIC_EVENTS):
        assert a[topic] == b[topic], topic
    assert a[S.TOPIC_TF] != c[S.TOPIC_TF]


@pytest.mark.parametrize(("args", "message"), [
    (["demo", "--objects", "3"], "invalid number of objects 3: choose 1 or 2"),
    (["demo", "--action", "grasp"], "unknown action 'grasp': choose one of approach, displace, withdraw, mixed"),
    (["demo", "--episodes", "0"], "invalid number of episodes 0: use an integer from 1 to 100000"),
    (["explore", "--action", "push"], "unknown action 'push': choose one of approach, displace, withdraw, mixed"),
    (["explore", "--objects", "3"], "invalid number of objects 3: choose 1 or 2"),
    (["explore", "--arm", "middle"], "unknown arm 'middle': choose one of left, right"),
])
def test_bad_input_is_one_line_naming_the_choices(tmp_path, one_line, args, message):
    res = run("record", *args, "-o", tmp_path / "x.mcap")
    assert one_line(res, 2, message) == f"error: {message}"
    assert not (tmp_path / "x.mcap").exists()
