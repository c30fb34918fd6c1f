# Thin wrapper over the package's own entry points; the logic lives in Python (golden/, accuracy/, warner/,
# cli/, sim/, tb/).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

SIM       ?= verilator
LINES     ?=
MODE      ?=
CONFIG    ?=
SET       ?=
SEED      ?= 0
CLOCK_MHZ ?= 100
OUT       ?=
LEFT      ?=
RIGHT     ?=
WAVES     ?=
BUDGET    ?=
EVAL_JOBS ?=
JOBS      ?= 2
PYTEST_ARGS ?=
BOARD     ?= ecp5-85f
PNR_SEED  ?= 1
PINS      ?=
BLOCK     ?=
SYNTH_OPTS ?=

# The configuration options every command takes: MODE=, CONFIG=FILE.toml and SET="key=value key=value".
CFG_ARGS = $(if $(MODE),--mode $(MODE)) $(if $(CONFIG),--config "$(CONFIG)") $(foreach s,$(SET),--set $(s))

.PHONY: install test test-all test-pnr prove lint evaluate throughput demo sim sim-icarus soak warn-soak bench-warner verilog ise synth pnr config clean

install: $(STAMP)

$(STAMP): pyproject.toml scripts/install.sh
	@scripts/install.sh "$(PYTHON)" "$(VENV)"
	@touch $(STAMP)

# The default suite: golden model, RTL blocks on Verilator and Icarus, lint, short co-simulations.
# Its Verilator models compile without C++ optimisation (sim.hdl.SimSettings.cxx_opt): a fresh clone
# builds some thirty of them, and none runs more than a few thousand lines' cycles.
test: $(STAMP)
	SEEING_EYE_CXX_OPT=-O0 $(BIN)/pytest -n $(JOBS) -m "not slow and not pnr" $(PYTEST_ARGS)

# Place and route of a small block with the YoWASP tools (their first run compiles them).
test-pnr: $(STAMP)
	$(BIN)/pytest -n $(JOBS) -m pnr $(PYTEST_ARGS)

# Every test, including the slow ones (20-line engines and a paper line on Icarus, ~30 min).
test-all: $(STAMP)
	$(BIN)/pytest -n $(JOBS)

# Every SymbiYosys proof (tests/test_formal.py, tests/test_formal_bound.py), the slow configurations
# of the line bound included (bounded liveness of a line on the whole engine; minutes, one core).
prove: $(STAMP)
	$(BIN)/pytest -p no:xdist -s tests/test_formal.py tests/test_formal_bound.py $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check golden accuracy warner cli rig rtl sim tb tests scripts

demo: $(STAMP)
	$(BIN)/seeing-eye match --demo --mode segment --out build/demo

# Every development pair (motorcycle + ../shared/data/middlebury), one process per core unless
# EVAL_JOBS=N; rewrites docs/evaluation.md/.json, docs/images/eval_*.png and the README's table.
evaluate: $(STAMP)
	$(BIN)/python scripts/evaluate.py --out $(or $(OUT),docs) --readme README.md $(if $(EVAL_JOBS),--jobs $(EVAL_JOBS)) \
	  $(if $(CONFIG),--config "$(CONFIG)") $(foreach s,$(SET),--set $(s))

# docs/throughput.md: the cycle bounds, the demo pair on Verilator per mode, the cap's accuracy cost
# (tens of minutes; --parts bounds,rtl,accuracy runs a part alone).
throughput: $(STAMP)
	$(BIN)/python scripts/throughput.py --out docs

sim: $(STAMP)
	$(BIN)/seeing-eye sim --simulator $(SIM) $(CFG_ARGS) --seed $(SEED) --clock-mhz $(CLOCK_MHZ) \
	  $(if $(LEFT),--left "$(LEFT)") $(if $(RIGHT),--right "$(RIGHT)") $(if $(LINES),--lines "$(LINES)") \
	  $(if $(OUT),--out "$(OUT)") $(if $(WAVES),--waves) $(if $(BUDGET),--budget)

# The full default frame on Icarus: hours (about 10 h paper, 3 h segment on this machine).
sim-icarus: $(STAMP)
	$(MAKE) sim SIM=icarus OUT="$(or $(OUT),build/sim-icarus)"

# RTL soak: FRAMES consecutive frames of a rendered walk through the top level on Verilator, every line
# checked, random FIFO starvation and camera gaps (not part of make test; LINES per frame, default
# every 8th line: about 10 s a frame on this machine).
FRAMES ?= 30
soak: $(STAMP)
	$(BIN)/python scripts/soak.py --frames $(FRAMES) --lines "$(or $(LINES),0:480:8)" --out build/soak

# False-warning soak: the clear corridor at 8 unseen seeds with 4 head motions (level, pitched,
# bobbing, rolled), 16 minutes of walking (about 3 h with the segment GA on 2 cores).
warn-soak: $(STAMP)
	$(BIN)/python scripts/warn_soak.py --seeds 2-9 --out build/warn-soak

# The warner's own time per 640x480 frame (everything after the disparity map), one core.
# The warner's own time per frame on one core (pinned to CPU 0 where taskset exists).
bench-warner: $(STAMP)
	$(shell command -v taskset >/dev/null 2>&1 && echo taskset -c 0) $(BIN)/python scripts/bench_warner.py

verilog: $(STAMP)
	$(BIN)/seeing-eye verilog $(CFG_ARGS) --out "$(or $(OUT),build/verilog)"

ise: $(STAMP)
	$(BIN)/seeing-eye ise $(CFG_ARGS) --out "$(or $(OUT),build/ise)"

synth: $(STAMP)
	$(BIN)/seeing-eye synth $(CFG_ARGS) --out "$(or $(OUT),build/synth)"

config: $(STAMP)
	$(BIN)/seeing-eye config $(CFG_ARGS)

# Place and route on an ECP5 (Yosys, nextpnr-ecp5, ecppack from PyPI): tens of minutes for the board.
# MODE= (default paper), SET="k=v ..." (configuration overrides), BOARD= (ecp5-85f), CLOCK_MHZ=, PNR_SEED=,
# PINS= (placeholder,ball[,io_type] per line; default: nextpnr places every pin),
# BLOCK= (one block of sim/flow.py BLOCKS instead of the board), SYNTH_OPTS= (extra synth_ecp5 options).
pnr: $(STAMP)
	$(BIN)/python scripts/pnr.py --mode $(or $(MODE),paper) --board $(BOARD) --freq-mhz $(CLOCK_MHZ) --seed $(PNR_SEED) \
	  $(if $(SET),--set "$(SET)") $(if $(PINS),--pins $(PINS)) $(if $(BLOCK),--block $(BLOCK)) \
	  $(if $(SYNTH_OPTS),--synth-opts="$(SYNTH_OPTS)") --out $(or $(OUT),build/pnr)

clean:
	rm -rf build .pytest_cache
