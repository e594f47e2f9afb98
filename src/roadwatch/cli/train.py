"""``roadwatch train``: train the YOLOv8 accident detector and export it to ONNX (extra ``train``)."""

from __future__ import annotations

from pathlib import Path

import typer

from roadwatch.cli.common import console


def train(
    data: Path = typer.Argument(..., help="data.yaml of a YOLO dataset (roadwatch dataset build)."),
    out: Path = typer.Option(Path("runs/accident"), "--out", help="Run folder."),
    model: str = typer.Option(
        "yolov8n.yaml",
        "--model",
        help="Model definition (yolov8n.yaml, 'reduced' for the small demo definition, a .yaml "
        "path) or a .pt weights file to fine-tune.",
    ),
    imgsz: int = typer.Option(1280, "--imgsz", help="Input size px (the paper: 1280 worked best)."),
    epochs: int = typer.Option(50, "--epochs"),
    batch: int = typer.Option(16, "--batch"),
    device: str = typer.Option("cpu", "--device", help="cpu or a CUDA device index."),
    seed: int = typer.Option(0, "--seed"),
) -> None:
    """Train offline (never downloads), write best.pt and its ONNX export, print their paths."""
    from roadwatch.vision.train import reduced_model_yaml
    from roadwatch.vision.train import train as run_train

    if model == "reduced":
        model = str(reduced_model_yaml(out / "yolov8n-reduced.yaml"))
    result = run_train(
        data, out, model=model, imgsz=imgsz, epochs=epochs, batch=batch, device=device, seed=seed
    )
    console.print(f"weights {result.weights}\nonnx    {result.onnx}")
