# Two commands matter: `make demo` (the main job) and `make test`. Both build .venv when missing.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
export MUJOCO_GL ?= egl
export HF_HUB_OFFLINE ?= 1
export TOKENIZERS_PARALLELISM ?= false

.PHONY: venv test test-slow demo benchmark-smoke benchmark-full report lint lock bench bench-env bench-play images clean

$(VENV)/.complete: requirements.lock pyproject.toml scripts/setup_venv.sh
	./scripts/setup_venv.sh

# The cached environment is shared by every clone with this lock file and its editable install points at
# the clone that ran setup last: re-point it here when it points elsewhere (seconds).
venv: $(VENV)/.complete
	@(cd / && $(CURDIR)/$(PY) -c "import os, sys, lerobot_vip; sys.exit(os.path.dirname(os.path.dirname(os.path.realpath(lerobot_vip.__file__))) != os.path.realpath('$(CURDIR)'))") 2>/dev/null \
		|| ./scripts/setup_venv.sh

test: venv
	$(PY) -m pytest -q tests

test-slow: venv
	$(PY) -m pytest -q -m slow tests

# The benchmark (eval/benchmark/): `make demo` is its demo size; each size resumes a killed run.
demo: venv
	$(PY) -m eval.benchmark --size demo --out outputs/demo

benchmark-smoke: venv
	$(PY) -m eval.benchmark --size smoke --out outputs/benchmark_smoke

benchmark-full: venv
	$(PY) -m eval.benchmark --size full --out outputs/benchmark_full --record docs/results/benchmark_full

# REPORT.md from a benchmark's results.json alone: make report OUT=outputs/benchmark_full
OUT ?= outputs/demo
report: venv
	$(PY) -m eval.benchmark.report $(OUT)

bench: venv
	$(PY) -m eval.bench_policy

bench-env: venv
	$(PY) -m eval.bench_tabletop

bench-play: venv
	$(PY) -m eval.bench_play_builder

images: venv
	$(PY) -m eval.render_variants

lint: venv
	$(VENV)/bin/ruff check . && $(VENV)/bin/ruff format --check .

lock: venv
	@echo "# Exact versions resolved on this machine class (Linux x86_64, CPython 3.12) from pyproject.toml." > requirements.lock.new
	@echo "# scripts/setup_venv.sh installs from this file; its hash keys the cached virtual environment." >> requirements.lock.new
	@echo "# Regenerate: make lock" >> requirements.lock.new
	$(VENV)/bin/pip freeze --exclude-editable | grep -v '^lerobot_policy_vip' >> requirements.lock.new
	mv requirements.lock.new requirements.lock

clean:
	rm -rf outputs .pytest_cache
