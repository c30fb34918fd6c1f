"""Configurations from the command line: preset, TOML file, --set, and their errors."""

from dataclasses import replace

import pytest

from cli.configuration import field_names, resolve, to_toml, work_width
from golden.config import PAPER_ENGINES, Config, ConfigError, preset


def test_default_is_the_papers():
    r = resolve()
    # the paper's configuration, on the paper preset's line engines (issue 17)
    assert r.cfg == preset("paper") and r.cfg == replace(Config(), engines=PAPER_ENGINES)
    assert r.explicit == frozenset()


def test_set_over_the_preset():
    r = resolve("segment", sets=["disp_max=127", "init_sweep=false", "steps=" + ",".join(["1"] * 32)])
    assert r.cfg.algorithm == "segment" and r.cfg.disp_max == 127 and not r.cfg.init_sweep
    assert r.cfg.steps == (1,) * 32
    assert r.explicit == {"disp_max", "init_sweep", "steps"}


def test_file_then_set(tmp_path):
    f = tmp_path / "cam.toml"
    f.write_text('mode = "segment"\n[config]\ndisp_max = 95\nlanes = 10\n')
    r = resolve(config_file=str(f), sets=["lanes=20"])
    assert r.cfg.mode == "segment" and r.cfg.disp_max == 95 and r.cfg.lanes == 20
    # --mode wins over the file's mode
    assert resolve("paper", config_file=str(f)).cfg.algorithm == "paper"


def test_toml_round_trip(tmp_path):
    cfg = preset("segment", disp_min=-4, disp_max=100, spacing=16, lanes=8, width=752)
    f = tmp_path / "out.toml"
    f.write_text(to_toml(cfg))
    assert resolve(config_file=str(f)).cfg == cfg
    text = to_toml(cfg)
    assert "[derived]" in text and "cost_bits = " in text and "[implied]" in text


@pytest.mark.parametrize("sets,message", [
    (["disp_mx=90"], r"unknown configuration key 'disp_mx' \(did you mean disp_max\?\); keys are"),
    (["disp_max"], "expected KEY=VALUE"),
    (["disp_max=ninety"], "disp_max = 'ninety': expected an integer"),
    (["init_sweep=maybe"], "expected true or false"),
    (["disp_max=300"], "disparity limit 0..300 must lie in the signed 8-bit gene range -128..127"),
    (["lanes=40"], "lanes 40 must divide the spacing 20"),
    (["steps=1,2"], "steps must be 32 integers"),
    (["mode=segment"], "choose the mode with --mode"),
    (["match=ncc"], "match must be 'ssd', 'sad', 'census' or 'census_ssd', not 'ncc'"),
])
def test_errors_name_the_key(sets, message):
    with pytest.raises(ConfigError, match=message):
        resolve("segment", sets=sets)


@pytest.mark.parametrize("text,message", [
    ("disp_max = [", "not valid TOML"),
    ("colour = 3", "unknown configuration key 'colour'"),
    ('disp_max = "x"', "expected an integer"),
    ('mode = "fast"', "unknown mode 'fast'"),
])
def test_file_errors(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=message):
        resolve(config_file=str(f))


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        resolve(config_file=str(tmp_path / "none.toml"))
    with pytest.raises(ConfigError, match="is a folder"):
        resolve(config_file=str(tmp_path))


def test_size_follows_the_images_unless_set():
    r = resolve("segment")
    cfg = r.fit_width(752, 480)
    assert (cfg.width, cfg.height) == (760, 480)  # padded to whole spacings
    assert resolve("segment", sets=["width=800"]).fit_width(752, 480).width == 800
    assert work_width(preset("paper", spacing=16, lanes=16, width=640), 741) == 752
    assert "mode" not in field_names()
