"""Hypothesis: every value written to the MCAP comes back from the dataset bit-identical."""

from __future__ import annotations

import tempfile
from pathlib import Path

import hypothesis.extra.numpy as hnp
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from logfactory import make_values, write_log

from sensorimotor.datasets import ConvertConfig, convert, open_dataset
from sensorimotor.datasets.dataset import fsl_to_numpy

floats = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 12), data=st.data(), commands=st.booleans())
def test_values_round_trip_bit_identical(n: int, data: st.DataObject, commands: bool) -> None:
    markers = ("hand_left", "object_0")
    v = make_values(n, markers, seed=0, commands=commands)
    for name in ("pos", "vel", "eff") + (("cmd",) if commands else ()):
        setattr(v, name, data.draw(hnp.arrays(np.float64, (n, 10), elements=floats)))
    v.xyz_true = data.draw(hnp.arrays(np.float64, (n, 2, 3), elements=floats))
    v.detected = data.draw(hnp.arrays(np.bool_, (n, 2)))
    est = data.draw(hnp.arrays(np.float64, (n, 2, 3), elements=floats))
    v.xyz = np.where(v.detected[..., None], est, np.nan)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.mcap"
        write_log(path, n=n, values=v, markers=markers, commands=commands)
        report = convert(ConvertConfig((path,), Path(tmp) / "ds"))
        ds = open_dataset(Path(tmp) / "ds")
        sid = report.files[0].session
        f = ds.frames(sid)
        for name, col in (("pos", "joint_position"), ("vel", "joint_velocity"), ("eff", "joint_effort")):
            assert fsl_to_numpy(f.column(col), 10).view(np.int64).tolist() == getattr(v, name).view(np.int64).tolist()
        cmd = f.column("joint_command")
        if commands:
            assert fsl_to_numpy(cmd, 10).view(np.int64).tolist() == v.cmd.view(np.int64).tolist()
        else:
            assert cmd.null_count == n
        m = ds.markers(sid).sort_by([("frame", "ascending"), ("marker", "ascending")])
        xyz = fsl_to_numpy(m.column("xyz"), 3).reshape(n, 2, 3)
        xt = fsl_to_numpy(m.column("xyz_true"), 3).reshape(n, 2, 3)
        det = np.asarray(m.column("detected")).reshape(n, 2)
        assert np.array_equal(det, v.detected)
        assert xt.view(np.int64).tolist() == v.xyz_true.view(np.int64).tolist()
        assert xyz[det].view(np.int64).tolist() == v.xyz[v.detected].view(np.int64).tolist()
        assert np.isnan(xyz[~det]).all()
        assert f.column("t").to_pylist() == v.t.tolist()


def test_joint_messages_in_another_order(tmp_path: Path) -> None:
    """Joints are matched by name: a log listing them in another order gives the same vectors."""
    order = (9, 3, 0, 1, 2, 4, 5, 6, 7, 8)
    v = write_log(tmp_path / "p.mcap", n=30, seed=4, joint_order=order)
    report = convert(ConvertConfig((tmp_path / "p.mcap",), tmp_path / "ds", batch_frames=8))
    f = open_dataset(tmp_path / "ds").frames(report.files[0].session)
    assert np.array_equal(fsl_to_numpy(f.column("joint_position"), 10), v.pos)
    assert np.array_equal(fsl_to_numpy(f.column("joint_command"), 10), v.cmd)
    assert np.array_equal(np.array(f.column("sim_qpos").to_pylist()), v.pos)  # MJCF order = JOINTS here
