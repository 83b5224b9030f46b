# Two-command set-up: `make demo` and `make test` each bootstrap .venv from nothing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Headless rendering: EGL (Mesa llvmpipe where there is no GPU); see README.
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: venv demo test test-all bench lint synth clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(BIN)/uavtb demo --out results/demo

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/uavtb bench --json results/bench.json

lint: $(STAMP)
	$(BIN)/ruff check sim detector rtl_bridge scenarios tests
	$(BIN)/python -m rtl_bridge.lint

synth: $(STAMP)
	$(BIN)/uavtb synth --json results/synth.json

clean:
	rm -rf $(VENV) results build .pytest_cache
