# One-command entry points (see README). Every target creates .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv demo reports test test-slow bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first, pinned to the CPU build this machine carries; the project's range admits it.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e ".[test,cluster]"
	touch $(STAMP)

venv: $(STAMP)

# The main job: trains PPO into runs/ppo_short/ (reused when finished) and writes reports/demo/ (ignored by git).
demo: $(STAMP)
	$(BIN)/python scripts/main.py --out reports/demo/benchmark.md

# Every committed report, regenerated: the paper reproduction, the benchmark (training PPO first when
# runs/ppo_short/ holds no finished run) and each campaign of configs/campaigns/ (its dataset under results/).
# Each report records the code version it was made from; interrupted, the training and campaigns resume.
reports: $(STAMP)
	$(BIN)/python scripts/reproduce_paper.py --no-progress
	$(BIN)/python scripts/main.py --out reports/benchmark.md --no-progress
	for spec in configs/campaigns/*.yaml; do \
		$(BIN)/tmgym-campaign run $$spec --no-progress && $(BIN)/tmgym-campaign report $$spec || exit 1; \
	done

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(STAMP)
	$(BIN)/python scripts/bench_sim.py

clean:
	rm -rf $(VENV)
