"""Map units said as they are: cells on a map in cell units (the paper's, the default), metres on a metric map.

``Terrain.unit`` is the one owner; plan, fly and export print it for lengths along the map (heights stay
metres), and the figures and the view label their axes with it.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib
import pytest
from test_cli_cost import run_main

from uavplan.plotting import finish_3d
from uavplan.scenario import default_scenario, paper_scenario

matplotlib.use("Agg")


def test_the_terrain_names_its_unit(paper_dem: Path) -> None:
    assert default_scenario().terrain.unit == "cells"
    paper = paper_scenario(3, 10, paper_dem)
    assert paper.terrain.unit == "cells" and paper.terrain.cell_size_m == 5.0  # 5 m cells, counted in cells
    assert paper.to_metric().terrain.unit == "m"


def test_plan_fly_and_export_print_the_maps_unit(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "plan"
    code, text, err = run_main(
        monkeypatch, capsys, "plan", "--scenario", "default", "--pop", "20", "--iters", "3", "--out", str(out),
        "--no-figures",
    )  # fmt: skip
    assert code == 0, err
    assert re.search(r"min clearance to obstacles \d+\.\d cells, to ground \d+\.\d m \(polyline\)", text), text
    assert re.search(r"required \d+\.\d cells sideways \(\d+\.\d m above a top\)", text), text
    assert " m, to ground" not in text
    code, text, err = run_main(
        monkeypatch, capsys, "fly", "--scenario", "default", "--plan", str(out / "result.json"), "--out",
        str(tmp_path / "fly"), "--no-figures", "--time-limit", "1",
    )  # fmt: skip
    assert code == 0, err
    assert re.search(r"^global path: \d+\.\d cells from ", text, re.M), text
    assert re.search(r"flown \d+\.\d cells \(global path \d+\.\d cells\)", text), text
    assert re.search(r"ground \d+\.\d m$", text, re.M) and re.search(r"max deviation \d+\.\d cells", text), text
    flight = json.loads((tmp_path / "fly" / "flight.json").read_text(encoding="utf-8"))
    plan = json.loads((out / "result.json").read_text(encoding="utf-8"))
    assert flight["map_units"] == plan["scenario"]["map_units"] == "cell"  # one spelling in both files
    pytest.importorskip("pyproj")
    code, text, err = run_main(
        monkeypatch, capsys, "export", str(out / "result.json"), "--format", "csv", "--origin", "52,5,0", "--out",
        str(tmp_path / "p.csv"),
    )  # fmt: skip
    assert code == 0, err
    assert re.search(r"legs: min clearance to obstacles \d+\.\d cells, min height above ground \d+\.\d m", text)


def test_plan_on_a_metric_map_prints_metres(
    paper_dem: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    code, text, err = run_main(
        monkeypatch, capsys, "plan", "--scenario", "paper:3", "--metric", "--pop", "50", "--iters", "5"
    )
    assert code == 0, err
    assert re.search(r"min clearance to obstacles (\d+\.\d m|none), to ground", text) and "cells" not in text, text


def test_figure_axes_name_the_unit(paper_dem: Path) -> None:
    import matplotlib.pyplot as plt

    for scenario, unit in ((default_scenario(), "cells"), (paper_scenario(3, 10, paper_dem).to_metric(), "m")):
        fig = plt.figure()
        ax = fig.add_subplot(projection="3d")
        finish_3d(ax, scenario, 500.0)
        labels = (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel())
        assert labels == (f"x ({unit})", f"y ({unit}, +y south)", "altitude (m)")
        plt.close(fig)
