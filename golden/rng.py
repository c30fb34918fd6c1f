"""The random source: the host's byte generator, the FIFO, and the Rnd256/Rnd100/Rnd32/Rnd10 registers.

Section 3.3 and figure 6: software on the PowerPC fills a FIFO with random bytes; four registers
present them in the ranges the GA needs. This module defines both halves exactly.

Host generator (the "documented software generator")
    Each scan line has its own byte stream, so that a line's result depends only on
    (configuration, frame seed, line index, the two pixel lines) and lines can run on parallel
    engines with identical results. The stream of line ``y`` in a frame with seed ``s`` (32 bits):

    1. ``h = (s * 0x9E3779B1 + (y + 1) * 0x85EBCA77 + 0x165667B1) mod 2**32``
    2. the murmur3 finaliser: ``h ^= h >> 16; h *= 0x85EBCA6B; h ^= h >> 13; h *= 0xC2B2AE35;
       h ^= h >> 16`` (all mod 2**32); a zero result is replaced by ``0x6D2B79F5``;
    3. Marsaglia's xorshift32 from state ``h``: ``x ^= x << 13; x ^= x >> 17; x ^= x << 5``; each
       step's new ``x`` gives four bytes, least significant first.

    The host writes line ``y``'s bytes into the FIFO in stream order; at the start of each line the
    engine empties the FIFO and the registers, so no byte of one line is ever used by another.

Registers
    ``RND256`` (the raw byte), ``RND100`` (``(b * 100) >> 8`` = floor(b / 2.56), 0..99, a 256-entry
    table), ``RND32`` (``(b * n) >> 8`` for n genes: ``b >> 3``, 0..31, for the paper's 32) and
    ``RND10`` (``(b * P) >> 8`` for P citizens: floor(b / 25.6), 0..9, for the paper's 10, a table).
    At the start of a line the four registers load the line's first four bytes, in the order
    Rnd256, Rnd100, Rnd32, Rnd10. Drawing from a register returns its value and reloads that
    register with the next byte of the FIFO. So the k-th draw returns either one of the first four
    bytes or the byte the register loaded at its previous draw; which byte goes to which register
    follows from the order of the draws alone, never from timing.
"""

from __future__ import annotations

import numpy as np

__all__ = ["xorshift_words", "RND256", "RND100", "RND32", "RND10", "KIND_NAMES", "line_seed", "byte_stream",
           "scale_table", "tables", "transform", "Streams", "Registers"]

RND256, RND100, RND32, RND10 = 0, 1, 2, 3
KIND_NAMES = ("Rnd256", "Rnd100", "Rnd32", "Rnd10")
M32 = 0xFFFFFFFF
_CHUNK_WORDS = 2048


def line_seed(frame_seed: int, line: int) -> int:
    """Initial xorshift32 state of scan line ``line`` for a frame seeded with ``frame_seed``."""
    h = (int(frame_seed) * 0x9E3779B1 + (int(line) + 1) * 0x85EBCA77 + 0x165667B1) & M32
    h ^= h >> 16
    h = (h * 0x85EBCA6B) & M32
    h ^= h >> 13
    h = (h * 0xC2B2AE35) & M32
    h ^= h >> 16
    return h or 0x6D2B79F5


