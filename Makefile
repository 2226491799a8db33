# hullpose developer tasks. Works on a fresh clone with only a Python >= 3.10 interpreter (python3.11 preferred).
#   make demo    venv + editable install, then `hullpose demo demo-out` (git-ignored)
#   make test    venv + editable install, then pytest -q (no tests collected = failure)
#   make bench   venv + editable install, then the benchmark scripts (need ../shared/data)
# The install is redone only when pyproject.toml changes (stamp file inside the venv).

SHELL := /bin/bash
PYTHON ?= $(shell for p in python3.11 python3.12 python3.13 python3.10 python3; do command -v $$p >/dev/null 2>&1 && { echo $$p; break; }; done)
VENV ?= .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.hullpose-installed
PYTEST_ARGS ?=
DEMO_OUT ?= demo-out
BENCH_ARGS ?=

.PHONY: install demo test bench clean-venv

install: $(STAMP)

$(VPY):
	@test -n "$(PYTHON)" || { echo "make: no python3 interpreter found (need Python >= 3.10)" >&2; exit 1; }
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(VPY)
	$(VPY) -m pip install --disable-pip-version-check -q -e '.[dev]'
	@touch $@

demo: $(STAMP)
	$(VENV)/bin/hullpose demo $(DEMO_OUT)

test: $(STAMP)
	@rc=0; $(VPY) -m pytest -q $(PYTEST_ARGS) || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests: that is a failure" >&2; fi; \
	exit $$rc

bench: $(STAMP)
	$(VPY) benchmarks/bench_silhouettes.py $(BENCH_ARGS)
	$(VPY) benchmarks/bench_carving.py $(BENCH_ARGS)
	$(VPY) benchmarks/bench_thinning.py
	$(VPY) benchmarks/bench_ragged.py
	$(VPY) benchmarks/bench_synthetic.py
	$(VPY) benchmarks/bench_pipeline.py --step 3 --per-keypoint
	$(VPY) benchmarks/bench_tracking.py
	$(VPY) benchmarks/bench_throughput.py
	$(VPY) benchmarks/bench_memory.py

clean-venv:
	rm -rf $(VENV)
