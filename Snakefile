# shearcell workflow: config -> scenes -> LAMMPS runs -> per-run analysis -> sweep tables -> report.
#   snakemake --cores 2                                  (the default config, config/config.yaml)
#   snakemake --cores 2 --configfile my.yaml             (another sweep: it replaces the default)
#   snakemake --workflow-profile profiles/slurm          (on a SLURM cluster; see README)
#   snakemake --report report.html                       (Snakemake's own report of the figures)
import re

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from shearcell.deck import render
from shearcell.plan import job_resources
from shearcell.report import FIGURES as REPORT_FIGURES
from shearcell.resources import schema_path
from shearcell.scene import SceneError, check_workflow_configfiles, insitu_rank_refusal
from shearcell.sweep import expand_config

# the default sweep only when the user gave none: --configfile replaces it, never merges with it
if not workflow.overwrite_configfiles:
    configfile: "config/config.yaml"

# every config file read again with the project's loader (repeated keys, alias bombs), before validation
try:
    check_workflow_configfiles(workflow.configfiles)
except SceneError as exc:
    raise WorkflowError(str(exc))
validate(config, schema_path("config"))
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
