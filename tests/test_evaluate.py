"""The evaluation machinery of ``make evaluate`` on one small pair: the range rule, the hole filling,
the report's fields, and the refusal of a missing pair folder."""

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

from accuracy import evaluate
from accuracy.anchors import fill_holes, num_disparities
from accuracy.io import load_truth
from golden import preset

NAN = np.nan


def test_range_rule_is_the_ceiling_of_the_quantile_capped_by_the_genes():
    truth = np.full((10, 100), NAN, np.float32)
    truth[:, :] = np.linspace(1, 40.2, 100, dtype=np.float32)[None]
    q = np.quantile(truth, evaluate.RANGE_QUANTILE)
    assert evaluate.fit_range(truth) == (0, math.ceil(q))
    truth[0, :50] = NAN  # unknown pixels do not count
    known = truth[np.isfinite(truth)]
    assert evaluate.fit_range(truth) == (0, math.ceil(np.quantile(known, evaluate.RANGE_QUANTILE)))
    assert evaluate.fit_range(truth * 10) == (0, 127)  # capped at the 8-bit genes
    assert evaluate.fit_range(truth * 5, gene_bits=9) == (0, math.ceil(np.quantile(known * 5, 0.995)))
    with pytest.raises(evaluate.EvaluationError, match="no known pixel"):
        evaluate.fit_range(np.full((2, 2), NAN))


def test_anchors_search_a_multiple_of_16_that_covers_the_range():
    for hi, nd in ((14, 16), (15, 16), (16, 32), (51, 64), (110, 112), (127, 128)):
        assert num_disparities(dataclasses.replace(preset("segment"), disp_max=hi)) == nd


def test_holes_are_filled_from_the_background_side_along_the_line():
    row = np.array([NAN, 5, NAN, NAN, 9, 3, NAN, 7, NAN, NAN], np.float32)
    assert fill_holes(row).tolist() == [5, 5, 5, 5, 9, 3, 3, 7, 7, 7]
    grid = np.array([[NAN, NAN, NAN], [2, NAN, 8], [NAN, 4, NAN]], np.float32)
    out = fill_holes(grid)
    assert np.isnan(out[0]).all()  # a line without an estimate stays empty
    assert out[1].tolist() == [2, 2, 8] and out[2].tolist() == [4, 4, 4]


@pytest.fixture(scope="module")
def tsukuba(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    pair, = evaluate.development_pairs(names=["tsukuba"])
    return out, evaluate.evaluate_pair(pair, str(out), seeds=(0, 1), line_step=8)


def test_one_pair_report(tsukuba):
    out, rep = tsukuba
    truth = load_truth(str(evaluate.DATA_DIR / "tsukuba" / "gt_left.npy"))
    assert rep["name"] == "tsukuba" and rep["size"] == [384, 288]
    assert rep["matched_width"] == 400  # padded to whole spacings, the maps cropped back
    assert rep["range"] == [0, math.ceil(np.quantile(truth[np.isfinite(truth)], 0.995))]
    assert rep["lines"] == {"every": 8, "paper_every": 32, "count": 36, "paper_count": 9}
    m = rep["methods"]
    assert set(m) == {key for key, _ in evaluate.METHODS}
    for key, x in m.items():
        assert {"bad1", "bad2", "bad4", "mae", "density"} <= set(x), key
        assert 0 <= x["bad1"] <= 100 and x["bad4"] <= x["bad2"] <= x["bad1"], key
    for name in ("StereoBM", "StereoSGBM"):  # filled maps are dense and no worse on bad-2 here
        assert m[name]["density"] < 100 and m[name + " filled"]["density"] == 100
    for mode in ("segment", "paper"):
        assert len(m[mode]["runs"]) == 2 and m[mode]["seeds"] == 2
        assert {"work_pct", "cost_gap_median_pct", "lines_at_optimum_pct", "bad2_spread"} <= set(m[mode])
        assert m[mode]["cost_gap_median_pct"] >= 0  # the DP is the optimum of the same cost
    assert m["paper"]["lines"] == m["dp"]["lines"] == "every 32nd line"
    assert m["segment"]["lines"] == "every 8th line"
    assert "ablations" not in rep  # the studies run on the motorcycle pair only
    png = out / "images" / "eval_tsukuba.png"
    assert rep["picture"] == "images/eval_tsukuba.png" and 0 < png.stat().st_size < evaluate.PICTURE_BYTES


def test_summary_markdown_and_readme_table(tsukuba):
    _, rep = tsukuba
    full = evaluate.summarize([rep, rep])
    assert full["mean"]["segment"]["bad2"] == rep["methods"]["segment"]["bad2"]
    assert full["segment_at_or_below_sgbm"][1] == 2
    table = evaluate.readme_table(full)
    row = f"| tsukuba (384x288, 0..{rep['range'][1]}) |"
    assert table.count(row) == 2 and "| **mean of 2 pairs** |" in table
    assert "every 32nd line" in table
    md = evaluate.render(full)
    assert "### tsukuba" in md and "SGBM, holes filled" in md


def test_a_missing_pair_folder_is_refused_with_where_it_looked(tmp_path):
    with pytest.raises(evaluate.EvaluationError, match=f"looked for the folder {tmp_path}/art"):
        evaluate.development_pairs(tmp_path, ["art"])
    r = subprocess.run([sys.executable, str(evaluate.ROOT / "scripts" / "evaluate.py"), "--data",
                        str(tmp_path), "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stdout == "" and not (tmp_path / "out").exists()
    assert r.stderr.startswith("evaluate: error: no development pair 'art': looked for the folder ")
    assert len(r.stderr.splitlines()) == 1
