"""The one decode function of foreign MCAP channels (ROS 2 bags, Foxglove files): swap it for a bulk decoder.

ROS 2 CDR is decoded with `mcap_ros2` from the message definition embedded in the bag (never hand-written CDR);
protobuf with the file's own descriptor set (`mcap_protobuf`); JSON with `json` (depth-bounded by the caller's
message-size bound). Returns None for an encoding we cannot decode (the caller names the type).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from mcap.records import Schema

_ROS2 = None


def _json_decode(data: bytes) -> Any:
    return json.loads(bytes(data))


def decoder_for(encoding: str, schema: Schema | None, protobuf_factory: Any) -> Callable[[bytes], Any] | None:
    """A decoder of the channel's messages, or None when its encoding is not one we read."""
    global _ROS2
    if encoding == "cdr":
        if schema is None or schema.encoding != "ros2msg":
            return None
        if _ROS2 is None:
            from mcap_ros2.decoder import DecoderFactory

            _ROS2 = DecoderFactory()
        return _ROS2.decoder_for(encoding, schema)
    if encoding == "json":
        return _json_decode
    if encoding == "protobuf":
        return protobuf_factory.decoder_for(encoding, schema)
    return None
