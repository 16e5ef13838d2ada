# rssm-jax: every target installs what it needs into .venv first.
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
# XLA_FLAGS: the CLI, the tests and the scripts call rssm_jax.configure_cpu(), which adds
# the CPU flags MJX needs (docs/design.md §9); a flag you set in XLA_FLAGS yourself wins.

.PHONY: install test lint bench bench-sim bench-study table1 robustness sensitivity sweep quick figures wheelhouse clean

install: $(STAMP)

# The exact tested versions (requirements-lock.txt), then the package itself on top.
$(STAMP): pyproject.toml requirements-lock.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -r requirements-lock.txt
	$(BIN)/pip install -q --no-deps -e '.[dev]'
	touch $(STAMP)

# Two worker processes, one per core of the 2-core CI machine, each taking whole test files
# (a file's tests share its compiled programs); -n 0 runs in this process.
test: $(STAMP)
	$(BIN)/pytest -n 2 --dist loadfile

lint: $(STAMP)
	$(BIN)/ruff check rssm_jax tests benchmarks experiments

bench: $(STAMP)
	$(BIN)/python benchmarks/dynamics.py

bench-sim: $(STAMP)
	$(BIN)/python benchmarks/simulate.py --runs 20

bench-study: $(STAMP)
	$(BIN)/python benchmarks/study.py $(or $(CONFIG),configs/quick.toml)

# The paper's Table 1: 100 runs x 7 payload bounds (timings: benchmarks/RESULTS.md).
table1: $(STAMP)
	$(BIN)/python -m rssm_jax run configs/table1.toml

robustness: $(STAMP)
	$(BIN)/python -m rssm_jax robustness configs/robustness.toml

# Each open choice varied alone around the defaults (sensitivity.csv, sensitivity.png).
sensitivity: $(STAMP)
	$(BIN)/python -m rssm_jax run configs/sensitivity.toml

quick: $(STAMP)
	$(BIN)/python -m rssm_jax run configs/quick.toml

# Fig. 2-4 into results/figures/ (Fig. 3 and 4 each simulate one run).
figures: $(STAMP)
	$(BIN)/python experiments/fig2.py
	$(BIN)/python experiments/fig3.py
	$(BIN)/python experiments/fig4.py

sweep: $(STAMP)
	@test -n "$(CONFIG)" || { echo "usage: make sweep CONFIG=configs/NAME.toml" >&2; exit 2; }
	$(BIN)/python -m rssm_jax run $(CONFIG)

# cp312 manylinux wheels of what the GPU image lacks, for an offline node (see README).
wheelhouse: $(STAMP)
	rm -rf .whl
	$(BIN)/pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
	  --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 \
	  --platform manylinux2014_x86_64 -d .whl \
	  mujoco==3.17.0 mujoco-mjx==3.17.0 glfw pyopengl trimesh absl-py etils websockets \
	  fsspec importlib_resources zipp typing_extensions

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
