"""The testbench helpers of tb/common.py: ``pack`` and ``unpack`` give exactly Amaranth's bits and
fields (``Layout.const``, a ``View``'s fields) for every layout the testbenches drive or read,
with values in and out of each field's range."""

from __future__ import annotations

import pytest
from amaranth.hdl import ShapeCastable
from amaranth.lib import data
from hypothesis import given, settings
from hypothesis import strategies as st

from common import pack, unpack
from golden.config import Config, preset
from rtl.control import condition_layout, state_layout
from rtl.fitness import segment_layout, tagged_citizen_layout, total_layout
from rtl.smoother import pixel_layout, word_layout

LAYOUTS = {
    "state": state_layout(),
    "condition": condition_layout(),
    "pixel": pixel_layout(Config()),
    "word_segment": word_layout(preset("segment")),
    "segment": segment_layout(preset("segment"), 4),
    "total": total_layout(Config(), 4),
    "signed": data.StructLayout({"a": data.signed(5), "b": data.unsigned(3), "c": data.signed(1)}),
}


def _plain(layout):
    return [name for name, field in layout if not isinstance(field.shape, ShapeCastable)]


@pytest.mark.parametrize("name", sorted(LAYOUTS))
@settings(max_examples=150, deadline=None)
@given(data_=st.data())
def test_pack_and_unpack_are_amaranths(name, data_):
    layout = LAYOUTS[name]
    names = _plain(layout)
    fields = data_.draw(st.dictionaries(st.sampled_from(names), st.integers(-(1 << 40), 1 << 40)))
    assert pack(layout, **fields) == layout.const(fields).as_bits()
    bits = data_.draw(st.integers(0, (1 << layout.size) - 1))
    const = layout.from_bits(bits)
    assert unpack(layout, bits) == {field: const[field] for field in names}


def test_pack_falls_back_to_amaranth_for_a_nested_layout():
    """An array field (the fitness citizen's genes) is packed by Layout.const itself."""
    layout = tagged_citizen_layout(Config(), 4)
    genes = list(range(-16, 16))
    assert pack(layout, genes=genes, tag=9) == layout.const({"genes": genes, "tag": 9}).as_bits()
    with pytest.raises(ValueError, match="not a part of the layout"):
        pack(layout, nope=1)
