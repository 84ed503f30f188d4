# Re-analysis of existing LAMMPS dumps: one 'shearcell analyse' job per dump set listed in the
# config, then one table and one report over all of them. A set's grains may also be a trajectory
# read through MDAnalysis (H5MD, TRR, ...) with a 'topology' (a LAMMPS data file: radii, masses);
# its contacts are still LAMMPS local dumps.
#   snakemake --snakefile workflow/reanalyse.smk --configfile my-dumps.yaml --cores 2
# Config: config/reanalyse.schema.yaml (example: config/reanalyse.yaml). Globs are expanded when
# the workflow starts; a set is analysed again when one of its files changes.
import glob
import re
import shlex

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from shearcell.resources import schema_path
from shearcell.scene import SceneError, check_workflow_configfiles

# every config file read again with the project's loader (repeated keys, alias bombs), before validation
try:
    check_workflow_configfiles(workflow.configfiles)
except SceneError as exc:
    raise WorkflowError(str(exc))
validate(config, schema_path("reanalyse"))
RES = config["results"]
SETS = config["dumpsets"]
OPTIONS = {"columns": "--columns", "density": "--density", "shear_rate": "--shear-rate", "dt": "--dt",
           "log": "--log", "dimension": "--dimension", "from_step": "--from-step", "to_step": "--to-step",
           "from_strain": "--from-strain", "to_strain": "--to-strain"}
FLAGS = {"skip_bad_frames": "--skip-bad-frames", "allow_unmatched": "--allow-unmatched",
         "correlations": "--correlations", "force_distribution": "--force-distribution"}


def files_of(name):
    out = []
    for key in ("grains", "contacts", "topology"):
        spec = SETS[name].get(key)
        if spec:
            found = sorted(glob.glob(spec))
            if not found:
                raise ValueError(f"dump set {name!r}: {key} {spec!r} matches no file")
            out += found
    return out


def arguments(name):
    s = SETS[name]
    args = []
    for key in ("grains", "contacts", "topology"):
        if s.get(key):
            args += [f"--{key}", s[key]]
    for key, opt in OPTIONS.items():
        if key in s:
            args += [opt, str(s[key])]
    args += [opt for key, opt in FLAGS.items() if s.get(key)]
    return " ".join(shlex.quote(a) for a in args)


wildcard_constraints:
    dumpset="|".join(re.escape(n) for n in SETS),


rule all:
    input:
        f"{RES}/summary.csv",
        f"{RES}/report/index.html",


rule analyse_dumps:
    input:
        lambda w: files_of(w.dumpset),
    output:
        summary=f"{RES}/analyses/{{dumpset}}/summary.json",
        manifest=f"{RES}/analyses/{{dumpset}}/manifest.json",
    params:
        args=lambda w: arguments(w.dumpset),
        out=lambda w: f"{RES}/analyses/{w.dumpset}",
    shell:
        "shearcell analyse {params.args} -o {params.out}"


rule gather_dumps:
    input:
        expand(f"{RES}/analyses/{{dumpset}}/manifest.json", dumpset=list(SETS)),
    output:
        csv=f"{RES}/summary.csv",
        parquet=f"{RES}/summary.parquet",
    params:
        dirs=[f"{RES}/analyses/{n}" for n in SETS],
        reference=f"--reference {config['reference']}" if config.get("reference") else "",
    shell:
        "shearcell gather {params.dirs} -o {output.csv} {params.reference}"


rule report_dumps:
    input:
        f"{RES}/summary.csv",
    output:
        html=f"{RES}/report/index.html",
    params:
        dirs=[f"{RES}/analyses/{n}" for n in SETS],
        target=",".join(f"{k}={v}" for k, v in config["target_error"].items()),
    shell:
        "shearcell report {params.dirs} -o {RES}/report --target {params.target}"
