"""Optional extras: which module belongs to which extra, and the one line a command gives when
one is missing (``pip install 'roadwatch[EXTRA]'``, exit 2, never a traceback)."""

from __future__ import annotations

import importlib.util

from roadwatch.errors import InputError

#: Top-level modules of the optional extras (pyproject.toml), by the extra that installs them.
EXTRA_MODULES: dict[str, tuple[str, ...]] = {
    "serve": (
        "starlette",
        "uvicorn",
        "httptools",
        "websockets",
        "httpx",
        "psycopg",
        "paho",
        "prometheus_client",
        "cloudpickle",
    ),
    "vision": ("onnxruntime", "PIL"),
    "train": ("ultralytics", "torch", "torchvision", "onnx", "onnxslim"),
    "dask": ("dask", "distributed"),
    "geo": ("pyproj",),
    "report": ("matplotlib",),
    "sim": ("sumolib", "libsumo", "traci", "sumo"),
}
#: The extra of each optional module.
MODULE_EXTRA: dict[str, str] = {m: e for e, mods in EXTRA_MODULES.items() for m in mods}


def missing_extra_message(module: str, what: str) -> str | None:
    """The one line for ``what`` (a command or option) missing ``module``; None when the module
    belongs to no extra (then it is no user's install problem but a bug)."""
    extra = MODULE_EXTRA.get(module.split(".")[0])
    if extra is None:
        return None
    return f"{what} needs the '{extra}' extra: pip install 'roadwatch[{extra}]' ({module} is not installed)"


def require_extra(extra: str, what: str, modules: tuple[str, ...] | None = None) -> None:
    """Raise :class:`InputError` (:func:`missing_extra_message`) unless the ``modules`` of
    ``extra`` (default: all of them) are importable; checked before any work starts."""
    for module in modules or EXTRA_MODULES[extra]:
        if importlib.util.find_spec(module) is None:
            raise InputError(missing_extra_message(module, what) or module)
