# The stability suite: `snakemake --cores 2 stability` (reduced set, minutes on 2 cores);
# `--config stability_full=true` runs the full set (meant for a cluster).


rule stability:
    input:
        "config/stability.yaml",
    output:
        f"{RES}/stability/map.png",
        f"{RES}/stability/map.svg",
        f"{RES}/stability/cases.csv",
        f"{RES}/stability/stability.json",
    params:
        full="--full" if config.get("stability_full", False) else "",
        runs=f"{RES}/stability/runs",
        figures=f"{RES}/stability",
    shell:
        "python bench/bench_stability.py map energy --config {input} --out {params.runs} "
        "--figures {params.figures} --results {params.figures} --name stability {params.full}"
