# Two commands a newcomer needs:  `make demo`  and  `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: demo test lint bench clean

$(BIN)/poecal: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	touch $(BIN)/poecal

## demo: calibrate a built-in PUMA 560 on simulated laser-tracker data
demo: $(BIN)/poecal
	$(BIN)/poecal demo -o demo-output

## test: lint and run the whole test suite
test: $(BIN)/poecal
	$(BIN)/ruff check .
	$(BIN)/pytest -n 2 -q

## bench: benchmarks against peer libraries (creates benchmarks/.venv*, writes docs/benchmarks.md)
bench:
	$(PYTHON) benchmarks/run.py

clean:
	rm -rf $(VENV) demo-output
