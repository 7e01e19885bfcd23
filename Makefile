# Two commands a newcomer needs:  `make demo`  and  `make test`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: demo test lint bench docs browser clean

# The runtime install (numpy, scipy, PyYAML, matplotlib, tqdm, orjson) is all the demo needs;
# the test extras (pytest, ruff, hypothesis, modern_robotics, pinocchio, URDFs) come on top.
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e .
	touch $@

$(VENV)/.installed-test: $(VENV)/.installed
	$(BIN)/pip install -q -e '.[test]'
	touch $@

## demo: calibrate a built-in PUMA 560 on simulated laser-tracker data
demo: $(VENV)/.installed
	$(BIN)/poecal demo -o demo-output
	@echo "poecal is in $(BIN)/ (not yet on your PATH): '. $(BIN)/activate' puts it there, in this shell; then the README's tutorial"

## lint: ruff over the whole tree
lint: $(VENV)/.installed-test
	$(BIN)/ruff check .

## test: lint and run the whole test suite
test: lint
	$(BIN)/pytest -n 2 -q

## docs: the API reference and the format pages (MkDocs, docs/ as its pages) into site/;
## --strict: a broken link or cross-reference, or a public name without a docstring, fails it
docs: $(VENV)/.installed-test
	$(BIN)/mkdocs build --strict --site-dir site

## browser: Debian's Chromium for the report's real-browser test (tests/report/test_browser.py);
## Playwright drives it, so no browser download of Playwright's own is needed
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  sudo=; [ "$$(id -u)" = 0 ] || sudo=sudo; \
	  $$sudo apt-get install -y -q chromium >/dev/null 2>&1 || \
	  { $$sudo apt-get update -q >/dev/null && $$sudo apt-get install -y -q chromium >/dev/null; }; }
	@chromium --version

## bench: benchmarks against peer libraries (creates benchmarks/.venv*, writes docs/benchmarks.md)
bench:
	$(PYTHON) benchmarks/run.py

clean:
	rm -rf $(VENV) demo-output site
