# Set-up and entry points. `make run` and `make test` create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
ARGS   ?=
PYTEST_ARGS ?=

.PHONY: venv run test bench clean-venv

venv: $(STAMP)

$(STAMP): pyproject.toml geocage/sysdeps.py
	@# open3d and pymeshlab load system libraries at import time (libusb, EGL, GL, OpenGL, ...):
	@# installed with apt-get when missing and root, else one sentence says what to install.
	$(PYTHON) geocage/sysdeps.py system --install
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	@# every compiled dependency imports, and pymeshlab has the filters the stages call
	$(BIN)/python -m geocage.sysdeps imports
	@$(BIN)/rerun analytics disable >/dev/null 2>&1 || true
	touch $(STAMP)

run: venv
	$(BIN)/python pipeline.py $(ARGS)

test: venv
	$(BIN)/python -m pytest $(PYTEST_ARGS)

bench: venv
	$(BIN)/python benchmarks/bench_stages.py

clean-venv:
	rm -rf $(VENV)
