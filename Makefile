# ocmsweep: `make run` (venv, install, run the shipped configs), `make test`, `make bench`.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= results
JOBS   ?= 2
CONFIGS := configs/scalar.yaml configs/two_state.yaml configs/two_state_perturbations.yaml \
           configs/two_state_ltr.yaml configs/two_state_fig7.yaml
DELAY_CONFIGS := configs/scalar.yaml configs/two_state.yaml
FLUTTER_CONFIGS := configs/goland.yaml configs/gtm_flutter.yaml
SIM_CONFIGS := configs/scalar_sim.yaml configs/two_state_sim.yaml

.PHONY: run test test-fast bench install clean paper

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	@echo "compiling the simulation kernels into numba's cache (once, about a minute)"
	$(BIN)/python -c "from ocmsweep.core.kernels import warm_up; warm_up()"
	touch $@

install: $(VENV)/.installed

run: install
	@for c in $(CONFIGS); do \
	  echo "== ocmsweep region $$c"; \
	  $(BIN)/ocmsweep region $$c --out $(OUT) --jobs $(JOBS) --no-progress || exit $$?; \
	done
	@for c in $(DELAY_CONFIGS); do \
	  echo "== ocmsweep delay-margin $$c"; \
	  $(BIN)/ocmsweep delay-margin $$c --out $(OUT) --jobs $(JOBS) || exit $$?; \
	done
	@for c in $(FLUTTER_CONFIGS); do \
	  echo "== ocmsweep flutter $$c"; \
	  $(BIN)/ocmsweep flutter $$c --out $(OUT) --jobs $(JOBS) || exit $$?; \
	done
	@echo "== ocmsweep flutter-suppression configs/gtm_suppression.yaml"
	@$(BIN)/ocmsweep flutter-suppression configs/gtm_suppression.yaml --out $(OUT)
	@for c in $(SIM_CONFIGS); do \
	  echo "== ocmsweep simulate $$c"; \
	  $(BIN)/ocmsweep simulate $$c --out $(OUT) || exit $$?; \
	done

test: install
	$(BIN)/python -m pytest -n 2

test-fast: install
	$(BIN)/python -m pytest -n 2 -m "not slow"

bench: install
	$(BIN)/python benchmarks/run.py --out $(OUT)/bench.json

# every figure of the paper (1-14) into $(OUT)/paper/ with README.md (see docs/figures.md)
paper: install
	$(BIN)/python -m ocmsweep.paper --out $(OUT)/paper --jobs $(JOBS)

clean:
	rm -rf $(VENV) $(OUT)/*.h5 $(OUT)/*.png $(OUT)/bench.json
