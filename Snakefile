# shearcell workflow: config -> scenes -> LAMMPS runs -> per-run analysis -> sweep tables -> report.
#   snakemake --cores 2                                  (the default config, config/config.yaml)
#   snakemake --cores 2 --configfile my.yaml             (another sweep: it replaces the default)
#   snakemake --workflow-profile profiles/slurm          (on a SLURM cluster; see README)
#   snakemake --report report.html                       (Snakemake's own report of the figures)
import re

from snakemake.exceptions import WorkflowError

from shearcell.deck import render
from shearcell.plan import job_resources
from shearcell.report import FIGURES as REPORT_FIGURES
from shearcell.scene import SceneError, insitu_rank_refusal, load_config
from shearcell.sweep import expand_config

# the default sweep only when the user gave none: --configfile replaces it, never merges with it.
# Every config is read by the project's loader (as `shearcell sweep/plan` read it: 1e4 is a number,
# a repeated key is refused), never by Snakemake's YAML 1.1 reader; --config key=value applies last.
try:
    _config = load_config(workflow.overwrite_configfiles or ["config/config.yaml"], workflow.config_settings.config)
except SceneError as exc:
    raise WorkflowError(str(exc))
config.clear()
config.update(_config)
RUNS = expand_config(config, "config")
RES = config["results"]
RANKS = config["mpi_ranks"]
DECKS = {name: render(scene) for name, scene in RUNS.items()}
RESOURCES = {name: job_resources(scene, RANKS, config["max_runtime"]) for name, scene in RUNS.items()}

# output.insitu runs on one MPI rank only: refused before any job starts
for _scene in RUNS.values():
    _refusal = insitu_rank_refusal(_scene, RANKS)
    if _refusal:
        raise WorkflowError(_refusal)

wildcard_constraints:
    run="|".join(re.escape(name) for name in RUNS),


include: "rules/simulate.smk"
include: "rules/summary.smk"
include: "rules/stability.smk"


rule all:
    input:
        f"{RES}/summary.csv",
        f"{RES}/summary.parquet",
        f"{RES}/report/index.html",
