# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= out/demo
export MUJOCO_GL ?= egl

.PHONY: demo test test-fast test-lerobot venv bench screenshot clean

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

## LeRobot's own reader (`LeRobotDataset`) on an export, in an environment of its own: not part of `make test`
## (torch and lerobot: 1.5 GB with a CPU build of torch, ~6 GB with PyPI's CUDA build; docs/lerobot.md). lerobot
## 0.4.4 pins rerun-sdk, opencv and datasets below ours, so its dataset reader's own dependencies are installed and
## lerobot itself with --no-deps. PyTorch's CPU index first (no retries), else PyPI's build.
LEROBOT_VENV := .venv-lerobot
LEROBOT_TORCH := "torch==2.10.*" "torchvision==0.25.*"
$(LEROBOT_VENV)/.installed:
	$(PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_VENV)/bin/pip install --quiet --retries 0 --timeout 20 --index-url https://download.pytorch.org/whl/cpu \
	  $(LEROBOT_TORCH) || $(LEROBOT_VENV)/bin/pip install --quiet $(LEROBOT_TORCH)
	$(LEROBOT_VENV)/bin/pip install --quiet "datasets>=4,<5" "huggingface-hub>=0.34.2,<0.36" "av>=15,<16" \
	  "accelerate>=1.10,<2" pillow "packaging<26" jsonlines
	$(LEROBOT_VENV)/bin/pip install --quiet --no-deps "lerobot==0.4.4"
	touch $@

test-lerobot: $(STAMP) $(LEROBOT_VENV)/.installed
	$(BIN)/pytest -q -p no:cacheprovider -rs tests/datasets/test_lerobot_reader.py

## Benchmarks: each prints ratios against a baseline measured in the same run.
bench: $(STAMP)
	for b in startup record convert import simulate replay; do [ -f bench/$$b.py ] && $(BIN)/python bench/$$b.py; done

## A headless screenshot of the demo's replay (installs xvfb and Mesa's Vulkan with apt when missing).
screenshot: $(STAMP)
	[ -f $(OUT)/test.rrd ] || $(MAKE) demo
	bash scripts/screenshot.sh $(OUT)/test.rrd docs/replay.png

clean:
	rm -rf $(VENV) $(LEROBOT_VENV) out
