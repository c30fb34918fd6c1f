# Thin wrapper over the package's own entry points; the logic lives in Python (golden/, accuracy/, warner/,
# cli/, sim/, tb/).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

SIM       ?= verilator
LINES     ?=
MODE      ?= paper
SEED      ?= 0
CLOCK_MHZ ?= 100
OUT       ?=
LEFT      ?=
RIGHT     ?=
WAVES     ?=
JOBS      ?= 2

.PHONY: install test test-all lint evaluate demo sim sim-icarus soak warn-soak verilog ise synth clean

install: $(STAMP)

$(STAMP): pyproject.toml scripts/install.sh
	@scripts/install.sh "$(PYTHON)" "$(VENV)"
	@touch $(STAMP)

# The default suite: golden model, RTL blocks on Verilator and Icarus, lint, short co-simulations.
test: $(STAMP)
	$(BIN)/pytest -n $(JOBS) -m "not slow"

# Every test, including the slow ones (20-line engines and a paper line on Icarus, ~30 min).
test-all: $(STAMP)
	$(BIN)/pytest -n $(JOBS)

lint: $(STAMP)
	$(BIN)/ruff check golden accuracy warner cli rig rtl sim tb tests scripts

demo: $(STAMP)
	$(BIN)/seeing-eye match --demo --mode segment --out build/demo

evaluate: $(STAMP)
	$(BIN)/python scripts/evaluate.py --out docs --readme README.md

sim: $(STAMP)
	$(BIN)/seeing-eye sim --simulator $(SIM) --mode $(MODE) --seed $(SEED) --clock-mhz $(CLOCK_MHZ) \
	  $(if $(LEFT),--left "$(LEFT)") $(if $(RIGHT),--right "$(RIGHT)") $(if $(LINES),--lines "$(LINES)") \
	  $(if $(OUT),--out "$(OUT)") $(if $(WAVES),--waves)

# The full default frame on Icarus: hours (about 10 h paper, 3 h segment on this machine).
sim-icarus: $(STAMP)
	$(MAKE) sim SIM=icarus OUT="$(or $(OUT),build/sim-icarus)"

# RTL soak: FRAMES consecutive frames of a rendered walk through the top level on Verilator, every line
# checked, random FIFO starvation and camera gaps (not part of make test; LINES per frame, default
# every 8th line: about 10 s a frame on this machine).
FRAMES ?= 30
soak: $(STAMP)
	$(BIN)/python scripts/soak.py --frames $(FRAMES) --lines "$(or $(LINES),0:480:8)" --out build/soak

# False-warning soak: the clear corridor at 8 unseen seeds, 4 minutes of walking (about 40 min).
warn-soak: $(STAMP)
	$(BIN)/python scripts/warn_soak.py --seeds 2-9 --out build/warn-soak

verilog: $(STAMP)
	$(BIN)/seeing-eye verilog --mode $(MODE) --out build/verilog

ise: $(STAMP)
	$(BIN)/seeing-eye ise --mode $(MODE) --out build/ise

synth: $(STAMP)
	$(BIN)/seeing-eye synth --mode $(MODE) --out build/synth

clean:
	rm -rf build .pytest_cache
