# One scene -> one run directory.


rule scene:
    output:
        f"{RES}/runs/{{run}}/scene.yaml",
    params:
        text=lambda w: RUNS[w.run].to_yaml(),
    script:
        "../scripts/write_scene.py"


rule simulate:
    input:
        f"{RES}/runs/{{run}}/scene.yaml",
    output:
        meta=f"{RES}/runs/{{run}}/meta.json",
        timeseries=f"{RES}/runs/{{run}}/timeseries.txt",
    log:
        f"{RES}/runs/{{run}}/log.lammps",
    threads: config["mpi_ranks"]
    resources:
        tasks=config["mpi_ranks"],
    params:
        rundir=lambda w: f"{RES}/runs/{w.run}",
        timeout=config["timeout"],
    shell:
        "shearcell run {input} -o {params.rundir} --np {resources.tasks} --timeout {params.timeout}"
