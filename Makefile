# Two entry points: `make validate` (the main job) and `make test` (the suite).
# Each creates the virtual environment .venv and installs the project on first use.
VENV ?= .venv
PYTHON ?= python3
BIN = $(VENV)/bin

.PHONY: setup validate test bench lint check-wheel optional-codes

$(BIN)/beadcol: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

setup: $(BIN)/beadcol

# The README's main job: a campaign (default: the shipped "default") and its verdict; fails
# (exit 1) when a gating comparison does (make validate CAMPAIGN=FILE OUT=DIR for another).
CAMPAIGN ?= default
OUT ?= results/default

validate: setup
	$(BIN)/beadcol sweep $(CAMPAIGN) --out $(OUT)
	$(BIN)/beadcol report $(OUT)

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports
	.ci/mypy

test: lint
	$(BIN)/python -m pytest -q

# The other DEM codes from Debian that tests use when present (CI requires them); needs root:
# LAMMPS (lmp) with Open MPI, LIGGGHTS-PUBLIC (liggghts) and Yade (yade, about 740 MB).
optional-codes:
	.ci/optional_codes.sh

# The wheel, installed into a fresh environment and run from an empty folder.
check-wheel:
	PYTHON=$(PYTHON) .ci/check_wheel.sh

bench: setup
	$(BIN)/python tests/benchmarks/bench_native.py
	$(BIN)/python tests/benchmarks/bench_linear.py
	$(BIN)/python tests/benchmarks/bench_campaign.py
