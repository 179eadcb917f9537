"""The interactive 3-D view: traces and hover data, a self-contained page, plan/fly --out, and a real browser."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from test_cli_cost import run_main  # the in-process CLI runner the CLI tests share

from uavplan.planner import plan_path, write_plan
from uavplan.resultfile import read_plan_file
from uavplan.scenario import default_scenario

plotly = pytest.importorskip("plotly")

from uavplan.view import (  # noqa: E402
    DRAWN_ATTRIBUTE,
    figure,
    figure_spec,
    plan_curves,
    write_html,
    write_view_files,
)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# Terrain, obstacle bodies, R + D shells, R + D + margin shells (default has a 5 m margin), start and goal;
# then waypoints and flight path per plan.
SCENE_TRACES = 5


@pytest.fixture(scope="module")
def two_results(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """ACOSRA_R and ACO_R on the default scenario, small budgets."""
    tmp = tmp_path_factory.mktemp("view")
    out = []
    for algorithm in ("acosrar", "acor"):
        plan = plan_path(default_scenario(), algorithm, pop_size=40, iterations=10, seed=2)
        write_plan(plan, tmp / algorithm, figures=False)
        out.append(tmp / algorithm / "result.json")
    return out


def test_traces_and_hover_read_outs(two_results: list[Path]) -> None:
    plan = read_plan_file(two_results[0])
    curves = plan_curves(plan.doc, "a", "#000000")
    fig = figure(plan.scenario, curves)
    assert len(fig.data) == SCENE_TRACES + 2
    kinds = [t.type for t in fig.data]
    assert kinds[:SCENE_TRACES] == ["surface", "mesh3d", "mesh3d", "mesh3d", "scatter3d"]
    waypoints = fig.data[SCENE_TRACES]
    custom = np.asarray(waypoints.customdata)
    # Height above ground at the waypoints is the planner's own z (path in result.json).
    assert np.allclose(custom[:, 0], np.asarray(plan.doc["path"])[:, 2], atol=1e-9)
    # Clearance to the nearest cylinder and to its R + D shell differ by D.
    assert np.allclose(custom[:, 1] - custom[:, 2], plan.scenario.cost.uav_size)
    assert "above ground" in waypoints.hovertemplate and "clearance" in waypoints.hovertemplate
    # Terrain downsampled, north up (y reversed).
    assert max(np.asarray(fig.data[0].z).shape) <= 150
    assert tuple(fig.layout.scene.yaxis.range) == tuple(plan.scenario.terrain.y_range)[::-1]
    # The axes say the map's unit and that +y is south (the README's convention), not metres.
    unit = plan.scenario.terrain.unit
    assert fig.layout.scene.yaxis.title.text == f"y ({unit}, +y south)" and unit in fig.layout.scene.xaxis.title.text


def _page_figure(html: str) -> tuple[object, object, object]:
    """The data, layout and config a page hands to Plotly.newPlot, parsed."""
    dec = json.JSONDecoder()
    rest = html[html.index("Plotly.newPlot(") + len("Plotly.newPlot(") :]
    rest = rest[rest.index(",") + 1 :]
    out = []
    for _ in range(3):
        value, end = dec.raw_decode(rest.lstrip())
        out.append(value)
        rest = rest.lstrip()[end:].lstrip()[1:]
    return out[0], out[1], out[2]


def test_page_holds_exactly_what_plotly_makes_of_the_figure(two_results: list[Path], tmp_path: Path) -> None:
    """The page is written from plain dicts: plotly's validation and JSON encoder would change nothing in it."""
    from plotly.io.json import to_json_plotly

    plan = read_plan_file(two_results[0])
    spec = figure_spec(plan.scenario, plan_curves(plan.doc, "a <b>", "#000000"), "title </script>")
    html = write_html(spec, tmp_path / "p.html").read_text(encoding="utf-8")
    data, layout, config = _page_figure(html)
    validated = figure(plan.scenario, plan_curves(plan.doc, "a <b>", "#000000"), "title </script>").to_dict()
    assert data == json.loads(to_json_plotly(validated["data"]))
    assert layout == json.loads(to_json_plotly(validated["layout"]))  # the default template included
    assert config == {"displaylogo": False, "responsive": True}
    assert html.count("</script>") == 3  # the title's closing tag is escaped
    assert (Path(plotly.__file__).parent / "package_data" / "plotly.min.js").read_text(encoding="utf-8") in html


def test_view_page_is_self_contained(two_results: list[Path], tmp_path: Path) -> None:
    out = write_view_files(two_results, tmp_path / "plan.html")
    html = out.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=", html)  # plotly.js embedded, nothing fetched
    assert "Plotly.newPlot" in html and DRAWN_ATTRIBUTE in html
    data = json.loads(re.search(r"Plotly\.newPlot\(\s*\"[^\"]+\",\s*(\[.*?\]),\s*\{", html, re.S).group(1))  # type: ignore[union-attr]
    assert len(data) == SCENE_TRACES + 2 * len(two_results)
    names = [t.get("name", "") for t in data]
    assert any(n.startswith("1. acosrar") for n in names) and any(n.startswith("2. acor") for n in names)


