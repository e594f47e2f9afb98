"""Image-dataset formats: CVAT exports, YOLO folders, OpenLABEL 2D boxes in; a YOLO dataset out.

Readers return :class:`~roadwatch.vision.dataset.LabelledImage` lists (boxes in pixels, class
index into ``names``); every box label must be one of ``names`` (case-insensitive), else it is an
:class:`InputError` naming the file and the label (an unknown label is never silently dropped).

Sequences (what the split keeps whole), from the image's name: its folder when it has one, a
TUMTraf name ``<sec>_<nsec>_<sensor>.jpg`` by sensor and :data:`SEQUENCE_CHUNK_S` of time, else
the stem without its trailing frame number (``cam3_000123.jpg`` -> ``cam3``). A Roboflow export
renames ``clip_17.jpg`` to ``clip_17_jpg.rf.<32 hex>.jpg``: that suffix is dropped first, and the
split folders of an export (``train/``, ``valid/``, ``test/``, ``images/``) are no sequence, so
frames of one clip that the export put in different splits are one sequence again.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Sequence
from pathlib import Path, PurePosixPath

import numpy as np
import orjson
from PIL import Image, UnidentifiedImageError

from roadwatch.errors import InputError
from roadwatch.vision.dataset import ACCIDENT_NAMES, SPLITS, LabelledImage

#: Image suffixes read from folders.
IMAGE_SUFFIXES: tuple[str, ...] = (".jpg", ".jpeg", ".png", ".bmp")
#: TUMTraf timestamped frames are grouped into sequences of this length per sensor, s.
SEQUENCE_CHUNK_S = 60.0
_TUMTRAF_NAME = re.compile(r"^(\d{9,11})_(\d{1,9})_(.+)$")
_TRAILING_NUMBER = re.compile(r"[_\-. ]*\d+[_\-. ]*$")
#: Roboflow's export suffix: the original extension and ``.rf.`` + a 32-digit hex hash.
_ROBOFLOW_SUFFIX = re.compile(r"_(?:jpe?g|png|bmp)\.rf\.[0-9a-f]{32}$", re.IGNORECASE)
#: Folder names of exported splits (ultralytics / Roboflow / CVAT), never a sequence.
EXPORT_FOLDERS: frozenset[str] = frozenset(
    {*SPLITS, "valid", "validation", "images", "labels", "obj_train_data"}
)


def sequence_of(name: str) -> str:
    """The sequence an image belongs to, from its (relative) name; see the module docstring."""
    p = PurePosixPath(name.replace("\\", "/"))
    folders = [part for part in p.parent.parts if part.lower() not in EXPORT_FOLDERS]
    if folders:
        return "/".join(folders)
    stem = _ROBOFLOW_SUFFIX.sub("", p.stem)
    m = _TUMTRAF_NAME.match(stem)
    if m:
        chunk = int(int(m.group(1)) // SEQUENCE_CHUNK_S)
        return f"{m.group(3)}@{chunk}"
    base = _TRAILING_NUMBER.sub("", stem)
    return base or stem


def _label_index(label: str, names: Sequence[str], source: str | Path, row: int | None) -> int:
    lowered = [n.lower() for n in names]
    key = label.strip().lower()
    if key not in lowered:
        raise InputError(
            f"unknown label {label!r} (expected one of {', '.join(names)})",
            source=source,
            field="label",
            row=row,
        )
    return lowered.index(key)


def image_size(path: Path | None = None, data: bytes | None = None) -> tuple[int, int]:
    """(width, height) of an image file or encoded bytes; a file that is no image -> InputError."""
    src = path if path is not None else "<image bytes>"
    try:
        with Image.open(path if path is not None else io.BytesIO(data or b"")) as im:
            im.verify()
            return int(im.width), int(im.height)
    except (UnidentifiedImageError, OSError, SyntaxError) as err:
        raise InputError(f"not a readable image ({err})", source=src, field="image") from None


def load_image(path: Path) -> np.ndarray:
    """An image file as an ``(H, W, 3)`` uint8 RGB array; missing or corrupt -> InputError."""
    path = Path(path)
    if not path.is_file():
        raise InputError("image file not found", source=path, field="image")
    try:
        with Image.open(path) as im:
            return np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError, SyntaxError) as err:
        raise InputError(f"not a readable image ({err})", source=path, field="image") from None


# ------------------------------------------------------------------------------------- CVAT XML


def read_cvat_xml(
    path: str | Path, images_dir: str | Path | None = None, *, names: Sequence[str] = ACCIDENT_NAMES
) -> list[LabelledImage]:
    """A "CVAT for images 1.1" XML export: ``<image name= width= height=>`` with ``<box label=
    xtl= ytl= xbr= ybr=>``; image files are looked up under ``images_dir`` (default: beside the
    XML; images that are not there are listed with ``path=None``)."""
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as err:
        raise InputError(f"not a CVAT XML file ({err})", source=path) from None
    if root.tag != "annotations":
        raise InputError(f"root element is <{root.tag}>, expected <annotations>", source=path)
    base = Path(images_dir) if images_dir is not None else path.parent
    out: list[LabelledImage] = []
    for k, img in enumerate(root.iter("image"), start=1):
        name = img.get("name")
        if not name:
            raise InputError("image without a name", source=path, field="name", row=k)
        try:
            width, height = int(img.get("width", "")), int(img.get("height", ""))
        except ValueError:
            raise InputError(
                "width/height missing or not integers", source=path, field="width", row=k
            ) from None
        boxes, classes = [], []
        for box in img.iter("box"):
            classes.append(_label_index(box.get("label", ""), names, path, k))
            try:
                boxes.append([float(box.get(a, "")) for a in ("xtl", "ytl", "xbr", "ybr")])
            except ValueError:
                raise InputError(
                    "box corner is not a number", source=path, field="xtl", row=k
                ) from None
        file = base / name
        seq = img.get("task_id")
        out.append(
            LabelledImage(
                name=_unique_stem(name),
                sequence=f"task{seq}/{sequence_of(name)}" if seq else sequence_of(name),
                width=width,
                height=height,
                boxes=np.asarray(boxes, dtype=np.float64).reshape(-1, 4),
                classes=np.asarray(classes, dtype=np.int64),
                path=file if file.is_file() else None,
            )
        )
    if not out:
        raise InputError("no <image> elements", source=path)
    return out


# ---------------------------------------------------------------------------------- YOLO formats


def _names_file(entries: dict[str, bytes]) -> list[str] | None:
    for key in ("obj.names", "classes.txt"):
        for k, v in entries.items():
            if PurePosixPath(k).name == key:
                return [ln.strip() for ln in v.decode().splitlines() if ln.strip()]
    for k, v in entries.items():
        if PurePosixPath(k).name in ("data.yaml", "dataset.yaml"):
            return _yaml_names(v.decode())
    return None


def _yaml_names(text: str) -> list[str] | None:
    """The ``names:`` of a YOLO data.yaml (list or index mapping; no yaml dependency)."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        m = re.match(r"^names:\s*(.*)$", line)
        if not m:
            continue
        rest = m.group(1).strip()
        if rest.startswith("["):
            return [t.strip().strip("'\"") for t in rest.strip("[]").split(",") if t.strip()]
        got: dict[int, str] = {}
        for sub in lines[i + 1 :]:
            mm = re.match(r"^\s+(\d+)\s*:\s*(.+)$", sub) or re.match(r"^\s+-\s*(.+)$", sub)
            if not mm:
                break
            if mm.lastindex == 2:
                got[int(mm.group(1))] = mm.group(2).strip().strip("'\"")
            else:
                got[len(got)] = mm.group(1).strip().strip("'\"")
        return [got[k] for k in sorted(got)]
    return None


