# Set-up and entry points. `make run` and `make test` create .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
ARGS   ?=
PYTEST_ARGS ?= -n auto  # pytest-xdist: one worker per core (about 4.5 min on 2 cores, 11.5 min on one)

.PHONY: venv run test bench lock clean-venv

venv: $(STAMP)

$(STAMP): pyproject.toml requirements.lock geocage/sysdeps.py
	@# open3d and pymeshlab load system libraries at import time (libusb, EGL, GL, OpenGL, ...):
	@# installed with apt-get when missing and root, else one sentence says what to install.
	$(PYTHON) geocage/sysdeps.py system --install
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	@# exact versions with hashes (requirements.lock), then the project itself without resolving again
	$(BIN)/python -m pip install --quiet --require-hashes -r requirements.lock
	$(BIN)/python -m pip install --quiet --no-deps -e .
	@# every compiled dependency imports, and pymeshlab has the filters the stages call
	$(BIN)/python -m geocage.sysdeps imports
	@$(BIN)/rerun analytics disable >/dev/null 2>&1 || true
	touch $(STAMP)

run: venv
	$(BIN)/python pipeline.py $(ARGS)

test: venv
	@# the tests compile Table I with pdflatex (booktabs, siunitx) and render it with pdftoppm
	$(PYTHON) geocage/sysdeps.py tex --install
	@# and take screenshots of Rerun's own viewer on a virtual screen (xvfb, xauth, mesa-vulkan-drivers)
	$(PYTHON) geocage/viewer_sysdeps.py --install
	$(BIN)/python -m pytest $(PYTEST_ARGS)

bench: venv
	$(BIN)/python benchmarks/bench_stages.py

# requirements.lock from pyproject.toml, every version pinned to what .venv has now (pip-tools in a
# throw-away venv; needs the package registry)
lock: venv
	$(BIN)/python -m pip freeze --exclude-editable > $(VENV)/freeze.txt
	test -x $(VENV)-tools/bin/pip-compile || ($(PYTHON) -m venv $(VENV)-tools && $(VENV)-tools/bin/pip install --quiet pip-tools)
	$(VENV)-tools/bin/pip-compile --quiet --generate-hashes --extra test --strip-extras --no-emit-index-url \
		--no-emit-find-links -c $(VENV)/freeze.txt -o requirements.lock pyproject.toml

clean-venv:
	rm -rf $(VENV)
