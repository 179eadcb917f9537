"""Study files: validation with one-line errors, flag overrides, sweeps, and the expansion into identified runs."""

from __future__ import annotations

from pathlib import Path

import pytest
from study_helpers import run, tiny_study

from uavplan.errors import StudyConfigError
from uavplan.study.config import load_study, study_from_flags
from uavplan.study.tasks import expand, scenario_hash

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _error(tmp_path: Path, text: str) -> str:
    with pytest.raises(StudyConfigError) as info:
        load_study(_write(tmp_path, text))
    message = str(info.value)
    assert "\n" not in message
    return message


def test_unknown_keys_and_algorithms_are_one_line_errors(tmp_path: Path) -> None:
    ok = '[[algorithms]]\nname = "acor"\n'
    assert "runz: unknown key" in _error(tmp_path, "runz = 3\n" + ok)
    assert "algorithms[0].paramz: unknown key" in _error(tmp_path, ok + "paramz = {}\n")
    message = _error(tmp_path, '[[algorithms]]\nname = "acor"\n[[algorithms]]\nname = "nope"\n')
    assert "algorithms[1].name: unknown algorithm 'nope'; known: " in message and "acosrar" in message
    assert "give iterations or evaluations, not both" in _error(tmp_path, "iterations = 3\nevaluations = 40\n" + ok)
    assert "algorithms: Field required" in _error(tmp_path, "runs = 3\n")
    assert "runs: Input should be greater than or equal to 1" in _error(tmp_path, "runs = 0\n" + ok)
    assert "phi_axis" in _error(tmp_path, ok + 'encoding = { phi_axis = "y" }\n')
    assert "unknown encoding element 'encoding.phi'" in _error(tmp_path, 'sweep = { "encoding.phi" = ["x"] }\n' + ok)
    zipped = ok + 'sweep_mode = "zip"\nsweep = { mu = [0.1, 0.2], q = [0.1] }\n'
    assert "lists of one length" in _error(tmp_path, zipped)
    assert "not valid TOML" in _error(tmp_path, "runs = \n")
    with pytest.raises(StudyConfigError, match="does not exist"):
        load_study(tmp_path / "missing.toml")


def test_bad_parameters_fail_before_any_run_naming_the_variant() -> None:
    with pytest.raises(StudyConfigError, match=r"ACO_R .* on default, n = 10: .*no parameter nope"):
        expand(tiny_study(algorithms=[{"name": "acor", "params": {"nope": 1}}]))
    with pytest.raises(StudyConfigError, match="q: Input should be greater than 0"):
        expand(tiny_study(algorithms=[{"name": "acor", "sweep": {"q": [0.2, -1.0]}}]))
    with pytest.raises(StudyConfigError, match="sweep profile: expected one of paper, code"):
        expand(tiny_study(algorithms=[{"name": "acor", "sweep": {"profile": ["paper", "matlab"]}}]))


def test_flags_override_the_file_and_select_variants(tmp_path: Path) -> None:
    path = _write(
        tmp_path,
        'name = "s"\nscenarios = ["default", "paper"]\nruns = 4\n'
        '[[algorithms]]\nname = "acor"\n[[algorithms]]\nname = "acosrar"\nprofile = "code"\n'
        '[[algorithms]]\nname = "pso"\nlabel = "my PSO"\n',
    )
    study = load_study(path)
    assert study.scenario_list[:2] == ["default", "paper:1"] and len(study.scenario_list) == 10
    assert [a.name for a in study.algorithms] == ["acor", "acosrar", "pso"]
    changed = study.with_overrides(runs=2, waypoints=[3], scenarios=["default"], algorithms=["acosrar", "my PSO"])
    assert changed.runs == 2 and changed.waypoints == [3] and changed.scenarios == ["default"]
    assert [a.name for a in changed.algorithms] == ["acosrar", "pso"] and changed.algorithms[0].profile == "code"
    assert study.with_overrides(evaluations=50).iterations is None
    assert study.with_overrides(evaluations=50).with_overrides(iterations=3).evaluations is None
    with pytest.raises(StudyConfigError, match="'cmaes' is not in the study"):
        study.with_overrides(algorithms=["cmaes"])
    # Relative scenario files are found next to the study file.
    rel = _write(tmp_path, 'scenarios = ["sub/case.toml"]\n[[algorithms]]\nname = "acor"\n')
    assert load_study(rel).scenarios == [str(tmp_path / "sub" / "case.toml")]
    flags = study_from_flags(["acor", "PSO"], runs=3, scenarios=["default"])
    assert [a.name for a in flags.algorithms] == ["acor", "pso"] and flags.runs == 3


