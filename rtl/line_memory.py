"""The "Left" and "Right" line memories of figure 7 (section 3.3): RAMs holding one scan line,
written mirrored by the smoother, read by the fitness module. The Left one is block RAM, the Right
one, a few dozen words deep, LUT RAM (:data:`DISTRIBUTED_DEPTH`).

The matcher works on mirrored lines (:mod:`golden.frame`): pixel k of a camera line, counted from
the pixel marked ``first``, is stored at address ``W - 1 - k``. After the ``last`` pixel the memory
holds ``smooth(camera line)[::-1]``, the line :func:`golden.frame.matcher_lines` hands the golden
matcher.
"""

from __future__ import annotations

from amaranth.hdl import Cat, Module, Mux, Signal, unsigned
from amaranth.lib import memory, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config

from .common import lane_read, read_register, strobe, word_read
from .smoother import word_layout

__all__ = ["DISTRIBUTED_DEPTH", "LeftLineMemory", "RightLineMemory", "right_memory_style"]

# Yosys would put a memory this small in LUT RAM by its own cost estimate; the paper uses block RAM.
_BLOCK_RAM = {"ram_style": "block"}

#: The deepest Right line memory held in LUT RAM rather than block RAM. Its words are a line's
#: ``lanes`` pixels, so it is only ``width // lanes`` deep (32 at 640 pixels and 20 lanes) and very
#: wide (160 or 320 bits): in block RAM it takes one RAMB16 or DP16KD per 36 bits of width and fills
#: 32 of their 512 words (6 % of their bits). Three paper engines with two of them each came to 30
#: of the XC4VFX60's 232 RAMB16 (issue 17: the board needed 174, over the 70 % limit; 144 in LUT
#: RAM). In LUT RAM (RAM16X1D on the Virtex-4) the same memory costs about four LUTs per bit of
#: width, and its synchronous read stays one register after the LUTs.
#:
#: A platform may overrule this with an attribute ``right_line_memory_style`` ("block" or
#: "distributed"): the ECP5 place-and-route platform (:class:`sim.pnr.ECP5Platform`) keeps block
#: RAM, because there the boards fit the DP16KDs (171 of 208) and the paper board in LUT RAM
#: routed at 88.8 MHz instead of 104.21 (seed 1; the random FIFO's read enable then has farther to
#: go to its twelve DP16KDs).
DISTRIBUTED_DEPTH = 64


def right_memory_style(cfg: Config, lanes: int, platform) -> str:
    """"distributed" or "block": the RAM a :class:`RightLineMemory` of ``lanes`` pixels a word is
    built from on ``platform`` (None when Verilog is written for any tool)."""
    style = getattr(platform, "right_line_memory_style", None)
    if style is not None:
        if style not in ("block", "distributed"):
            raise ValueError(f"right_line_memory_style must be 'block' or 'distributed', not {style!r}")
        return style
    return "distributed" if cfg.width // lanes <= DISTRIBUTED_DEPTH else "block"


def _check(cfg, lanes):
    if not isinstance(cfg, Config):
        raise TypeError(f"cfg must be a golden.config.Config, not {cfg!r}")
    lanes = cfg.lanes if lanes is None else lanes
    if not isinstance(lanes, int) or isinstance(lanes, bool) or lanes <= 0:
        raise ValueError(f"lanes must be a positive integer, not {lanes!r}")
    return lanes


def _equals(value, k: int):
    # Yosys writes ``x == 0`` as ``!x``, which Verilator -Wall flags as a truncating logical NOT of a
    # multi-bit operand; ``~|x`` is the same function and lints clean.
    return ~value.any() if k == 0 else value == k


