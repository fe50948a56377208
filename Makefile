# nmpcbench: every target creates and uses the project's own virtual environment (.venv).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
NMPC   := $(VENV)/bin/nmpcbench
STAMP  := $(VENV)/.installed

BENCH_SCENARIOS ?= eight eight_constrained eight_robot eight_heading
BENCH_OUT ?= results/bench-$(shell date +%Y%m%d-%H%M%S)

.PHONY: bench test report bench-micro bench-check bench-baseline clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

## bench: the paper's four experiments, three solvers, then the report of that run
bench: $(STAMP)
	$(NMPC) run $(BENCH_SCENARIOS) --out $(BENCH_OUT)
	$(NMPC) report $(BENCH_OUT)

## test: the correctness suite (no timing assertions)
test: $(STAMP)
	$(PY) -m pytest -q

clean:
	rm -rf $(VENV) .pytest_cache .benchmarks
