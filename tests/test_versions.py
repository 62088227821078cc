"""The one format-version helper: every file of ours says "<name>/<N>"; refusals are one line naming both."""

from __future__ import annotations

import pytest

from sensorimotor.errors import InputFileError
from sensorimotor.versions import check_version, version_tag


def _check(found, **kw):
    args = dict(name="sensorimotor-log", current=2, what="f.mcap: the log", error=InputFileError)
    args.update(kw)
    return check_version(found, **args)


def test_versions_it_reads():
    assert version_tag("sensorimotor-log", 2) == "sensorimotor-log/2"
    assert _check("sensorimotor-log/1") == 1 and _check("sensorimotor-log/2") == 2
    assert _check(1, allow_int=True) == 1


@pytest.mark.parametrize("found,text", [
    ("sensorimotor-log/3", "f.mcap: the log has format version sensorimotor-log/3, newer than this version of "
                           "sensorimotor reads (sensorimotor-log/1 to sensorimotor-log/2): upgrade sensorimotor to read it"),
    ("sensorimotor-log/0", "f.mcap: the log has format version 'sensorimotor-log/0', which is not a sensorimotor-log "
                           "version: this version of sensorimotor reads sensorimotor-log/1 to sensorimotor-log/2"),
    (0, "has format version 0, which is not a sensorimotor-log version"),
    (2, "has format version 2, which is not a sensorimotor-log version"),  # a bare int only where allowed
    (True, "has format version True, which is not"),
    ("sensorimotor-dataset/2", "has format version 'sensorimotor-dataset/2', which is not a sensorimotor-log"),
    ("sensorimotor-log/2\n", "which is not a sensorimotor-log version"),
    (None, "f.mcap: the log has no format version: this version of sensorimotor reads sensorimotor-log/1 to"),
])
def test_what_it_refuses_in_one_line(found, text):
    with pytest.raises(InputFileError) as exc:
        _check(found)
    msg = str(exc.value)
    assert text in msg and "\n" not in msg
    assert ("newer" in msg) == (found == "sensorimotor-log/3")  # version 0 is not "newer"


def test_older_than_the_oldest_it_reads():
    with pytest.raises(InputFileError, match=r"sensorimotor-log/1, older than .*\(sensorimotor-log/2\)$"):
        _check("sensorimotor-log/1", oldest=2)
