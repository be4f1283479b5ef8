"""Merging recorded participants with simulated drivers into one folder analyze and train read."""

from __future__ import annotations

import json

import pytest

import preempt_cli
import tests.study.recorder.conftest  # noqa: F401  (headless SDL; skips without pygame)
from preempt_base import InvalidInputError
from study import StudyProtocol, load_demonstrations, run_study
from study.recorder import (
    ParticipantForm,
    SessionSettings,
    SimulatedDriverSource,
    SimulatorWindow,
    ViewSettings,
    WindowSettings,
    merge_demonstrations,
    run_session,
)
from vehicle import VehicleParams


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """Two participants (simulated drivers at the wheel) through two scenarios, written once."""
    out = tmp_path_factory.mktemp("recorded") / "recorded"
    settings = SessionSettings(
        StudyProtocol(scenario_names=("van-near-uni", "truck-far-bi")), seed=1, pilot=False
    )
    window = SimulatorWindow(WindowSettings(ViewSettings(320, 180), realtime=False, interactive=False))
    try:
        for k, name in enumerate(("P01", "P02")):
            run_session(window, SimulatedDriverSource(seed=k), out, ParticipantForm(name, 5 + k, 4), settings)
    finally:
        window.close()
    return out


def test_recorded_and_simulated_participants_merge(tmp_path, recorded, small_study):
    merged = merge_demonstrations([recorded, small_study.path], tmp_path / "merged")
    data = load_demonstrations(merged)
    rec, sim = load_demonstrations(recorded), load_demonstrations(small_study.path)
    assert len(data.runs) == len(rec.runs) + len(sim.runs)
    assert [r.run_id for r in data.runs] == list(range(len(data.runs)))
    assert data.driver_ids() == list(range(len(rec.driver_ids()) + len(sim.driver_ids())))
    assert data.manifest["source"] == "mixed"
    drivers = data.manifest["population"]["drivers"]
    assert [d["source"] for d in drivers] == ["recorded"] * 2 + ["simulated"] * len(sim.driver_ids())
    assert [d.get("participant") for d in drivers[:2]] == ["P01", "P02"]
    assert drivers[2]["original_driver_id"] == 0 and "cruise_speed_mps" in drivers[2]
    # The samples survive the renumbering unchanged.
    first_sim = data.runs[len(rec.runs)]
    assert first_sim.t_s.tolist() == sim.runs[0].t_s.tolist() and first_sim.scenario == sim.runs[0].scenario

    report, models = tmp_path / "report", tmp_path / "models.json"
    assert preempt_cli.main(["analyze", str(merged), "--out", str(report), "--no-plots"]) == 0
    assert preempt_cli.main(["train", str(merged), "--out", str(models)]) == 0
    trained = {m["name"]: m for m in json.loads(models.read_text())["models"]}
    for name in ("van-near-uni", "truck-far-bi"):
        good = [r for r in data.good_runs() if r.scenario == name]
        recorded_drivers = {str(r.driver_id) for r in good} & {"0", "1"}
        assert recorded_drivers  # a recorded participant is among the demonstrations
        assert trained[name]["n_demonstrations"] == len(good)
        assert recorded_drivers <= {str(d) for d in trained[name]["driver_ids"]}


def test_merge_errors(tmp_path, recorded, small_study):
    with pytest.raises(InvalidInputError, match="at least two datasets"):
        merge_demonstrations([recorded], tmp_path / "m")
    with pytest.raises(InvalidInputError, match="must not be one of its sources"):
        merge_demonstrations([recorded, small_study.path], recorded)
    with pytest.raises(InvalidInputError, match="lies inside the merged dataset"):
        merge_demonstrations([recorded, small_study.path], small_study.path.parent)
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    with pytest.raises(InvalidInputError, match="exists"):
        merge_demonstrations([recorded, small_study.path], tmp_path / "taken")
    with pytest.raises(InvalidInputError, match=r"holds notes\.txt, which the dataset writer did not write"):
        merge_demonstrations([recorded, small_study.path], tmp_path / "taken", overwrite=True)
    assert (tmp_path / "taken" / "notes.txt").read_text() == "mine"
    other = run_study(
        tmp_path / "other-car",
        n_drivers=1,
        seed=2,
        protocol=StudyProtocol(vehicle=VehicleParams(width_m=1.7, name="narrow")),
    )
    with pytest.raises(InvalidInputError, match="differs"):
        merge_demonstrations([recorded, other.path], tmp_path / "m")
