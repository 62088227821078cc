"""A public rosbag2 test bag (ros2/rosbag2's `talker`, written by ROS 2's own recorder; see tests/data/
rosbag2_talker/README.md): import-mapping says plainly that it has no joint states, and its messages decode with
the bag's embedded definitions."""

from __future__ import annotations

from pathlib import Path

BAG = Path(__file__).parents[1] / "data" / "rosbag2_talker"


def test_import_mapping_on_a_public_bag_says_it_has_no_joint_states(tmp_path):
    from typer.testing import CliRunner

    from sensorimotor.cli import app

    out = tmp_path / "m.toml"
    res = CliRunner().invoke(app, ["import-mapping", str(BAG), "-o", str(out)])
    lines = [ln for ln in res.output.splitlines() if ln.strip()]
    assert res.exit_code != 0 and len(lines) == 1, res.output
    assert "no joint states (sensor_msgs/msg/JointState or foxglove.JointStates); its topics: /parameter_events " \
           "(rcl_interfaces/msg/ParameterEvent), /rosout (rcl_interfaces/msg/Log), /topic (std_msgs/msg/String)" \
           in " ".join(res.output.split())
    assert not out.exists()


def test_its_messages_decode_with_the_embedded_definitions():
    from sensorimotor.datasets.ros_read import bag_files
    from sensorimotor.recorder.log.log_reader import SessionReader

    files = bag_files(BAG)  # metadata.yaml's relative_file_paths
    assert [f.name for f in files] == ["talker.mcap"]
    reader = SessionReader(files[0], decode=["/topic"], foreign=True)
    texts = [m.msg.data for m in reader.messages()]
    assert texts == [f"Hello, world! {i}" for i in range(10)] and reader.damage is None
