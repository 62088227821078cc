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



def _json_decode(data: bytes) -> Any:
    return json.loads(bytes(data))


def ros2_factory() -> Any:
    """A new ROS 2 decoder factory: one per file, since it caches decoders by schema id (ids are per file)."""
    from mcap_ros2.decoder import DecoderFactory

    return DecoderFactory()


def decoder_for(encoding: str, schema: Schema | None, protobuf_factory: Any,
                ros2: Any) -> Callable[[bytes], Any] | None:
    """A decoder of the channel's messages, or None when its encoding is not one we read.

    Args:
        protobuf_factory, ros2: the reader's own factories (`ros2_factory()`), never shared between files.
    """
    if encoding == "cdr":
        if schema is None or schema.encoding != "ros2msg":
            return None
        return ros2.decoder_for(encoding, schema)
    if encoding == "json":
        return _json_decode
    if encoding == "protobuf":
        return protobuf_factory.decoder_for(encoding, schema)
    return None
