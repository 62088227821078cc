# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= out/demo
export MUJOCO_GL ?= egl

.PHONY: demo test test-fast venv bench screenshot clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,ray]'  # ray: --engine ray is tested too (~80 s to install)
	touch $(STAMP)

venv: $(STAMP)

## The main job end to end on the embedded defaults.
demo: $(STAMP)
	OUT=$(OUT) SENSORIMOTOR=$(BIN)/sensorimotor bash scripts/demo.sh

## The whole test suite (2 workers).
test: $(STAMP)
	bash scripts/chromium.sh  # the replay --web browser test's Chromium (apt, where possible; never fails)
	$(BIN)/pytest -n 2 -q -p no:cacheprovider $(PYTEST_ARGS)

## The same without the checks marked slow (a developer's quick loop; `make test` still runs them all).
test-fast: $(STAMP)
	$(BIN)/pytest -n 2 -q -p no:cacheprovider -m "not slow" $(PYTEST_ARGS)

## Benchmarks: each prints ratios against a baseline measured in the same run.
bench: $(STAMP)
	for b in startup record convert import simulate replay; do [ -f bench/$$b.py ] && $(BIN)/python bench/$$b.py; done

## A headless screenshot of the demo's replay (installs xvfb and Mesa's Vulkan with apt when missing).
screenshot: $(STAMP)
	[ -f $(OUT)/test.rrd ] || $(MAKE) demo
	bash scripts/screenshot.sh $(OUT)/test.rrd docs/replay.png

clean:
	rm -rf $(VENV) out
