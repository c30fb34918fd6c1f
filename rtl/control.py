"""The one-hot control state machine of the GA datapath (section 3.3), built from
:data:`golden.control.TRANSITIONS`."""

from __future__ import annotations

from amaranth.hdl import Const, Module, Signal
from amaranth.lib import data, wiring
from amaranth.lib.wiring import In, Out

from golden.control import CONDITIONS, STATES, TRANSITIONS

__all__ = ["state_layout", "condition_layout", "Control"]


def state_layout() -> data.StructLayout:
    """One bit per state, named as in :data:`golden.control.STATES`."""
    return data.StructLayout({s: 1 for s in STATES})


def condition_layout() -> data.StructLayout:
    return data.StructLayout({c: 1 for c in CONDITIONS})


class Control(wiring.Component):
    """One-hot state machine: ``state`` has exactly one bit set in every cycle.

    Each cycle the machine takes the first exit of its current state whose condition holds
    (:data:`golden.control.TRANSITIONS`, in priority order) and otherwise holds. ``state`` is the
    register itself (no output logic), so the datapath sees the state one cycle after the conditions
    that chose it. Reset: synchronous, to IDLE. Each next-state bit is the OR of the exits that enter
    it, the one-hot way; a state with no true exit keeps its own bit.
    """

    def __init__(self):
        super().__init__({"cond": In(condition_layout()), "state": Out(state_layout())})

    def elaborate(self, platform):
        m = Module()
        bits = {s: Signal(name=f"s_{s}", init=(s == STATES[0])) for s in STATES}
        nxt = {s: [] for s in STATES}
        for s in STATES:
            taken = Const(0)  # an earlier exit of s was taken
            for condition, target in TRANSITIONS[s]:
                term = Const(1)
                for lit in condition.split():
                    c = getattr(self.cond, lit.lstrip("!"))
                    term = term & (~c if lit.startswith("!") else c)
                fire = bits[s] & term & ~taken
                nxt[target].append(fire)
                taken = taken | term
            nxt[s].append(bits[s] & ~taken)  # no exit: hold
        for s in STATES:
            expr = Const(0)
            for t in nxt[s]:
                expr = expr | t
            m.d.sync += bits[s].eq(expr)
            m.d.comb += getattr(self.state, s).eq(bits[s])
        return m