def _mirrored_writes(m, cfg: Config, i, written, lanes: int):
    """Write-side control shared by both memories: for a valid pixel of an open line returns
    ``(we, word, lane)`` with ``word * lanes + lane = W - 1 - k`` (``lane`` is None for one lane);
    drives the ``written`` pulse."""
    words = cfg.width // lanes
    first, last = i.payload.first, i.payload.last
    word = Signal(range(words))  # address of the next pixel
    in_line = Signal()  # between a first and its last
    room = Signal()  # fewer than W pixels of the open line written
    we = Signal()
    cur_word = Signal.like(word)
    m.d.comb += [
        cur_word.eq(Mux(first, words - 1, word)),
        we.eq(i.valid & (first | (in_line & room))),
    ]
    if lanes == 1:
        cur_lane, at_lane0 = None, 1
    else:
        lane = Signal(range(lanes))
        cur_lane = Signal.like(lane)
        at_lane0 = _equals(cur_lane, 0)
        m.d.comb += cur_lane.eq(Mux(first, lanes - 1, lane))
        with m.If(we):
            m.d.sync += lane.eq(Mux(at_lane0, lanes - 1, cur_lane - 1))
    with m.If(we):
        m.d.sync += [
            word.eq(Mux(at_lane0, cur_word - 1, cur_word)),
            room.eq(~(at_lane0 & _equals(cur_word, 0))),
        ]
    with m.If(i.valid & (first | in_line)):
        m.d.sync += in_line.eq(~last)
    m.d.sync += written.eq(i.valid & last & (first | in_line))
    return we, cur_word, cur_lane


