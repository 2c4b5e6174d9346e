# The two entry points of the README: `make run` and `make test`.
VENV := .venv
STAMP := $(VENV)/.installed
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export MPLBACKEND := Agg
OUT ?= out
PAPER_CASES := $(addprefix cases/paper_,$(addsuffix .toml,circles ellipses_2 ellipses_3 squares rectangles_2 rectangles_3))

.PHONY: run test lint setup clean mesostructures study power

$(STAMP): pyproject.toml constraints.txt scripts/setup.sh
	./scripts/setup.sh

setup: $(STAMP)

# the paper's study, quick preset (one specimen per family); the full 6 x 5: `make study`
run: $(STAMP)
	$(VENV)/bin/ldpm study cases/paper_compression_quick.toml -o $(OUT)/study_quick

study: $(STAMP)
	$(VENV)/bin/ldpm study cases/paper_compression.toml -o $(OUT)/study

# the findings decided: rounds of 5 seeds a family up to 40 (docs/results.md; ~30 min on 2 cores)
power: $(STAMP)
	$(VENV)/bin/python cases/power_study.py $(OUT)/power

mesostructures: $(STAMP)
	$(VENV)/bin/ldpm generate $(PAPER_CASES) -o $(OUT)/mesostructures

# two processes (pytest-xdist): the suite's runs are single-threaded; `-n 0` for one.
# loadgroup: the tests of one xdist_group share a worker, so its module fixtures are made once
test: $(STAMP)
	$(VENV)/bin/python -m pytest -q -n 2 --dist loadgroup

lint: $(STAMP)
	$(VENV)/bin/ruff check ldpm_implicit tests benchmarks cases

clean:
	rm -rf $(VENV) $(OUT)
