# The two commands of the README contract: `make demo` and `make test`.
# Both set everything up on a fresh machine (venv, pip packages, Debian packages) and are
# quick on a second run: the venv is rebuilt only when pyproject.toml changes.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
DEBS   := gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev pkg-config
# speed factor for the demo mission (simulated seconds per wall second)
DEMO_SPEED ?= 8
DEMO_POLICY ?= bayes

.PHONY: help setup debs venv demo test test-fast lint firmware bench missions maps results clean

help:
	@echo "make demo      set up, then fly a simulated search mission in the canyon end to end"
	@echo "make test      set up, then run lint, firmware host/simavr tests and the whole test suite"
	@echo "make lint      ruff check"
	@echo "make bench     benchmark tables (world, environment, policies, training, companion, SITL, firmware, search: long, 200 episodes a pair)"
	@echo "make missions  the whole regression mission library"
	@echo "make maps      render the built-in scenario maps into out/maps/"
	@echo "make results   regenerate the README's results block (search table, trajectory figure)"

setup: debs venv

debs:
	@bash scripts/install-debs.sh $(DEBS)

venv: $(STAMP)

$(STAMP): pyproject.toml
	@test -x $(PY) || { echo "==> creating $(VENV)"; \
	  $(PYTHON) -m ensurepip --version >/dev/null 2>&1 || bash scripts/install-debs.sh python3-venv; \
	  $(PYTHON) -m venv $(VENV); }
	@echo "==> installing Python packages into $(VENV) (first time: torch is large, a few minutes)"
	@$(PY) -m pip install -q --upgrade pip
	@$(PY) -m pip install -q -e '.[dev]'
	@touch $@

lint: venv
	$(VENV)/bin/ruff check .

firmware: debs
	$(MAKE) -C firmware all test sim

test: setup lint firmware
	$(PY) -m pytest -q -p no:cacheprovider

test-fast: venv
	$(PY) -m pytest -q -x -m "not slow" -p no:cacheprovider

maps: venv
	@mkdir -p out/maps
	@for s in $$($(PY) -m sitl scenarios --names); do \
	  $(PY) -m sitl map $$s --out out/maps/$$s.png || exit 1; done

demo: setup firmware
	@DEMO_SPEED=$(DEMO_SPEED) DEMO_POLICY=$(DEMO_POLICY) bash scripts/demo.sh

bench: setup firmware
	$(PY) -m sitl.bench

missions: setup firmware
	$(PY) -m sitl missions tests/missions --jobs 2 --report out/missions

results: setup
	$(PY) scripts/readme_results.py --run

clean:
	rm -rf out runs firmware/build .pytest_cache
