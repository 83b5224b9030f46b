# Two-command set-up: `make demo` and `make test` each bootstrap .venv from nothing (Python >= 3.11 and PyPI
# access needed), then run. See README.md.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Headless rendering: EGL (Mesa's llvmpipe where there is no GPU); sim/gl.py picks it by itself too. See README.
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: venv demo test test-fast bench lint synth clean

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "make: Python >= 3.11 is needed, found " + sys.version.split()[0] + " ($(PYTHON)); run make PYTHON=python3.11 ...")'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# Fly the collision course cc_crossing_uav unequipped and equipped (sw-carry + baseline policy) in the closed
# loop: side-by-side MP4, plots and metrics under results/demo/.
demo: $(STAMP)
	$(BIN)/uavtb demo --out results/demo

# The whole suite, with the 25 slowest tests listed at the end.
test: $(STAMP)
	$(BIN)/python -m pytest -q --durations=25

# Everything except the tests marked slow or rtl (a quick check while editing).
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow and not rtl"

bench: $(STAMP)
	$(BIN)/uavtb bench --json results/bench.json

# ruff, then the Verilator lint of the RTL core (verilator --lint-only -Wall); seconds. CI runs it before the tests.
lint: $(STAMP)
	$(BIN)/ruff check sim detector rtl_bridge scenarios tests
	$(BIN)/python -m rtl_bridge.lint

synth: $(STAMP)
	$(BIN)/uavtb synth --pnr --json results/synth.json

clean:
	rm -rf $(VENV) results build .pytest_cache
