"""``roadwatch dataset build``: a YOLO detection dataset from CVAT, YOLO or OpenLABEL labels.

Sources (several may be combined; the format is chosen by content):

* a CVAT "CVAT for images 1.1" XML export (``annotations.xml``; images under ``--images`` or
  beside it);
* a CVAT "YOLO 1.1" export (``.zip`` or folder with ``obj.names``), or any folder of images with
  YOLO ``.txt`` labels beside them or in a parallel ``labels/`` tree;
* OpenLABEL (``.json`` file or folder of them) with 2D boxes; objects of the ``--names`` types
  are the boxes.

The frames are split 80/10/10 (``--fractions``) by sequence — every recording stays in one
split — stratified by accident / non-accident frames, and the composition table is printed.

``roadwatch dataset eval DATASET [--model MODEL.onnx] [--json]`` scores an ONNX model on a YOLO
folder or a ``data.yaml`` split (contract section 4; figures in :mod:`roadwatch.evaluate.scoring`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import orjson
import typer
from rich.table import Table

from roadwatch.cli.common import console
from roadwatch.errors import InputError
from roadwatch.vision.dataset import (
    CompositionRow,
    LabelledImage,
    composition,
    split_by_sequence,
)

dataset_app = typer.Typer(help="Image datasets for the accident detector.", no_args_is_help=True)


def _read_source(src: Path, images: Path | None, names: list[str]) -> list[LabelledImage]:
    from roadwatch.io.yolo import read_cvat_xml, read_openlabel_2d, read_yolo

    if not src.exists():
        raise InputError("no such file or folder", source=src)
    if src.suffix.lower() == ".xml":
        return read_cvat_xml(src, images, names=names)
    if src.suffix.lower() == ".json" or (src.is_dir() and any(src.glob("*.json"))):
        return read_openlabel_2d(src, images, names=names)
    return read_yolo(src, names=names)


@dataset_app.command("build")
def build(
    sources: list[Path] = typer.Argument(
        ..., help="CVAT XML, YOLO zip/folder or OpenLABEL sources."
    ),
    out: Path = typer.Option(..., "--out", help="Output folder (images/, labels/, data.yaml)."),
    images: Path | None = typer.Option(
        None, "--images", help="Image folder of a CVAT XML or OpenLABEL source."
    ),
    names: str = typer.Option(
        "accident", "--names", help="Comma-separated class names (YOLO ids in order)."
    ),
    fractions: str = typer.Option("0.8,0.1,0.1", "--fractions", help="train,val,test shares."),
    seed: int = typer.Option(0, "--seed", help="Seed of the split."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace a non-empty output folder."),
    allow_missing: bool = typer.Option(
        False, "--allow-missing", help="Skip labelled images whose file is missing (else an error)."
    ),
) -> None:
    """Build a YOLO dataset, split by sequence and stratified; print its composition."""
    from roadwatch.io.yolo import write_yolo_dataset

    name_list = [n.strip() for n in names.split(",") if n.strip()]
    if not name_list:
        raise InputError("no class names", source="--names")
    try:
        frac = tuple(float(v) for v in fractions.split(","))
    except ValueError:
        raise InputError(
            f"expected three numbers, got {fractions!r}", source="--fractions"
        ) from None
    items: list[LabelledImage] = []
    for src in sources:
        items.extend(_read_source(src, images, name_list))
    missing = [it for it in items if it.path is None and it.data is None]
    if missing and not allow_missing:
        raise InputError(
            f"{len(missing)} labelled images have no image file (first: {missing[0].name}); "
            "pass --images DIR or --allow-missing",
            source=sources[0],
            field="image",
        )
    items = [it for it in items if it.path is not None or it.data is not None]
    if not items:
        raise InputError("no images", source=sources[0])
    acc = np.array([it.has_accident for it in items])
    split = split_by_sequence([it.sequence for it in items], acc, fractions=frac, seed=seed)
    data_yaml = write_yolo_dataset(items, split, out, names=name_list, overwrite=overwrite)
    rows = composition(split, acc, [len(it.classes) for it in items], [it.sequence for it in items])
    print_composition(rows, title=f"{out} ({rows[-1].sequences} sequences)")
    console.print(f"wrote {data_yaml}")


def print_composition(rows: list[CompositionRow], *, title: str) -> None:
    tab = Table(title=title)
    cols = ("split", "sequences", "frames", "accident", "no accident", "with accident", "boxes")
    for col in cols:
        tab.add_column(col, justify="left" if col == "split" else "right")
    for row in rows:
        tab.add_row(
            row.split,
            str(row.sequences),
            str(row.total),
            str(row.accident),
            str(row.no_accident),
            f"{100 * row.accident_share:.2f} %",
            str(row.boxes),
        )
    console.print(tab)


@dataset_app.command("eval")
def eval_(
    dataset: Path = typer.Argument(
        ..., help="YOLO folder (images/ + labels/, class 0 = accident) or a data.yaml."
    ),
    model: Path | None = typer.Option(
        None, "--model", help="ONNX model (default: the shipped verifier model)."
    ),
    split: str = typer.Option("test", "--split", help="Split of a data.yaml: train, val, test."),
    config: str = typer.Option(
        "default", "--config", help="Preset or TOML file: vision.confidence, imgsz, nms_iou."
    ),
    confidence: float | None = typer.Option(
        None, "--confidence", help="Score at which a detection counts (default: the config's)."
    ),
    imgsz: int | None = typer.Option(None, "--imgsz", help="Network input px (default: config)."),
    json: bool = typer.Option(False, "--json", help="Print one JSON object only."),
) -> None:
    """Score an image model: box AP, image AUC / AP, P / R, calibration, time per image."""
    from roadwatch.config import load_config
    from roadwatch.evaluate.scoring import EVAL_DECODE_SCORE, predict_dataset, score_predictions
    from roadwatch.io.yolo import read_data_yaml_split, read_yolo
    from roadwatch.vision import demo_model_path
    from roadwatch.vision.onnx_detector import OnnxDetector

    cfg = load_config(config).vision
    conf = cfg.confidence if confidence is None else confidence
    if not 0.0 < conf <= 1.0:
        raise InputError(f"confidence must be within (0, 1], got {conf}", source="--confidence")
    if not dataset.exists():
        raise InputError("no such file or folder", source=dataset)
    folder = read_data_yaml_split(dataset, split) if dataset.is_file() else dataset
    items = read_yolo(folder)
    model_path = model or demo_model_path()
    size = imgsz if imgsz is not None else (cfg.imgsz or None)
    detector = OnnxDetector(
        model_path, imgsz=size, score_threshold=EVAL_DECODE_SCORE, iou_threshold=cfg.nms_iou
    )
    score = score_predictions(items, predict_dataset(detector, items), confidence=conf)
    if json:
        doc = {
            "dataset": str(folder),
            "model": str(model_path),
            "imgsz": detector.imgsz,
            **score.to_dict(),
        }
        sys.stdout.write(orjson.dumps(doc, option=orjson.OPT_INDENT_2).decode() + "\n")
        return
    _print_score(score, title=f"{model_path.name} on {folder} ({detector.imgsz} px)")


def _fmt(value: float, digits: int = 3) -> str:
    return "-" if np.isnan(value) else f"{value:.{digits}f}"


def _print_score(score, *, title: str) -> None:
    s = score
    tab = Table(title=title)
    tab.add_column("figure")
    tab.add_column("value", justify="right")
    rows = [
        ("images / with accident / boxes", f"{s.images} / {s.accident_images} / {s.boxes}"),
        ("detections (score >= 0.001)", str(s.detections)),
        ("box AP@0.5", _fmt(s.box_ap50)),
        ("box AP@0.5:0.95", _fmt(s.box_ap50_95)),
        ("image AUC", _fmt(s.image_auc)),
        ("image AP", _fmt(s.image_ap)),
        (
            f"box precision / recall at {s.confidence:g}",
            f"{_fmt(s.box_precision)} / {_fmt(s.box_recall)}",
        ),
        (
            f"accident / normal images flagged at {s.confidence:g}",
            f"{_fmt(s.image_recall)} / {_fmt(s.normal_flagged)}",
        ),
        (
            "confidence flagging <= 5 % of normal images / accident images flagged",
            f"{_fmt(s.fpr5_confidence)} / {_fmt(s.fpr5_image_recall)}",
        ),
        ("calibration error (boxes / images)", f"{_fmt(s.box_ece)} / {_fmt(s.image_ece)}"),
        (
            "ms per image (median / mean)",
            f"{_fmt(s.ms_per_image, 1)} / {_fmt(s.ms_per_image_mean, 1)}",
        ),
    ]
    for name, value in rows:
        tab.add_row(name, value)
    console.print(tab)
    cal = Table(title="calibration: share right per score bin")
    for col in ("score", "boxes", "matched", "images", "with accident"):
        cal.add_column(col, justify="right")
    for b, i in zip(s.box_calibration, s.image_calibration, strict=True):
        cal.add_row(
            f"{b.lo:.1f}-{b.hi:.1f}", str(b.count), _fmt(b.rate, 2), str(i.count), _fmt(i.rate, 2)
        )
    console.print(cal)
