"""The board-level wrapper: the stereo engine (:class:`rtl.top.Top`) behind an interface narrow enough
for package pins, and the XC4VFX60 platform whose pins are named placeholders.

The Top's ports suit an on-chip bus (section 3.2, figure 4: the engine is a pcore beside the PowerPC
and the SDRAM frame buffer): a 262-bit disparity beat, a 48-bit line selection, per-line statistics,
447 bits in all. :class:`Board` keeps the camera and host ports and narrows the rest:

* the disparity leaves as a packet of 16-bit words per matched line (:class:`LineSerialiser`),
  one word per clock with back-pressure, carrying the line number and the line's statistics too;
* the line selection is loaded through a 2-pin shift register (:class:`SelectRegister`), reset to
  all lines;
* ``rnd_level`` (the host's ``rnd_almost_empty`` is enough) is not brought out.

:class:`BoardPins` connects a :class:`Board` to the resources of :class:`FX60Platform`, whose pins are
placeholders (``TBD_...``): this repository does not have the Helios pin-out, and invented ball names
would make a bitstream that drives the wrong pins. ``docs/flow.md`` lists them.
"""

from __future__ import annotations

from amaranth.build import Clock, Pins, Resource, Subsignal
from amaranth.hdl import Cat, Elaboratable, Module, Signal, unsigned
from amaranth.lib import data, io, stream, wiring
from amaranth.lib.fifo import SyncFIFOBuffered
from amaranth.lib.wiring import In, Out
from amaranth.vendor import XilinxPlatform

from golden.config import Config

from .common import strobe
from .line_engine import disparity_layout
from .top import LINE_BITS, Top, camera_layout, host_ports, output_layout

#: The Top's host ports the board brings out (``rnd_level`` stays inside).
HOST_PORTS = ("rnd", "rnd_almost_empty", "line_start", "line_index")

__all__ = ["WORD_BITS", "SEL_BITS", "packet_layout", "packet_words", "sel_reset", "LineSerialiser",
           "SelectRegister", "Board", "FX60Platform", "BoardPins", "PACKAGE_IO", "placeholder_pins"]

#: Width of an output word.
WORD_BITS = 16
#: The line selection register: sel_start, sel_stop, sel_step (16 bits each, sel_start on top).
SEL_BITS = 3 * LINE_BITS
#: User I/O pins of the XC4VFX60's packages (Xilinx DS112, table 1).
PACKAGE_IO = {"ff672": 352, "ff1152": 576}


def packet_layout() -> data.StructLayout:
    """An output word: ``first`` on a packet's header word, ``last`` on its final word."""
    return data.StructLayout({"data": unsigned(WORD_BITS), "first": 1, "last": 1})


def packet_words(cfg: Config) -> int:
    """Words per packet: the line number, ``width`` disparities, cycles (2), generations, cost (2)."""
    return 1 + cfg.width + 5


def sel_reset(cfg: Config) -> int:
    """The selection register after reset: every line (start 0, stop ``height``, step 1)."""
    return (0 << 2 * LINE_BITS) | (cfg.height << LINE_BITS) | 1


def _check(cfg: Config, lines) -> None:
    if not isinstance(cfg, Config):
        raise TypeError(f"cfg must be a golden.config.Config, not {cfg!r}")
    if not isinstance(lines, int) or isinstance(lines, bool) or lines < 2:
        raise ValueError(f"lines must be an integer of at least 2, not {lines!r}")
    if cfg.disparity_bits > WORD_BITS:
        raise ValueError(f"a {cfg.disparity_bits}-bit disparity does not fit a {WORD_BITS}-bit word")
    if cfg.cost_bits > 2 * WORD_BITS or cfg.generations.bit_length() > WORD_BITS:
        raise ValueError(f"the line statistics (a {cfg.cost_bits}-bit cost, {cfg.generations} "
                         f"generations) do not fit their {WORD_BITS}-bit words")


