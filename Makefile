# Every target sets itself up on a fresh machine (only Python 3.11 needed).
# torch is installed as torch==2.13.0 *before* the [ml] extra: that takes the CPU build on disk
# rather than pulling a multi-GB CUDA build.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
PYTEST_ARGS ?=
VCAN_RUN ?= ../shared/tools/vcan-run

NATIVE_FLAGS ?=

.PHONY: setup native test lint typecheck unit unit-pure hil demo bench vcan-test clean browser studio

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e '.[ml,dev,studio]'
	touch $(STAMP)

# The simulator compiled by mypyc (dorahand_native, tools/build_native.py): a no-op while current,
# seconds after a small change; a failed build leaves the pure-Python simulator
# (NATIVE_FLAGS=--strict, as CI sets, makes it an error).
native: $(STAMP)
	$(PY) -m tools.build_native $(NATIVE_FLAGS)

setup: $(STAMP) native

lint: setup
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

typecheck: setup
	$(PY) -m mypy

unit: setup
	$(PY) -m pytest -n 2 $(PYTEST_ARGS) tests

# The same unit tests on the pure-Python simulator (what runs where no C compiler is).
unit-pure: setup
	DORAHAND_PURE_PYTHON=1 $(PY) -m pytest -n 2 $(PYTEST_ARGS) tests

# The HIL suite runs on its own, serially: its emulator runs in real time and its timing checks
# (report rate, trigger skew, speed) need the CPU that a parallel unit run would take.
hil: setup browser
	$(PY) -m pytest $(PYTEST_ARGS) --junitxml=hil-junit.xml hil_tests

# The whole suite: lint and type checks fail it, then every test (vcan tests skip, visibly, where the
# kernel has no SocketCAN; `make vcan-test` runs them inside a VM that has it).
test: lint typecheck unit unit-pure hil

# candump (Debian's can-utils) records the bus in the two-process test; vcan-run --setup installs
# qemu and fetches Debian's kernel once per machine.
vcan-test: setup
	command -v candump >/dev/null || { apt-get update -qq && apt-get install -y -qq can-utils; }
	$(VCAN_RUN) --setup
	$(VCAN_RUN) --rw "$(CURDIR)" --timeout 900 -- \
		$(CURDIR)/$(PY) -m pytest -p no:cacheprovider -m vcan -v tests/platform

# The main job: the emulated hand (dorahand-sim in its own process) plus a short scripted grasp
# through the SDK over TCP, printing live state.
demo: setup
	$(PY) -m tools.demo

bench: setup browser
	$(PY) -m tools.bench

# Headless Chromium from Debian for the studio's browser tests and figures (Playwright drives this
# executable; it never downloads a browser of its own).
browser:
	command -v chromium >/dev/null || { apt-get update -qq && apt-get install -y -qq chromium; }

# DoraHand Studio over an emulated hand: dorahand-sim on a free port and the studio on
# http://127.0.0.1:8020/ (STUDIO_ARGS="--open" opens a browser). Ctrl-C stops both.
STUDIO_ARGS ?=
studio: setup
	$(PY) -m tools.studio $(STUDIO_ARGS)

clean:
	-$(PY) -m tools.build_native --clean
	rm -rf $(VENV) .mypy_cache .ruff_cache .pytest_cache .hypothesis
