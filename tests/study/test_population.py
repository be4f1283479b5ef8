"""Population configs: the shipped calibration, user configs, and bad files."""

from __future__ import annotations

import numpy as np
import pytest

from preempt_base import InvalidInputError, ScenarioFileError
from study import DriverParams, default_population_config, draw_population, load_population_config


def test_default_config_documents_every_parameter():
    config = default_population_config()
    assert "not recorded people" in config.description or "simulated" in config.description
    assert len(config.parameters) >= 15
    for name, dist in config.parameters.items():
        assert name in DriverParams.field_names()
        assert dist.source, f"{name} has no source"


def test_default_onsets_are_those_of_table_1():
    params = default_population_config().expected_params()
    # The plan is made so that the departure the analysis measures is D_thresh itself, so the
    # means are Table 1's rows (one-way between the size and the closeness rows, as the paper's
    # rows do not average to one value) ...
    assert params.d_thresh_uni_m == pytest.approx(37.4)
    assert params.d_thresh_bi_m == pytest.approx(14.1)
    # ... and the driver's own defaults are the population's means.
    assert params == DriverParams()


def test_draws_are_reproducible_and_follow_the_distribution():
    config = default_population_config()
    a = draw_population(config, 200, seed=1)
    b = draw_population(config, 200, seed=1)
    assert a == b
    assert draw_population(config, 3, seed=1) == a[:3]  # driver i depends only on (seed, i)
    onsets = np.array([d.d_thresh_uni_m for d in a])
    dist = config.parameters["d_thresh_uni_m"]
    # Sample mean within 4 standard errors of the configured mean.
    assert abs(onsets.mean() - dist.mean) < 4 * dist.sd / np.sqrt(len(onsets))
    assert onsets.min() >= dist.min and onsets.max() <= dist.max


def test_user_config(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(
        '[population]\nname = "mine"\n[parameters.d_thresh_uni_m]\ndistribution = "constant"\n'
        'value = 25.0\n[parameters.cruise_speed_mps]\ndistribution = "uniform"\nlow = 8.0\n'
        "high = 9.0\n"
    )
    config = load_population_config(path)
    drivers = draw_population(config, 10, seed=0)
    assert all(d.d_thresh_uni_m == 25.0 for d in drivers)
    assert all(8.0 <= d.cruise_speed_mps <= 9.0 for d in drivers)
    assert all(d.d_thresh_bi_m == DriverParams().d_thresh_bi_m for d in drivers)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('[parameters.d_thresh_uni]\ndistribution = "constant"\nvalue = 3.0\n', "unknown driver parameter"),
        ('[parameters.d_thresh_uni_m]\ndistribution = "gamma"\nvalue = 3.0\n', "distribution must be one of"),
        ('[parameters.d_thresh_uni_m]\ndistribution = "normal"\nmean = 30.0\n', "needs a finite 'sd'"),
        ('[parameters.d_thresh_uni_m]\ndistribution = "normal"\nmean = 30.0\nsd = -1.0\n', "sd must be"),
        ('[parameters.d_thresh_uni_m]\ndistribution = "constant"\nvalue = "far"\n', "must be a number"),
        ("[parameters.d_thresh_uni_m]\nvalue = 3.0\n", "distribution' is missing"),
        ('[parameters.reaction_time_s]\ndistribution = "constant"\nvalue = -1.0\n', "reaction_time_s"),
        ('[parameters.d_thresh_uni_m]\ndistribution = "constant"\nvalue = 3.0\ncolour = 1\n', "unknown keys"),
        ("[parameters\n", "not valid TOML"),
    ],
)
def test_bad_configs_raise_naming_file_and_field(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioFileError, match=match) as info:
        load_population_config(path)
    assert "bad.toml" in str(info.value)


def test_missing_config_and_bad_counts_raise(tmp_path):
    with pytest.raises(ScenarioFileError, match="cannot read"):
        load_population_config(tmp_path / "none.toml")
    with pytest.raises(InvalidInputError, match="n_drivers"):
        draw_population(default_population_config(), 0, seed=0)
