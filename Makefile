# radarcli: two commands do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DEMO_DIR ?= demo_out

.PHONY: demo test lint bench clean install install-dev

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# The demo's install has the extras the README's snippets use: xarray (+ h5netcdf) and plot.
$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[xarray,plot]'
	touch $@

$(VENV)/.installed-dev: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[dev,plot,xarray]'
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed
install-dev: $(VENV)/.installed-dev

demo: $(VENV)/.installed
	@mkdir -p $(DEMO_DIR)
	@echo "== 1/5 simulate the paper's Fig. 7 scene (two cars side by side at 50 m)"
	$(BIN)/radarcli simulate side-by-side -o $(DEMO_DIR)/side-by-side.mcap --cycles 60 --seed 1 --force
	$(BIN)/radarcli info $(DEMO_DIR)/side-by-side.mcap
	@echo "== 2/5 process it with the proposed pipeline (unitary transform + time averaging)"
	$(BIN)/radarcli process $(DEMO_DIR)/side-by-side.mcap -o $(DEMO_DIR)/side-by-side.proposed.h5 --force
	$(BIN)/radarcli process $(DEMO_DIR)/side-by-side.mcap -o $(DEMO_DIR)/side-by-side.proposed.mcap --force
	$(BIN)/radarcli foxglove-layout -o $(DEMO_DIR)/radarcli-layout.json --force
	@echo "== 3/5 and with conventional MUSIC"
	$(BIN)/radarcli process $(DEMO_DIR)/side-by-side.mcap -o $(DEMO_DIR)/side-by-side.conventional.h5 --pipeline conventional --force
	@echo "== 4/5 look at the result: the last cycle's targets, a quick-look figure"
	$(BIN)/radarcli targets $(DEMO_DIR)/side-by-side.proposed.h5 --cycle 59
	$(BIN)/radarcli plot $(DEMO_DIR)/side-by-side.proposed.h5 -o $(DEMO_DIR)/side-by-side.proposed.png --force
	@echo "== 5/5 compare the two against the ground truth"
	$(BIN)/radarcli compare $(DEMO_DIR)/side-by-side.mcap --pipeline conventional --pipeline proposed
	@echo
	@echo "demo: files in $(DEMO_DIR)/:"
	@echo "  side-by-side.mcap               the simulated recording (ADC cycles + ground truth)"
	@echo "  side-by-side.proposed.h5        radar images + targets (xarray: engine='h5netcdf')"
	@echo "  side-by-side.proposed.mcap      the same for Foxglove (colour image, bird's-eye grid, truth)"
	@echo "  radarcli-layout.json            its Foxglove layout (Layouts, Import from file)"
	@echo "  side-by-side.conventional.h5    conventional MUSIC, for comparison"
	@echo "  side-by-side.proposed.png       radar image, targets over time, ground truth"

# One BLAS thread, as the CLI sets it (see radarcli/cli.py), whatever loads numpy first.
test: $(VENV)/.installed-dev
	OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(BIN)/python -m pytest -q

lint: $(VENV)/.installed-dev
	$(BIN)/ruff check radarcli tests bench
	$(BIN)/ruff format --check radarcli tests bench
	$(BIN)/mypy radarcli

bench: $(VENV)/.installed-dev
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) $(DEMO_DIR) .pytest_cache .mypy_cache .ruff_cache
