"""The README's accuracy table is the one ``make evaluate`` writes from docs/evaluation.json."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
spec = importlib.util.spec_from_file_location("evaluate", ROOT / "scripts" / "evaluate.py")
evaluate = importlib.util.module_from_spec(spec)
spec.loader.exec_module(evaluate)


def test_readme_table_is_generated_from_the_report():
    rep = json.loads((ROOT / "docs" / "evaluation.json").read_text())
    readme = (ROOT / "README.md").read_text()
    block = readme.split(evaluate.README_BEGIN)[1].split(evaluate.README_END)[0].strip()
    assert block == evaluate.readme_table(rep)
    seg = rep["modes"]["segment"]["mean"]
    assert f"| {seg['bad2']} | {seg['bad2_spread']} |" in block


def test_update_readme_replaces_only_the_block(tmp_path):
    rep = json.loads((ROOT / "docs" / "evaluation.json").read_text())
    rep["modes"]["segment"]["mean"]["bad2"] = 12.34
    f = tmp_path / "README.md"
    f.write_text(f"intro\n{evaluate.README_BEGIN}\nold table\n{evaluate.README_END}\noutro\n")
    evaluate.update_readme(f, rep)
    text = f.read_text()
    assert text.startswith("intro\n") and text.endswith(f"{evaluate.README_END}\noutro\n")
    assert "old table" not in text and "| 12.34 |" in text


def test_update_readme_without_marks_is_refused(tmp_path):
    f = tmp_path / "README.md"
    f.write_text("no marks here\n")
    with pytest.raises(SystemExit, match="no '<!-- evaluate:begin"):
        evaluate.update_readme(f, {})
    assert f.read_text() == "no marks here\n"
