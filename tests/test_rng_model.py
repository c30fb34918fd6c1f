import numpy as np
import pytest

from golden.rng import (
    RND10,
    RND32,
    RND100,
    RND256,
    Registers,
    Streams,
    byte_stream,
    line_seed,
    tables,
    xorshift_words,
)


def test_xorshift32_known_answer():
    # Marsaglia's xorshift32 (13, 17, 5) from state 1: 270369, 67634689, 2647435461
    words, _ = xorshift_words(np.array([1], dtype=np.uint32), 3)
    assert words[0].tolist() == [270369, 67634689, 2647435461]


def test_byte_order_is_little_endian():
    s = line_seed(5, 7)
    x = s
    expected = []
    for _ in range(2):
        x ^= (x << 13) & 0xFFFFFFFF
        x ^= x >> 17
        x ^= (x << 5) & 0xFFFFFFFF
        expected += [(x >> (8 * k)) & 0xFF for k in range(4)]
    assert byte_stream(5, 7, 8).tolist() == expected


def test_line_seeds_differ_and_are_nonzero():
    seeds = {line_seed(f, y) for f in (0, 1, 2**32 - 1) for y in range(480)}
    assert len(seeds) == 3 * 480 and 0 not in seeds


def test_streams_match_single_line_generator():
    st = Streams(42, [0, 5, 479])
    st.ensure(10000)
    for k, y in enumerate([0, 5, 479]):
        assert np.array_equal(st.buf[k, :10000], byte_stream(42, y, 10000))


def test_tables():
    t256, t100, t32, t10 = tables()
    assert t256[200] == 200
    assert (t100[0], t100[2], t100[3], t100[255]) == (0, 0, 1, 99)  # floor(b / 2.56)
    assert (t32[7], t32[8], t32[255]) == (0, 1, 31)  # b >> 3
    assert (t10[25], t10[26], t10[255]) == (0, 1, 9)  # floor(b / 25.6)
    assert np.array_equal(t32, np.arange(256) >> 3)
    for t, k in ((t100, 100), (t32, 32), (t10, 10)):
        counts = np.bincount(t, minlength=k)
        assert counts.min() >= 256 // k and counts.max() <= -(-256 // k)


def test_register_refill_order():
    st = Streams(0, [0])
    st.ensure(16)
    b = st.buf[0, :8].astype(int)
    t = tables()
    regs = Registers(st)
    # registers hold bytes 0..3 (Rnd256, Rnd100, Rnd32, Rnd10); each draw reloads from byte 4, 5, ...
    assert regs.draw(RND100)[0, 0] == t[1][b[1]]
    assert regs.draw(RND100)[0, 0] == t[1][b[4]]
    assert regs.draw(RND256)[0, 0] == b[0]
    assert regs.draw(RND10)[0, 0] == t[3][b[3]]
    assert regs.draw(RND256)[0, 0] == b[6]
    assert regs.draw(RND32)[0, 0] == t[2][b[2]]
    assert regs.ptr[0] == 10 and regs.draws[0] == 6
    assert np.array_equal(regs.consumed(0), st.buf[0, :10])


def test_batched_draw_equals_single_draws():
    a, b = Registers(Streams(3, [9])), Registers(Streams(3, [9]))
    many = a.draw(RND256, None, 40)[0]
    one = [b.draw(RND256)[0, 0] for _ in range(40)]
    assert many.tolist() == one
    assert a.ptr[0] == b.ptr[0]


def test_masked_draws_leave_other_lines_alone():
    regs = Registers(Streams(1, [0, 1, 2]))
    regs.draw(RND32, np.array([True, False, True]), 5)
    assert regs.ptr.tolist() == [9, 4, 9]


@pytest.mark.parametrize("kind", [RND256, RND100, RND32, RND10])
def test_trace_records_every_draw(kind):
    regs = Registers(Streams(1, [4]), trace=True)
    regs.draw(kind, None, 3)
    assert [k for k, _, _ in regs.trace[0]] == [kind] * 3
