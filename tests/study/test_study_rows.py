"""Rows of parked cars in the study world: the protocol option, the dataset, the analysis, training."""

from __future__ import annotations

import numpy as np
import pytest

from constraints import TrainingSettings, train_models
from preempt_base import InvalidInputError
from preempt_cli import main
from scenarios.families import is_parked_row
from study import (
    StudyProtocol,
    analyze_demonstrations,
    default_population_config,
    draw_population,
    simulate_runs,
)

ROWS = StudyProtocol(parked_row_variations=(1, 4))


@pytest.fixture(scope="module")
def with_and_without_rows():
    drivers = draw_population(default_population_config(), 1, seed=5)
    return simulate_runs(drivers, 5), simulate_runs(drivers, 5, ROWS)


def _study_runs(result):
    return [r for r in result.runs if not is_parked_row(r.scenario)]


def test_rows_are_driven_by_every_driver_after_the_eight_scenes(with_and_without_rows):
    plain, rows = with_and_without_rows
    extra = [r for r in rows.runs if is_parked_row(r.scenario)]
    assert sorted((r.driver_id, r.scenario) for r in extra) == [
        (0, f"parked-row-{v}") for v in (1, 4)]
    for run in extra:  # a run's hazard is the row's first car
        spec = ROWS.row_scenarios()[run.scenario]
        assert run.hazard == spec.hazards[0]
        assert spec.pedestrians[0].emergence_probability == ROWS.emergence_probability
    # Their own random stream: the 8 scenes' runs are the same with or without rows.
    for a, b in zip(_study_runs(plain), _study_runs(rows), strict=True):
        assert (a.driver_id, a.scenario, a.collision) == (b.driver_id, b.scenario, b.collision)
        np.testing.assert_array_equal(a.d_m, b.d_m)


def test_rows_are_kept_out_of_table1_and_the_tests(with_and_without_rows):
    plain, rows = with_and_without_rows
    a, b = analyze_demonstrations(plain.runs), analyze_demonstrations(rows.runs)
    np.testing.assert_equal([g.__dict__ for g in a.groups], [g.__dict__ for g in b.groups])
    np.testing.assert_equal([(t.ttest_p, t.wilcoxon_p) for t in a.tests],
                            [(t.ttest_p, t.wilcoxon_p) for t in b.tests])
    assert a.n_runs == b.n_runs == 8
    driven = {r.scenario for r in rows.runs if r.good and is_parked_row(r.scenario)}
    assert driven and driven <= set(b.profiles)  # profiles only
    with pytest.raises(InvalidInputError, match="no runs of the study scenes"):
        analyze_demonstrations([r for r in rows.runs if is_parked_row(r.scenario)])


def test_training_makes_no_model_of_a_row(with_and_without_rows):
    _, rows = with_and_without_rows
    models = train_models(rows.runs, TrainingSettings(min_demonstrations=1))
    names = {m.name for m in models.models}
    assert not any(is_parked_row(n) for n in names)
    assert any(is_parked_row(n) for n in models.metadata["skipped_scenarios"])


@pytest.mark.parametrize(
    ("variations", "match"),
    [((1, 1), "repeats"), ((-1,), "non-negative"), ([1, 2], "tuple"), ((True,), "non-negative")],
)
def test_bad_row_variations_are_refused(variations, match):
    with pytest.raises(InvalidInputError, match=match):
        StudyProtocol(parked_row_variations=variations)


@pytest.mark.parametrize("name", ["parked-row-0", "parked-row-12"])
def test_row_names_are_recognised(name):
    assert is_parked_row(name)


@pytest.mark.parametrize("name", ["van-near-uni", "parked-row", "parked-row-x", "my-parked-row-3x"])
def test_other_names_are_not_rows(name):
    assert not is_parked_row(name)


def test_cli_refuses_bad_row_lists(tmp_path, capsys):
    assert main(["study", "--out", str(tmp_path / "x"), "--parked-rows", "1,-2"]) == 2
    assert "--parked-rows" in capsys.readouterr().err