class LeftLineMemory(wiring.Component):
    """The "Left" line memory (the paper's I_l): ``lanes`` random-access read ports into one line.

    Built from ``ceil(lanes / 2)`` copies of a W x ``word_bits`` dual-port block RAM; every pixel is
    written into every copy. Port A of copy j serves read lane 2j and the writes, port B lane 2j + 1.
    Port B is declared transparent to the write (a block RAM's read across a write on the other port
    is not reliable, and a read-first port B made Yosys build each copy from two ECP5 DP16KD); when it
    reads the address being written, its data is replaced by port A's (the old word there), so it
    reads first as below, and each copy is one block RAM (on the ECP5 one DP16KD).

    Write side ``i``: the smoother's output, or the census block's (:func:`rtl.smoother.word_layout`:
    ``cfg.word_bits`` a pixel, :attr:`golden.config.Config.word_bits`; valid-strobed, no
    back-pressure). Pixel k of a line, counted from the one marked ``first``, goes to address
    ``W - 1 - k``; ``written`` is high for one cycle right after the ``last`` pixel was written,
    and a read issued in that cycle or later sees the whole line. Any number of idle cycles
    between pixels, none needed between lines. Pixels before the first ``first`` after reset and
    pixels beyond the W-th of a line are dropped (never written elsewhere); a shorter line leaves the
    rest of the previous line in place.

    Read side ``r`` (:func:`rtl.common.lane_read`): ``addr[k]`` in cycle t gives ``data[k]`` in cycle
    t + 2 (latency :data:`rtl.common.LINE_READ_LATENCY` = 2: the block RAM's synchronous read, then a
    register on its read data, so the RAM's clock-to-out ends at a register beside it; timing,
    issue 15), one read per lane per cycle, fully pipelined.

    Read during write (a pixel written in the same cycle): reads are read-first, they return the
    contents before the write (on a Virtex-4 block RAM this holds on both ports because the write
    port is in READ_FIRST mode). In a write cycle the even lanes' ports are lent to the write: the
    ``data[2j]`` of that read is the old pixel at the write address, not at ``addr[2j]``. Odd lanes
    read normally. The fitness module reads a line only after ``written``, never during its writes.

    Reset: synchronous; forgets the open line (the next line must start with ``first``) and clears
    ``written``. The RAM contents and the read data registers are not reset.

    Parameters
    ----------
    cfg : Config
        Line width and word width (``cfg.word_bits``).
    lanes : int, keyword-only
        Read ports (default ``cfg.lanes``); ``ceil(lanes / 2)`` block RAMs.
    """

    def __init__(self, cfg: Config, *, lanes: int | None = None):
        self._lanes = lanes = _check(cfg, lanes)
        self._cfg = cfg
        super().__init__({
            "i": In(strobe(word_layout(cfg))),
            "written": Out(1),
            "r": In(lane_read(cfg, lanes)),
        })

    @property
    def lanes(self) -> int:
        return self._lanes

    @property
    def copies(self) -> int:
        return -(-self._lanes // 2)

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        we, waddr, _ = _mirrored_writes(m, cfg, self.i, self.written, 1)
        for j in range(self.copies):
            mem = memory.Memory(shape=unsigned(cfg.word_bits), depth=cfg.width, init=[], attrs=_BLOCK_RAM)
            m.submodules[f"copy{j}"] = mem
            # port A: one address for the write and lane 2j, so the pair maps to one block RAM port
            port_a = Signal(range(cfg.width), name=f"copy{j}_port_a")
            m.d.comb += port_a.eq(Mux(we, waddr, self.r.addr[2 * j]))
            wp = mem.write_port()
            ra = mem.read_port()
            m.d.comb += [wp.addr.eq(port_a), wp.data.eq(self.i.payload.pixel), wp.en.eq(we),
                         ra.addr.eq(port_a),
                         self.r.data[2 * j].eq(read_register(m, ra.data, f"copy{j}_a_data"))]
            if 2 * j + 1 < self._lanes:
                # Port B reads across the write on port A. A block RAM's port B does not reliably
                # return the old word when port A writes the same address (the ECP5 DP16KD has no
                # cross-port read-first), and a read-first port B makes Yosys emulate it with a
                # second block RAM per copy (timing/fit, issue 15: the paper board needed 210
                # DP16KD of 208). So port B is declared transparent (what the RAM gives on a
                # collision does not matter), and on a collision its data is replaced by port A's,
                # which in a write cycle is the old word at the write address: read-first, as before.
                rb = mem.read_port(transparent_for=(wp,))
                hit = Signal(name=f"copy{j}_b_hit")
                m.d.sync += hit.eq(we & (self.r.addr[2 * j + 1] == waddr))
                b_data = Signal.like(rb.data, name=f"copy{j}_b_old")
                m.d.comb += [rb.addr.eq(self.r.addr[2 * j + 1]),
                             b_data.eq(Mux(hit, ra.data, rb.data)),
                             self.r.data[2 * j + 1].eq(read_register(m, b_data, f"copy{j}_b_data"))]
        return m


class RightLineMemory(wiring.Component):
    """The "Right" line memory (the paper's I_r): one read port returning ``lanes`` consecutive pixels.

    A (W / lanes) x (lanes x ``word_bits``) RAM whose write port has one enable per pixel, so a
    single pixel is written into its place in a word: LUT RAM when it is at most
    :data:`DISTRIBUTED_DEPTH` words deep (32 in the presets), block RAM otherwise or where the
    platform asks for it (:func:`right_memory_style`).

    Write side ``i`` and ``written``: exactly as :class:`LeftLineMemory` (pixel k at address
    ``W - 1 - k``, i.e. word ``(W - 1 - k) // lanes``, position ``(W - 1 - k) % lanes``).

    Read side ``r`` (:func:`rtl.common.word_read`): ``addr`` = a in cycle t gives pixels
    ``a * lanes .. a * lanes + lanes - 1`` in cycle t + 2 (latency
    :data:`rtl.common.LINE_READ_LATENCY`: the synchronous read and a register on the read data, as
    :class:`LeftLineMemory`), one word per cycle.

    Read during write: read-first; a read of the word being written returns the word before the
    write (in LUT RAM the read data register samples the old word at the write's clock edge; in a
    Virtex-4 block RAM the write port is in READ_FIRST mode).

    Reset: as :class:`LeftLineMemory`.

    Parameters
    ----------
    cfg : Config
        Line width and word width (``cfg.word_bits``).
    lanes : int, keyword-only
        Pixels per word (default ``cfg.lanes``); must divide the line width.
    """

    def __init__(self, cfg: Config, *, lanes: int | None = None):
        self._lanes = lanes = _check(cfg, lanes)
        if cfg.width % lanes:
            raise ValueError(f"lanes {lanes} must divide the line width {cfg.width}")
        self._cfg = cfg
        super().__init__({
            "i": In(strobe(word_layout(cfg))),
            "written": Out(1),
            "r": In(word_read(cfg, lanes)),
        })

    @property
    def lanes(self) -> int:
        return self._lanes

    def elaborate(self, platform):
        m = Module()
        cfg, lanes, pw = self._cfg, self._lanes, self._cfg.word_bits
        we, word, lane = _mirrored_writes(m, cfg, self.i, self.written, lanes)
        attrs = {"ram_style": right_memory_style(cfg, lanes, platform)}
        m.submodules.words = mem = memory.Memory(shape=unsigned(lanes * pw), depth=cfg.width // lanes,
                                                 init=[], attrs=attrs)
        wp = mem.write_port(granularity=pw)
        rp = mem.read_port()
        m.d.comb += [
            wp.addr.eq(word),
            wp.data.eq(Cat([self.i.payload.pixel] * lanes)),
            wp.en.eq(we if lane is None else Cat([we & _equals(lane, k) for k in range(lanes)])),
            rp.addr.eq(self.r.addr),
            self.r.data.eq(read_register(m, rp.data, "words_data")),
        ]
        return m
