"""ArUco vision (`--vision aruco`, DESIGN §3): the markers carry ArUco patterns, the camera is rendered every frame
and OpenCV's ArUco detector with `solvePnP` gives the pixel and 3D estimates.

Each marker (every box site of the world, in `World.markers` order) gets ArUco pattern `DICTIONARY` id = its
index: a white plate `PLATE` m square in the site's xy plane (its normal the site's +z), one white cell of margin
around the 6×6 cells of the pattern (its black border included), the black cells as thin boxes 0.2 mm above the
plate. MJCF text cannot hold image textures made in memory ("no support for buffer textures"), so the pattern
is geometry: it survives the MJCF round trip (the attachment, replay) and the renderer draws it like a texture.
The plates are drawn (geom group 2) and collide with nothing.

The estimate: the 3D position is `solvePnP`'s (IPPE_SQUARE) translation of the black square's centre, moved back
along the estimated normal by the plate's known lift to the site, taken from the camera frame to the torso frame
with the camera's pose; the pixel position is that estimate's projection (the site's pixel, as the geometric
detector reports it; the plate floats above the site where a hand box would hide it). A marker is detected when its id is found; ground truth comes with it (for
evaluation only). OpenCV's pixel centres are at integer coordinates, ours at +0.5 (pixel i covers [i, i + 1]).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from sensorimotor.errors import UsageError
from sensorimotor.recorder.perception.vision import Camera, Observation, VisionConfig

DICTIONARY = "DICT_4X4_50"
#: Side of a marker's white plate (m); the black square is 6/8 of it.
PLATE = 0.04
CELLS = 6  # the 4×4 code and its one-cell black border
MARGIN = 1  # white cells around the black border
PART_NAME = "aruco_markers"
CELL_FACE = 8e-4  # height of the black cells' faces above the plate's lift (m)


def _cv2() -> Any:
    try:
        import cv2
    except ImportError:  # pragma: no cover - a pinned dependency
        raise UsageError("--vision aruco needs OpenCV: pip install opencv-python-headless") from None
    return cv2


def pattern(marker_id: int) -> np.ndarray:
    """(6, 6) bool, True where ArUco marker `marker_id` of `DICTIONARY` is black (border included)."""
    cv2 = _cv2()
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, DICTIONARY))
    if not 0 <= marker_id < 50:
        raise UsageError(f"ArUco id {marker_id} is outside {DICTIONARY} (0 to 49): too many markers")
    img = cv2.aruco.generateImageMarker(dictionary, marker_id, CELLS)
    return img < 128


def black_side() -> float:
    """Side of the black square (m)."""
    return PLATE * CELLS / (CELLS + 2 * MARGIN)


def _clearances(spec: mujoco.MjSpec, sites: list[str], reach: float = 0.05) -> list[float]:
    """How far (m) along each site's normal its plate must float to be clear of the geometry there (a Nao hand
    marker sits under the hand box, facing into it): a ray cast back toward the site from `reach` out, at the
    model's default pose, plus 1 mm."""
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    geomid = np.zeros(1, np.int32)
    out = []
    for name in sites:
        sid = m.site(name).id
        p, n = d.site_xpos[sid], d.site_xmat[sid].reshape(3, 3)[:, 2]
        hit = mujoco.mj_ray(m, d, p + reach * n, -n, None, 1, -1, geomid)
        out.append((reach - hit if 0 <= hit < reach else 0.0) + 1e-3)
    return out


class ArucoMarkers:
    """A part that gives every box site of the world its ArUco plate (added after every other part)."""

    name = PART_NAME

    def add_to(self, spec: mujoco.MjSpec) -> None:
        cell = PLATE / (CELLS + 2 * MARGIN)
        boxes = [s for s in spec.sites if s.type == mujoco.mjtGeom.mjGEOM_BOX]
        lift = _clearances(spec, [s.name for s in boxes])
        for k, site in enumerate(boxes):
            body, pos, quat = site.parent, np.array(site.pos, float), np.array(site.quat, float)
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, quat / np.linalg.norm(quat))
            rot = rot.reshape(3, 3)
            common = {"contype": 0, "conaffinity": 0, "group": 2, "density": 0.0, "quat": quat.tolist()}
            body.add_geom(name=f"aruco{k}_plate_{site.name}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[PLATE / 2, PLATE / 2, 2e-4],
                          pos=(pos + rot @ [0, 0, lift[k] + 2e-4]).tolist(), rgba=[1, 1, 1, 1], **common)
            black = pattern(k)
            for r in range(CELLS):
                for c in range(CELLS):
                    if not black[r, c]:
                        continue
                    # image row r runs down (-y of the plate), column c runs right (+x): seen from +z, unmirrored
                    x = (c + 0.5 - CELLS / 2) * cell
                    y = -(r + 0.5 - CELLS / 2) * cell
                    body.add_geom(name=f"aruco{k}_{r}_{c}_{site.name}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                  size=[cell / 2, cell / 2, 2e-4],
                                  pos=(pos + rot @ [x, y, lift[k] + 6e-4]).tolist(),
                                  rgba=[0, 0, 0, 1], **common)


