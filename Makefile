# Quick start: `make demo` and `make test`. Both bootstrap .venv on first use.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
OUT    ?= out

.PHONY: demo test bench clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (Python 3.11 is required)"; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,distributed]'
	@touch $(STAMP)

# The main job: the paper's scenario (section 4.1) on the full stack, uuv-autopilot and
# uuv-sitl as two processes over the virtual CAN bus in lockstep; metrics table and
# Figs. 2-7 from their logs; the helix again on the vehicle's own sensors (IMU, magnetometer,
# depth, DVL; NAV_SOURCE 1, currents off, RK4 plant) with the estimation error and the drift
# per distance travelled; a scripted ground station (pymavlink on udp 14550) that arms,
# flies a GUIDED square and surfaces; then ANTSMC vs PID side by side in-process, currents
# off and paper currents for a few seeds.
demo: $(STAMP)
	$(BIN)/uuv-stack --speedup 0 --duration 100 --arm-on-start --trajectory paper-helix \
		--log-dir $(OUT)/stack
	$(BIN)/uuv-plot $(OUT)/stack/sitl.csv $(OUT)/stack/autopilot.csv --metrics --out $(OUT)/plots
	$(BIN)/uuv-stack --speedup 0 --duration 100 --currents off --set NAV_SOURCE=1 --set SIM_INTEG=1 \
		--arm-on-start --trajectory paper-helix --log-dir $(OUT)/sensors
	$(BIN)/uuv-plot $(OUT)/sensors/sitl.csv $(OUT)/sensors/autopilot.csv --metrics \
		--out $(OUT)/sensors/plots
	$(BIN)/python -m tools.demo_gcs --out $(OUT)/mission
	$(BIN)/python -m tools.compare --seeds 1 2 3 --markdown $(OUT)/compare.md

test: $(STAMP)
	$(BIN)/ruff check autopilot sitl tools tests
	$(BIN)/mypy
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/uuv-bench

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
