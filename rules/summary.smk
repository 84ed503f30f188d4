# Per-run analysis, then one table for the sweep.


rule analyse:
    input:
        meta=f"{RES}/runs/{{run}}/meta.json",
    output:
        summary=f"{RES}/runs/{{run}}/summary.json",
        frames=f"{RES}/runs/{{run}}/frames.parquet",
    params:
        rundir=lambda w: f"{RES}/runs/{w.run}",
    shell:
        "shearcell analyse {params.rundir}"


rule summary:
    input:
        expand(f"{RES}/runs/{{run}}/summary.json", run=list(RUNS)),
    output:
        csv=f"{RES}/summary.csv",
        parquet=f"{RES}/summary.parquet",
    params:
        rundirs=[f"{RES}/runs/{name}" for name in RUNS],
        reference=f"--reference {config['reference']}" if config.get("reference") else "",
    shell:
        "shearcell gather {params.rundirs} -o {output.csv} {params.reference}"
