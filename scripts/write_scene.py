"""Snakemake script: write one run's validated scene (params.text) to output[0] atomically."""
from pathlib import Path

out = Path(snakemake.output[0])  # noqa: F821 (provided by Snakemake)
tmp = out.with_name(out.name + ".tmp")
tmp.write_text(snakemake.params.text)  # noqa: F821
tmp.replace(out)
