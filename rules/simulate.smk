# One scene -> one run directory. Every file a run writes is declared: the data files depend on
# the scene's observables, so runs are grouped by the files their decks write, one rule a group.
# A run is built in <run>/incomplete/ (not declared: a failed or interrupted run keeps its log and
# meta.json there, and the next attempt resumes from its checkpoint).

RUN_FILES = ["meta.json", "in.shear", "grains.data", "log.lammps", "shear_start.txt"]


def run_files(name):
    """Every file of a complete run folder, meta.json first."""
    return [f"{RES}/runs/{name}/{f}" for f in RUN_FILES + DECKS[name].outputs]


rule scene:
    output:
        f"{RES}/runs/{{run}}/scene.yaml",
    params:
        text=lambda w: RUNS[w.run].to_yaml(),
    resources:
        runtime=5,
        mem_mb=200,
    localrule: True
    script:
        "../scripts/write_scene.py"


MPI = {"mpi": "srun", "cpus_per_task": 1} if RANKS > 1 else {}
GROUPS = {}
for _name in RUNS:
    GROUPS.setdefault(tuple(DECKS[_name].outputs), []).append(_name)

_RULE_NAMES = {}
for _outputs in GROUPS:
    _rule_name = "simulate_" + "_".join(o.split(".")[0] for o in _outputs)
    if _rule_name in _RULE_NAMES.values():     # e.g. grains.bin (LAMMPS) and grains.txt (LIGGGHTS)
        _rule_name = "simulate_" + "_".join(o.replace(".", "_") for o in _outputs)
    _RULE_NAMES[_outputs] = _rule_name

for _outputs, _names in GROUPS.items():
    rule:
        name:
            _RULE_NAMES[_outputs]
        input:
            f"{RES}/runs/{{run}}/scene.yaml",
        output:
            [f"{RES}/runs/{{run}}/{f}" for f in RUN_FILES + list(_outputs)],
        wildcard_constraints:
            run="|".join(re.escape(n) for n in _names),
        threads: RANKS
        resources:
            runtime=lambda w: RESOURCES[w.run]["simulate"]["runtime"],
            mem_mb=lambda w: RESOURCES[w.run]["simulate"]["mem_mb"],
            disk_mb=lambda w: RESOURCES[w.run]["simulate"]["disk_mb"],
            tasks=RANKS,
            **MPI,
        # new attempts are new jobs (each with its own time limit), never a retry inside a job
        retries: 0 if workflow.remote_exec else max(RESOURCES[n]["simulate"]["attempts"] for n in _names) - 1
        # Snakemake reruns a job whose shell or params changed, deleting its outputs first: here that
        # would throw a finished simulation away. So they hold only what the run is (the scene, its
        # folder, the time limit), and shearcell run itself removes the analysis of a run that is
        # gone (Snakemake deleted its meta.json): that analysis is out of date from then on.
        params:
            rundir=lambda w: f"{RES}/runs/{w.run}",
            timeout=f"--timeout {config['timeout']}" if config["timeout"] else "",
        shell:
            "shearcell run {input} -o {params.rundir} --np {resources.tasks} {params.timeout}"
