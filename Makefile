# modelac: `make test` and `make demo` set everything up themselves on a fresh machine.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup test demo bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,serial]'
	touch $(STAMP)

test: setup
	$(BIN)/python -m pytest -q

# The demo pipeline, as file targets: each stage's output depends on its inputs, so a change
# reruns only what is downstream of it. `make -n demo` prints the commands.
DEMO := runs/demo

$(DEMO):
	mkdir -p $(DEMO)

$(DEMO)/random.h5: $(STAMP) | $(DEMO)
	rm -f $@
	$(BIN)/modelac collect --robot crawler --policy random --steps 2000 --seed 0 --out $@

demo: $(DEMO)/random.h5
	$(BIN)/modelac inspect $(DEMO)/random.h5

bench: setup
	$(BIN)/python bench/sim_speed.py

clean:
	rm -rf $(DEMO)
