# Quick start: `make demo` and `make test`. Both bootstrap .venv on first use.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= out

.PHONY: demo test lint typecheck clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (Python 3.11 is required)"; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

# The main job: the paper's scenario (section 4.1) in-process, metrics table and Figs. 2-7,
# then ANTSMC vs PID side by side, currents off and paper currents for a few seeds.
demo: $(STAMP)
	$(BIN)/uuv-sim --log $(OUT)/paper-helix.csv --plots $(OUT)/plots
	$(BIN)/python -m tools.compare --seeds 1 2 3 --markdown $(OUT)/compare.md

test: $(STAMP)
	$(BIN)/ruff check autopilot sitl tools tests
	$(BIN)/mypy
	$(BIN)/python -m pytest -q

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