class LineSerialiser(wiring.Component):
    """The Top's disparity beats and line statistics as one packet of 16-bit words per line.

    Input: ``i`` (:mod:`amaranth.lib.stream`) takes the Top's ``disp`` beats (``lanes`` pixels each,
    camera order); ``done`` pulses when a line's last beat is taken, when ``cycles``, ``generations``
    and ``best_cost`` describe that line and ``i.payload.line`` is its number. ``i.ready`` is high
    while the FIFOs below have room for the beat (and, on a line's last beat, for its statistics),
    so no beat and no line end is ever lost: a consumer that falls behind by more than the buffer
    holds the Top (its engines wait in OUT, then its cameras).

    Output: ``o`` (:mod:`amaranth.lib.stream`, :func:`packet_layout`) sends per line, in order: the
    line number (``first``); the disparity of camera pixels 0 .. width-1, signed, sign-extended to 16
    bits, in units of 1/spacing pixel; ``cycles`` low and high half; ``generations``; ``best_cost``
    low and high half (``last``). :func:`packet_words` words in all. ``valid`` does not wait for
    ``ready``; a word is taken when both are high, at most one per cycle.

    Latency: an idle serialiser offers a line's header 2 cycles after its ``done``; while ``ready``
    stays high the packet's words follow on consecutive cycles, and the next packet's header right
    after the last word if that line is complete.

    Buffering: ``lines`` whole lines (beats in block RAM, statistics in a small FIFO), so a consumer
    may fall that far behind before it holds the Top. The cameras deliver at most one line per
    ``width`` cycles and a packet takes ``width + 6``, so a consumer taking a word every cycle falls
    behind by 6 cycles per line at most, 2,880 cycles over a 480-line frame, well inside the buffer;
    the engine's own time per line is longer still.
    """

    def __init__(self, cfg: Config, *, lines: int = 16):
        _check(cfg, lines)
        self._cfg = cfg
        self._lines = lines
        super().__init__({
            "i": In(stream.Signature(output_layout(cfg))),
            "done": In(1),
            "cycles": In(32),
            "generations": In(range(cfg.generations + 1)),
            "best_cost": In(cfg.cost_bits),
            "o": Out(stream.Signature(packet_layout())),
        })

    @property
    def lines(self) -> int:
        return self._lines

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        beats = cfg.width // cfg.lanes
        beat_layout = disparity_layout(cfg)
        meta_layout = data.StructLayout({"line": unsigned(LINE_BITS), "cycles": 32,
                                         "generations": range(cfg.generations + 1),
                                         "best_cost": unsigned(cfg.cost_bits)})
        m.submodules.beats = bf = SyncFIFOBuffered(width=beat_layout.size, depth=self._lines * beats)
        m.submodules.meta = mf = SyncFIFOBuffered(width=meta_layout.size, depth=self._lines)

        # a beat needs room for itself, a line's last beat room for the line's statistics too
        m.d.comb += [self.i.ready.eq(bf.w_rdy & (mf.w_rdy | ~self.i.payload.last)),
                     bf.w_data.eq(self.i.payload.pixels.as_value()), bf.w_en.eq(self.i.valid & self.i.ready),
                     mf.w_data.eq(Cat(self.i.payload.line, self.cycles, self.generations, self.best_cost)),
                     mf.w_en.eq(self.done)]

        beat = data.View(beat_layout, bf.r_data)
        meta = data.View(meta_layout, mf.r_data)
        px = Signal(range(cfg.lanes))   # pixel of the head beat sent next
        nbeat = Signal(range(beats))    # beats of this line sent
        k = Signal(range(5))            # statistics word sent next
        stats = [meta.cycles[:WORD_BITS], meta.cycles[WORD_BITS:], meta.generations,
                 meta.best_cost[:WORD_BITS], meta.best_cost[WORD_BITS:]]
        o = self.o
        take = o.valid & o.ready
        with m.FSM():
            with m.State("Header"):
                m.d.comb += [o.valid.eq(mf.r_rdy), o.payload.data.eq(meta.line), o.payload.first.eq(1)]
                with m.If(take):
                    m.d.sync += [px.eq(0), nbeat.eq(0)]
                    m.next = "Pixels"
            with m.State("Pixels"):
                m.d.comb += [o.valid.eq(bf.r_rdy), o.payload.data.eq(beat[px].as_signed())]
                with m.If(take):
                    m.d.sync += px.eq(px + 1)
                    with m.If(px == cfg.lanes - 1):
                        m.d.comb += bf.r_en.eq(1)
                        m.d.sync += [px.eq(0), nbeat.eq(nbeat + 1)]
                        with m.If(nbeat == beats - 1):
                            m.d.sync += k.eq(0)
                            m.next = "Stats"
            with m.State("Stats"):
                m.d.comb += [o.valid.eq(1), o.payload.last.eq(k == len(stats) - 1)]
                with m.Switch(k):
                    for j, word in enumerate(stats):
                        with m.Case(j):
                            m.d.comb += o.payload.data.eq(word)
                with m.If(take):
                    m.d.sync += k.eq(k + 1)
                    with m.If(k == len(stats) - 1):
                        m.d.comb += mf.r_en.eq(1)
                        m.next = "Header"
        return m