class ArucoCamera(Camera):
    """The session's camera with ArUco detection on its rendered image (same intrinsics as the geometric one)."""

    def __init__(self, world: Any, config: VisionConfig | None = None, *, noise_block: int = 1):
        super().__init__(world, config, noise_block=noise_block)
        from sensorimotor.recorder.perception.camera import CameraImager

        cv2 = self._cv2 = _cv2()
        k = self.intrinsics
        self.imager = CameraImager(world, k.width, k.height, self.config.fov_v_deg)
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, DICTIONARY))
        self._detector = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters())
        self._k = np.array([[k.fx, 0, k.cx - 0.5], [0, k.fy, k.cy - 0.5], [0, 0, 1.0]])
        h = black_side() / 2
        # IPPE_SQUARE's corner order: top-left, top-right, bottom-right, bottom-left (marker frame, y up)
        self._square = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], np.float64)
        self.last_image: np.ndarray | None = None
        # ArUco id -> marker index, from the plates' names (aruco<id>_plate_<site>)
        m = world.model
        self._index: dict[int, int] = {}
        self._lift = np.zeros(len(world.marker_ids))
        ids = list(world.marker_ids)
        for g in range(m.ngeom):
            name = m.geom(g).name
            head, sep, site = name.partition("_plate_")
            if sep and head.startswith("aruco") and head[5:].isdigit() and site in ids:
                i = ids.index(site)
                self._index[int(head[5:])] = i
                # the plate's height above its site, along the site's normal: how the marker was made
                sid = self._sites[i]
                rot = np.zeros(9)
                mujoco.mju_quat2Mat(rot, m.site_quat[sid])
                self._lift[i] = float((m.geom_pos[g] - m.site_pos[sid]) @ rot.reshape(3, 3)[:, 2]) - 2e-4 + CELL_FACE

    def observe(self, rng: np.random.Generator) -> Observation:
        """Detect the markers in the rendered image (`rng` is not used: the image is the noise)."""
        cv2 = self._cv2
        geo = super().observe(rng)  # in_image and ground truth from the geometry; its detections are dropped
        n = len(self._sites)
        detected = np.zeros(n, bool)
        uv = np.full((n, 2), np.nan)
        xyz = np.full((n, 3), np.nan)
        rgb = self.last_image = self.imager.render()
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._detector.detectMarkers(gray)
        if ids is not None:
            pos, rot = self.pose()
            flip = np.array([1.0, -1.0, -1.0])  # OpenCV camera: x right, y down, z forward; MuJoCo's: y up, -z
            for c, aruco_id in zip(corners, ids.ravel().tolist()):
                i = self._index.get(aruco_id)
                if i is None or detected[i]:
                    continue
                pts = c.reshape(4, 2).astype(np.float64)
                ok, rvec, tvec = cv2.solvePnP(self._square, pts, self._k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
                if not ok:
                    continue
                normal = cv2.Rodrigues(rvec)[0][:, 2]  # the marker's +z (out of its face) in the camera frame
                # the black cells' faces lie above the site: back along the estimated normal
                xyz[i] = pos + rot @ (flip * (tvec.ravel() - self._lift[i] * normal))
                detected[i] = True
        if detected.any():  # the pixel of the estimated site, as the geometric detector reports the site's
            uv[detected] = self.project(xyz[detected])[0]
        return Observation(detected, geo.in_image, uv, xyz, geo.xyz_true)

    def close(self) -> None:
        self.imager.close()
