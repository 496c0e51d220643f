# patrol — every target sets itself up; `make help` lists them.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# Pinned, hashed versions of every dependency (make lock); pyproject.toml keeps the ranges.
LOCK   := requirements.lock
WORKERS ?= 0
# make test runs the suite on this many pytest-xdist workers (auto: one per core)
TEST_WORKERS ?= auto
# make reproduce-paper RESUME=--resume continues an interrupted reproduction; RESUME=--force
# redoes it from scratch (without either, a rerun into used output directories is refused)
RESUME ?=

.DEFAULT_GOAL := help
.PHONY: help install install-neural lock lock-neural train-neural train-neural-ablations reproduce-neural test test-all lint typecheck demo bench reproduce-paper reproduce-readings reproduce-beyond reproduce-dynamic quick leaderboard leaderboard-learners rankings peer docs clean

help: ## List the targets
	@grep -E '^[a-zA-Z_-]+:.*?## ' $(MAKEFILE_LIST) | awk 'BEGIN {FS = ":.*?## "}; {printf "  \033[36m%-16s\033[0m %s\n", $$1, $$2}'

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --require-hashes -r $(LOCK)
	$(BIN)/pip install --quiet --no-deps -e .
	touch $(STAMP)

install: $(STAMP) ## Create .venv: the locked dependencies (requirements.lock), then patrol itself

