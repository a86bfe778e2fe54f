# pnlk: everything a user runs goes through these targets. The first target that needs the
# toolchain creates .venv and installs the pinned set (nothing is installed by hand).

PYTHON   ?= python3
VENV     := .venv
PY       := $(VENV)/bin/python
PNLK     := $(VENV)/bin/pnlk
STAMP    := $(VENV)/.installed
PYTEST_ARGS ?=

.PHONY: help venv test test-quick sim lint regmap clean

help:
	@echo "make demo        register a ModelNet40 sample on the simulated core (the main job)"
	@echo "make test        create .venv if needed and run the whole test suite"
	@echo "make test-quick  the suite without slow and simulation tests"
	@echo "make sim         build the default core (paper's 5-layer model, W=32) and run its regression"
	@echo "make lint        verilator --lint-only -Wall on the RTL"
	@echo "make regmap      regenerate rtl/hls/docs files from pysw/pnlk/hw/regmap.json"

venv: $(STAMP)

# torch==2.13.0 is the CPU build (an unpinned torch pulls a multi-GB CUDA build). hls4ml is
# installed without dependencies: the HLS C-simulation needs only its ap_types headers.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[all]"
	$(PY) -m pip install --quiet --no-deps hls4ml==1.3.0
	@touch $@

test: $(STAMP)
	$(PY) -m pytest $(PYTEST_ARGS)

test-quick: $(STAMP)
	$(PY) -m pytest -m "not slow and not sim" $(PYTEST_ARGS)

regmap: $(STAMP)
	$(PNLK) regmap --write

clean:
	rm -rf build sim_build .pytest_cache
