"""golden.haptic: the pulse-train model against a plain edge-by-edge reading of its timing contract,
and the encoding of warnings into registers."""

import numpy as np
import pytest

from golden.haptic import (
    CTRL,
    ChannelCommand,
    HapticConfig,
    channel_base,
    encode,
    frame_writes,
    pack_level,
    pack_tap,
    tap_intervals,
    waveform,
)

TINY = HapticConfig(clock_hz=1000, tick_div=3, pwm_div=2, pwm_bits=3, period_bits=8, on_bits=4, gap_bits=4,
                    count_bits=2)


def edge_by_edge(writes, n, h: HapticConfig) -> np.ndarray:
    """The contract of golden/haptic.py's docstring, one edge at a time (slow, obvious)."""
    by_edge = {e: (a, d) for e, a, d in writes}
    shadow = [0] * 8
    ch = [dict(run=0, ph=0, sp=0, k=0, act=(0, 0, 0, 0, 0)) for _ in range(2)]
    out = np.zeros((2, n), np.uint8)

    def fields(c):
        b = channel_base(c)
        tap, lev = shadow[b + 1], shadow[b + 2]
        on, gap = tap & ((1 << h.on_bits) - 1), (tap >> h.on_bits) & ((1 << h.gap_bits) - 1)
        return shadow[b] & h.max_period, on, gap, (lev >> h.pwm_bits) & h.max_count, lev & h.pwm_levels

    for e in range(n):
        pwm_before = (e // h.pwm_div) % h.pwm_levels
        tick = e % h.tick_div == h.tick_div - 1
        # the output register takes the state before this edge
        for c in range(2):
            s = ch[c]
            period, on, gap, count, duty = s["act"]
            tapping = s["run"] and period != 0 and s["k"] < count and s["sp"] < on
            out[c, e] = int(bool(tapping) and pwm_before < duty)
        w = by_edge.get(e)
        new = [dict(s) for s in ch]
        for c in range(2):
            s, ns = ch[c], new[c]
            period, on, gap, count, duty = s["act"]
            if w and w[0] == CTRL and (w[1] >> c) & 1 and not s["run"]:
                ns.update(run=1, ph=0, sp=0, k=0, act=fields(c))
            elif w and w[0] == CTRL and not (w[1] >> c) & 1:
                ns["run"] = 0
            elif s["run"] and tick:
                busy = period != 0 and s["k"] < count and s["sp"] + 1 < on
                if s["ph"] + 1 >= shadow[channel_base(c)] & h.max_period and not busy:
                    ns.update(ph=0, sp=0, k=0, act=fields(c))
                else:
                    ns["ph"] = min(s["ph"] + 1, h.max_period)
                    if s["sp"] + 1 >= on + gap:
                        ns.update(sp=0, k=min(s["k"] + 1, h.max_count))
                    else:
                        ns["sp"] = s["sp"] + 1
        if w and w[0] != CTRL:
            shadow[w[0]] = w[1]
        ch = new
    return out


def random_writes(rng, n, h: HapticConfig, density=0.02):
    writes = []
    for e in range(n):
        if rng.random() >= density:
            continue
        c = int(rng.integers(0, 2))
        kind = rng.choice(["ctrl", "period", "tap", "level"], p=[0.3, 0.3, 0.2, 0.2])
        if kind == "ctrl":
            writes.append((e, CTRL, int(rng.integers(0, 4))))
        elif kind == "period":
            choice = [0, 1, 2, int(rng.integers(0, h.max_period + 1))]
            writes.append((e, channel_base(c), int(rng.choice(choice))))
        elif kind == "tap":
            writes.append((e, channel_base(c) + 1, pack_tap(rng.integers(0, 16), rng.integers(0, 16), h)))
        else:
            writes.append((e, channel_base(c) + 2, pack_level(rng.integers(0, h.pwm_levels + 1),
                                                              rng.integers(0, h.max_count + 1), h)))
    return writes


@pytest.mark.parametrize("cfg", [TINY, HapticConfig(clock_hz=1000, tick_div=1, pwm_div=1, pwm_bits=1,
                                                   period_bits=6, on_bits=3, gap_bits=3, count_bits=3)])
def test_waveform_matches_the_contract_edge_by_edge(cfg, rng):
    n = 4000
    writes = random_writes(rng, n, cfg)
    assert np.array_equal(waveform(writes, n, cfg), edge_by_edge(writes, n, cfg))


def test_directed_corners():
    """Enable on a tick edge, disable on the period's last tick, a period change mid-period."""
    h = TINY
    tap, lev = pack_tap(2, 1, h), pack_level(h.pwm_levels, 2, h)
    t0 = 2 * h.tick_div - 1                                   # a tick edge
    writes = [(0, 1, 9), (1, 2, tap), (2, 3, lev), (t0, CTRL, 1),  # enable on a tick edge
              (20, 1, 4),                                      # a shorter period: at once
              (t0 + 9 * h.tick_div, CTRL, 0),                  # off on the period's last tick
              (60, CTRL, 1), (61, CTRL, 1), (200, 1, 0)]       # again; re-enabling changes nothing
    n = 400
    assert np.array_equal(waveform(writes, n, h), edge_by_edge(writes, n, h))


def test_burst_timing_in_ticks():
    """Full duty: a burst of 2 taps of 2 ticks with 1 tick rest every 9 ticks, one edge late."""
    h = HapticConfig(clock_hz=1000, tick_div=1, pwm_div=1, pwm_bits=2, period_bits=8, on_bits=4, gap_bits=4,
                     count_bits=2)
    writes = [(0, 1, 9), (1, 2, pack_tap(2, 1, h)), (2, 3, pack_level(h.pwm_levels, 2, h)), (3, CTRL, 1)]
    out = waveform(writes, 3 + 1 + 27, h)[0]
    # enabled at edge 3: state phase 0 after edge 3, output one edge later
    expected = ([0] * 4 + [1, 1, 0, 1, 1, 0, 0, 0, 0]) + ([1, 1, 0, 1, 1, 0, 0, 0, 0] * 2)
    assert out.tolist() == expected
    assert [(a, b) for a, b, _ in tap_intervals(writes, 31, h, 0)] == [(4, 6), (7, 9), (13, 15), (16, 18),
                                                                          (22, 24), (25, 27)]


def test_encode_warning():
    h = HapticConfig()  # 1 ms ticks
    en, period, tap, level = encode(ChannelCommand(rate_hz=2.0, intensity=0.5, taps=2), h)
    assert en and period == 500
    assert tap == pack_tap(30, 40, h) and level == pack_level(128, 2, h)
    assert encode(ChannelCommand(), h) == (False, 0, 0, 0)
    # a burst of 3 taps (210 ms) caps the rate: the period never cuts it
    assert encode(ChannelCommand(rate_hz=8.0, intensity=1.0, taps=3), h)[1] == 210


def test_frame_writes_only_changes():
    h = HapticConfig()
    a = ChannelCommand(2.0, 1.0, 1)
    off = ChannelCommand()
    writes = frame_writes([(a, off), (a, off), (off, off)], [0, 100_000_000, 200_000_000], h)
    assert [w[1] for w in writes] == [1, 2, 3, CTRL, CTRL]
    assert writes[3][2] == 1 and writes[4][2] == 0
    assert all(b[0] > a_[0] for a_, b in zip(writes, writes[1:]))


def test_two_writes_on_one_edge_refused():
    with pytest.raises(ValueError, match="two bus writes at edge 5"):
        waveform([(5, 1, 3), (5, CTRL, 1)], 10, TINY)


def test_bad_config_refused():
    with pytest.raises(ValueError, match="tick_div must be a positive integer, not 0"):
        HapticConfig(tick_div=0)
    with pytest.raises(ValueError, match="on_bits \\+ gap_bits must fit the 16-bit bus"):
        HapticConfig(on_bits=10, gap_bits=8)
