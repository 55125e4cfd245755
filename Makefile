# mech2ep: two commands on a fresh machine (Python 3.11, pip, gcc):
#   make demo   set up .venv, then generate and render one heart; simulate a focal beat and a
#               reentrant episode in hearts of templates no model saw, predict their voltage
#               from their motion with the shipped model, and score it (all into demo-output/)
#   make test   set up .venv, then run the whole default test suite
#   make test PYTHON=python3.12   the same with another Python (3.11-3.13), in its own .venv-3.12
PYTHON ?= python3.11
# The interpreter's path and version. pyenv's shim runs python3.12 only where a 3.12 is the
# active version, so where the name alone does not run, the newest installed version that has it.
PYTHON_INFO := $(shell for v in "$${PYENV_VERSION:-}" $$(pyenv whence $(PYTHON) 2>/dev/null | tail -n 1); do \
	PYENV_VERSION=$$v $(PYTHON) -c 'import sys; print(sys.executable, "%d.%d" % sys.version_info[:2])' \
	2>/dev/null && break; done)
PYTHON_EXE := $(word 1,$(PYTHON_INFO))
PYTHON_VERSION := $(word 2,$(PYTHON_INFO))
ifeq ($(PYTHON_VERSION),)
$(error $(PYTHON): no such Python interpreter (PYTHON=python3.12 or a path))
endif
# 3.11 (CI's) uses .venv; any other version its own, so that they never share one.
VENV ?= $(if $(filter-out 3.11,$(PYTHON_VERSION)),.venv-$(PYTHON_VERSION),.venv)
BIN := $(VENV)/bin
# The extras installed. The 'pardiso' extra (Intel MKL, about 1 GB more) is left out by default:
# on CI's machine the venv with it ran out of disk. `make install EXTRAS=all,dev` adds it.
EXTRAS ?= nn,dev
comma := ,
STAMP := $(VENV)/.installed-$(subst $(comma),-,$(EXTRAS))

.PHONY: install demo test golden-record golden-exact lint typecheck bench clean

install: $(STAMP)

# Reinstalls only when the pins change; a second `make install` is a no-op.
$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON_EXE) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade "pip==25.3"
	$(BIN)/python -m pip install --quiet --no-cache-dir -c constraints.txt -e ".[$(EXTRAS)]"
	@touch $(STAMP)

demo: install
	$(BIN)/mech2ep geometry --template 1 --seed 116 --dp 2.0 \
		--out demo-output/heart.vtu --png demo-output/heart.png
	$(BIN)/mech2ep simulate --template 9 --seed 2026 --dp 3.0 --model FK --protocol S1 \
		--duration 1000 --dt-save 20 --out demo-output/focal.zarr --overwrite
	$(BIN)/mech2ep export demo-output/focal.zarr --frame 15 --png demo-output/focal-frame.png
	$(BIN)/mech2ep predict --input demo-output/focal.zarr --out demo-output/focal-pred.zarr \
		--overwrite --png demo-output/focal-pred.png \
		--activation-png demo-output/focal-activation.png --mp4 demo-output/focal-pred.mp4
	$(BIN)/mech2ep simulate --template 10 --seed 2027 --dp 3.0 --model MS --protocol S1S2 \
		--duration 1600 --dt-save 20 --out demo-output/reentry.zarr --overwrite
	$(BIN)/mech2ep predict --input demo-output/reentry.zarr --out demo-output/reentry-pred.zarr \
		--overwrite --png demo-output/reentry-pred.png --mp4 demo-output/reentry-pred.mp4
	$(BIN)/mech2ep evaluate --data demo-output/focal.zarr --data demo-output/reentry.zarr \
		--out demo-output/report --no-videos

# One test process per core (pytest-xdist); a module's tests share one process, so its
# module-scoped fixtures are built once. TEST_WORKERS=0 runs everything in this process.
TEST_WORKERS ?= auto
test: install
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadscope

# The refactoring guard byte for byte: record on this machine before a change that must not
# change one bit, then compare after it (docs/architecture.md). `make test` compares the
# committed record to a tolerance instead, on any machine.
GOLDEN_LOCAL := .cache/golden-local.json
golden-record: install
	$(BIN)/python tests/golden.py --write $(GOLDEN_LOCAL)

golden-exact: install
	@test -f $(GOLDEN_LOCAL) || { echo "error: $(GOLDEN_LOCAL) missing: run make golden-record before the change"; exit 1; }
	MECH2EP_GOLDEN_EXACT=1 MECH2EP_GOLDEN_FILE=$(GOLDEN_LOCAL) $(BIN)/python -m pytest -p no:xdist tests/test_golden.py

lint: install
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

typecheck: install
	$(BIN)/mypy

bench: install
	$(BIN)/python benchmarks/geometry.py

clean:
	rm -rf $(VENV) demo-output .pytest_cache .mypy_cache .ruff_cache
