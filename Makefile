# Mapless Lab — `make lab` starts the browser lab, `make test` runs the whole suite.
# Both create .venv when it is missing and install the project into it with pip.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: lab test lint format bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e ".[dev]"
	touch $(STAMP)

lab: $(STAMP)
	$(BIN)/lab serve

# Two pytest workers, one per core of the 2-core CI machine, each test file on one worker (its
# module fixtures, servers and browsers stay together): 6.6 min against 11.3 min in one process.
test: $(STAMP)
	$(BIN)/ruff check lab tests experiments
	$(BIN)/ruff format --check lab tests experiments
	$(BIN)/python -m pytest -q -n 2 --dist loadfile

lint: $(STAMP)
	$(BIN)/ruff check lab tests experiments
	$(BIN)/ruff format --check lab tests experiments

format: $(STAMP)
	$(BIN)/ruff format lab tests experiments
	$(BIN)/ruff check --fix lab tests experiments

bench: $(STAMP)
	$(BIN)/lab bench sim --json

clean:
	rm -rf $(VENV) build *.egg-info
