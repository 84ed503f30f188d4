# make demo : virtual environment with everything, then the default sweep (config/config.yaml)
# make quicktest : the fast part of the suite (no engine run longer than seconds)
# make test : the same environment (and Debian's SLURM and LIGGGHTS for the cluster and walls tests, g++ for the
#             project's LAMMPS plugin, Chromium for the report's browser test), then the whole test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: venv demo test quicktest bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	bash scripts/install-compiler.sh
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/snakemake --cores 2 --snakefile Snakefile
	@echo "report: $(abspath results)/report/index.html  (table: $(abspath results)/summary.csv, runs: $(abspath results)/runs/)"

test: $(STAMP)
	bash scripts/install-compiler.sh
	bash scripts/install-slurm.sh
	bash scripts/install-liggghts.sh
	bash scripts/install-yade.sh
	bash scripts/install-chromium.sh
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/pytest -q -ra --durations=25

# the fast part of the suite (under 2 minutes on 2 idle cores): the floor plan, the statistics, scenes
# and configs, the frame loop, hand-built configurations, preflight refusals; engine runs of seconds
QUICK_TESTS := tests/test_architecture.py tests/test_stats.py tests/test_scene.py tests/test_scene_loader.py \
	tests/test_hand_built.py tests/test_measured.py tests/test_frames.py tests/test_lammps_log.py \
	tests/test_config_loader.py tests/test_bench_tables.py tests/test_docs_links.py tests/test_output_volume.py \
	tests/test_step_limits.py tests/test_fit_scatter.py

quicktest: $(STAMP)
	bash scripts/install-compiler.sh
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/pytest -q -ra $(QUICK_TESTS)

bench: $(STAMP)
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python bench/run_all.py
	$(BIN)/python scripts/bench_tables.py

clean:
	rm -rf results .snakemake
