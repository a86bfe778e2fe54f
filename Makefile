# pnlk: everything a user runs goes through these targets. The first target that needs the
# toolchain creates .venv and installs the pinned set (nothing is installed by hand).

PYTHON   ?= python3
VENV     := .venv
PY       := $(VENV)/bin/python
PNLK     := $(VENV)/bin/pnlk
STAMP    := $(VENV)/.installed
PYTEST_ARGS ?=

.PHONY: help venv demo test test-quick sim lint regmap bench train train-base eval eval-real clean
CONFIG   ?= paper-w32

help:
	@echo "make demo        register a ModelNet40 sample on the simulated core (the main job)"
	@echo "make test        create .venv if needed and run the whole test suite"
	@echo "make test-quick  the suite without slow and simulation tests"
	@echo "make sim         build the default core (paper's 5-layer model, W=32) and run its regression"
	@echo "make lint        verilator --lint-only -Wall on the RTL"
	@echo "make regmap      regenerate rtl/hls/docs files from pysw/pnlk/hw/regmap.json"
	@echo "make bench       print the benchmarks (registration time and extractor calls vs N)"
	@echo "make train       train the default model on the CPU (two runs, docs/training.md) into pysw/pnlk/data/"
	@echo "make eval        reproduce the paper's figures into docs/figures (~45 min)"
	@echo "make eval-real   accuracy on realistic inputs (resampled, noisy, partial, bunny scans)"

venv: $(STAMP)

# The main job: the paper's core (built once with Verilator) as a simulated PYNQ overlay,
# the packaged model uploaded, a perturbed ModelNet40 shape registered on it by the on-board
# script. DEMO_ARGS are added to `pnlk board`.
DEMO_CLOUD ?= pysw/pnlk/data/samples/monitor_0001.off
DEMO_ARGS  ?=
demo: $(STAMP)
	$(PNLK) board --sim --template $(DEMO_CLOUD) --num-points 256 --normalize --sweep 30 $(DEMO_ARGS)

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

# The default core (the paper's 5-layer model, W=32): build once, run the cocotb regression and
# print the summary. CONFIG=... picks another configuration (`pnlk sim --list`), WAVES=1 dumps FST,
# CORE=hls HLS_RTL=<exported syn/verilog dir> runs the same regression on the HLS core.
sim: $(STAMP)
	@if [ "$(origin CORE)" = "command line" ] && [ "$(CORE)" = "hls" ] && [ -z "$(HLS_RTL)" ]; then \
	  echo "make sim CORE=hls needs HLS_RTL=<exported syn/verilog dir> (see hls/README.md)" >&2; exit 2; fi
	$(PNLK) sim --config $(CONFIG) $(if $(WAVES),--waves,) $(if $(HLS_RTL),--core hls --hls-rtl $(HLS_RTL),)

lint: $(STAMP)
	$(PNLK) lint
	$(VENV)/bin/ruff check --select F,E9 pysw tests sim examples

regmap: $(STAMP)
	$(PNLK) regmap --write

# Benchmarks print measured figures (nothing is asserted about time). Registration: PointNetLK
# (float, fixed W=32) and ICP (brute force, kd-tree) for N = 128..4096.
bench: $(STAMP)
	$(PNLK) bench registration

# The packaged default model (docs/training.md), in two runs on the CPU (a GPU is optional:
# TRAIN_ARGS=--device=cuda):
# 1. train-base: classifier pre-training, then PointNetLK fine-tuning on pairs whose source is the
#    template's own points (PointNetLK's protocol, the previous default model; about 45 min on 2
#    quiet cores) into build/train-base;
# 2. train: PointNetLK fine-tuning from that base on realistic pairs (independently resampled
#    sources with noise, outliers and partial views), into build/train, exported into pysw/pnlk/data.
# Continue an interrupted run with TRAIN_ARGS=--resume (TRAIN_BASE_ARGS=--resume for run 1).
TRAIN_ARGS ?=
TRAIN_BASE_ARGS ?=
BASE_MODEL := build/train-base/final.npz
train-base: $(STAMP)
	$(PNLK) train --out build/train-base --resample 0 --noise 0 --outliers 0 --partial 0 \
	  --loss squared --export $(BASE_MODEL) $(TRAIN_BASE_ARGS)
	@mkdir -p docs/figures && cp build/train-base/loss.png docs/figures/training_loss.png

train: $(STAMP)
	@test -f $(BASE_MODEL) || $(MAKE) train-base
	$(PNLK) train --out build/train --init $(BASE_MODEL) --cls-epochs 0 --lk-epochs 3 --lk-lr 3e-4 \
	  --export pysw/pnlk/data/pointnetlk_default.npz $(TRAIN_ARGS)
	@mkdir -p docs/figures && cp build/train/loss.png docs/figures/training_loss_real.png

