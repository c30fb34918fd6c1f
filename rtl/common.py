"""Interface signatures shared by the blocks."""

from __future__ import annotations

from amaranth.lib import wiring
from amaranth.lib.wiring import Out

__all__ = ["strobe"]


def strobe(payload) -> wiring.Signature:
    """A valid-strobed flow without back-pressure (``valid``, ``payload``), seen from the producer.

    Used where the consumer cannot stall the producer: a camera's pixels, a pipeline's results.
    (``amaranth.lib.stream`` with ``always_ready`` would do, but Amaranth 0.5 cannot export its
    constant ``ready`` as a port of a top-level component.)
    """
    return wiring.Signature({"valid": Out(1), "payload": Out(payload)})
