"""The robot registry: each built-in `RobotSpec` agrees with the model it describes, and the log contract's joint
lists are derived from it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sensorimotor.errors import UsageError
from sensorimotor.recorder import robots, schemas
from sensorimotor.recorder.nao import NAO
from sensorimotor.recorder.parts import compose
from sensorimotor.recorder.puma import Puma
from sensorimotor.recorder.world import World


def test_the_registry_holds_the_two_built_in_robots_and_the_log_lists_derive_from_it():
    assert tuple(robots.ROBOTS) == ("nao", "puma")
    assert dict(schemas.ROBOT_JOINTS) == {n: s.joint_names for n, s in robots.ROBOTS.items()}
    assert schemas.NAO_JOINTS == robots.NAO.joint_names and len(schemas.NAO_JOINTS) == 10
    assert schemas.PUMA_JOINTS == robots.PUMA.joint_names and len(schemas.PUMA_JOINTS) == 6
    with pytest.raises(UsageError, match=r"unknown robot 'kuka': choose one of nao, puma"):
        robots.builtin("kuka")


@pytest.mark.parametrize("name", ["nao", "puma"])
def test_each_spec_agrees_with_its_compiled_model(name):
    """Axes, limits, actuators and markers of the spec against MuJoCo's compiled model (an independent reading)."""
    spec = robots.ROBOTS[name]
    part = NAO if name == "nao" else Puma()
    world = World(compose(NAO, [] if name == "nao" else [part]), [NAO] if name == "nao" else [NAO, part])
    m = world.model
    for j in spec.joints:
        jid = m.joint(j.name).id
        np.testing.assert_allclose(m.jnt_axis[jid], j.axis, atol=1e-12)
        # 1e-5: a composed world passes through MJCF text, which keeps 6 significant digits
        np.testing.assert_allclose(m.jnt_range[jid], (j.lower, j.upper), atol=1e-5)
    for a, j in zip(spec.actuators, spec.joints):
        assert m.joint(m.actuator(a).trnid[0]).name == j.name
    for marker, link in zip(spec.markers, spec.effector_links):
        assert m.body(m.site(marker).bodyid[0]).name == link
    lo, hi = np.array(spec.limits).T
    assert np.all((lo <= np.array(spec.rest)) & (np.array(spec.rest) <= hi))


def test_the_naos_babbling_ranges_are_the_thesis_ranges_mirrored():
    ranges = dict(zip(robots.NAO.joint_names, robots.NAO.babble_ranges))
    assert [math.degrees(x) for x in ranges["RShoulderRoll"]] == pytest.approx([-95, 0])
    assert [math.degrees(x) for x in ranges["LShoulderRoll"]] == pytest.approx([0, 95])
    assert [math.degrees(x) for x in ranges["LElbowRoll"]] == pytest.approx([-90, 0])
    assert ranges["HeadYaw"] == (robots.NAO.joints[0].lower, robots.NAO.joints[0].upper)


def test_a_spec_with_mismatched_lengths_is_refused():
    j = robots.JointSpec("a", (0.0, 0.0, 1.0), -1.0, 1.0, 2.0)
    with pytest.raises(UsageError, match="robot 'x': 2 rest for 1 joints"):
        robots.RobotSpec("x", (j,), ("a",), ("l",), ("m",), (0.0, 0.0), ((-1.0, 1.0),), "test")