def test_sweeps_expand_into_labelled_variants() -> None:
    study = tiny_study(
        runs=2,
        algorithms=[
            {"name": "acosrar", "sweep": {"mu": [0.02, 0.5], "q0_lambda": [0.05, 0.15, 0.5]}},
            {"name": "acosrar", "sweep_mode": "zip", "sweep": {"mu": [0.1, 0.3], "q0_lambda": [0.25, 0.35]}},
            {"name": "acor", "sweep": {"encoding.phi_axis": ["x", "reference"], "repair_style": ["reference"]}},
            {"name": "acosrar", "profile": "code"},
        ],
    )
    tasks = expand(study)
    labels = list(dict.fromkeys(t.label for t in tasks))
    assert len(labels) == 6 + 2 + 2 + 1 and len(tasks) == 2 * len(labels)
    assert "ACOSRA_R [mu=0.02, q0_lambda=0.05]" in labels and "ACOSRA_R [mu=0.3, q0_lambda=0.35]" in labels
    assert "ACOSRA_R (code profile)" in labels
    swept = next(t for t in tasks if t.sweep == {"mu": 0.5, "q0_lambda": 0.15})
    assert swept.params["mu"] == 0.5 and swept.params["q0_lambda"] == 0.15 and swept.params["q"] == 0.2
    ref = next(t for t in tasks if t.sweep.get("encoding.phi_axis") == "reference")
    assert ref.encoding["phi_axis"] == "reference" and ref.encoding_overrides == {"phi_axis": "reference"}
    assert ref.repair_style == "reference"
    code = next(t for t in tasks if t.label == "ACOSRA_R (code profile)")
    assert code.params["q0_mode"] == "const" and code.repair_style == "reference"
    assert code.encoding["phi_axis"] == "reference"
    # Every distinct configuration has its own run_id; a run's id does not depend on its label or study.
    assert len({t.run_id for t in tasks}) == len(tasks)
    relabelled = expand(tiny_study(name="other", runs=2, algorithms=[{"name": "acosrar", "label": "mine"}]))
    plain = expand(tiny_study(runs=2, algorithms=[{"name": "acosrar"}]))
    assert [t.run_id for t in relabelled] == [t.run_id for t in plain]


def test_run_identity_covers_every_setting() -> None:
    base = {t.run_id for t in expand(tiny_study())}
    for changes in (
        {"base_seed": 6},
        {"pop_size": 9},
        {"iterations": 3},
        {"waypoints": [9]},
        {"profile": "code"},
        {"encoding": {"phi_axis": "reference"}},
        {"repair_style": "reference"},
        {"algorithms": [{"name": "acor", "params": {"xi": 0.5}}, {"name": "pso"}]},
        {"safety": {"obstacle_margin": 8}},
        {"safety": {"ground_clearance": "waypoints"}},
    ):
        changed = {t.run_id for t in expand(tiny_study(**changes))}
        assert len(changed & base) < len(base), changes
    # Iterations and the equivalent evaluation budget are the same runs.
    assert {t.run_id for t in expand(tiny_study(iterations=None, evaluations=60))} == base


def test_scenario_hash_is_content_not_name(paper_dem: Path) -> None:
    from dataclasses import replace

    from uavplan.scenario import resolve_scenario

    a = resolve_scenario("paper:1", 10, paper_dem)
    assert scenario_hash(a) == scenario_hash(replace(a, name="renamed"))
    assert scenario_hash(a) != scenario_hash(resolve_scenario("paper:1", 11, paper_dem))
    assert scenario_hash(a) != scenario_hash(resolve_scenario("paper:2", 10, paper_dem))


