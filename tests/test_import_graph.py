"""The import graph of ``src/roadwatch``: no cycle, counting imports inside functions too.

A cycle dodged by moving one import into a function is still a cycle: the graph holds every
``import`` statement of a module, wherever it stands. Command modules are loaded by
``cli/main.py`` from its registry only, never imported by another module.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


def module_names(src: Path) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` below ``src`` (packages by their __init__)."""
    out = {}
    for path in src.rglob("*.py"):
        parts = list(path.relative_to(src).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def import_graph(src: Path, top: str) -> dict[str, set[str]]:
    """Module -> the modules of package ``top`` it imports, at any depth of its code."""
    modules = module_names(src)

    def owner(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets: set[str | None] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets.update(owner(a.name) for a in node.names if a.name.split(".")[0] == top)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    head = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join([*head, base] if base else head)
                if base.split(".")[0] != top:
                    continue
                for alias in node.names:
                    sub = f"{base}.{alias.name}"
                    targets.add(sub if sub in modules else owner(base))
        targets.discard(None)
        targets.discard(name)
        graph[name] = {t for t in targets if t is not None}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (each a cycle), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        # iterative Tarjan: (node, iterator over its successors)
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        while work:
            node, successors = work[-1]
            step = next(successors, None)
            if step is not None:
                if step not in index:
                    index[step] = low[step] = len(index)
                    stack.append(step)
                    work.append((step, iter(sorted(graph.get(step, ())))))
                elif step in stack:
                    low[node] = min(low[node], index[step])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return sorted(found)


def _package(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        (  # a cycle dodged inside a function is found
            {
                "pkg/__init__.py": "",
                "pkg/a.py": "from pkg.b import f\n",
                "pkg/b.py": "def f():\n    from pkg.a import g\n",
            },
            [["pkg.a", "pkg.b"]],
        ),
        (  # relative imports, a three-module ring and an acyclic module beside it
            {
                "pkg/__init__.py": "",
                "pkg/sub/__init__.py": "",
                "pkg/sub/x.py": "from . import y\n",
                "pkg/sub/y.py": "from ..z import q\n",
                "pkg/z.py": "import pkg.sub.x\n",
                "pkg/free.py": "from pkg.z import q\n",
            },
            [["pkg.sub.x", "pkg.sub.y", "pkg.z"]],
        ),
        (  # imports of other packages and a chain without a ring
            {
                "pkg/__init__.py": "import numpy\n",
                "pkg/a.py": "from pkg import b\nimport os\n",
                "pkg/b.py": "from pkg.c import h\n",
                "pkg/c.py": "",
            },
            [],
        ),
    ],
)
def test_cycles_found_in_a_small_package(
    tmp_path: Path, files: dict[str, str], expected: list[list[str]]
) -> None:
    assert cycles(import_graph(_package(tmp_path, files), "pkg")) == expected


def test_roadwatch_has_no_import_cycle() -> None:
    graph = import_graph(SRC, "roadwatch")
    assert "roadwatch.io.bags" in graph and "roadwatch.io.sniff" in graph["roadwatch.io.bags"]
    assert cycles(graph) == []


def test_no_module_imports_a_command_module() -> None:
    from roadwatch.cli.main import COMMANDS

    commands = {spec.module for spec in COMMANDS.values()}
    importers = {
        name: sorted(targets & commands)
        for name, targets in import_graph(SRC, "roadwatch").items()
        if targets & commands
    }
    assert importers == {}
