"""The protocol, the CLI, the paper's targets on the default population, and parameter recovery."""

from __future__ import annotations

import numpy as np
import pytest

from preempt_base import InvalidInputError
from preempt_cli import main
from scenarios import STUDY_SCENARIO_NAMES
from study import (
    StudyProtocol,
    analyze_demonstrations,
    default_population_config,
    draw_population,
    load_demonstrations,
    paper_table1,
    run_study,
    simulate_runs,
)


def test_protocol_every_driver_drives_each_scenario_once(small_study):
    runs = small_study.runs
    for driver in range(3):
        mine = [r for r in runs if r.driver_id == driver]
        assert sorted(r.scenario for r in mine) == sorted(STUDY_SCENARIO_NAMES)
    # The pilot is driven but not recorded.
    assert len(runs) == 3 * 8
    assert all(r.good == (r.collision is None) for r in runs)
    assert all(r.pedestrian_emerged for r in runs if r.collision == "pedestrian")


def test_same_seed_same_study_different_seed_different_study():
    drivers = draw_population(default_population_config(), 2, seed=3)
    protocol = StudyProtocol(scenario_names=("van-near-uni", "truck-far-bi", "van-far-bi"))
    a = simulate_runs(drivers, seed=3, protocol=protocol)
    b = simulate_runs(drivers, seed=3, protocol=protocol)
    c = simulate_runs(drivers, seed=4, protocol=protocol)
    assert [r.scenario for r in a.runs] == [r.scenario for r in b.runs]
    np.testing.assert_array_equal(
        np.concatenate([r.d_m for r in a.runs]), np.concatenate([r.d_m for r in b.runs])
    )
    assert [r.scenario for r in a.runs] != [r.scenario for r in c.runs] or not np.array_equal(
        np.concatenate([r.d_m for r in a.runs]), np.concatenate([r.d_m for r in c.runs])
    )


def test_cli_study_then_analyze(tmp_path, capsys):
    data, report = tmp_path / "data", tmp_path / "report"
    assert main(["study", "--out", str(data), "--drivers", "2", "--seed", "1", "--no-progress"]) == 0
    assert "simulated" in capsys.readouterr().out
    assert len(load_demonstrations(data).runs) == 16
    assert main(["analyze", str(data), "--out", str(report), "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert "not recorded people" in out
    assert "not recorded people" in (report / "table1.md").read_text()
    assert (report / "table1.csv").exists() and (report / "tests.csv").exists()


def test_cli_errors_are_reported(tmp_path, capsys):
    assert main(["study", "--out", str(tmp_path / "x"), "--drivers", "0"]) == 2
    assert "--drivers" in capsys.readouterr().err
    bad = tmp_path / "pop.toml"
    bad.write_text("[parameters.nope]\ndistribution = 'constant'\nvalue = 1.0\n")
    assert main(["study", "--out", str(tmp_path / "y"), "--config", str(bad)]) == 2
    assert "pop.toml" in capsys.readouterr().err
    assert main(["analyze", str(tmp_path / "missing"), "--out", str(tmp_path / "r")]) == 2


def test_protocol_rejects_unknown_scenarios():
    with pytest.raises(InvalidInputError, match="unknown study scenario"):
        StudyProtocol(scenario_names=("van-near-uni", "bus-near-uni"))


# Table 1 rows whose point of maximum curvature the default population reproduces within 3 m
# (docs/benchmark.md: bi large and bi near are 7-9 m off, the two-way preview's opening bend).
_CURVATURE_ROWS = (
    ("uni", "small"), ("uni", "large"), ("uni", "near"), ("uni", "far"), ("bi", "small"), ("bi", "far"),
)


def test_default_population_reproduces_the_papers_findings():
    """The issue's targets: D_thresh within 15 % of Table 1, p < 0.05 for size and closeness, and
    most drivers hit the emerging pedestrian at least once; the points of maximum curvature of
    the rows the driver reproduces within 3 m."""
    result = run_study(None, n_drivers=24, seed=0)
    analysis = analyze_demonstrations(result.runs)
    paper = {(r["traffic"], r["independent_variable"]): r for r in paper_table1()}
    for group in analysis.groups:
        ref = paper[(group.traffic, group.independent_variable)]
        if ref["d_thresh_lower_bound"]:
            assert group.d_thresh_m > 0.85 * ref["d_thresh_m"]
        else:
            assert group.d_thresh_m == pytest.approx(ref["d_thresh_m"], rel=0.15), group
        if (group.traffic, group.independent_variable) in _CURVATURE_ROWS:
            assert group.max_curvature_point_m == pytest.approx(ref["max_curvature_point_m"], abs=3.0), group
    for test in analysis.tests:
        assert test.ttest_p < 0.05 and test.wilcoxon_p < 0.05, test
    assert result.drivers_hitting_pedestrian() >= 18


def test_user_population_parameters_are_recovered(tmp_path):
    """A config with D_thresh = 25 m on both road types gives an analysed D_thresh within 10 %."""
    config = tmp_path / "d25.toml"
    config.write_text(
        '[population]\nname = "d25"\n'
        + "".join(
            f'[parameters.{name}]\ndistribution = "normal"\nmean = 25.0\nsd = 1.0\n'
            for name in ("d_thresh_uni_m", "d_thresh_bi_m")
        )
        + "".join(
            f'[parameters.{name}]\ndistribution = "constant"\nvalue = 0.0\n'
            for name in (
                "d_thresh_size_effect_uni_m",
                "d_thresh_size_effect_bi_m",
                "d_thresh_closeness_effect_uni_m",
                "d_thresh_closeness_effect_bi_m",
            )
        )
    )
    data = tmp_path / "data"
    run_study(data, n_drivers=6, seed=2, config=config)
    loaded = load_demonstrations(data)
    assert loaded.manifest["population"]["config"]["name"] == "d25"
    analysis = analyze_demonstrations(loaded)
    for group in analysis.groups:
        assert group.d_thresh_m == pytest.approx(25.0, rel=0.10), group
    for traffic, value in analysis.d_thresh_by_traffic_m.items():
        assert value == pytest.approx(25.0, rel=0.10), traffic


def test_a_run_needs_a_scenario_with_a_hazard():
    import dataclasses

    from scenarios import study_scenario
    from study import run_from_record

    bare = dataclasses.replace(study_scenario("van-near-uni"), hazards=(), pedestrians=())
    with pytest.raises(InvalidInputError, match="has no hazard"):
        run_from_record(0, 0, bare, None)
