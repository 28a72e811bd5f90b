# sketchpilot: `make run` starts the web interface on the simulated drone,
# `make test` runs the checks. Both set up everything they need and are safe to
# run again: the virtual environment is rebuilt only when pyproject.toml changes.

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Offscreen rendering for the simulator (EGL through Mesa, OSMesa as fallback)
# and Chromium for the browser tests.
RUN_DEBS := libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6
TEST_DEBS := $(RUN_DEBS) chromium
HOST ?= 127.0.0.1
PORT ?= 8080

.PHONY: run test lint typecheck unit bench clean debs-run debs-test clients

run: debs-run $(STAMP)
	$(BIN)/sketchpilot serve --drone sim --host $(HOST) --port $(PORT)

test: debs-test $(STAMP) clients lint typecheck unit

lint: $(STAMP)
	$(BIN)/ruff check src tests bench
	$(BIN)/ruff format --check src tests bench

typecheck: $(STAMP)
	$(BIN)/mypy

# pytest exits 5 when it collects no tests: not a failure of the code. Most tests wait
# on real time (a paced flight, a watchdog, a browser), so TEST_WORKERS processes share
# them out a file at a time (a file's tests stay together, with its fixtures);
# TEST_WORKERS=0 runs them all in this one process.
TEST_WORKERS ?= 2
unit: $(STAMP)
	$(BIN)/python -m pytest -q -p no:cacheprovider -n $(TEST_WORKERS) --dist loadfile; \
	rc=$$?; [ $$rc -eq 5 ] && rc=0; exit $$rc

bench: $(STAMP)
	for b in bench/*.py; do $(BIN)/python $$b || exit 1; done

debs-run:
	@./scripts/ensure-debs $(RUN_DEBS)

debs-test:
	@./scripts/ensure-debs $(TEST_DEBS)

# Third-party drone clients that the tests point at the emulators: node-ar-drone from
# npm (locked in package-lock.json; `npm ci` only when the lock changes), and
# djitellopy from PyPI without its dependencies: it asks for opencv-python, which must
# never sit beside opencv-contrib-python-headless, and what it uses (av, numpy,
# pillow) is installed already.
NODE_CLIENTS := tests/clients/node
NODE_STAMP := $(NODE_CLIENTS)/node_modules/.installed
CLIENTS_STAMP := $(VENV)/.clients
DJITELLOPY := djitellopy==2.5.0

clients: $(NODE_STAMP) $(CLIENTS_STAMP)

$(NODE_STAMP): $(NODE_CLIENTS)/package.json $(NODE_CLIENTS)/package-lock.json
	cd $(NODE_CLIENTS) && npm ci --no-audit --no-fund
	touch $@

$(CLIENTS_STAMP): $(STAMP) Makefile
	$(BIN)/python -m pip install -q --no-deps $(DJITELLOPY)
	touch $@

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

clean:
	rm -rf $(VENV) build src/*.egg-info .mypy_cache .ruff_cache $(NODE_CLIENTS)/node_modules
