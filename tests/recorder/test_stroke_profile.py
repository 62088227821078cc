"""The PUMA's stroke profile (`trajectory.stroke_profile`): a trapezoid whose mean and peak speed are set apart."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.mark.parametrize(("move", "ramp"), [(1.0, 0.0), (0.5, 0.0), (0.5122, 0.4601), (0.8, 0.25), (0.3, 0.5)])
def test_profile_mean_and_peak_speed(move, ramp):
    from sensorimotor.recorder.behaviours.trajectory import stroke_profile

    tau = np.linspace(0, 1, 200_001)
    s = np.array([stroke_profile(t, move, ramp) for t in tau])
    assert s[0] == 0 and s[-1] == pytest.approx(1.0) and np.all(np.diff(s) >= -1e-15)
    assert np.all(s[tau >= move] == pytest.approx(1.0))  # holds the end after moving
    v = np.diff(s) / np.diff(tau)  # path per stroke time, by finite differences (independent of the formula)
    moving = v[tau[1:] <= move]
    assert moving.mean() == pytest.approx(1 / move, rel=1e-3)
    assert v.max() == pytest.approx(1 / (move * (1 - ramp)), rel=1e-3)


def test_profile_rejects_out_of_range_parameters():
    from sensorimotor.errors import UsageError
    from sensorimotor.recorder.behaviours.trajectory import TrajectoryConfig, TrajectoryParams

    for p in ({"puma_move": 0.0}, {"puma_move": 1.5}, {"puma_ramp": 0.6}, {"puma_ramp": -0.1}):
        with pytest.raises(UsageError, match="puma_"):
            TrajectoryConfig(robot="puma", trajectory=TrajectoryParams(**p)).validate()
    TrajectoryConfig(robot="puma", trajectory=TrajectoryParams(puma_move=0.5, puma_ramp=0.5)).validate()
