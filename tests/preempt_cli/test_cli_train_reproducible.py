"""`preempt train` is reproducible: the same data give the same model file, byte for byte."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from constraints import ScenarioModelSet

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def study_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from study import run_study

    path = run_study(tmp_path_factory.mktemp("train") / "data", n_drivers=2, seed=3).path
    assert path is not None  # a study given a directory writes its data there
    return path


def train_in_a_new_process(data: Path, out: Path, hash_seed: str) -> bytes:
    """Train in its own interpreter; a different hash seed reorders every set and str-keyed dict
    that a writer might iterate unsorted."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONHASHSEED": hash_seed}
    command = [sys.executable, "-m", "preempt_cli", "train", str(data), "--out", str(out), "--quiet"]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return out.read_bytes()


def test_training_twice_gives_byte_identical_files(study_path, tmp_path):
    first = train_in_a_new_process(study_path, tmp_path / "a.json", "1")
    second = train_in_a_new_process(study_path, tmp_path / "b.json", "2")
    assert first == second
    document = json.loads(first)
    assert "training_time_s" not in document["metadata"]
    assert not any("time" in key or "utc" in key for key in document["metadata"])
    # The file is written in its canonical form: loading and saving it again changes no byte.
    assert ScenarioModelSet.load(tmp_path / "a.json").save(tmp_path / "c.json").read_bytes() == first


@pytest.mark.parametrize("order", [("a", "b"), ("b", "a")])
def test_the_metadata_order_does_not_change_the_file(tmp_path, order):
    models = ScenarioModelSet.load(ROOT / "constraints" / "data" / "default_models.json")
    metadata = {key: {"a": 1, "b": 2}[key] for key in order}
    saved = ScenarioModelSet(models.models, metadata).save(tmp_path / "m.json").read_text()
    assert saved.index('"a": 1') < saved.index('"b": 2')
