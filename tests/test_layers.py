"""The package layers of ``src/roadwatch`` (docs/architecture.md): a package imports only from
packages of lower layers (and the few same-layer peers listed), at any depth of its code, so the
packages form no cycle. A violation is reported with its file and line."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "roadwatch"

#: Bottom to top. The data flow: readers -> columnar tables -> detectors -> events -> writers,
#: store, alerts, reports; the core (layers 0-4) knows no CLI, files, network or screen.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "classes", "config", "events", "scenario", "recording", "sumo", "__init__"),
    ("road",),  # lane maps, geometry, lane context, kinematics, georeference, map checks
    ("rules",),  # per-row features and the rules' predicates
    ("pipeline",),  # the batch and live drivers over the rules
    ("traffic", "vision"),  # statistics and conflicts; cameras, the verifier, the hybrid
    ("io", "alerts"),  # readers and writers of files; alert formats
    ("evaluate", "sim", "report", "runners"),  # scoring, simulation, reports, batch and suites
    ("service", "dashboard"),  # the live service and its static dashboard
    ("cli",),
    ("__main__",),
)
#: Same-layer imports that are allowed (importer, imported).
PEERS: frozenset[tuple[str, str]] = frozenset(
    {
        ("sim", "evaluate"),  # the SSM reference conflicts
        ("runners", "sim"),  # the accuracy suite simulates its scenarios
        ("runners", "evaluate"),
        ("report", "evaluate"),
        ("report", "runners"),  # the field report reads a batch's outputs
        ("service", "dashboard"),  # the static files it serves
        ("classes", "errors"),
        ("config", "errors"),
        ("events", "errors"),
        ("scenario", "errors"),
        ("recording", "errors"),
        ("recording", "classes"),
        ("__init__", "errors"),
        ("__init__", "events"),
        ("__init__", "recording"),
    }
)
LAYER_OF = {pkg: k for k, layer in enumerate(LAYERS) for pkg in layer}


def package_of(path: Path, src: Path = SRC) -> str:
    """The top-level package (or module) of a file under ``src``."""
    return path.relative_to(src).parts[0].removesuffix(".py")


def imports(path: Path) -> list[tuple[str, int]]:
    """``(imported top-level package, line)`` of every roadwatch import in a file."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "roadwatch" and len(parts) > 1:
                out.append((parts[1], node.lineno))
    return out


def violations(src: Path = SRC) -> list[str]:
    bad = []
    for path in sorted(src.rglob("*.py")):
        a = package_of(path, src)
        for b, line in imports(path):
            if b == a:
                continue
            if b not in LAYER_OF or a not in LAYER_OF:
                bad.append(f"{path.relative_to(src.parent)}:{line}: {a} -> {b}: not in LAYERS")
            elif LAYER_OF[b] > LAYER_OF[a] or (LAYER_OF[b] == LAYER_OF[a] and (a, b) not in PEERS):
                bad.append(
                    f"{path.relative_to(src.parent)}:{line}: {a} (layer {LAYER_OF[a]}) imports "
                    f"{b} (layer {LAYER_OF[b]})"
                )
    return bad


def test_every_package_has_a_layer():
    found = {package_of(p) for p in SRC.rglob("*.py")}
    assert found <= set(LAYER_OF), sorted(found - set(LAYER_OF))


def test_no_package_imports_upwards():
    assert violations() == []


def test_peers_form_no_cycle():
    for a, b in PEERS:
        assert (b, a) not in PEERS, (a, b)


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        ({"road/a.py": "from roadwatch.rules import x\n"}, "road (layer 1) imports rules"),
        ({"rules/a.py": "def f():\n    import roadwatch.pipeline.batch\n"}, "rules (layer 2)"),
        ({"vision/a.py": "from roadwatch.traffic import x\n"}, "vision (layer 4) imports traffic"),
    ],
)
def test_an_upward_import_is_found_with_file_and_line(tmp_path, files, expected):
    root = tmp_path / "roadwatch"
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    (found,) = violations(root)
    assert expected in found and found.startswith(f"roadwatch/{next(iter(files))}:")


def test_downward_imports_pass(tmp_path):
    root = tmp_path / "roadwatch"
    (root / "cli").mkdir(parents=True)
    (root / "cli" / "a.py").write_text("from roadwatch.pipeline import x\nimport roadwatch.road\n")
    assert violations(root) == []
