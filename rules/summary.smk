# Per-run analysis, then one table for the sweep.


rule analyse:
    # the scene as well as the run's files: when a job rerunning the run starts, Snakemake deletes
    # the run's files (meta.json first), and a job stopped then leaves this analysis behind; the
    # scene, never deleted, keeps it out of date until the run is complete again
    input:
        lambda w: [f"{RES}/runs/{w.run}/scene.yaml", *run_files(w.run)],
    output:
        summary=f"{RES}/runs/{{run}}/summary.json",
        frames=f"{RES}/runs/{{run}}/frames.parquet",
        # written last: the analysis's files (the curves the scene asked for too) with their hashes
        manifest=f"{RES}/runs/{{run}}/manifest.json",
    resources:
        runtime=lambda w: RESOURCES[w.run]["analyse"]["runtime"],
        mem_mb=lambda w: RESOURCES[w.run]["analyse"]["mem_mb"],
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
    resources:
        runtime=10,
        mem_mb=1000,
    # light work on small files: on the submitting host, not a batch job of its own
    localrule: True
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
    resources:
        runtime=20,
        mem_mb=2000,
    localrule: True
    shell:
        "shearcell report {params.rundirs} -o {RES}/report --table {input.summary} --target {params.target}"
