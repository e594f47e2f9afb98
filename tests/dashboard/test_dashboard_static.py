"""The dashboard's files: nothing from the network, every asset present, the modules' pure
functions checked in the real browser (served by a plain loopback HTTP server)."""

from __future__ import annotations

import re

import pytest

from roadwatch.dashboard import static_dir


def test_page_loads_only_its_own_files():
    root = static_dir()
    html = (root / "index.html").read_text()
    refs = re.findall(r"""(?:src|href)=["']([^"']+)["']""", html)
    assert refs and not [r for r in refs if re.match(r"(https?:)?//", r)]
    for r in refs:
        if not r.startswith(("data:", "#")):
            assert (root / r).is_file(), r
    for js in root.glob("*.js"):
        text = js.read_text()
        assert not re.search(r"""(from|import\()\s*["'](https?:)?//""", text), js.name
        for mod in re.findall(r"""from\s+["']\./([^"']+)["']""", text):
            assert (root / mod).is_file(), f"{js.name} imports {mod}"
        assert "?token=" not in text and "access_token" not in text  # never a token in a URL


def test_login_screen_and_module_functions(page, static_server):
    page.goto(static_server + "/")
    page.wait_for_selector("#login-form")
    assert page.is_visible("#token") and not page.is_visible("#app")
    got = page.evaluate(
        """async () => {
          const api = await import('./api.js');
          const col = await import('./colours.js');
          const inc = await import('./incidents.js');
          return {
            block: api.parseBlock('id: e1:2\\nevent: frame\\ndata: {"a":\\ndata: 1}'),
            comment: api.parseBlock(': keep-alive'),
            red: col.speedColour(0, 100), green: col.speedColour(100, 100),
            mid: col.speedColour(50, 100), none: col.speedColour(null),
            ages: [inc.age(12), inc.age(600), inc.age(7200)],
          };
        }"""
    )
    assert got["block"] == {"id": "e1:2", "event": "frame", "data": '{"a":\n1}'}
    assert got["comment"] is None
    # the report's colour scale (matplotlib RdYlGn) at 0, 0.5 and 1
    assert got["red"] == "rgb(165,0,38)" and got["green"] == "rgb(0,104,55)"
    assert got["mid"] == "rgb(255,255,191)" and got["none"] == "#ffffff"
    assert got["ages"] == ["12 s", "10 min", "2.0 h"]
    page.click("#login-button")  # empty token: refused in the page, nothing sent
    assert page.text_content("#login-error") == "enter the operator token"
    assert page.console_log.errors == []


def test_speed_colours_match_the_report_scale(page, static_server):
    mpl = pytest.importorskip("matplotlib")
    page.goto(static_server + "/")
    page.wait_for_selector("#login-form")
    for f in (0.0, 0.25, 0.5, 0.8, 1.0):
        css = page.evaluate(f"import('./colours.js').then(m => m.speedColour({f * 130}, 130))")
        want = [round(c * 255) for c in mpl.colormaps["RdYlGn"](f)[:3]]
        got = [int(v) for v in re.findall(r"\d+", css)]
        assert max(abs(a - b) for a, b in zip(got, want, strict=True)) <= 3, (f, got, want)


def test_report_in_the_browser(page, screenshots, cli, tmp_path):
    """A detect-run report of the bundled example's accident opens with every figure decoded
    and no request leaving the file (screenshot for CI)."""
    pytest.importorskip("matplotlib")
    from pathlib import Path

    from roadwatch.config import load_config
    from roadwatch.io.events import write_events
    from roadwatch.io.inputs import read_recording
    from roadwatch.io.lanes import read_lanes
    from roadwatch.pipeline.detect import detect

    example = Path(__file__).resolve().parents[2] / "src" / "roadwatch" / "examples" / "demo"
    rec = read_recording(example / "tracks.parquet")
    events = detect(rec, read_lanes(example / "lanes.geojson"), load_config("default"))
    events = [e for e in events if e.type == "accident"]  # one card keeps the test short
    ev = write_events(tmp_path / "events.jsonl", events)
    out = tmp_path / "report.html"
    assert cli("report", ev, "--recording", example / "tracks.parquet", "--out", out).exit_code == 0
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(out.as_uri())
    sizes = page.eval_on_selector_all("img", "els => els.map(e => [e.complete, e.naturalWidth])")
    assert len(sizes) == 1 + 2 * sum(e.counts for e in events) + 4  # + traffic and safety
    assert all(done and w > 0 for done, w in sizes)
    assert [u for u in requests if not u.startswith(("file:", "data:"))] == []
    page.screenshot(path=str(screenshots / "report.png"), full_page=False)
    assert page.console_log.errors == []
