"""Camera images on disk for the verifier: the folder layout, camera calibration files.

Layout of an images folder (``roadwatch detect INPUT --images DIR``)::

    DIR/cameras.json            calibration of every camera (optional when INPUT is OpenLABEL,
                                whose streams and coordinate systems give the cameras)
    DIR/<camera>/<name>.jpg     one image per frame (.jpg, .jpeg, .png), or
    DIR/<name>.jpg              flat, where the name contains the camera's name (TUMTraf:
                                ``<sec>_<nsec>_<camera>.jpg``; the longest matching name wins)

``<camera>`` is the camera's name (as in ``cameras.json`` or the OpenLABEL streams). The image
name says which frame it shows, in one of three ways:

* an integer below 10^9 (``000123.jpg``): the recording's frame index;
* an integer of 10^9 or more: a Unix timestamp in ns (``1646667310053239541.jpg``);
* a TUMTraf name ``<sec>_<nsec>[_<anything>]`` (``1646667310_044372291_s110_camera_basler_south1_8mm.jpg``).

A timestamp is matched to the nearest frame of the recording, within half the median frame
interval (images farther from every frame are ignored). ``cameras.json``::

    {"cameras": {"<camera>": {"width_px": 1920, "height_px": 1200,
                              "P": [[...4], [...4], [...4]],   # 3x4 projection
                              "pose": [[...4] x 4]}}}           # map frame -> camera frame

(the same conventions as :class:`roadwatch.vision.camera.Camera`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import orjson

from roadwatch.errors import InputError
from roadwatch.io.atomic import atomic_path
from roadwatch.io.yolo import load_image
from roadwatch.vision.camera import Camera

IMAGE_SUFFIXES: tuple[str, ...] = (".jpg", ".jpeg", ".png")
CAMERAS_FILE = "cameras.json"
#: Integer image names at or above this are timestamps in ns, below it frame indices.
TIMESTAMP_NS_MIN = 10**9
_TUMTRAF = re.compile(r"^(\d{9,11})_(\d{1,9})(?:_.*)?$")


def read_cameras_json(path: str | Path) -> dict[str, Camera]:
    """Cameras from a ``cameras.json`` (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise InputError("camera calibration file not found", source=path)
    try:
        doc = orjson.loads(path.read_bytes())
        entries = doc["cameras"]
        if not isinstance(entries, dict):
            raise TypeError
    except (orjson.JSONDecodeError, KeyError, TypeError):
        raise InputError(
            'expected {"cameras": {name: {...}}}', source=path, field="cameras"
        ) from None
    out = {}
    for name, c in entries.items():
        try:
            out[name] = Camera(
                name, int(c["width_px"]), int(c["height_px"]), c["P"], c.get("pose", np.eye(4))
            )
        except (KeyError, TypeError, ValueError) as err:
            raise InputError(f"bad camera ({err})", source=path, field=f"cameras.{name}") from None
    if not out:
        raise InputError("no cameras", source=path, field="cameras")
    return out


def write_cameras_json(cameras: Mapping[str, Camera], path: str | Path) -> None:
    """Write ``cameras.json`` atomically."""
    doc = {
        "cameras": {
            name: {
                "width_px": cam.width_px,
                "height_px": cam.height_px,
                "P": np.asarray(cam.P).tolist(),
                "pose": np.asarray(cam.pose).tolist(),
            }
            for name, cam in cameras.items()
        }
    }
    with atomic_path(path) as tmp:
        tmp.write_bytes(orjson.dumps(doc, option=orjson.OPT_INDENT_2))


def frame_key(stem: str) -> tuple[str, float] | None:
    """``("frame", index)`` or ``("time", seconds)`` from an image name, ``None`` if it names neither."""
    m = _TUMTRAF.match(stem)
    if m:
        return "time", int(m.group(1)) + int(m.group(2)) * 1e-9
    if stem.isdigit():
        v = int(stem)
        return ("time", v * 1e-9) if v >= TIMESTAMP_NS_MIN else ("frame", float(v))
    return None


class FolderImages:
    """An :class:`~roadwatch.vision.verify.ImageSource` over files: ``files[camera][frame] = path``."""

    def __init__(
        self, files: Mapping[str, Mapping[int, Path]], cameras: Mapping[str, Camera]
    ) -> None:
        missing = sorted(set(files) - set(cameras))
        if missing:
            raise InputError(
                f"images of camera {missing[0]!r} but no calibration for it", field="camera"
            )
        self._files = {c: dict(sorted(files[c].items())) for c in files}
        self._cameras = {c: cameras[c] for c in self._files}

    @property
    def cameras(self) -> Mapping[str, Camera]:
        return self._cameras

    def frames(self, camera: str) -> np.ndarray:
        return np.fromiter(self._files[camera].keys(), dtype=np.int64)

    def load(self, camera: str, frame: int) -> np.ndarray:
        return load_image(self._files[camera][int(frame)])

    @property
    def n_images(self) -> int:
        return sum(len(v) for v in self._files.values())

    @classmethod
    def from_folder(
        cls,
        folder: str | Path,
        frame_ids: np.ndarray,
        frame_times: np.ndarray,
        cameras: Mapping[str, Camera] | None = None,
    ) -> FolderImages:
        """Index ``folder`` (layout in the module docstring) against a recording's frames
        (``frame_ids``: frame index of each frame, ``frame_times``: its time in s); ``cameras``
        default to ``folder/cameras.json``. Returned frames are positions into ``frame_ids``."""
        folder = Path(folder)
        if not folder.is_dir():
            raise InputError("images folder not found", source=folder, field="images")
        if cameras is None or (folder / CAMERAS_FILE).is_file():
            cameras = {**(cameras or {}), **read_cameras_json(folder / CAMERAS_FILE)}
        ids = np.asarray(frame_ids, dtype=np.int64)
        times = np.asarray(frame_times, dtype=np.float64)
        pos_of_id = {int(v): k for k, v in enumerate(ids)}
        half = float(np.median(np.diff(times))) / 2 if len(times) > 1 else np.inf
        files: dict[str, dict[int, Path]] = {}
        groups: dict[str, list[Path]] = {
            d.name: sorted(d.iterdir()) for d in sorted(folder.iterdir()) if d.is_dir()
        }
        # flat layout: DIR/<...camera name...>.jpg (TUMTraf file names carry the camera)
        for img in sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES):
            cam = max((c for c in cameras if c in img.stem), key=len, default=None)
            if cam is None:
                raise InputError("image name names no known camera", source=img, field="camera")
            groups.setdefault(cam, []).append(img)
        for cam_name, paths in groups.items():
            found: dict[int, Path] = {}
            for img in paths:
                if img.suffix.lower() not in IMAGE_SUFFIXES:
                    continue
                key = frame_key(img.stem)
                if key is None:
                    raise InputError(
                        "image name is neither a frame index nor a timestamp",
                        source=img,
                        field="name",
                    )
                kind, value = key
                if kind == "frame":
                    pos = pos_of_id.get(int(value))
                else:
                    k = int(np.searchsorted(times, value))
                    near = [j for j in (k - 1, k) if 0 <= j < len(times)]
                    j = min(near, key=lambda j: abs(times[j] - value)) if near else None
                    pos = j if j is not None and abs(times[j] - value) <= half else None
                if pos is not None:
                    found[pos] = img
            if found:
                files[cam_name] = found
        if not files:
            raise InputError(
                "no images of the recording's frames found", source=folder, field="images"
            )
        return cls(files, cameras)