def read_yolo(path: str | Path, *, names: Sequence[str] = ACCIDENT_NAMES) -> list[LabelledImage]:
    """A YOLO dataset: a CVAT "YOLO 1.1" export (zip or folder with ``obj.names`` and
    ``obj_train_data/``), or any folder of images with same-stem ``.txt`` labels beside them or in
    a parallel ``labels/`` tree. The file's own class names (``obj.names``, ``classes.txt``,
    ``data.yaml``) are mapped onto ``names`` by name; an image without a label file has no boxes."""
    path = Path(path)
    if not path.exists():
        raise InputError("dataset not found", source=path)
    if path.is_file():
        if not zipfile.is_zipfile(path):
            raise InputError("expected a folder or a .zip", source=path)
        with zipfile.ZipFile(path) as zf:
            entries = {i.filename: zf.read(i) for i in zf.infolist() if not i.is_dir()}
        files = entries
    else:
        files = {p.relative_to(path).as_posix(): p for p in sorted(path.rglob("*")) if p.is_file()}
        files.update(_parallel_labels(path, files))
        entries = {
            k: p.read_bytes()
            for k, p in files.items()
            if PurePosixPath(k).name in ("obj.names", "classes.txt", "data.yaml", "dataset.yaml")
        }
    own_names = _names_file(entries)
    images = sorted(k for k in files if PurePosixPath(k).suffix.lower() in IMAGE_SUFFIXES)
    if not images:
        raise InputError("no images found", source=path)
    labels = {k for k in files if k.endswith(".txt")}
    out: list[LabelledImage] = []
    for key in images:
        p = PurePosixPath(key)
        candidates = [str(p.with_suffix(".txt"))]
        if "images" in p.parts:
            parts = list(p.parts)
            parts[len(parts) - 1 - parts[::-1].index("images")] = "labels"
            candidates.append(str(PurePosixPath(*parts).with_suffix(".txt")))
        label_key = next((c for c in candidates if c in labels), None)
        if isinstance(files[key], Path):
            img_path, data = files[key], None
        else:
            img_path, data = None, files[key]
        width, height = image_size(img_path, data)
        boxes, classes = [], []
        if label_key is not None:
            text = (
                files[label_key].read_bytes()
                if isinstance(files[label_key], Path)
                else files[label_key]
            ).decode()
            src = f"{path}:{label_key}"
            for row, line in enumerate(text.splitlines(), start=1):
                parts = line.split()
                if not parts:
                    continue
                if len(parts) != 5:
                    raise InputError(
                        f"expected 'class cx cy w h', got {line!r}", source=src, row=row
                    )
                try:
                    cid = int(parts[0])
                    cx, cy, w, h = (float(v) for v in parts[1:])
                except ValueError:
                    raise InputError(f"not numbers: {line!r}", source=src, row=row) from None
                if own_names is not None:
                    if not 0 <= cid < len(own_names):
                        raise InputError(
                            f"class id {cid} not in the names file",
                            source=src,
                            field="label",
                            row=row,
                        )
                    cid = _label_index(own_names[cid], names, src, row)
                elif not 0 <= cid < len(names):
                    raise InputError(f"unknown class id {cid}", source=src, field="label", row=row)
                classes.append(cid)
                boxes.append(
                    [
                        (cx - w / 2) * width,
                        (cy - h / 2) * height,
                        (cx + w / 2) * width,
                        (cy + h / 2) * height,
                    ]
                )
        rel_parts = [q for q in p.parts[:-1] if q.lower() not in EXPORT_FOLDERS]
        rel = str(PurePosixPath(*rel_parts, p.name))
        out.append(
            LabelledImage(
                name=_unique_stem(rel),
                sequence=sequence_of(rel),
                width=width,
                height=height,
                boxes=np.asarray(boxes, dtype=np.float64).reshape(-1, 4),
                classes=np.asarray(classes, dtype=np.int64),
                path=img_path,
                data=data,
            )
        )
    return out