# The neural extra (torch CPU, TorchRL, TensorBoard) from its own lock. torch's CPU build
# comes from the PyTorch index, unless this machine keeps the wheel on disk (pip's find-links).
NEURAL_LOCK := requirements-neural.lock
NEURAL_STAMP := $(VENV)/.installed-neural
TORCH_INDEX ?= $(if $(wildcard /opt/wheels/torch-2.13.0+cpu-*),,--extra-index-url https://download.pytorch.org/whl/cpu)

$(NEURAL_STAMP): $(STAMP) $(NEURAL_LOCK)
	$(BIN)/pip install --quiet --require-hashes $(TORCH_INDEX) -r $(NEURAL_LOCK)
	touch $(NEURAL_STAMP)

install-neural: $(NEURAL_STAMP) ## Add the neural extra (strategy gnn: torch CPU, TorchRL) to .venv

lock-neural: install ## Regenerate requirements-neural.lock (pins shared with requirements.lock kept)
	$(BIN)/pip install --quiet uv
	printf 'torch==2.13.0+cpu\ntorchrl==0.15.0\ntensorboard>=2.16\n' > $(VENV)/neural.in
	$(BIN)/uv pip compile $(VENV)/neural.in -c $(LOCK) $(TORCH_INDEX) \
		$(if $(wildcard /opt/wheels),--find-links /opt/wheels) --python-version 3.11 --python-platform x86_64-manylinux_2_28 \
		--generate-hashes --quiet -o $(NEURAL_LOCK)

lock: ## Regenerate requirements.lock from pyproject.toml's ranges (newest allowed versions)
	test -x $(BIN)/pip || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet uv
	$(BIN)/uv pip compile pyproject.toml --extra dev --universal --python-version 3.11 \
		--generate-hashes --quiet -o $(LOCK)

LINTED := patrol_cli tests bench tools examples
TYPED  := patrol_cli/maps patrol_cli/sim patrol_cli/strategies patrol_cli/experiment

lint: install ## ruff check and ruff format --check
	$(BIN)/ruff check $(LINTED)
	$(BIN)/ruff format --check $(LINTED)

typecheck: install ## mypy on maps, sim, strategies and experiment (zero errors)
	$(BIN)/mypy $(TYPED)

test: lint typecheck ## Lint, types and the test suite without the slow tests (under 5 minutes on 2 cores)
	$(BIN)/pytest -q -n $(TEST_WORKERS) -m "not slow"

test-all: lint typecheck ## Lint, types and every test, the slow ones included (what CI runs)
	$(BIN)/pytest -q -n $(TEST_WORKERS)

demo: install ## Evaluate the baselines on Maps A and B and print the table
	$(BIN)/patrol eval configs/demo.yaml --workers $(WORKERS) --force

bench: install ## Benchmarks: decisions/s of the loop and learners, run memory, cost scaling, Dask vs loky
	$(BIN)/python bench/bench_core.py
	$(BIN)/python bench/bench_world.py
	@if [ -f bench/bench_learners.py ]; then $(BIN)/python bench/bench_learners.py; fi
	$(BIN)/python bench/bench_memory.py
	$(BIN)/python bench/bench_scaling.py
	$(BIN)/python bench/bench_env.py
	$(BIN)/python bench/bench_neural.py

quick: install ## The shape of the paper's Fig. 4 on Map B, short training (results/quick)
	$(BIN)/patrol run configs/quick.yaml --workers $(WORKERS) --force

reproduce-paper: install ## Fig. 3 and Fig. 4 at full scale -> results/paper/REPORT.md
	@start=$$(date +%s); \
	$(BIN)/patrol run configs/paper-fig3.yaml --out results/paper/fig3 --workers $(WORKERS) $(RESUME) && \
	$(BIN)/patrol run configs/paper-fig4.yaml --out results/paper/fig4 --workers $(WORKERS) $(RESUME) && \
	$(BIN)/patrol report --fig3 results/paper/fig3 --fig4 results/paper/fig4 --out results/paper \
		--wall $$(( $$(date +%s) - $$start )) --notes docs/reproduction-notes.md

reproduce-readings: install ## The pre-registered readings of the paper at full scale -> results/readings/READINGS.md
	$(BIN)/patrol study readings --out results/readings --workers $(WORKERS) $(RESUME)

train-neural: install-neural ## Train gnn on generated maps, two stages -> results/neural/train*, then commit its policy
	$(BIN)/patrol train configs/neural-train.yaml $(if $(filter --resume,$(RESUME)),--resume)
	$(BIN)/patrol train configs/neural-train-in-turn.yaml $(if $(filter --resume,$(RESUME)),--resume)
	cp results/neural/train-in-turn/policy.pt patrol_cli/strategies/neural/gnn.pt

train-neural-ablations: install-neural ## gnn's training without the critic, and with a smaller network (20 updates each)
	$(BIN)/patrol train configs/neural-ablation-critic.yaml $(if $(filter --resume,$(RESUME)),--resume)
	$(BIN)/patrol train configs/neural-ablation-small.yaml $(if $(filter --resume,$(RESUME)),--resume)

reproduce-neural: install-neural ## The committed gnn policy on Maps A and B, both worlds -> results/neural/NEURAL.md
	$(BIN)/patrol study neural $(RESUME)

leaderboard: install ## Every non-learning strategy x every map x team sizes -> results/leaderboard/LEADERBOARD.md
	$(BIN)/patrol study leaderboard --workers $(WORKERS) $(RESUME)

rankings: install ## The leaderboard in each world, the published rankings judged (after make leaderboard) -> RANKINGS.md
	$(BIN)/patrol study rankings --workers $(WORKERS) $(RESUME)

peer: install ## M2Bench's heuristics on its Map B beside ours (M2BENCH=path of its checkout) -> PEER.md
	$(BIN)/patrol study peer --m2bench $(M2BENCH) --workers $(WORKERS) $(RESUME)

leaderboard-learners: install ## BBLA, GBLA, beyond trained per map on 5 maps (after make leaderboard) -> LEARNERS.md
	$(BIN)/patrol study leaderboard-learners --workers $(WORKERS) $(RESUME)

reproduce-beyond: install ## The learners beyond the paper: preset, ablation, other maps -> results/beyond/BEYOND.md
	$(BIN)/patrol study beyond --workers $(WORKERS) $(RESUME)

reproduce-dynamic: install ## Recovery after scripted events on Map B, ideal world and robots' -> results/dynamic/DYNAMIC.md
	$(BIN)/patrol study dynamics --config configs/dynamic.yaml --workers $(WORKERS) $(RESUME)
	$(BIN)/patrol study dynamics --config configs/dynamic-robots.yaml --notes docs/dynamic-robots-notes.md --workers $(WORKERS) $(RESUME)

docs: install ## The documentation site, API reference included, into site/ (strict: broken links fail)
	$(BIN)/mkdocs build --strict --site-dir site

clean: ## Remove the venv and caches
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
