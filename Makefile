# The two commands a user needs: `make demo` and `make test`. Both set up everything first (idempotent).
VENV ?= .venv
BIN := $(VENV)/bin

.PHONY: setup demo test test-fast lint bench clean

setup:
	@bash scripts/bootstrap.sh

demo: setup
	$(BIN)/safenav generate datasets/demo.yaml
	$(BIN)/safenav demo --dataset data/demo --out out/demo
	$(BIN)/safenav eval evaluation/demo.yaml

test:
	@bash scripts/bootstrap.sh --test
	$(BIN)/python -m pytest -q

test-fast: setup
	$(BIN)/python -m pytest -q -m "not slow"

lint: setup
	$(BIN)/ruff check toolkit tests && $(BIN)/ruff format --check toolkit tests && $(BIN)/lint-imports

bench: setup
	$(BIN)/safenav generate datasets/demo.yaml
	@for b in render slam plan train record trackability ppo-cartpole flat; do $(BIN)/safenav bench $$b; done
	$(BIN)/safenav bench texture --dataset data/demo --split train --episodes 2

clean:
	rm -rf out data/demo .pytest_cache
