"""Camera images (DESIGN §3, §4): the session's camera rendered with `mujoco.Renderer`, JPEG on `/camera/image`.

The camera is the world's (`World.camera`: the Nao's bottom camera, or the scene camera that watches a robot
from a file), imaged at the vision config's size (320×240 by default) with its vertical field of view, so the
pinhole model on `/camera/calibration` (`foxglove.CameraCalibration`, no distortion) is the one the geometric
detector projects with. Images are taken every `fps / rate` frames (a rate that does not divide the frame rate
takes the frame at or after each period), before the frame's physics, of the same state the frame logs.

Rendering needs an OpenGL context: `MUJOCO_GL=egl` (headless, the default of `make`), with `osmesa` (Mesa's
software renderer, slower) as the fallback where EGL is missing. Pillow encodes the JPEG.
"""

from __future__ import annotations

import io
import math
from dataclasses import asdict, dataclass

import numpy as np

from sensorimotor.errors import RecordingError, UsageError

#: Highest image rate accepted (Hz); the session's frame rate bounds it too.
MAX_CAMERA_RATE = 100.0
DEFAULT_JPEG_QUALITY = 90


def check_camera_rate(rate: float | None, fps: int) -> float | None:
    """`rate` (Hz) if it is a valid image rate for a session at `fps`, None for no images; else UsageError."""
    if rate is None:
        return None
    top = min(float(fps), MAX_CAMERA_RATE)
    if not (math.isfinite(rate) and 0 < rate <= top):
        raise UsageError(f"invalid --camera-rate {rate:g}: use a rate above 0 and at most {top:g} Hz "
                         f"(the frame rate, --fps {fps})")
    return float(rate)


@dataclass(frozen=True)
class ImageConfig:
    """How camera images are taken (recorded in the session metadata under `vision.images`).

    Attributes:
        rate: images per simulated second (Hz), at most the frame rate.
        quality: JPEG quality, 1..95.
    """

    rate: float
    quality: int = DEFAULT_JPEG_QUALITY

    def to_dict(self) -> dict:
        return asdict(self) | {"format": "jpeg"}


def image_frames(rate: float, fps: int, n_frames: int) -> np.ndarray:
    """The frames (k,) at which images are taken: the first frame at or after each period of 1/rate s."""
    k = np.arange(int(math.ceil(n_frames * rate / fps - 1e-9)))
    frames = np.ceil(k * fps / rate - 1e-9).astype(int)
    return np.unique(frames[frames < n_frames])


def encode_jpeg(rgb: np.ndarray, quality: int = DEFAULT_JPEG_QUALITY) -> bytes:
    """JPEG bytes of an (H, W, 3) uint8 RGB image."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb, "RGB").save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


def decode_jpeg(data: bytes) -> np.ndarray:
    """(H, W, 3) uint8 RGB of JPEG bytes (for tests and readers)."""
    from PIL import Image

    with Image.open(io.BytesIO(data)) as im:
        if im.format != "JPEG":
            raise ValueError(f"not a JPEG image: {im.format}")
        return np.asarray(im.convert("RGB"))


def calibration(width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> dict:
    """The fields of a `foxglove.CameraCalibration` (ROS conventions: K 3×3, R 3×3, P 3×4 row-major)."""
    return {"width": width, "height": height, "distortion_model": "plumb_bob", "D": [0.0] * 5,
            "K": [fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0], "R": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
            "P": [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]}


class CameraImager:
    """Renders the world's camera.

    Args:
        world: the compiled world (`World`); its camera is rendered at `width`×`height` px with the vertical
            field of view `fov_v_deg` (the detector's: set on the model's camera, so both project alike).
        samples: multisampling (anti-aliasing) samples per pixel; 0 by default, as software OpenGL spends most
            of an image's time resolving them (MuJoCo's default, 4, took 2.5x as long per image here).

    Raises:
        RecordingError: no OpenGL context (the message names MUJOCO_GL and its choices).
    """

    def __init__(self, world: object, width: int, height: int, fov_v_deg: float, samples: int = 0):
        import mujoco

        self.world = world
        m = world.model  # type: ignore[attr-defined]
        # The offscreen buffer must hold the image; a model's default is 640×480.
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), width)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), height)
        m.vis.quality.offsamples = samples
        try:
            self._renderer = mujoco.Renderer(m, height=height, width=width)
        except Exception as exc:  # mujoco raises plain RuntimeError/FatalError without a GL context
            import os

            raise RecordingError(f"cannot render the camera with MUJOCO_GL={os.environ.get('MUJOCO_GL', '')!r}: "
                                 f"{exc}; set MUJOCO_GL=egl (or osmesa, Mesa's software renderer)") from None
        self._camera = int(world.camera)  # type: ignore[attr-defined]
        m.cam_fovy[self._camera] = fov_v_deg
        self.name = m.camera(self._camera).name

    def render(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB of the current state."""
        import mujoco

        r = self._renderer
        r.update_scene(self.world.data, camera=self._camera)  # type: ignore[attr-defined]
        # Software OpenGL (EGL on a CPU machine) spends ~0.5 s per image on the 4096² shadow map and the
        # reflection pass; neither helps a detector. Without them an image takes ~30-60 ms here.
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        return r.render()

    def close(self) -> None:
        self._renderer.close()