def _parallel_labels(folder: Path, files: dict[str, Path]) -> dict[str, Path]:
    """Label files of an image folder inside an ``images/`` tree (``X/images/test/`` or
    ``X/test/images/``) from the parallel ``labels/`` tree, keyed as if they lay beside the images."""
    parts = folder.resolve().parts
    if "images" not in parts:
        return {}
    k = len(parts) - 1 - parts[::-1].index("images")
    labels = Path(*parts[:k], "labels", *parts[k + 1 :])
    if not labels.is_dir():
        return {}
    found = {p.relative_to(labels).as_posix(): p for p in sorted(labels.rglob("*.txt"))}
    return {key: p for key, p in found.items() if key not in files}


def read_data_yaml_split(path: str | Path, split: str) -> Path:
    """The image folder of ``split`` (``train`` / ``val`` / ``test``) of a YOLO ``data.yaml``:
    relative to its ``path:`` (default: the file's folder); a ``../x`` entry that does not exist
    there is also tried as ``x`` (Roboflow's exports, as ultralytics does)."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read the dataset description ({err})", source=path) from None
    keys: dict[str, str] = {}
    for line in text.splitlines():
        m = re.match(r"^(path|train|val|test)\s*:\s*(.+?)\s*$", line)
        if m:
            keys[m.group(1)] = m.group(2).strip("'\"")
    if split not in keys:
        raise InputError(f"no {split!r} split in the dataset description", source=path, field=split)
    root = Path(keys.get("path", "."))
    root = root if root.is_absolute() else path.parent / root
    folder = (root / keys[split]).resolve()
    if not folder.is_dir() and keys[split].startswith("../"):
        folder = (root / keys[split][3:]).resolve()
    if not folder.is_dir():
        raise InputError(
            f"the {split} image folder {folder} does not exist", source=path, field=split
        )
    return folder


# ------------------------------------------------------------------------------ OpenLABEL 2D boxes


def read_openlabel_2d(
    path: str | Path,
    images_dir: str | Path | None = None,
    *,
    names: Sequence[str] = ACCIDENT_NAMES,
    label_types: Sequence[str] | None = None,
) -> list[LabelledImage]:
    """2D boxes (``object_data.bbox`` ``full_bbox`` = x_center, y_center, width, height px) of an
    OpenLABEL file or folder, one image per frame and camera (``image_file_names``; the camera of
    a box from its ``sensor_id`` attribute, or the only image). Objects whose type is in
    ``label_types`` (default: ``names``) become boxes of the class of that position in ``names``
    (one name: every listed type is that class); other objects are not accidents and ignored."""
    path = Path(path)
    files = sorted(path.glob("*.json")) if path.is_dir() else [path]
    if not files:
        raise InputError("no OpenLABEL .json files", source=path)
    types = [t.upper() for t in (label_types or names)]
    base = Path(images_dir) if images_dir is not None else (path if path.is_dir() else path.parent)
    out: list[LabelledImage] = []
    for file in files:
        try:
            doc = orjson.loads(file.read_bytes())["openlabel"]
            frames = doc.get("frames") or {}
        except (orjson.JSONDecodeError, KeyError, TypeError, AttributeError):
            raise InputError("not an OpenLABEL file", source=file, field="openlabel") from None
        streams = doc.get("streams") or {}
        for fkey, frame in frames.items():
            props = frame.get("frame_properties") or {}
            images = list(props.get("image_file_names") or [])
            per_image: dict[str, list[tuple[int, list[float]]]] = {im: [] for im in images}
            for obj in (frame.get("objects") or {}).values():
                data = obj.get("object_data") or {}
                otype = str(data.get("type", "")).upper()
                if otype not in types:
                    continue
                cid = types.index(otype) if len(names) > 1 else 0
                for bb in data.get("bbox") or []:
                    val = bb.get("val") if isinstance(bb, dict) else None
                    if not isinstance(val, list) or len(val) != 4:
                        raise InputError(
                            "bbox val must be [x_center, y_center, width, height]",
                            source=file,
                            field="bbox",
                            row=int(fkey) if str(fkey).isdigit() else None,
                        )
                    sensor = _text_attr(bb, "sensor_id")
                    target = next((im for im in images if sensor and sensor in im), None)
                    if target is None and len(images) == 1:
                        target = images[0]
                    if target is None:
                        continue
                    cx, cy, w, h = (float(v) for v in val)
                    per_image[target].append(
                        (cid, [cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2])
                    )
            for im, items in per_image.items():
                cam = next((s for s in streams if s in im), None)
                intr = ((streams.get(cam) or {}).get("stream_properties") or {}).get(
                    "intrinsics_pinhole"
                ) or {}
                img_path = base / im
                if "width_px" in intr and "height_px" in intr:
                    width, height = int(intr["width_px"]), int(intr["height_px"])
                elif img_path.is_file():
                    width, height = image_size(img_path)
                else:
                    continue
                out.append(
                    LabelledImage(
                        name=_unique_stem(im),
                        sequence=sequence_of(im),
                        width=width,
                        height=height,
                        boxes=np.asarray([b for _c, b in items], dtype=np.float64).reshape(-1, 4),
                        classes=np.asarray([c for c, _b in items], dtype=np.int64),
                        path=img_path if img_path.is_file() else None,
                    )
                )
    return out


def _text_attr(bb: dict, name: str) -> str | None:
    for item in (bb.get("attributes") or {}).get("text") or []:
        if isinstance(item, dict) and item.get("name") == name:
            return str(item.get("val"))
    return None


# ------------------------------------------------------------------------------------ the writer


def _unique_stem(name: str) -> str:
    p = PurePosixPath(name.replace("\\", "/"))
    return "__".join([*p.parent.parts, p.stem]) if len(p.parts) > 1 else p.stem


def write_yolo_dataset(
    items: Sequence[LabelledImage],
    splits: np.ndarray,
    out_dir: str | Path,
    *,
    names: Sequence[str] = ACCIDENT_NAMES,
    overwrite: bool = False,
) -> Path:
    """Write ``images/<split>/<name><ext>``, ``labels/<split>/<name>.txt`` and ``data.yaml``
    (ultralytics format, absolute ``path``). Built in a temporary sibling folder and renamed into
    place, so a failed build leaves nothing behind. Returns the path of ``data.yaml``."""
    out = Path(out_dir)
    if out.exists() and any(out.iterdir()) and not overwrite:
        raise InputError("output folder exists and is not empty (use --overwrite)", source=out)
    missing = [it.name for it in items if it.path is None and it.data is None]
    if missing:
        raise InputError(
            f"{len(missing)} labelled images have no image file (first: {missing[0]})",
            source=out,
            field="image",
        )
    names_seen: set[str] = set()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        for it, k in zip(items, np.asarray(splits), strict=True):
            split = SPLITS[int(k)]
            if it.name in names_seen:
                raise InputError(f"two images are both named {it.name!r}", source=out, field="name")
            names_seen.add(it.name)
            ext = (it.path.suffix if it.path is not None else ".jpg").lower()
            (tmp / "images" / split).mkdir(parents=True, exist_ok=True)
            (tmp / "labels" / split).mkdir(parents=True, exist_ok=True)
            dst = tmp / "images" / split / f"{it.name}{ext}"
            if it.path is not None:
                shutil.copyfile(it.path, dst)
            else:
                dst.write_bytes(it.data or b"")
            (tmp / "labels" / split / f"{it.name}.txt").write_text(
                "".join(f"{ln}\n" for ln in it.yolo_lines())
            )
        for split in SPLITS:
            (tmp / "images" / split).mkdir(parents=True, exist_ok=True)
            (tmp / "labels" / split).mkdir(parents=True, exist_ok=True)
        yaml = [f"path: {out.resolve()}"] + [f"{s}: images/{s}" for s in SPLITS] + ["names:"]
        yaml += [f"  {i}: {n}" for i, n in enumerate(names)]
        (tmp / "data.yaml").write_text("\n".join(yaml) + "\n")
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out / "data.yaml"
