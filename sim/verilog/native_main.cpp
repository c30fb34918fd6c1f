// The same co-simulation harness run by Verilator's own C++ main: the clock toggled here, no cocotb,
// no Python. Its wall time is the reference that `seeing-eye sim --native` holds the cocotb run to.
#include <cstdio>
#include <memory>
#include "Vcosim_tb.h"
#include "verilated.h"

int main(int argc, char** argv) {
    auto ctx = std::make_unique<VerilatedContext>();
    ctx->commandArgs(argc, argv);
    auto top = std::make_unique<Vcosim_tb>(ctx.get());
    top->clk = 0;
    top->rst = 1;
    top->run = 0;
    for (int i = 0; i < 8; i++) {
        top->clk = !top->clk;
        top->eval();
    }
    top->rst = 0;
    top->run = 1;
    while (!top->frame_done && !ctx->gotFinish()) {
        top->clk = 1;
        top->eval();
        top->clk = 0;
        top->eval();
    }
    top->final();
    std::printf("frame_cycles %u\n", static_cast<unsigned>(top->frame_cycles));
    return 0;
}
