# shearcell workflow: config -> scenes -> LAMMPS runs -> per-run analysis -> sweep tables -> report.
#   snakemake --report report.html           (Snakemake's own report of the figures)
#   snakemake --cores 2                       (the default config, config/config.yaml)
#   snakemake --cores 2 --configfile my.yaml  (another sweep)
import re

from snakemake.utils import validate

from shearcell.report import FIGURES as REPORT_FIGURES
from shearcell.resources import schema_path
from shearcell.sweep import expand_config

configfile: "config/config.yaml"

validate(config, schema_path("config"))
RUNS = expand_config(config, "config")
RES = config["results"]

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
