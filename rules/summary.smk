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


rule report:
    input:
        summary=f"{RES}/summary.csv",
    output:
        html=f"{RES}/report/index.html",
        figures=[report(f"{RES}/report/{name}.png", category="figures", caption="../report/figure.rst")
                 for name in REPORT_FIGURES],
        tables=[f"{RES}/report/{t}.csv" for t in ("published", "sweep", "provenance", "run_length_for_target")],
    params:
        rundirs=[f"{RES}/runs/{name}" for name in RUNS],
        target=",".join(f"{k}={v}" for k, v in config["target_error"].items()),
    shell:
        "shearcell report {params.rundirs} -o {RES}/report --table {input.summary} --target {params.target}"
