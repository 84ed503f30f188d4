# Per-run results -> one table for the sweep.


rule summary:
    input:
        expand(f"{RES}/runs/{{run}}/meta.json", run=list(RUNS)),
    output:
        csv=f"{RES}/summary.csv",
    params:
        rundirs=[f"{RES}/runs/{name}" for name in RUNS],
    shell:
        "shearcell tabulate {params.rundirs} -o {output.csv}"
