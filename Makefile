# The two commands of the README. Each makes its own virtual environment.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: test experiments bench-tests

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"
	touch $@

test: $(VENV)/.installed
	$(PY) -m pytest -q

experiments: $(VENV)/.installed
	$(PY) -m drake_wbgrasp.experiments $(ARGS)

# The benchmark-sized checks the suite leaves out (pytest's `bench` marker).
bench-tests: $(VENV)/.installed
	$(PY) -m pytest -q -m bench