def test_view_refuses_plans_of_different_scenarios(
    two_results: list[Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = json.loads(two_results[1].read_text(encoding="utf-8"))
    doc["scenario"]["obstacles"][0][3] += 1.0
    other = tmp_path / "other.json"
    other.write_text(json.dumps(doc), encoding="utf-8")
    code, _, err = run_main(
        monkeypatch, capsys, "view", str(two_results[0]), str(other), "--out", str(tmp_path / "v.html")
    )
    assert code == 2 and "one page shows one scenario" in err and err.count("\n") == 1
    assert not (tmp_path / "v.html").exists()


def _no_png_figures(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("plot_3d", "plot_top", "plot_convergence"):  # the PNG figures are tested elsewhere
        monkeypatch.setattr(f"uavplan.plotting.{name}", lambda *_, **__: None)
    monkeypatch.setattr("uavplan.figure_worker.spare_core", lambda: False)  # in this process, where the patch is


def test_plan_out_writes_view_html(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    _no_png_figures(monkeypatch)
    out = tmp_path / "run"
    code, stdout, err = run_main(monkeypatch, capsys, "plan", "--pop", "20", "--iters", "3", "--out", str(out))
    assert code == 0, err
    assert (out / "view.html").is_file() and "view.html" in stdout
    assert (out / "result.json").is_file() and (out / "path.csv").is_file()


def test_fly_out_writes_view_html(
    two_results: list[Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr("uavplan.local.plots.plot_flight", lambda *_, **__: None)  # fly.png is tested elsewhere
    out = tmp_path / "fly"
    code, stdout, err = run_main(
        monkeypatch,
        capsys,
        "fly",
        "--plan",
        str(two_results[0]),
        "--no-gif",
        "--time-limit",
        "5",
        "--obstacle",
        "200,170,300,15,-3,0,0",
        "--out",
        str(out),
    )
    assert code == 0, err
    assert "view.html" in stdout and (out / "view.html").is_file() and (out / "flight.json").is_file()
    html = (out / "view.html").read_text(encoding="utf-8")
    assert "flown (DWA)" in html and "global path" in html and ": moving sphere centre (radius 15)" in html


def test_a_failing_view_never_costs_the_data_files(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import uavplan.view

    def broken(*_: object) -> None:
        raise RuntimeError("plotly is broken")

    monkeypatch.setattr(uavplan.view, "write_plan_view", broken)
    _no_png_figures(monkeypatch)
    plan = plan_path(default_scenario(), "acosrar", pop_size=20, iterations=2, seed=1)
    written = write_plan(plan, tmp_path, figures=True)
    assert "view.html" in written.failed and "plotly is broken" in written.failed["view.html"]
    assert (tmp_path / "result.json").is_file() and not (tmp_path / "view.html").exists()


@pytest.mark.skipif(CHROMIUM is None, reason="no Chromium: the browser test needs Debian's chromium")
def test_view_draws_in_headless_chromium(two_results: list[Path], tmp_path: Path) -> None:
    """Load the page in headless Chromium, let it draw, and check the plot: trace count and a non-blank screenshot."""
    from PIL import Image

    page = write_view_files(two_results, tmp_path / "plan.html")
    shot = tmp_path / "shot.png"
    assert CHROMIUM is not None
    cmd = [
        CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",  # software WebGL for plotly's 3-D scene, on a trusted local page
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--window-size=1000,750",
        "--virtual-time-budget=20000",  # wait (in page time) until plotly has drawn
        f"--screenshot={shot}",
        "--dump-dom",
        page.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=50, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    drawn = re.search(rf'{DRAWN_ATTRIBUTE}="(\d+)"', proc.stdout)
    assert drawn is not None, "plotly never finished drawing (no trace count on <body>)"
    assert int(drawn.group(1)) == SCENE_TRACES + 2 * len(two_results)
    img = np.asarray(Image.open(shot).convert("RGB"), dtype=np.int64)
    assert img.shape[:2] == (750, 1000)
    scene = img[150:650, 200:800]
    background = (np.abs(scene - 255).sum(axis=2) < 30).mean()
    assert background < 0.8, f"the 3-D scene is {background:.0%} blank"
    colours = np.unique(scene.reshape(-1, 3) // 8, axis=0).shape[0]
    assert colours > 200, f"only {colours} colour levels: the terrain surface did not render"
    saturated = (scene.max(axis=2) - scene.min(axis=2) > 60).mean()
    assert saturated > 0.1, "no coloured terrain (RdYlGn) or obstacles in the scene"
