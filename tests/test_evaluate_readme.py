"""The README's accuracy table is the one ``make evaluate`` writes from docs/evaluation.json."""

import json
from pathlib import Path

import pytest

from accuracy import evaluate

ROOT = Path(__file__).resolve().parents[1]


def test_readme_table_is_generated_from_the_report():
    rep = json.loads((ROOT / "docs" / "evaluation.json").read_text())
    readme = (ROOT / "README.md").read_text()
    block = readme.split(evaluate.README_BEGIN)[1].split(evaluate.README_END)[0].strip()
    assert block == evaluate.readme_table(rep)
    names = [r["name"] for r in rep["pairs"]]
    assert names == ["motorcycle", *evaluate.MIDDLEBURY_PAIRS]
    for r in rep["pairs"]:  # every pair has its row, with both SGBM figures and the segment mode
        m = r["methods"]
        row = next(line for line in block.splitlines() if line.startswith(f"| {r['name']} ("))
        assert (f"| {m['StereoSGBM']['bad2']:.1f} | {m['StereoSGBM filled']['bad2']:.1f} | "
                f"{m['segment']['bad2']:.1f} |") in row
    assert f"| **{rep['mean']['segment']['bad2']:.1f}** |" in block


def test_docs_report_every_pair_with_a_small_picture():
    rep = json.loads((ROOT / "docs" / "evaluation.json").read_text())
    md = (ROOT / "docs" / "evaluation.md").read_text()
    study = json.loads((ROOT / "docs" / "cost_study.json").read_text())
    assert md == evaluate.render(rep, study)
    for r in rep["pairs"]:
        png = ROOT / "docs" / r["picture"]
        assert png.is_file() and png.stat().st_size < evaluate.PICTURE_BYTES, png
        assert f"### {r['name']}" in md


def test_update_readme_replaces_only_the_block(tmp_path):
    rep = json.loads((ROOT / "docs" / "evaluation.json").read_text())
    rep["pairs"][0]["methods"]["segment"]["bad2"] = 12.34
    f = tmp_path / "README.md"
    f.write_text(f"intro\n{evaluate.README_BEGIN}\nold table\n{evaluate.README_END}\noutro\n")
    evaluate.update_readme(f, rep)
    text = f.read_text()
    assert text.startswith("intro\n") and text.endswith(f"{evaluate.README_END}\noutro\n")
    assert "old table" not in text and "| 12.3 |" in text


def test_update_readme_without_marks_is_refused(tmp_path):
    f = tmp_path / "README.md"
    f.write_text("no marks here\n")
    with pytest.raises(SystemExit, match="no '<!-- evaluate:begin"):
        evaluate.update_readme(f, {})
    assert f.read_text() == "no marks here\n"