class SelectRegister(wiring.Component):
    """The Top's line selection as a 48-bit shift register loaded through two pins.

    While ``shift`` is high, each clock shifts ``data`` in at the bottom: sending sel_start, sel_stop
    and sel_step (16 bits each), most significant bit first, leaves them in ``start``, ``stop`` and
    ``step``. Reset (synchronous): :func:`sel_reset`, every line of the frame.
    """

    def __init__(self, cfg: Config):
        self._cfg = cfg
        super().__init__({"shift": In(1), "data": In(1), "start": Out(LINE_BITS), "stop": Out(LINE_BITS),
                          "step": Out(LINE_BITS)})

    def elaborate(self, platform):
        m = Module()
        word = Signal(SEL_BITS, init=sel_reset(self._cfg))
        with m.If(self.shift):
            m.d.sync += word.eq(Cat(self.data, word[:-1]))
        m.d.comb += [self.step.eq(word[:LINE_BITS]), self.stop.eq(word[LINE_BITS:2 * LINE_BITS]),
                     self.start.eq(word[2 * LINE_BITS:])]
        return m


class Board(wiring.Component):
    """:class:`rtl.top.Top` with the ports a board brings to pins (78 with the clock and reset).

    Kept from the Top as they are: ``cam_left``, ``cam_right``, ``line_ready`` (the camera side,
    behind the board's frame buffer), ``rnd``, ``rnd_almost_empty``, ``line_start``, ``line_index``
    (the host's random-byte FIFO and the line whose bytes it must write) and ``busy``.

    ``out``: the packet stream of :class:`LineSerialiser` (``lines`` lines of buffering; a consumer
    further behind holds the Top, and nothing is lost).

    ``sel_shift``, ``sel_data``: the :class:`SelectRegister` (sel_start, sel_stop, sel_step, most
    significant bit first; reset: every line). The Top reads it at each frame mark, so a change takes
    effect at the next frame.
    """

    def __init__(self, cfg: Config, *, lines: int = 16):
        self._cfg = cfg
        self._lines = lines
        _check(cfg, lines)
        cam = camera_layout(cfg)
        super().__init__({
            "cam_left": In(strobe(cam)),
            "cam_right": In(strobe(cam)),
            "line_ready": Out(1),
            **{name: host_ports(cfg)[name] for name in HOST_PORTS},
            "sel_shift": In(1),
            "sel_data": In(1),
            "out": Out(stream.Signature(packet_layout())),
            "busy": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        m.submodules.top = top = Top(cfg)
        m.submodules.ser = ser = LineSerialiser(cfg, lines=self._lines)
        for name in ("cam_left", "cam_right"):
            wiring.connect(m, wiring.flipped(getattr(self, name)), getattr(top, name))
        for ours, theirs in [(self.rnd, top.rnd)] if cfg.engines == 1 else zip(self.rnd, top.rnd):
            wiring.connect(m, wiring.flipped(ours), theirs)
        m.d.comb += [self.line_ready.eq(top.line_ready), self.busy.eq(top.busy)]
        for name in ("rnd_almost_empty", "line_start", "line_index"):  # arrays with several engines
            ours, theirs = getattr(self, name), getattr(top, name)
            pairs = [(ours, theirs)] if cfg.engines == 1 else zip(ours, theirs)
            m.d.comb += [a.eq(b) for a, b in pairs]

        m.submodules.sel = sel = SelectRegister(cfg)
        m.d.comb += [sel.shift.eq(self.sel_shift), sel.data.eq(self.sel_data), top.sel_start.eq(sel.start),
                     top.sel_stop.eq(sel.stop), top.sel_step.eq(sel.step)]

        wiring.connect(m, top.disp, ser.i)
        m.d.comb += [ser.done.eq(top.line_done), ser.cycles.eq(top.line_cycles),
                     ser.generations.eq(top.line_generations), ser.best_cost.eq(top.line_best_cost)]
        wiring.connect(m, ser.o, wiring.flipped(self.out))
        return m


def _pins(prefix: str, n: int, dir: str) -> Pins:
    names = [prefix] if n == 1 else [f"{prefix}{k}" for k in range(n)]
    return Pins(" ".join(names), dir=dir)


def _cam(number: int, side: str, cfg_pixel_bits: int) -> Resource:
    p = f"TBD_CAM{side}_"
    return Resource("camera", number,
                    Subsignal("pixel", _pins(p + "D", cfg_pixel_bits, "i")),
                    Subsignal("valid", _pins(p + "VALID", 1, "i")),
                    Subsignal("first", _pins(p + "FIRST", 1, "i")),
                    Subsignal("last", _pins(p + "LAST", 1, "i")),
                    Subsignal("frame", _pins(p + "FRAME", 1, "i")))


def _engine_host(e: int) -> Resource:
    """The random-FIFO pins of line engine ``e`` >= 1 (issue 17; engine 0's are in ``host``)."""
    p = f"TBD_E{e}_"
    return Resource("host_rnd", e,
                    Subsignal("rnd_data", _pins(p + "RND_D", 8, "i")),
                    Subsignal("rnd_valid", _pins(p + "RND_VALID", 1, "i")),
                    Subsignal("rnd_ready", _pins(p + "RND_READY", 1, "o")),
                    Subsignal("rnd_almost_empty", _pins(p + "RND_AEMPTY", 1, "o")),
                    Subsignal("line_start", _pins(p + "LINE_START", 1, "o")),
                    Subsignal("line_index", _pins(p + "LINE_IDX", LINE_BITS, "o")))


def _resources(pixel_bits: int, engines: int = 1) -> list:
    return [*(_engine_host(e) for e in range(1, engines)),
        Resource("clk100", 0, _pins("TBD_CLK100", 1, "i"), Clock(100e6)),
        Resource("rst", 0, _pins("TBD_RST", 1, "i")),
        _cam(0, "L", pixel_bits),
        _cam(1, "R", pixel_bits),
        Resource("line_ready", 0, _pins("TBD_LINE_READY", 1, "o")),
        Resource("host", 0,
                 Subsignal("rnd_data", _pins("TBD_RND_D", 8, "i")),
                 Subsignal("rnd_valid", _pins("TBD_RND_VALID", 1, "i")),
                 Subsignal("rnd_ready", _pins("TBD_RND_READY", 1, "o")),
                 Subsignal("rnd_almost_empty", _pins("TBD_RND_AEMPTY", 1, "o")),
                 Subsignal("line_start", _pins("TBD_LINE_START", 1, "o")),
                 Subsignal("line_index", _pins("TBD_LINE_IDX", LINE_BITS, "o")),
                 Subsignal("sel_shift", _pins("TBD_SEL_SHIFT", 1, "i")),
                 Subsignal("sel_data", _pins("TBD_SEL_DATA", 1, "i")),
                 Subsignal("busy", _pins("TBD_BUSY", 1, "o"))),
        Resource("out", 0,
                 Subsignal("data", _pins("TBD_OUT_D", WORD_BITS, "o")),
                 Subsignal("valid", _pins("TBD_OUT_VALID", 1, "o")),
                 Subsignal("ready", _pins("TBD_OUT_READY", 1, "i")),
                 Subsignal("first", _pins("TBD_OUT_FIRST", 1, "o")),
                 Subsignal("last", _pins("TBD_OUT_LAST", 1, "o"))),
    ]


class FX60Platform(XilinxPlatform):
    """An XC4VFX60 in the FF672 package, speed grade -10, built with ISE; every pin a placeholder.

    FF672 (352 user I/Os) is the smaller of the device's two packages and holds the board's 78 pins;
    -10 is the slowest speed grade, so a design that meets 100 MHz there meets it on any FX60. Both
    are our choices, not facts about the Helios board. The pins are named ``TBD_<signal><bit>``, which
    are no sites of the device; no I/O standard is set (ISE's default is LVCMOS25). Both depend on
    the board and must be filled in (an edited .ucf, or ``add_constraints``) before implementation.
    """

    device = "xc4vfx60"
    package = "ff672"
    speed = "10"
    default_clk = "clk100"
    default_rst = "rst"

    resources = []   # per instance: the camera buses follow cfg.pixel_bits
    connectors = []

    def __init__(self, cfg: Config):
        self.resources = _resources(cfg.pixel_bits, cfg.engines)
        super().__init__(toolchain="ISE")


def placeholder_pins(cfg: Config) -> list[tuple[str, str, str]]:
    """(placeholder pin, resource.subsignal, direction) of every pin of :class:`FX60Platform`."""
    out = []
    for res in _resources(cfg.pixel_bits, cfg.engines):
        items = [(res.name, res.ios[0])] if not isinstance(res.ios[0], Subsignal) else \
            [(f"{res.name}{res.number}.{s.name}", s.ios[0]) for s in res.ios]
        for where, pins in items:
            out += [(name, where, pins.dir) for name in pins.names]
    return out


class BoardPins(Elaboratable):
    """A :class:`Board` wired to the resources of :class:`FX60Platform` through plain I/O buffers
    (``amaranth.lib.io.Buffer``, no I/O registers: the ``rnd`` and ``out`` handshakes are
    combinational, as on the :class:`Board`)."""

    def __init__(self, cfg: Config, *, lines: int = 16):
        self._cfg = cfg
        self._lines = lines

    def elaborate(self, platform):
        m = Module()
        m.submodules.board = b = Board(self._cfg, lines=self._lines)

        def buf(port, direction, name):
            m.submodules[name] = buffer = io.Buffer(direction, port)
            return buffer.i if direction == "i" else buffer.o

        host = platform.request("host", 0, dir="-")
        out = platform.request("out", 0, dir="-")
        for k, cam in enumerate((b.cam_left, b.cam_right)):
            pins = platform.request("camera", k, dir="-")
            m.d.comb += [cam.valid.eq(buf(pins.valid, "i", f"cam{k}_valid")),
                         cam.payload.pixel.eq(buf(pins.pixel, "i", f"cam{k}_pixel")),
                         cam.payload.first.eq(buf(pins.first, "i", f"cam{k}_first")),
                         cam.payload.last.eq(buf(pins.last, "i", f"cam{k}_last")),
                         cam.payload.frame.eq(buf(pins.frame, "i", f"cam{k}_frame"))]
        one = self._cfg.engines == 1
        for e in range(self._cfg.engines):  # issue 17: engine e >= 1 on its own host_rnd pins
            pins, sfx = (host, "") if e == 0 else (platform.request("host_rnd", e, dir="-"), f"_e{e}")
            rnd, aempty, start, index = ((b.rnd, b.rnd_almost_empty, b.line_start, b.line_index) if one else
                                         (b.rnd[e], b.rnd_almost_empty[e], b.line_start[e], b.line_index[e]))
            m.d.comb += [
                rnd.payload.eq(buf(pins.rnd_data, "i", "rnd_data" + sfx)),
                rnd.valid.eq(buf(pins.rnd_valid, "i", "rnd_valid" + sfx)),
                buf(pins.rnd_ready, "o", "rnd_ready" + sfx).eq(rnd.ready),
                buf(pins.rnd_almost_empty, "o", "rnd_almost_empty" + sfx).eq(aempty),
                buf(pins.line_start, "o", "line_start" + sfx).eq(start),
                buf(pins.line_index, "o", "line_index" + sfx).eq(index),
            ]
        m.d.comb += [
            buf(platform.request("line_ready", 0, dir="-"), "o", "line_ready").eq(b.line_ready),
            b.sel_shift.eq(buf(host.sel_shift, "i", "sel_shift")),
            b.sel_data.eq(buf(host.sel_data, "i", "sel_data")),
            buf(host.busy, "o", "busy").eq(b.busy),
            buf(out.data, "o", "out_data").eq(b.out.payload.data),
            buf(out.valid, "o", "out_valid").eq(b.out.valid),
            b.out.ready.eq(buf(out.ready, "i", "out_ready")),
            buf(out.first, "o", "out_first").eq(b.out.payload.first),
            buf(out.last, "o", "out_last").eq(b.out.payload.last),
        ]
        return m
