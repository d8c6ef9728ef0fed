# EventKubric: `make install` then `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
OUT    ?= out/render

.PHONY: install test test-all render bench clean

install: $(VENV)/.installed

$(VENV)/.installed: requirements.lock pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install --quiet --upgrade pip
	$(PIP) install --quiet -r requirements.lock
	$(PIP) install --quiet --no-deps --no-build-isolation -e .
	$(PY) -m eventkubric install-weights
	touch $@

test: install
	OMP_NUM_THREADS=2 $(PY) -m pytest -q

test-all: install
	$(PY) -m pytest -q -m "slow or not slow"

render: install
	$(VENV)/bin/eventkubric render --preset preview --out $(OUT)

bench: install
	for stage in render upsample events tracks loader tracker gen; do \
		$(VENV)/bin/eventkubric bench $$stage --json --out out/bench_$$stage.json || exit 1; done

clean:
	rm -rf out .pytest_cache
