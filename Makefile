# modelac: `make test` and `make demo` set everything up themselves on a fresh machine.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup test test-slow fuzz baselines test-baselines demo bench sample-efficiency clean
.DELETE_ON_ERROR:

setup: $(STAMP)

# setuptools says "Editable installation. Please be careful with folders in your working directory
# with the same name as your package" for every editable install whose packages are not all under
# one folder (robots/ ships as modelac_cli.robots_data, setup.py): information, not a fault, so
# filtered; every other setuptools warning still shows.
PIP_INSTALL := PYTHONWARNINGS="ignore:Editable installation" $(BIN)/python -m pip install --quiet

$(STAMP): pyproject.toml setup.py
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(PIP_INSTALL) -e '.[test,serial,cluster,mp4]'
	touch $(STAMP)

# The default set on two workers (pytest-xdist; every test is independent of the others and of
# its worker; the tests paced by the wall clock share one worker, tests/conftest.py); the long
# runs marked `slow` apart, in make test-slow. CI runs both (.ci/run).
TEST_WORKERS ?= 2

test: setup
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup

test-slow: setup
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadgroup -m slow

# The long fuzz run of issue 14 (tests/fuzzing.py): 33,334 damaged files of each kind (log,
# snapshot, plan: 10^5 in all), each read by a worker process that is restarted when it crashes or
# hangs (30 s per read), and 10^6 byte streams for each of the two frame-parser properties; seeded,
# every failing input saved in runs/fuzz/failures (replay: python -m tests.fuzzing --replay DIR).
fuzz: setup
	$(BIN)/python -m tests.fuzzing --files 33334 --streams 1000000 --seed 0 --out runs/fuzz

# The SB3 baselines (train --method ppo|dqn|a2c): stable-baselines3 and the CPU build of torch.
BASELINES := $(VENV)/.baselines

baselines: $(BASELINES)

$(BASELINES): $(STAMP)
	$(PIP_INSTALL) -e '.[test,serial,cluster,baselines]'
	touch $(BASELINES)

test-baselines: $(BASELINES)
	$(BIN)/python -m pytest -q -m baselines

# The demo pipeline, as file targets: each stage's output depends on its inputs, so a change
# reruns only what is downstream of it. `make -n demo` prints the commands to copy.
DEMO    := runs/demo
MODELAC := $(BIN)/modelac
EVAL    := --robot crawler --steps 300 --trials 3 --seed 100 --json

$(DEMO)/.dir:
	mkdir -p $(DEMO) && touch $@

$(DEMO)/random.h5: $(STAMP) | $(DEMO)/.dir
	rm -f $@
	$(MODELAC) collect --robot crawler --policy random --steps 3000 --seed 0 --out $@

$(DEMO)/model.h5: $(DEMO)/random.h5
	$(MODELAC) fit-model $< --states 13 --out $@ --force

$(DEMO)/plan.h5: $(DEMO)/model.h5
	$(MODELAC) plan $< --out $@ --force

$(DEMO)/train/snapshot.h5: $(DEMO)/model.h5
	rm -rf $(DEMO)/train
	$(MODELAC) train --robot crawler --model $< --minutes 5 --steps 100000 --seed 0 --out $(DEMO)/train

$(DEMO)/eval-random.json: $(STAMP) | $(DEMO)/.dir
	$(MODELAC) evaluate random $(EVAL) > $@

$(DEMO)/eval-plan.json: $(DEMO)/plan.h5
	$(MODELAC) evaluate $< $(EVAL) > $@

$(DEMO)/eval-train.json: $(DEMO)/train/snapshot.h5
	$(MODELAC) evaluate $< $(EVAL) > $@

demo: $(DEMO)/eval-random.json $(DEMO)/eval-plan.json $(DEMO)/eval-train.json
	$(MODELAC) inspect $(DEMO)/random.h5
	$(BIN)/python tools/demo_table.py random=$(DEMO)/eval-random.json planned=$(DEMO)/eval-plan.json trained=$(DEMO)/eval-train.json

bench: setup
	$(BIN)/python bench/sim_speed.py

# The README's sample-efficiency figure (issue 27): evaluated forward speed against robot-minutes
# for modelac, ac, PPO and DQN (and random poses), the median and inter-quartile band over seeds
# 300-302, each seed with its own random data (the README pipeline), every run evaluated on fresh
# robots at every robot-minute (bench/learning.py's docstring). About 50 minutes on 2 cores.
EFFICIENCY := runs/sample-efficiency

sample-efficiency: $(BASELINES)
	$(BIN)/python bench/learning.py --own-data --minutes 15 --seeds 3 --first-seed 300 --methods modelac,ac,ppo,dqn --checkpoint-minutes 1 --jobs 2 --out $(EFFICIENCY)
	cp $(EFFICIENCY)/sample-efficiency.png docs/sample-efficiency.png

clean:
	rm -rf $(DEMO)
