# make demo : virtual environment with everything, then the default sweep (config/config.yaml)
# make test : the same environment (and Debian's SLURM and LIGGGHTS for the cluster and walls tests, g++ for the
#             project's LAMMPS plugin, Chromium for the report's browser test), then the whole test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: venv demo test bench clean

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
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/pytest -q -ra

bench: $(STAMP)
	PATH="$(abspath $(BIN)):$$PATH" $(BIN)/python bench/run_all.py
	$(BIN)/python scripts/bench_tables.py

clean:
	rm -rf results .snakemake
