"""An overwritten `preempt drive` folder holds only the new run, and nothing else is deleted."""

from __future__ import annotations

import json

from preempt_cli import main
from tests.conftest import require_extra

HUMAN = ["drive", "--scenario", "van-near-uni", "--policy", "human", "--no-progress"]


@require_extra("matplotlib", "PIL")
def test_an_overwritten_folder_holds_only_the_new_run(tmp_path):
    out = tmp_path / "run"
    assert main([*HUMAN, "--seed", "2", "--out", str(out)]) == 0
    assert {"episode.png", "episode.gif"} <= {p.name for p in out.iterdir()}
    assert main([*HUMAN, "--seed", "3", "--out", str(out), "--overwrite", "--no-plots"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["ego.csv", "episode.json", "metrics.json", "objects.csv"]
    assert json.loads((out / "metrics.json").read_text())["seed"] == 3
    # Nothing of the swap is left beside the folder (temporary folders, the old run).
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_folder_holding_other_files_is_not_replaced(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*HUMAN, "--seed", "2", "--out", str(out), "--no-plots"]) == 0
    (out / "notes.txt").write_text("my notes")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main([*HUMAN, "--seed", "3", "--out", str(out), "--overwrite", "--no-plots"]) == 2
    assert "holds notes.txt, which preempt drive did not write" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
