"""Reading TOML and JSON files with errors that name the file."""

from __future__ import annotations

import pytest

from preempt_base import ModelFileError, ScenarioFileError
from scenarios import read_document


def test_reads_by_suffix_or_explicit_format(tmp_path):
    (tmp_path / "a.toml").write_text('x = 1\n[t]\ny = "z"\n')
    (tmp_path / "b.json").write_text('{"x": [1, 2]}')
    (tmp_path / "c.txt").write_text('{"x": 3}')
    assert read_document(tmp_path / "a.toml", "file") == {"x": 1, "t": {"y": "z"}}
    assert read_document(tmp_path / "b.json", "file") == {"x": [1, 2]}
    assert read_document(tmp_path / "c.txt", "file", fmt="json") == {"x": 3}


def test_errors_name_the_file_and_use_the_given_class(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ModelFileError, match=r"bad\.json: not valid JSON"):
        read_document(bad, "model file", ModelFileError)
    with pytest.raises(ScenarioFileError, match=r"missing\.toml: cannot read scenario file"):
        read_document(tmp_path / "missing.toml", "scenario file")
    with pytest.raises(ScenarioFileError, match=r"x\.yaml: a network file must end in \.toml or \.json"):
        read_document(tmp_path / "x.yaml", "network file")
    truncated = tmp_path / "t.toml"
    truncated.write_bytes(b"a = \xff\xfe")
    with pytest.raises(ScenarioFileError, match=r"t\.toml: not valid TOML"):
        read_document(truncated, "scenario file")
