"""The simulated Nao's world under its first names: `NaoWorld`, `build_mjcf` and the Nao's facts.

The pieces live in `nao` (the robot's facts), `parts` (composition with MjSpec), `world` (the compiled world
and its index tables); this module keeps the names the rest of the project has used since the first issue.
"""

from __future__ import annotations

import hashlib

from sensorimotor.recorder.nao import (  # noqa: F401 - re-exported
    ARMS, CAMERA, CAMERA_FOV_H_DEG, CAMERA_FOV_V_DEG, CAMERA_HEIGHT, CAMERA_WIDTH, DEFAULT_TOOL_LENGTH, HAND_MARKERS,
    HAND_POINT, MJCF_RESOURCE, NAO, REST_POSE, TOOL_MARKER, TOOL_MARKER_QUAT, arm_joints, base_mjcf, check_arm,
)
from sensorimotor.recorder.parts import ExtensionTool, compose
from sensorimotor.recorder.schemas import ARM_JOINT_SUFFIXES, HEAD_JOINTS, NAO_JOINTS  # noqa: F401
from sensorimotor.recorder.world import Marker, World, _as_slice  # noqa: F401

#: The Nao's world (the Nao alone, or with the tool): a `World` of the Nao.
NaoWorld = World


def build_mjcf(*, tool: bool = False, tool_length: float = DEFAULT_TOOL_LENGTH) -> str:
    """MJCF text of the world: the Nao, plus the extension tool on the left hand when `tool` (thesis 4.3.2)."""
    return compose(NAO, [ExtensionTool(tool_length)] if tool else [])


def mjcf_sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()
