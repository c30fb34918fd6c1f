import numpy as np

from golden.smoother import div5_table, smooth, smooth_float


def test_div5_table_rounds_to_nearest():
    t = div5_table()
    assert len(t) == 1276
    assert list(t[:8]) == [0, 0, 0, 1, 1, 1, 1, 1]  # 2/5 -> 0, 3/5 -> 1, 7/5 -> 1
    assert t[1275] == 255 and t[12] == 2 and t[13] == 3
    s = np.arange(1276)
    assert np.all(np.abs(t - s / 5) <= 0.4 + 1e-9)


def test_hand_worked_line():
    # replicated ends: p[-2] = p[-1] = 10 and p[5] = p[6] = 50
    line = np.array([[10, 20, 30, 40, 50]])
    # (10+10+10+20+30)/5 = 16, (10+10+20+30+40)/5 = 22, 150/5 = 30, 190/5 = 38, 220/5 = 44
    assert smooth(line).tolist() == [[16, 22, 30, 38, 44]]


def test_rounding_of_a_sum():
    # sum 3 -> 0.6 -> 1; sum 7 -> 1.4 -> 1; sum 8 -> 1.6 -> 2
    assert smooth(np.array([[0, 0, 3, 0, 0, 0, 0]]))[0, 2] == 1
    assert smooth(np.array([[0, 0, 7, 0, 0, 0, 0]]))[0, 2] == 1
    assert smooth(np.array([[0, 0, 8, 0, 0, 0, 0]]))[0, 2] == 2


def test_extremes_and_constant_lines(rng):
    for v in (0, 255, 77):
        assert np.all(smooth(np.full((2, 640), v)) == v)
    alt = np.tile([0, 255], 320)[None]
    out = smooth(alt)[0]
    assert set(out[2:-2].tolist()) == {102, 153}  # 2 x 255 / 5 and 3 x 255 / 5


def test_commutes_with_mirroring(rng):
    lines = rng.integers(0, 256, (8, 640))
    assert np.array_equal(smooth(lines[:, ::-1]), smooth(lines)[:, ::-1])


def test_float_version_within_half_a_level(rng):
    lines = rng.integers(0, 256, (4, 640))
    assert np.max(np.abs(smooth(lines) - smooth_float(lines))) <= 0.4 + 1e-9
