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
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from roadwatch.cli.common import console
from roadwatch.errors import InputError
from roadwatch.vision.dataset import LabelledImage, composition, split_by_sequence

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
    print_composition(
        split, acc, title=f"{out} ({len(set(it.sequence for it in items))} sequences)"
    )
    console.print(f"wrote {data_yaml}")


def print_composition(split: np.ndarray, acc: np.ndarray, *, title: str) -> None:
    tab = Table(title=title)
    for col in ("split", "accident", "no accident", "total", "with accident"):
        tab.add_column(col, justify="left" if col == "split" else "right")
    for row in composition(split, acc):
        tab.add_row(
            row.split,
            str(row.accident),
            str(row.no_accident),
            str(row.total),
            f"{100 * row.accident_share:.2f} %",
        )
    console.print(tab)
