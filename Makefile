# Two entry points for a fresh machine: `make study` and `make test`.
# One BLAS thread per process, parallelism over processes: docs/decisions/0002.
export OPENBLAS_NUM_THREADS := 1
export OMP_NUM_THREADS := 1
export MKL_NUM_THREADS := 1
export MPLBACKEND := Agg

PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
OUT ?= results

.PHONY: study test bench setup clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"
	touch $@

setup: $(VENV)/.installed

study: setup
	$(PY) -m experiments.compare --out $(OUT)

test: setup
	$(PY) -m pytest -n 2 -rs --durations=15

bench: setup
	$(PY) -m benchmarks

clean:
	rm -rf $(VENV) $(OUT)
