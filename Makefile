# mech2ep: two commands on a fresh machine (Python 3.11, pip, gcc):
#   make demo   set up .venv, then generate and render one heart, simulate a coarse beat of it
#               and render it (PNG + MP4), all into demo-output/
#   make test   set up .venv, then run the whole default test suite
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test lint typecheck bench clean

install: $(STAMP)

# Reinstalls only when the pins change; a second `make install` is a no-op.
$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade "pip==25.3"
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[dev]"
	@touch $(STAMP)

demo: install
	$(BIN)/mech2ep geometry --template 1 --seed 116 --dp 2.0 \
		--out demo-output/heart.vtu --png demo-output/heart.png
	$(BIN)/mech2ep simulate --template 1 --seed 116 --dp 3.0 --model AP --protocol S1 \
		--duration 500 --dt-save 10 --out demo-output/beat.zarr --overwrite
	$(BIN)/mech2ep export demo-output/beat.zarr --frame 30 --png demo-output/beat.png \
		--mp4 demo-output/beat.mp4

test: install
	$(BIN)/python -m pytest

lint: install
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

typecheck: install
	$(BIN)/mypy

bench: install
	$(BIN)/python benchmarks/geometry.py

clean:
	rm -rf $(VENV) demo-output .pytest_cache .mypy_cache .ruff_cache
