"""Without its extra, every command and option says in one line which extra to install and
exits 2; ``--help`` of every command works with no extra at all. Each case runs in a fresh
interpreter whose import system refuses every module of the optional extras (as a core-only
install would; ``.ci/run`` also checks a real core-only virtual environment)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from roadwatch.cli.extras import EXTRA_MODULES
from roadwatch.cli.main import COMMANDS
from roadwatch.service.replay import DEMO_DIR

#: Runs the CLI with the given extras' modules unimportable.
RUNNER = """
import sys
from importlib.abc import MetaPathFinder
blocked = set(sys.argv[1].split(","))
class Block(MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in blocked:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None
sys.meta_path.insert(0, Block())
from roadwatch.cli.main import main
sys.argv = ["roadwatch", *sys.argv[2:]]
main()
"""
#: A lane in WGS84 that names its CRS: converting it needs pyproj (extra 'geo').
WGS84_LANES = (
    '{"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": '
    '"urn:ogc:def:crs:OGC:1.3:CRS84"}}, "features": [{"type": "Feature", "properties": '
    '{"lane_id": "1", "width": 3.75}, "geometry": {"type": "LineString", "coordinates": '
    "[[11.6, 48.2], [11.601, 48.2]]}}]}"
)
ALL = sorted({m for mods in EXTRA_MODULES.values() for m in mods})


def run(blocked: list[str], *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    # SUMO_HOME (which earlier tests or the user may have set) would point at SUMO without the
    # extra: a core-only install has neither
    env = {k: v for k, v in os.environ.items() if k != "SUMO_HOME"}
    return subprocess.run(
        [sys.executable, "-c", RUNNER, ",".join(blocked), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
        env=env,
    )


@pytest.mark.parametrize("command", [*COMMANDS, "dataset build", "dataset eval"])
def test_help_of_every_command_needs_no_extra(command):
    r = run(ALL, *command.split(), "--help")
    assert r.returncode == 0, r.stderr
    assert "Traceback" not in r.stderr and "Usage" in r.stdout


@pytest.mark.parametrize(
    ("extra", "args"),
    [
        ("serve", ["serve", "--port", "0"]),
        ("serve", ["serve", "--port", "0", "--store", "postgresql://127.0.0.1/test"]),
        ("vision", ["dataset", "eval", "{tmp}"]),
        ("vision", ["detect", DEMO_DIR, "--images", "{tmp}", "--out", "{tmp}/out"]),
        ("report", ["report", DEMO_DIR / "truth.jsonl", "--out", "{tmp}/r.html"]),
        ("sim", ["simulate", "{tmp}/sim", "--kind", "rear_end"]),
        ("train", ["train", "{tmp}/data.yaml", "--out", "{tmp}/runs"]),
        ("dask", ["batch", DEMO_DIR, "--out", "{tmp}/b", "--scheduler", "tcp://127.0.0.1:1"]),
        ("geo", ["map", "{tmp}/wgs84.geojson", "--out", "{tmp}/lanes.geojson"]),
    ],
)
def test_a_call_without_its_extra_names_it(tmp_path, extra, args):
    (tmp_path / "data.yaml").write_text("path: .\ntrain: images\nval: images\nnames: [accident]\n")
    (tmp_path / "wgs84.geojson").write_text(WGS84_LANES)
    argv = [str(a).replace("{tmp}", str(tmp_path)) for a in args]
    r = run(list(EXTRA_MODULES[extra]), *argv, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert f"pip install 'roadwatch[{extra}]'" in lines[0]
