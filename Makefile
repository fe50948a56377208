# nmpcbench: every target creates and uses the project's own virtual environment (.venv).
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
NMPC   := $(VENV)/bin/nmpcbench
STAMP  := $(VENV)/.installed

BENCH_SCENARIOS ?= eight eight_constrained eight_robot eight_heading eight_robot_paper_weights
# the paper's three solvers, then the compiled peers in RCPROP's call path
BENCH_SOLVERS   ?= rcprop ipopt active_set gauss_newton rti
BENCH_OUT ?= results/bench-$(shell date +%Y%m%d-%H%M%S)
# a work-precision study of the same commit (make bench-precision) whose equal-accuracy lines the
# report's verdict then carries: make bench PRECISION_FROM=results/precision-...
PRECISION_FROM ?=

.PHONY: bench bench-precision bench-problems bench-robust test test-data report bench-micro bench-check bench-baseline clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

## bench: the paper's four experiments (and Table 3 with its per-method weights), the paper's three
## solvers and the compiled peers gauss_newton and rti, then the report
bench: $(STAMP)
	$(NMPC) run $(BENCH_SCENARIOS) $(addprefix --solver ,$(BENCH_SOLVERS)) --out $(BENCH_OUT)
	$(NMPC) report $(BENCH_OUT) $(if $(PRECISION_FROM),--precision-from $(PRECISION_FROM))

## bench-precision: the paper's four experiments as a work-precision study (every solver over its
## accuracy ladder on replayed states, and in closed loop), then the report (docs/precision.md)
PRECISION_SCENARIOS ?= eight eight_constrained eight_robot eight_heading
PRECISION_SOLVERS   ?= $(BENCH_SOLVERS)
PRECISION_OUT ?= results/precision-$(shell date +%Y%m%d-%H%M%S)
bench-precision: $(STAMP)
	$(NMPC) run $(PRECISION_SCENARIOS) $(addprefix --solver ,$(PRECISION_SOLVERS)) --precision \
		--out $(PRECISION_OUT)
	$(NMPC) report $(PRECISION_OUT)

## bench-problems: one scenario of every model of the library (docs/models.md) with the solvers of
## make bench, each solver on the form of the limits it takes (constraints = "native"), as a
## work-precision study on short ladders whose rungs run on replayed states only; then one report:
## per problem its tables, tracking, limits and work-precision diagram, and the performance
## profile across the problems (a ladder of a solver not in PROBLEM_SOLVERS is left out)
PROBLEM_SCENARIOS ?= eight_constrained cartpole_balance navigation quadrotor chain_mass_3 cstr
PROBLEM_SOLVERS   ?= $(BENCH_SOLVERS)
PROBLEM_LADDERS   ?= rcprop.I_max=5,50,200 ipopt.tol=1e-3 active_set.max_iter=1,3 \
	gauss_newton.max_iter=1,3 gauss_newton.tol=1e-4
PROBLEMS_OUT ?= results/problems-$(shell date +%Y%m%d-%H%M%S)
bench-problems: $(STAMP)
	$(NMPC) run $(PROBLEM_SCENARIOS) $(addprefix --solver ,$(PROBLEM_SOLVERS)) --precision \
		--replay-only $(foreach l,$(PROBLEM_LADDERS),$(if $(filter $(firstword $(subst ., ,$l)),\
		$(PROBLEM_SOLVERS)),--ladder $l)) --out $(PROBLEMS_OUT)
	$(NMPC) report $(PROBLEMS_OUT)

## bench-robust: the robustness scenarios (docs/robustness.md) over ROBUST_SEEDS seeds with the
## solvers of make bench, then the report with its robustness section (per solver the RMS
## distribution, its mean with a bootstrap interval, the failure rate, the paired tests). It
## measures tracking: one timed solve a step and no reference solves, so its times are not to be
## compared. In this process by default; ROBUST_CLUSTER=local:2 runs it on two worker processes.
## The issue's 32 seeds: make bench-robust ROBUST_SEEDS=0..31 ROBUST_CLUSTER=local:2
ROBUST_SCENARIOS ?= robust_eight_noise_low robust_eight_noise_high robust_eight_delay \
	robust_eight_gain robust_eight_rk4 robust_eight_robot_slip robust_cartpole_mass
ROBUST_SOLVERS   ?= $(BENCH_SOLVERS)
ROBUST_SEEDS     ?= 0..9
ROBUST_CLUSTER   ?=
ROBUST_OUT ?= results/robust-$(shell date +%Y%m%d-%H%M%S)
bench-robust: $(STAMP)
	$(NMPC) run $(ROBUST_SCENARIOS) $(addprefix --solver ,$(ROBUST_SOLVERS)) \
		--set seed=$(ROBUST_SEEDS) --no-suboptimality --rounds 1 --max-rounds 1 \
		$(if $(ROBUST_CLUSTER),--cluster $(ROBUST_CLUSTER)) --out $(ROBUST_OUT)
	$(NMPC) report $(ROBUST_OUT)

## test: the correctness suite (no timing assertions), one pytest worker per core (pytest-xdist;
## each test file stays on one worker, so its module fixtures are built once, and the report's
## files share one: tests/conftest.py)
test: $(STAMP)
	$(PY) -m pytest -q -n auto --dist loadgroup

## test-data: rewrite the small results folders the report's tests read (tests/data/results-*),
## after a change to the results folder's schema
test-data: $(STAMP)
	$(PY) tests/data/make_results.py

## bench-micro: pytest-benchmark suites of single solves, builds, cost evaluations, runner overhead
BENCH_MICRO_JSON ?= results/bench-micro.json
bench-micro: $(STAMP)
	$(PY) -m pytest benchmarks/micro -p no:cacheprovider --benchmark-only \
		--benchmark-columns=min,median,max,rounds,iterations --benchmark-sort=name -q \
		--benchmark-json=$(BENCH_MICRO_JSON)

## bench-check: a short repeated measurement, then the regression check against the baseline
CHECK_OUT ?= results/bench-check
BASELINE  ?= benchmarks/baseline.json
bench-check: $(STAMP)
	rm -rf $(CHECK_OUT)
	$(NMPC) measure --out $(CHECK_OUT) --quiet
	$(NMPC) check $(CHECK_OUT) --baseline $(BASELINE)

## bench-baseline: rewrite the baseline from BASELINE_RUNS measurements of this tree
BASELINE_RUNS ?= 10
BASELINE_DIR  ?= results/bench-baseline
bench-baseline: $(STAMP)
	rm -rf $(BASELINE_DIR)
	for i in $$(seq -w 1 $(BASELINE_RUNS)); do \
		$(NMPC) measure --out $(BASELINE_DIR)/run-$$i --quiet || exit 1; done
	$(NMPC) baseline $(BASELINE_DIR)/run-* --out $(BASELINE)

clean:
	rm -rf $(VENV) .pytest_cache .benchmarks
