"""A bag imports to the same dataset as before the import's speed work (issue 20 item 2): each table's content
hash (`table_hash`: sorted rows, every value) of bags of the test arm against the hashes the importer of commit
730da3f gave (scipy's Slerp, the record-by-record walk). The session row is hashed without the fields that name
the file's bytes (its id, sha256, size: they change with the MCAP writer's version, not with the importer)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import rosbag_factory as rf  # noqa: E402
from table_hash import rows_hash, staged_hashes  # noqa: E402

OBJECTS = rf.MAPPING + '[objects]\nframes = ["cup", "shelf"]\n[segments]\ntopic = "/label"\n'
POSE = rf.MAPPING.replace('frame = "tool0"\nbase = "base_link"', 'pose_topic = "/hand_pose"')
CASES = {
    # name: (write_bag keywords, mapping, batch_frames, frames computed at once (`ros_ingest.COMPUTE_FRAMES`))
    "tf-gap": ({"duration": 4.0}, rf.MAPPING, 4096, 1 << 14),
    "tf-windows": ({"duration": 6.0, "seed": 3}, rf.MAPPING, 97, 250),
    "objects-labels": ({"duration": 5.0, "seed": 1, "objects": True, "command": True,
                        "labels": ((0.5, "reach:cup"), (2.5, "rest"))}, OBJECTS, 64, 0),
    "pose": ({"duration": 3.0, "seed": 2, "pose": True, "gap": None}, POSE, 4096, 1 << 14),
}
#: computed at 730da3f (before this work) by `hashes()` below
EXPECTED = {
    "objects-labels": {
        "frames": "4916d60f2bdb448937176e6d2a84c3dc042b587f9ae722084cc8ba78877b5002",
        "markers": "99e3cfaba2530e22f0b4cabc126adb1d191c33b7d6b2477d999b555805e10c6f",
        "segments": "8c5e444321637a9ecfa1c52fb573d892d7a134d20c8fcc9c02e82eed607fcdfa",
        "session": "17346ca7fc6aafea9fa07a4246e5389c29b98e96a314f6c0cae0a38fe1b5711f"},
    "pose": {
        "frames": "6aa5fdd1b31e2a1b696d5faa9402cc871497373c474bb3666985ce20078e8dd4",
        "markers": "5daaf224ed93979322ad530f3d9a946cbbc4febf0e6c84d5dd8b4ab0e97eb74e",
        "segments": "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855",
        "session": "7c49d2bf358dc56a1492a1ec271dccf8060d3ae67b539eba72ae8bc12b3bebd7"},
    "tf-gap": {
        "frames": "0a76c12e00044dd0a7305ab131f20e0edecf7f9496c5617510f36df1e147e767",
        "markers": "3d55c8a5248c7ec7288514501e8afc9e83b000aa8059d33e67b197c37d8d9761",
        "segments": "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855",
        "session": "603508dafd7bec1ec429290d8a6def960a913576ca808f6712249e0c9dc41512"},
    "tf-windows": {
        "frames": "f7f51680cbd4759ad85f88bd9e675390662740be9a4641a846939a8973080967",
        "markers": "03e870bf219b67e61f8feace23a610d600907611e258d869c2aa5b681f904172",
        "segments": "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855",
        "session": "3a0f0908960df6a427d9c5cc09c35f34a619badae5330ba18fe8b8a67099dccd"},
}
_FILE_FIELDS = ("session", "source_sha256", "source_bytes", "source_file")


def hashes(name: str, tmp: Path) -> dict[str, str]:
    from sensorimotor.datasets import ros_ingest
    from sensorimotor.datasets.ros_mapping import parse_mapping

    kw, text, batch, at_once = CASES[name]
    bag = rf.write_bag(tmp / f"{name}.mcap", **kw)
    staging = tmp / f"stage-{name}"
    staging.mkdir()
    before, ros_ingest.COMPUTE_FRAMES = getattr(ros_ingest, "COMPUTE_FRAMES", None), at_once
    try:
        staged = ros_ingest.ingest_foreign(bag, "ab" * 32, staging, parse_mapping(text), batch_frames=batch)
    finally:
        ros_ingest.COMPUTE_FRAMES = before
    out = staged_hashes(staged)
    out["session"] = rows_hash([{k: v for k, v in staged.row.items() if k not in _FILE_FIELDS}])
    return out


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_bag_imports_to_the_dataset_it_did_before(name, tmp_path):
    assert hashes(name, tmp_path) == EXPECTED[name]


if __name__ == "__main__":  # print the hashes of this code (to refresh EXPECTED after a deliberate change)
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        for n in sorted(CASES):
            (Path(d) / n).mkdir()
            print(f"    {n!r}: {hashes(n, Path(d) / n)!r},")