# The paper's figures and the tables of docs/results.md, written to docs/figures: accuracy on the
# unseen and the seen class half (with the rtl backend on a subset), the word-width sweep and
# time vs N with the RTL projection. EVAL_ARGS are added to the two accuracy runs.
EVAL_ARGS ?=
FIGURES  := docs/figures
eval: $(STAMP)
	$(PNLK) eval accuracy --split unseen --rtl --out-dir $(FIGURES) $(EVAL_ARGS)
	$(PNLK) eval accuracy --split seen --samples 8 --out-dir $(FIGURES) $(EVAL_ARGS)
	$(PNLK) eval quant --split unseen --samples 6 --out-dir $(FIGURES)
	$(PNLK) bench time --rtl --out-dir $(FIGURES)

# Realistic inputs (docs/results.md): the source an independent sample of the shape, then with
# noise and outliers, then a one-sided partial view, on the unseen half with 3 pairs per shape
# and angle (rtl on one shape at two angles), and the Stanford Bunny scan pairs.
REAL_ARGS ?= --repeats 3 --methods float,fixed32,icp,icp-centered --rtl --rtl-pairs 1 --rtl-angles 10,45
eval-real: $(STAMP)
	$(PNLK) eval accuracy --protocol resampled --out-dir $(FIGURES) $(REAL_ARGS) $(EVAL_ARGS)
	$(PNLK) eval accuracy --protocol noisy --out-dir $(FIGURES) $(REAL_ARGS) $(EVAL_ARGS)
	$(PNLK) eval accuracy --protocol partial --out-dir $(FIGURES) $(REAL_ARGS) $(EVAL_ARGS)
	$(PNLK) eval scans --repeats 5 --out-dir $(FIGURES)

clean:
	rm -rf build sim_build .pytest_cache

# --- HLS core and board designs (hls/README.md) ------------------------------------------------
# hls-csim runs here: g++ with the ap_types headers of hls4ml. hls-ip needs Vitis HLS, bitstream
# needs Vivado; each stops with a message when its tool is not on PATH. The core's configuration
# comes from PNLK_W, PNLK_F, PNLK_DIMS and PNLK_PAR (hls/pnlk_config.tcl), for example
# `make hls-ip BOARD=ultra96v2 PNLK_W=16 PNLK_DIMS=3-64-128-1024`, then the same for bitstream.
BOARD ?= zcu104
CORE  ?= hls
HLS_PART_zcu104    := xczu7ev-ffvc1156-2-e
HLS_PART_ultra96v2 := xczu3eg-sbva484-1-e

.PHONY: hls-csim hls-ip bitstream

hls-csim: $(STAMP)
	$(PY) -m pytest -m hls tests/test_hls_csim.py tests/test_hls_tcl.py $(PYTEST_ARGS)

hls-ip:
	@mkdir -p build/hls-vitis
	@if command -v vitis_hls >/dev/null 2>&1; then run="vitis_hls -l build/hls-vitis/vitis_hls.log -f"; \
	elif command -v vitis-run >/dev/null 2>&1; then run="vitis-run --mode hls --tcl"; \
	else echo "make hls-ip: Vitis HLS is not on PATH (neither vitis_hls nor vitis-run)." >&2; \
	     echo "  Source the settings64.sh of a Vitis 2022.1 or later install first (hls/README.md)." >&2; \
	     exit 2; fi; \
	echo "PNLK_PART=$${PNLK_PART:-$(HLS_PART_$(BOARD))} $$run hls/run_hls.tcl"; \
	PNLK_PART=$${PNLK_PART:-$(HLS_PART_$(BOARD))} $$run hls/run_hls.tcl

# CORE=hls uses the IP that `make hls-ip` exported for the same configuration; CORE=rtl packages
# rtl/ as an IP on the way. Output: build/board/<board>_<core>_<configuration>/pnlk.{bit,hwh}.
bitstream:
	@case "$(BOARD)" in zcu104|ultra96v2) ;; \
	  *) echo "make bitstream: BOARD must be zcu104 or ultra96v2, not '$(BOARD)'" >&2; exit 2;; esac
	@case "$(CORE)" in hls|rtl) ;; \
	  *) echo "make bitstream: CORE must be hls or rtl, not '$(CORE)'" >&2; exit 2;; esac
	@command -v vivado >/dev/null 2>&1 || { \
	  echo "make bitstream: Vivado is not on PATH." >&2; \
	  echo "  Source the settings64.sh of a Vivado 2022.1 or later install first (hls/README.md)." >&2; \
	  exit 2; }
	@mkdir -p build/board
	vivado -mode batch -nojournal -log build/board/vivado_$(BOARD)_$(CORE).log \
	  -source board/build_board.tcl -tclargs $(BOARD) $(CORE)
