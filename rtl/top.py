"""The stereo engine as the FPGA holds it (section 3.2, figure 4): two camera interfaces, the inline
smoothers, the double-buffered line memories, the scan-line engine, the host's random FIFO, and the
disparity out. Golden model: :func:`golden.frame.match_frame`."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal, unsigned
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config

from .census import Census
from .common import strobe
from .line_engine import LineEngine, disparity_layout
from .smoother import Smoother

__all__ = ["camera_layout", "output_layout", "Top"]

LINE_BITS = 16


def camera_layout(cfg: Config) -> data.StructLayout:
    """A camera pixel: ``first`` and ``last`` mark a line's ends, ``frame`` the first pixel of a frame."""
    return data.StructLayout({"pixel": unsigned(cfg.pixel_bits), "first": 1, "last": 1, "frame": 1})


def output_layout(cfg: Config) -> data.StructLayout:
    """One disparity beat: ``lanes`` pixels in camera order, the line and the beat within it."""
    return data.StructLayout({"pixels": disparity_layout(cfg), "line": unsigned(LINE_BITS),
                              "beat": range(cfg.width // cfg.lanes), "last": 1})


class Top(wiring.Component):
    """Two cameras in, the dense disparity out, line by line.

    Cameras: ``cam_left`` and ``cam_right`` carry one pixel per cycle each, in step (the left
    camera's marks count the lines: the line with ``frame`` is line 0). A line may start only while
    ``line_ready`` is high, i.e. one of the two line-memory pairs is free; a camera behind a frame
    buffer (the paper's board keeps images in SDRAM) is read out at that pace. Only the lines
    ``sel_start``, ``sel_start + sel_step``, ... below ``sel_stop`` are matched (a host register set,
    latched at each frame mark); the others pass the smoothers and are dropped.

    Host: ``rnd`` is the random FIFO's write port (the PowerPC's generator, golden/rng.py). When
    ``line_start`` pulses, the engine has emptied the FIFO for scan line ``line_index`` of the frame;
    the host writes that line's bytes from the next cycle on.

    Output: ``disp`` beats in camera order (beat j: camera pixels j*lanes .. j*lanes + lanes - 1 of
    line ``line``; ``last`` on the final beat), each pixel the disparity N in units of 1/spacing
    pixel, as golden.frame reports it times the spacing. ``line_done`` pulses with the last beat;
    ``line_cycles``, ``line_generations`` and ``line_best_cost`` describe that line.

    The segment GA seeds every matched line from the one matched before it, except the first of a
    frame.

    With ``match="census"`` a census block (:class:`rtl.census.Census`) behind each smoother turns
    the smoothed pixels into census codes, which the line memories hold instead.

    Latency: a selected line reaches the line memories 3 cycles behind the camera (the smoothers'
    latency; with the census blocks R + 1 = 5 more) and is started (``line_start``) once its last
    pixel is in and the engine is idle; its W/lanes beats end with ``line_done``, which
    ``line_cycles`` counts from ``line_start``. Measured on the motorcycle pair at 640 pixels and 20
    lanes (README): the paper's GA about 47,300 cycles per line with 100 generations (715 with an
    early stop after generation 1), the segment GA about 5,300 (median), i.e. 4.55 and 38.2 frames
    per second of 480 lines at 100 MHz.

    Throughput: one matched line per engine run; the next selected line is loaded into the other
    line-memory pair while one is matched, and ``line_ready`` paces the cameras. Dropped lines cost
    only their pixels' cycles. ``disp`` beats are consecutive, one per cycle, W/lanes per line.

    Reset: synchronous. The line count, the selection and the queue of lines waiting for the engine
    are cleared, both line-memory pairs are free and the engine is in IDLE; no line is selected before
    the first ``frame`` mark, which latches ``sel_stop`` and ``sel_step``.
    """

    def __init__(self, cfg: Config):
        self._cfg = cfg
        cam = camera_layout(cfg)
        super().__init__({
            "cam_left": In(strobe(cam)),
            "cam_right": In(strobe(cam)),
            "line_ready": Out(1),
            "sel_start": In(LINE_BITS), "sel_stop": In(LINE_BITS), "sel_step": In(LINE_BITS),
            "rnd": In(stream.Signature(unsigned(8))),
            "rnd_level": Out(range(cfg.fifo_depth + 1)),
            "rnd_almost_empty": Out(1),
            "line_start": Out(1),
            "line_index": Out(LINE_BITS),
            "disp": Out(strobe(output_layout(cfg))),
            "line_done": Out(1),
            "line_cycles": Out(32),
            "line_generations": Out(range(cfg.generations + 1)),
            "line_best_cost": Out(cfg.cost_bits),
            "busy": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        m.submodules.smooth_left = smooth_l = Smoother(cfg)
        m.submodules.smooth_right = smooth_r = Smoother(cfg)
        sl, sr = smooth_l, smooth_r  # what the line memories take: smoothed pixels, or their census
        if cfg.match == "census":
            m.submodules.census_left = sl = Census(cfg)
            m.submodules.census_right = sr = Census(cfg)
            wiring.connect(m, smooth_l.o, sl.i)
            wiring.connect(m, smooth_r.o, sr.i)
        m.submodules.engine = eng = LineEngine(cfg, banks=2, camera_order=True)
        wiring.connect(m, wiring.flipped(self.rnd), eng.rnd)
        for cam, smoother in ((self.cam_left, smooth_l), (self.cam_right, smooth_r)):
            m.d.comb += [smoother.i.valid.eq(cam.valid), smoother.i.payload.pixel.eq(cam.payload.pixel),
                         smoother.i.payload.first.eq(cam.payload.first),
                         smoother.i.payload.last.eq(cam.payload.last)]
        m.d.comb += [self.rnd_level.eq(eng.rnd_level), self.rnd_almost_empty.eq(eng.rnd_almost_empty),
                     self.line_ready.eq(eng.line_ready)]

        # ---- line numbers and the selection, decided as a line comes in --------------------------
        cam = self.cam_left
        new_line = cam.valid & cam.payload.first
        frame = cam.payload.frame
        count = Signal(LINE_BITS)     # index of the line coming in
        next_sel = Signal(LINE_BITS)  # the next line to be matched
        stop, step = Signal(LINE_BITS), Signal(LINE_BITS)
        fresh_frame = Signal()        # no line of this frame selected yet
        idx = Signal(LINE_BITS)
        want = Signal(LINE_BITS)
        hit = Signal()
        m.d.comb += [idx.eq(Mux(frame, 0, count + 1)), want.eq(Mux(frame, self.sel_start, next_sel)),
                     hit.eq((idx == want) & (idx < Mux(frame, self.sel_stop, stop)))]
        # lines between the camera and the engine: the smoothers' outputs trail their inputs, and
        # a selected line waits in its line-memory pair until the engine starts it (2 pairs)
        q_line = [Signal(LINE_BITS, name=f"q_line{k}") for k in range(3)]
        q_fresh = [Signal(name=f"q_fresh{k}") for k in range(3)]
        q_n = Signal(range(4))
        sel_q = Signal(2)  # selection of the lines entering the smoothers, oldest in bit 0
        sel_n = Signal(range(3))
        push, pop = Signal(), Signal()

        with m.If(new_line):
            m.d.sync += [count.eq(idx), next_sel.eq(Mux(hit, want + Mux(frame, self.sel_step, step), want))]
            with m.If(frame):
                m.d.sync += [stop.eq(self.sel_stop), step.eq(self.sel_step)]
            m.d.sync += fresh_frame.eq(Mux(hit, 0, frame | fresh_frame))
            m.d.comb += push.eq(hit)

        # the smoothers' output line is the oldest line whose selection is queued
        out_first = sl.o.valid & sl.o.payload.first
        keep = Signal()   # the current smoothed line goes into the line memories
        keep_now = Mux(out_first, sel_q[0], keep)
        with m.If(out_first):
            m.d.sync += keep.eq(sel_q[0])
        m.d.comb += [eng.left_pixels.valid.eq(sl.o.valid & keep_now),
                     eng.left_pixels.payload.eq(sl.o.payload),
                     eng.right_pixels.valid.eq(sr.o.valid & keep_now),
                     eng.right_pixels.payload.eq(sr.o.payload)]
        shifted, n_after = Signal(2), Signal(range(3))
        m.d.comb += [shifted.eq(Mux(out_first, sel_q >> 1, sel_q)),
                     n_after.eq(Mux(out_first, sel_n - 1, sel_n))]
        with m.If(new_line):
            m.d.sync += [sel_q.eq(shifted | Mux(hit, Mux(n_after == 0, 1, 2), 0)), sel_n.eq(n_after + 1)]
        with m.Elif(out_first):
            m.d.sync += [sel_q.eq(shifted), sel_n.eq(n_after)]

        # ---- start the engine on the oldest complete line ----------------------------------------
        start = Signal()
        m.d.comb += [start.eq(~eng.busy & (eng.lines_waiting != 0) & (q_n != 0)), pop.eq(start),
                     eng.start.eq(start), eng.seeded.eq(~q_fresh[0]), self.line_start.eq(start),
                     self.line_index.eq(q_line[0])]
        for k in range(3):
            nxt_line = q_line[k + 1] if k < 2 else q_line[k]
            nxt_fresh = q_fresh[k + 1] if k < 2 else q_fresh[k]
            slot = Mux(pop, q_n - 1, q_n)  # where a pushed entry lands
            with m.If(push & (slot == k)):
                m.d.sync += [q_line[k].eq(idx), q_fresh[k].eq(frame | fresh_frame)]
            with m.Elif(pop):
                m.d.sync += [q_line[k].eq(nxt_line), q_fresh[k].eq(nxt_fresh)]
        m.d.sync += q_n.eq(q_n + push - pop)

        # ---- out ----------------------------------------------------------------------------------
        line = Signal(LINE_BITS)
        beat = Signal(range(cfg.width // cfg.lanes))
        with m.If(start):
            m.d.sync += [line.eq(q_line[0]), beat.eq(0)]
        with m.If(eng.disp.valid):
            m.d.sync += beat.eq(beat + 1)
        m.d.comb += [
            self.disp.valid.eq(eng.disp.valid), self.disp.payload.pixels.eq(eng.disp.payload),
            self.disp.payload.line.eq(line), self.disp.payload.beat.eq(beat),
            self.disp.payload.last.eq(beat == cfg.width // cfg.lanes - 1),
            self.line_done.eq(eng.done), self.line_cycles.eq(eng.cycles),
            self.line_generations.eq(eng.generations), self.line_best_cost.eq(eng.best_cost),
            self.busy.eq(eng.busy),
        ]
        return m