def test_every_algorithm_of_a_cell_starts_from_the_same_population() -> None:
    """With a budget of one population, the result is the best initial member: equal across algorithms.

    (Base seed 2: both runs' first population holds a feasible path on the default scenario's margins.)
    """
    from uavplan.optimisers import available

    names = available(evaluation_budget=True)  # the population-based ones
    study = tiny_study(runs=2, base_seed=2, iterations=None, evaluations=20, algorithms=[{"name": n} for n in names])
    by_run: dict[int, set[float]] = {0: set(), 1: set()}
    for task in expand(study):
        by_run[task.run_index].add(run(task).cost)
    assert len(by_run[0]) == 1 and len(by_run[1]) == 1 and by_run[0] != by_run[1]


def test_shipped_paper_studies(paper_dem: Path) -> None:
    counts = {
        "paper_grid": 8 * 9 * 3 * 30,
        "paper_ablation": 5 * 9 * 30,
        "paper_tuning": 10 * 30,
        "paper_time": 8 * 9 * 3 * 30,
        "paper_grid_extra": 5 * 9 * 3 * 30,
    }
    for name, count in counts.items():
        study = load_study(EXAMPLES / f"{name}.toml")
        assert study.name == name.removesuffix("_extra")
        tasks = expand(study.with_overrides(waypoints=[10]), str(paper_dem))
        assert len(tasks) * (3 if len(study.waypoints) == 3 else 1) == count
        assert all(t.pop_size == 500 for t in tasks)
    tuning = expand(load_study(EXAMPLES / "paper_tuning.toml"), str(paper_dem))
    pairs = list(dict.fromkeys((t.params["mu"], t.params["q0_lambda"]) for t in tuning))
    assert pairs[:5] == [(0.02, 0.05), (0.05, 0.15), (0.10, 0.25), (0.30, 0.35), (0.50, 0.50)]
    assert pairs[5:] == [(0.02, 0.50), (0.05, 0.35), (0.10, 0.15), (0.30, 0.15), (0.50, 0.05)]
    assert {
        t.budget
        for t in expand(
            load_study(EXAMPLES / "paper_time.toml").with_overrides(waypoints=[10], scenarios=["paper:1"]),
            str(paper_dem),
        )
    } == {10_000}
    grid = load_study(EXAMPLES / "paper_grid.toml")
    assert grid.iterations == 200 and grid.runs == 30 and grid.waypoints == [10, 20, 30]
    # The ablation shares its ACO_R and ACOSRA_R runs with Table 6 (same seeds, same settings).
    ablation = {
        t.run_id
        for t in expand(
            load_study(EXAMPLES / "paper_ablation.toml").with_overrides(runs=2, scenarios=["paper:1"]), str(paper_dem)
        )
    }
    table6 = {
        t.run_id for t in expand(grid.with_overrides(runs=2, scenarios=["paper:1"], waypoints=[10]), str(paper_dem))
    }
    assert len(ablation & table6) == 2 * 2


def test_safety_overrides_reach_the_runs() -> None:
    """[safety] in a study (or --margin / --ground-clearance) is what the worker scores against."""
    study = tiny_study(safety={"obstacle_margin": 8.0, "ground_clearance": 110.0})
    task = expand(study)[0]
    sc = task.resolve()
    assert (sc.safety.obstacle_margin, sc.safety.ground_clearance) == (8.0, 110.0)
    record = run(task)
    assert record.scenario_hash == scenario_hash(sc)
    flags = tiny_study().with_overrides(margin=8.0, ground_clearance="110")
    assert [t.run_id for t in expand(flags)] == [t.run_id for t in expand(study)]
    paperlike = expand(tiny_study().with_overrides(ground_clearance="waypoints"))[0].resolve()
    assert paperlike.safety.ground_clearance is None
    with pytest.raises(StudyConfigError, match="ground-clearance"):
        tiny_study().with_overrides(ground_clearance="high")
    with pytest.raises(StudyConfigError, match="obstacle_margin"):
        tiny_study().with_overrides(margin=-1.0)
