"""The stereo engine as the FPGA holds it (section 3.2, figure 4): two camera interfaces, the inline
smoothers, the double-buffered line memories, the scan-line engine, the host's random FIFO, and the
disparity out. Golden model: :func:`golden.frame.match_frame`."""

from __future__ import annotations

from amaranth.hdl import Array, Cat, Module, Mux, Signal, unsigned
from amaranth.lib import data, stream, wiring
from amaranth.lib.fifo import SyncFIFO
from amaranth.lib.wiring import In, Out

from golden.config import Config

from .census import Census
from .common import strobe
from .line_engine import LineEngine, disparity_layout
from .smoother import Smoother

__all__ = ["host_ports", "camera_layout", "output_layout", "out_fifo_depth", "OUT_LATENCY", "Top"]

LINE_BITS = 16

#: Beats of the output FIFO besides one whole line: an engine may start a line's beats while the
#: tail of the line before (at most this many beats) still waits for the consumer.
OUT_SLACK = 4

#: Cycles from a beat on an engine's output to the same beat on ``disp`` (the output FIFO's write
#: and its first-word-fall-through read): the frame's last beat leaves this much later.
OUT_LATENCY = 1


def host_ports(cfg: Config) -> dict:
    """The host's ports of the Top: the random FIFO's write port, its level, and the line whose
    bytes it wants; with ``cfg.engines`` > 1 (issue 17) each of them an array, element e the
    engine e's (every engine has its own FIFO, which the host fills with its line's stream)."""
    ports = {
        "rnd": In(stream.Signature(unsigned(8))),
        "rnd_level": Out(range(cfg.fifo_depth + 1)),
        "rnd_almost_empty": Out(1),
        "line_start": Out(1),
        "line_index": Out(LINE_BITS),
    }
    if cfg.engines > 1:
        ports = {name: member.array(cfg.engines) for name, member in ports.items()}
    return ports


def camera_layout(cfg: Config) -> data.StructLayout:
    """A camera pixel: ``first`` and ``last`` mark a line's ends, ``frame`` the first pixel of a frame."""
    return data.StructLayout({"pixel": unsigned(cfg.pixel_bits), "first": 1, "last": 1, "frame": 1})


