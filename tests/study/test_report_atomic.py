"""Item 5 of the robustness issue: a report folder appears complete (with table1.md) or not at all."""

from __future__ import annotations

import pytest

from study import analyze_demonstrations, write_report


def test_a_failed_plot_leaves_no_report_folder(small_study, tmp_path, monkeypatch):
    analysis = analyze_demonstrations(small_study.runs)

    def broken(*_args, **_kwargs):
        raise RuntimeError("matplotlib broke")
    monkeypatch.setattr("study.report.plot_profiles", broken)
    with pytest.raises(RuntimeError):
        write_report(analysis, tmp_path / "report", source_note="test")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    files = write_report(analysis, tmp_path / "report", source_note="test")
    assert {p.name for p in (tmp_path / "report").iterdir()} == {p.name for p in files.values()}
    assert "table1.md" in files
