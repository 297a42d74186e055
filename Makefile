# The two set-up commands (README): `make run` and `make test`. Each creates .venv and installs
# the project with its pinned dependencies; nothing needs to be installed by hand.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# run needs the package and its dependencies; test, fuzz and bench also the test extras
STAMP := $(VENV)/.sins-fmu-installed
TEST_STAMP := $(VENV)/.sins-fmu-test-installed

.PHONY: run test check fuzz build bench clean host

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e .
	touch $(STAMP)

$(TEST_STAMP): $(STAMP)
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(TEST_STAMP)

build: $(STAMP)
	$(VENV)/bin/sins-fmu build

# main job on the embedded defaults: FMUs, SSP archives, both paper scenarios with ideal sensors
run: build
	$(VENV)/bin/sins-fmu run ssp/pole_crossing.ssp --ssv ssp/ideal_sensors.ssv --out results/pole_crossing_ideal
	$(VENV)/bin/sins-fmu run ssp/loop.ssp --ssv ssp/ideal_sensors.ssv --out results/loop_ideal

# no preload: the FMU binaries carry the fix of pythonfmu's exit-time heap corruption themselves
# (sins_compat.pythonfmu_binary), so the tests run the way users' Python hosts do
test: $(TEST_STAMP) host
	$(VENV)/bin/ruff check src tests bench tools
	$(PY) -m pytest -q

# the quick loop for developers: every package, without the tests marked slow (pyproject.toml)
check: $(TEST_STAMP) host
	$(VENV)/bin/ruff check src tests bench tools
	$(PY) -m pytest -q -m "not slow"

# the fuzz harness (tests/fuzz/) with a large budget: FUZZ_EXAMPLES per property (make test runs
# the same properties with 25 each), the fixed cases and the signal family of record
FUZZ_EXAMPLES ?= 2000
fuzz: $(TEST_STAMP)
	SINS_FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) $(PY) -m pytest -q tests/fuzz

# the plain-C FMI host (strict modes for tests/hosts/test_strict_hosts.py) and the interpreter preload
# library for FMUs without the C bootstrap (host/README.md); skipped without cc
host: $(TEST_STAMP)
	@if command -v $${CC:-cc} >/dev/null 2>&1; then $(MAKE) -C host PY=$(abspath $(PY)); \
	else echo "no C compiler: host/ not built (tests/hosts/test_c_host.py will skip)"; fi

bench: build
	$(PY) bench/bench_master.py

clean:
	rm -rf fmus/*.fmu ssp/*.ssp results