def xorshift_words(state: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n xorshift32 outputs for each state in ``state`` (uint32 array); returns (words, new state)."""
    x = state.astype(np.uint32).copy()
    out = np.empty(state.shape + (n,), dtype=np.uint32)
    for k in range(n):
        x ^= x << np.uint32(13)
        x ^= x >> np.uint32(17)
        x ^= x << np.uint32(5)
        out[..., k] = x
    return out, x


def byte_stream(frame_seed: int, line: int, nbytes: int) -> np.ndarray:
    """The first ``nbytes`` random bytes the host writes for one line."""
    words, _ = xorshift_words(np.array([line_seed(frame_seed, line)], dtype=np.uint32), -(-nbytes // 4))
    return words.astype("<u4").view(np.uint8).reshape(-1)[:nbytes].copy()


def scale_table(k: int) -> np.ndarray:
    """The 256-entry table ``(b * k) >> 8``: a uniform draw from 0 .. k - 1."""
    return (np.arange(256) * k >> 8).astype(np.uint8)


def tables(n_genes: int = 32, population: int = 10) -> tuple[np.ndarray, ...]:
    """The tables of Rnd256, Rnd100, Rnd32 and Rnd10, indexed by the raw byte."""
    return (np.arange(256, dtype=np.uint8), scale_table(100), scale_table(n_genes),
            scale_table(population))


def transform(kind: int, raw, n_genes: int = 32, population: int = 10):
    """The value register ``kind`` presents for raw byte(s) ``raw``."""
    return tables(n_genes, population)[kind][np.asarray(raw, dtype=np.uint8)]


class Streams:
    """The host byte streams of a batch of lines, generated on demand."""

    def __init__(self, frame_seed: int, lines):
        lines = np.asarray(lines, dtype=np.int64).reshape(-1)
        self.frame_seed = int(frame_seed) & M32
        self.lines = lines
        self._state = np.array([line_seed(self.frame_seed, y) for y in lines], dtype=np.uint32)
        self.buf = np.zeros((len(lines), 0), dtype=np.uint8)

    def rows(self, rows) -> Streams:
        """The streams of a subset of the lines (shares nothing with this object)."""
        sub = Streams.__new__(Streams)
        sub.frame_seed, sub.lines = self.frame_seed, self.lines[rows]
        sub._state, sub.buf = self._state[rows].copy(), self.buf[rows].copy()
        return sub

    def ensure(self, nbytes: int) -> None:
        while self.buf.shape[1] < nbytes:
            words, self._state = xorshift_words(self._state, _CHUNK_WORDS)
            chunk = words.astype("<u4").view(np.uint8).reshape(len(self.lines), -1)
            self.buf = np.concatenate([self.buf, chunk], axis=1)


class Registers:
    """The four Rnd registers of a batch of lines, drawing from their FIFOs (one stream per line).

    ``draw(kind, mask, count)`` performs ``count`` consecutive draws from register ``kind`` on the
    lines selected by boolean ``mask`` and returns the presented values, shape
    ``(mask.sum(), count)``. ``ptr`` counts the bytes each line has popped from its FIFO; the bytes
    consumed by line b are ``streams.buf[b, :ptr[b]]``.
    """

    def __init__(self, streams: Streams, n_genes: int = 32, population: int = 10, trace: bool = False):
        self.streams = streams
        self.tables = tables(n_genes, population)
        b = len(streams.lines)
        streams.ensure(4)
        self.raw = streams.buf[:, :4].copy()  # raw byte held by each register
        self.pos = np.tile(np.arange(4), (b, 1))  # stream index of that byte
        self.ptr = np.full(b, 4, dtype=np.int64)
        self.draws = np.zeros(b, dtype=np.int64)
        self.trace = [[] for _ in range(b)] if trace else None

    def draw(self, kind: int, mask=None, count: int = 1) -> np.ndarray:
        b = len(self.ptr)
        idx = np.arange(b) if mask is None else np.flatnonzero(mask)
        if len(idx) == 0:
            return np.zeros((0, count), dtype=np.uint8)
        ptr = self.ptr[idx]
        self.streams.ensure(int(ptr.max()) + count)
        buf = self.streams.buf
        raw = np.empty((len(idx), count), dtype=np.uint8)
        raw[:, 0] = self.raw[idx, kind]
        pos = np.empty((len(idx), count), dtype=np.int64)
        pos[:, 0] = self.pos[idx, kind]
        if count > 1:
            take = ptr[:, None] + np.arange(count - 1)
            raw[:, 1:] = buf[idx[:, None], take]
            pos[:, 1:] = take
        last = ptr + count - 1
        self.raw[idx, kind] = buf[idx, last]
        self.pos[idx, kind] = last
        self.ptr[idx] = ptr + count
        self.draws[idx] += count
        if self.trace is not None:
            for row, line in enumerate(idx):
                self.trace[line].extend((kind, int(v), int(p)) for v, p in zip(raw[row], pos[row]))
        return self.tables[kind][raw]

    def consumed(self, b: int) -> np.ndarray:
        """The bytes line ``b`` popped from its FIFO so far, in order (the first four loaded the
        registers at line start)."""
        return self.streams.buf[b, :self.ptr[b]].copy()
