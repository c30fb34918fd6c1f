"""The false-warning soak pools the corridor sequences of every seed."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("warn_soak", ROOT / "scripts" / "warn_soak.py")
warn_soak = importlib.util.module_from_spec(spec)
spec.loader.exec_module(warn_soak)


def test_parse_seeds():
    assert warn_soak.parse_seeds("2-4,7") == [2, 3, 4, 7]
    with pytest.raises(ValueError):
        warn_soak.parse_seeds("two")


def _row(rule, fps, false, seconds):
    return {"matcher": "segment", "rule": rule, "fps": fps,
            "sequences": [{"sequence": f"corridor-f{fps}", "false_warnings": false, "seconds": seconds}]}


def test_pooled_over_seeds(tmp_path, capsys):
    for seed, false in ((2, 0), (3, 1)):  # evaluations already on disk are reused, not re-run
        (tmp_path / f"seed{seed}").mkdir()
        (tmp_path / f"seed{seed}" / "evaluation.json").write_text(json.dumps(
            [_row("robust", 10, 0, 20.0), _row("robust", 30, false, 10.0), _row("paper", 10, 2, 20.0)]))
    assert warn_soak.main(["--seeds", "2-3", "--out", str(tmp_path)]) == 0
    rows = {r["detector"]: r for r in json.loads((tmp_path / "soak.json").read_text())["rows"]}
    assert rows["robust"]["minutes"] == 1.0 and rows["robust"]["false_warnings"] == 1
    assert rows["robust"]["false_per_min"] == 1.0 and rows["robust"]["sequences"] == 4
    assert rows["paper"]["false_warnings"] == 4 and rows["paper"]["false_per_min"] == 6.0
    assert "| segment | robust | - | 4 | 1.0 | 1 | 1.0 |" in (tmp_path / "soak.md").read_text()


def test_pooled_per_head_motion(tmp_path):
    for seed in (2, 3):
        rows = [dict(_row("robust", 10, 1 if head == "bobbing" else 0, 20.0), head=head)
                for head in ("level", "bobbing")]
        (tmp_path / f"seed{seed}").mkdir()
        (tmp_path / f"seed{seed}" / "evaluation.json").write_text(json.dumps(rows))
    assert warn_soak.main(["--seeds", "2-3", "--out", str(tmp_path)]) == 0
    rows = {r["head"]: r for r in json.loads((tmp_path / "soak.json").read_text())["rows"]}
    assert rows["level"]["false_warnings"] == 0 and rows["bobbing"]["false_warnings"] == 2
    assert rows["bobbing"]["minutes"] == pytest.approx(40 / 60, abs=0.01)
