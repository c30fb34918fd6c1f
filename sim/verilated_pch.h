// The precompiled header of every Verilator model this project builds (sim/hdl.py, _Verilator).
// Verilator's own (Vtop__pch.h) adds the model's headers, which makes it differ from model to
// model; this one is the same text for all of them, so ccache compiles it once per checkout.
// It must not define VL_PCH_INCLUDED: the model's Vtop__pch.h is still read, as text.
#include "verilated.h"
#include "verilated_dpi.h"
