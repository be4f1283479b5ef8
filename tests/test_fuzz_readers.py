"""Fuzzing every reader (issue 33): mutated copies of the project's own valid files either load
or raise the project's error, within a time bound. The long run is ``preempt bench fuzz``; each
crash it found is a fixed case below."""

from __future__ import annotations

import json
import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from benchmarks.fuzz_readers import FUZZ_TARGETS, available_targets, fuzz_file, mutate
from preempt_base import InvalidInputError, ScenarioFileError

TIME_BOUND_S = 20.0  # a hang, not a speed: the loads take milliseconds
PRESENT, _MISSING = available_targets()


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    """Each reader's valid file, written once."""
    folder = tmp_path_factory.mktemp("fuzz")
    out = {}
    for target in PRESENT:
        (folder / target.name).mkdir()
        out[target.name] = target.seed(folder / target.name)
    return out


def test_every_reader_loads_its_own_valid_file(seeds):
    for target in PRESENT:
        loaded, _seconds, finding = fuzz_file(target, seeds[target.name].read_bytes(), seeds[target.name],
                                              TIME_BOUND_S)
        assert finding is None and loaded, target.name


@pytest.mark.parametrize("name", [t.name for t in PRESENT])
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(r=st.randoms(use_true_random=False))
def test_mutated_files_load_or_raise_the_projects_error(seeds, name, r):
    target, original = FUZZ_TARGETS[name], seeds[name]
    data = mutate(r, original.read_bytes(), original.suffix.lstrip("."))
    _loaded, _seconds, finding = fuzz_file(target, data, original, TIME_BOUND_S)
    assert finding is None, f"{finding.kind}: {finding.error} at {finding.where}"


@pytest.mark.parametrize("seed", range(3))
def test_mutations_change_the_file(seeds, seed):
    """The mutator does mutate (a fuzzer that hands back the valid file tests nothing)."""
    r = random.Random(seed)
    original = seeds["scenario-json"].read_bytes()
    assert sum(mutate(r, original, "json") != original for _ in range(20)) >= 18


def test_unknown_reader_names_are_refused():
    with pytest.raises(InvalidInputError, match=r"unknown readers \['nope'\]; known: \["):
        available_targets(["nope"])


# Crashes the long run found, fixed ------------------------------------------------------------
@pytest.mark.parametrize(("edit", "match"), [
    # bench fuzz --seed 1: TypeError: 'bool' object is not iterable (network.py, hazards)
    (lambda d: d["streets"][0].update(hazards=True),
     r"field 'streets\[0\]\.hazards' must be a list, got bool"),
    # an unhashable node name: TypeError in the membership test
    (lambda d: d["streets"][0].update({"from": [1, 2]}), r"field 'streets\[0\]\.from' names unknown node"),
])
def test_network_crashes_found_by_fuzzing(seeds, tmp_path, edit, match):
    from scenarios import load_network

    data = json.loads(seeds["network"].read_text())
    edit(data)
    path = tmp_path / "network.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ScenarioFileError, match=match):
        load_network(path)


def test_bench_fuzz_command_reports_and_keeps_the_cli_convention(tmp_path, capsys):
    from preempt_cli import main

    out = tmp_path / "fuzz"
    argv = ["bench", "fuzz", "--examples", "5", "--readers", "command-script,calibration", "--out", str(out),
            "--no-progress", "--json"]
    assert main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["readers"] == ["command-script", "calibration"] and summary["crashes"] == 0
    assert summary["files_tried"] == {"command-script": 5, "calibration": 5}
    assert json.loads((out / "report.json").read_text())["files_tried"] == summary["files_tried"]
    assert main(argv) == 2  # the report exists: refused without --overwrite
    assert "pass --overwrite" in capsys.readouterr().err


def test_the_structure_mutation_survives_a_file_an_earlier_mutation_nested_deep():
    """bench fuzz --seed 7 stopped here: the mutator's own json.loads ran out of recursion."""
    r = random.Random(0)
    deep = b"[" * 100_000 + b"]" * 100_000
    assert all(mutate(r, deep, "json") is not None for _ in range(30))