def out_fifo_depth(cfg: Config) -> int:
    """Beats the Top's output FIFO holds: one line's W/lanes and :data:`OUT_SLACK` more."""
    return cfg.width // cfg.lanes + OUT_SLACK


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

    Output: ``disp`` (:mod:`amaranth.lib.stream`: ``valid``, ``ready``, ``payload``) beats in camera
    order (beat j: camera pixels j*lanes .. j*lanes + lanes - 1 of line ``line``; ``last`` on the
    final beat), each pixel the disparity N in units of 1/spacing pixel, as golden.frame reports it
    times the spacing. A beat is taken when ``valid`` and ``ready`` are both high. ``line_done``
    pulses when the last beat of a line is taken; ``line_cycles``, ``line_generations`` and
    ``line_best_cost`` describe that line.

    Back-pressure (issue 18): the beats pass an output FIFO of :func:`out_fifo_depth` beats (one line
    and :data:`OUT_SLACK`), and an engine starts sending a line only while the FIFO has room for all
    of it. A consumer that holds ``ready`` low keeps the matched lines in their engines' OUT step,
    then the cameras (``line_ready``): it changes when results leave, never a result, and no beat is
    ever dropped.

    The segment GA seeds every matched line from the one matched before it, except the first of a
    frame.

    Several line engines (``cfg.engines`` > 1, the paper preset's 3; issue 17): the matched lines go
    to the engines in turn, each with its own line memories and random FIFO; the host ports
    (``rnd``, ``rnd_level``, ``rnd_almost_empty``, ``line_start``, ``line_index``) are then arrays,
    element e engine e's, and the host writes line ``line_index[e]``'s bytes into ``rnd[e]`` after
    ``line_start[e]``. The engines take turns on ``disp`` (a whole line each), so lines may leave out
    of order; ``line``, ``line_done`` and the statistics belong to the line on ``disp``. A line's
    result is the same on any engine. ``line_ready`` is the free pair of the engine the next
    matched line goes to; ``busy``: any engine is matching. One engine is the case E = 1 of the
    same logic (its host ports are then single ports, not arrays of one).

    With ``match="census"`` a census block (:class:`rtl.census.Census`) behind each smoother turns
    the smoothed pixels into census codes, which the line memories hold instead; with
    ``match="census_ssd"`` the line memories hold each smoothed pixel with its code, in words of
    ``cfg.word_bits`` (16 bits for 8-bit pixels).

    Latency: a selected line reaches the line memories 3 cycles behind the camera (the smoothers'
    latency; with the census blocks R + 1 = 5 more) and is started (``line_start``) once its last
    pixel is in and the engine is idle; its W/lanes beats leave the engine with its ``done``, which
    ``line_cycles`` counts from ``line_start``, and reach ``disp`` :data:`OUT_LATENCY` cycle later
    while ``ready`` is high. Measured on the motorcycle pair at 640 pixels and 20
    lanes (README): the paper's GA about 47,300 cycles per line with 100 generations (715 with an
    early stop after generation 1), the segment GA about 5,300 (median), i.e. 4.55 (one engine; 13.6
    on the paper preset's three) and 38.2 frames per second of 480 lines at 100 MHz. With several
    engines a line may also wait in its engine's OUT for its turn on ``disp``, and under
    back-pressure for room in the output FIFO; ``line_cycles`` includes those waits.

    Throughput: one matched line per engine run (with ``cfg.engines`` engines, that many at once:
    the paper mode's frame is about 480 / engines times its median line); the next selected line is
    loaded into the other line-memory pair while one is matched, and ``line_ready`` paces the
    cameras. Dropped lines cost only their pixels' cycles. While ``ready`` stays high, ``disp``
    beats are consecutive, one per cycle, W/lanes per line.

    Reset: synchronous. The line count, the selection and the queue of lines waiting for the engine
    are cleared, the output FIFOs are empty, both line-memory pairs are free and the engine is in
    IDLE; no line is selected before
    the first ``frame`` mark, which latches ``sel_stop`` and ``sel_step``.
    """

    def __init__(self, cfg: Config):
        self._cfg = cfg
        cam = camera_layout(cfg)
        # issue 17: with cfg.engines > 1 the host ports are arrays, one element per engine
        host = host_ports(cfg)
        super().__init__({
            "cam_left": In(strobe(cam)),
            "cam_right": In(strobe(cam)),
            "line_ready": Out(1),
            "sel_start": In(LINE_BITS), "sel_stop": In(LINE_BITS), "sel_step": In(LINE_BITS),
            **host,
            "disp": Out(stream.Signature(output_layout(cfg))),
            "line_done": Out(1),
            "line_cycles": Out(32),
            "line_generations": Out(range(cfg.generations + 1)),
            "line_best_cost": Out(cfg.cost_bits),
            "busy": Out(1),
        })

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        n_eng = cfg.engines
        sl, sr = self._front_end(m)
        engs = []
        for e in range(n_eng):
            eng = LineEngine(cfg, banks=2, camera_order=True, out_hold=True)
            m.submodules["engine" if n_eng == 1 else f"engine{e}"] = eng
            engs.append(eng)
            wiring.connect(m, wiring.flipped(self._host("rnd", e)), eng.rnd)
            m.d.comb += [self._host("rnd_level", e).eq(eng.rnd_level),
                         self._host("rnd_almost_empty", e).eq(eng.rnd_almost_empty)]

        def next_engine(e):
            return Mux(e == n_eng - 1, 0, e + 1)

        def engine_index(name):  # an engine number; one bit (always 0) for one engine, not zero bits
            return Signal(range(max(n_eng, 2)), name=name)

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
        push = Signal()
        with m.If(new_line):
            m.d.sync += [count.eq(idx), next_sel.eq(Mux(hit, want + Mux(frame, self.sel_step, step), want))]
            with m.If(frame):
                m.d.sync += [stop.eq(self.sel_stop), step.eq(self.sel_step)]
            m.d.sync += fresh_frame.eq(Mux(hit, 0, frame | fresh_frame))
            m.d.comb += push.eq(hit)

        # the engine the next matched line goes to (camera side); the cameras wait for its free pair
        tgt = engine_index("tgt")
        with m.If(push):
            m.d.sync += tgt.eq(next_engine(tgt))
        m.d.comb += self.line_ready.eq(Array(eng.line_ready for eng in engs)[tgt])

        # the smoothers' output line is the oldest line whose selection is queued; it goes to the
        # engine of that selection (the lines leave the smoothers in the order they came in, so a
        # second pointer follows the first)
        out_first = sl.o.valid & sl.o.payload.first
        sel_q = Signal(2)  # selection of the lines entering the smoothers, oldest in bit 0
        sel_n = Signal(range(3))
        keep = Signal()    # the current smoothed line goes into the line memories
        keep_now = Mux(out_first, sel_q[0], keep)
        wr_ptr = engine_index("wr_ptr")  # the engine of the next kept line (smoother side)
        wr_eng = engine_index("wr_eng")  # the engine of the line leaving the smoothers
        wr_now = Mux(out_first, wr_ptr, wr_eng)
        with m.If(out_first):
            m.d.sync += keep.eq(sel_q[0])
            with m.If(sel_q[0]):
                m.d.sync += [wr_eng.eq(wr_ptr), wr_ptr.eq(next_engine(wr_ptr))]
        for e, eng in enumerate(engs):
            mine = keep_now & (wr_now == e)
            m.d.comb += [eng.left_pixels.valid.eq(sl.o.valid & mine),
                         eng.left_pixels.payload.eq(sl.o.payload),
                         eng.right_pixels.valid.eq(sr.o.valid & mine),
                         eng.right_pixels.payload.eq(sr.o.payload)]
        shifted, n_after = Signal(2), Signal(range(3))
        m.d.comb += [shifted.eq(Mux(out_first, sel_q >> 1, sel_q)),
                     n_after.eq(Mux(out_first, sel_n - 1, sel_n))]
        with m.If(new_line):
            m.d.sync += [sel_q.eq(shifted | Mux(hit, Mux(n_after == 0, 1, 2), 0)), sel_n.eq(n_after + 1)]
        with m.Elif(out_first):
            m.d.sync += [sel_q.eq(shifted), sel_n.eq(n_after)]

        # ---- per engine: the queue of its lines (at most 3: two line-memory pairs and the one in
        # the smoothers), the start on its oldest complete line, the host's line -----------------
        eng_line = []   # the line each engine matches (for its output beats)
        for e, eng in enumerate(engs):
            pre = "" if n_eng == 1 else f"e{e}_"
            q_line = [Signal(LINE_BITS, name=f"{pre}q_line{k}") for k in range(3)]
            q_fresh = [Signal(name=f"{pre}q_fresh{k}") for k in range(3)]
            q_n = Signal(range(4), name=f"{pre}q_n")
            e_push = push & (tgt == e)
            start = Signal(name=f"{pre}start")
            m.d.comb += [start.eq(~eng.busy & (eng.lines_waiting != 0) & (q_n != 0)), eng.start.eq(start),
                         # the segment GA seeds a line from the one matched before it on the same
                         # engine; with several engines (Config refuses seed_prev_line) never
                         eng.seeded.eq(~q_fresh[0] if n_eng == 1 else 0),
                         self._host("line_start", e).eq(start), self._host("line_index", e).eq(q_line[0])]
            for k in range(3):
                nxt_line = q_line[k + 1] if k < 2 else q_line[k]
                nxt_fresh = q_fresh[k + 1] if k < 2 else q_fresh[k]
                slot = Mux(start, q_n - 1, q_n)  # where a pushed entry lands
                with m.If(e_push & (slot == k)):
                    m.d.sync += [q_line[k].eq(idx), q_fresh[k].eq(frame | fresh_frame)]
                with m.Elif(start):
                    m.d.sync += [q_line[k].eq(nxt_line), q_fresh[k].eq(nxt_fresh)]
            m.d.sync += q_n.eq(q_n + e_push - start)
            line = Signal(LINE_BITS, name=f"{pre}line")
            with m.If(start):
                m.d.sync += line.eq(q_line[0])
            eng_line.append(line)

        self._out(m, engs, eng_line)
        m.d.comb += self.busy.eq(Cat(eng.busy for eng in engs).any())
        return m

    def _front_end(self, m):
        """The cameras into the smoothers and, with the census codes (``cfg.uses_census``), the census
        blocks behind them; returns the (left, right) blocks whose ``o`` streams feed the line memories."""
        cfg = self._cfg
        m.submodules.smooth_left = smooth_l = Smoother(cfg)
        m.submodules.smooth_right = smooth_r = Smoother(cfg)
        sl, sr = smooth_l, smooth_r  # what the line memories take: smoothed pixels, or their census
        if cfg.uses_census:  # match "census" or "census_ssd"
            m.submodules.census_left = sl = Census(cfg)
            m.submodules.census_right = sr = Census(cfg)
            wiring.connect(m, smooth_l.o, sl.i)
            wiring.connect(m, smooth_r.o, sr.i)
        for cam, smoother in ((self.cam_left, smooth_l), (self.cam_right, smooth_r)):
            m.d.comb += [smoother.i.valid.eq(cam.valid), smoother.i.payload.pixel.eq(cam.payload.pixel),
                         smoother.i.payload.first.eq(cam.payload.first),
                         smoother.i.payload.last.eq(cam.payload.last)]
        return sl, sr

    def _host(self, name: str, e: int):
        """Host port ``name`` of engine ``e`` (an array element with several engines)."""
        port = getattr(self, name)
        return port if self._cfg.engines == 1 else port[e]

    def _out(self, m, engs, eng_line):
        """The output: the engines take turns (the lowest waiting one first, a whole line at a time)
        and write their beats into the output FIFO, which ``disp`` reads; an engine is let out of
        OUT's first step only while the FIFO has room for its whole line and the statistics FIFO for
        its statistics, so back-pressure on ``disp`` holds the engines in OUT and never drops a
        beat."""
        cfg = self._cfg
        n_eng = len(engs)
        beats_per_line = cfg.width // cfg.lanes
        out_layout = output_layout(cfg)
        stats_layout = data.StructLayout({"cycles": 32, "generations": range(cfg.generations + 1),
                                          "best_cost": unsigned(cfg.cost_bits)})
        depth = out_fifo_depth(cfg)
        m.submodules.out_fifo = fifo = SyncFIFO(width=out_layout.size, depth=depth)
        m.submodules.stats_fifo = sfifo = SyncFIFO(width=stats_layout.size,
                                                   depth=-(-depth // beats_per_line) + 1)

        out_busy = Signal()
        owner = Signal(range(max(n_eng, 2)))  # one bit (always 0) for one engine, not zero bits
        grant = Signal(range(max(n_eng, 2)))
        requests = Signal(n_eng)
        m.d.comb += requests.eq(Cat(eng.out_request for eng in engs))
        for e in reversed(range(n_eng)):
            with m.If(requests[e]):
                m.d.comb += grant.eq(e)
        room = (fifo.w_level <= depth - beats_per_line) & sfifo.w_rdy
        give = ~out_busy & (requests != 0) & room
        for e, eng in enumerate(engs):
            m.d.comb += eng.out_hold.eq(~(give & (grant == e)))
        beat = Signal(range(beats_per_line))
        done = Array(eng.done for eng in engs)[owner] & out_busy
        with m.If(give):
            m.d.sync += [out_busy.eq(1), owner.eq(grant), beat.eq(0)]
        with m.Elif(done):
            m.d.sync += out_busy.eq(0)
        valid = Array(eng.disp.valid for eng in engs)[owner] & out_busy
        with m.If(valid):
            m.d.sync += beat.eq(beat + 1)
        pick = Array(engs)[owner]
        w_beat = data.View(out_layout, fifo.w_data)
        w_stats = data.View(stats_layout, sfifo.w_data)
        m.d.comb += [
            fifo.w_en.eq(valid), w_beat.pixels.eq(pick.disp.payload), w_beat.line.eq(Array(eng_line)[owner]),
            w_beat.beat.eq(beat), w_beat.last.eq(beat == beats_per_line - 1),
            sfifo.w_en.eq(done), w_stats.cycles.eq(pick.cycles), w_stats.generations.eq(pick.generations),
            w_stats.best_cost.eq(pick.best_cost),
        ]
        r_stats = data.View(stats_layout, sfifo.r_data)
        m.d.comb += [
            self.disp.valid.eq(fifo.r_rdy), self.disp.payload.eq(fifo.r_data), fifo.r_en.eq(self.disp.ready),
            self.line_done.eq(self.disp.valid & self.disp.ready & self.disp.payload.last),
            sfifo.r_en.eq(self.line_done),
            self.line_cycles.eq(r_stats.cycles), self.line_generations.eq(r_stats.generations),
            self.line_best_cost.eq(r_stats.best_cost),
        ]
